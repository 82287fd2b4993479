"""Step-response figures of Table 5, computed from a trajectory.

For a response y(t) that starts at y0 when control switches on (t_on) and
should reach the target r:

* steady-state error [%]: |mean(y over the last ``tail_s``) - r| / |r| * 100
  (relative to the step when r = 0);
* overshoot [%]: max excursion beyond r, as a share of the step |r - y0|;
* rise time [s]: from the first crossing of 10 % of the step to the first
  crossing of 90 %;
* settling time [s]: from t_on until y stays within +-2 % of the step
  around r (the MATLAB ``stepinfo`` convention: 2 % of the peak error).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class StepMetrics:
    """Table 5's figures of one response: steady-state error and overshoot [%], rise and settling
    time [s] (NaN where not reached), the value at t_on and the mean over the tail."""

    steady_state_error_pct: float
    overshoot_pct: float
    rise_time_s: float
    settling_time_s: float
    initial: float
    final: float

    def as_dict(self) -> dict:
        """The fields as a dict."""
        return asdict(self)


def step_metrics(t: np.ndarray, y: np.ndarray, target: float, t_on: float,
                 tail_s: float = 1.0, band: float = 0.02) -> StepMetrics:
    """The :class:`StepMetrics` of ``y(t)`` stepping to ``target`` from ``t_on`` [s] (see the module
    doc); ``tail_s`` [s] and ``band`` (share of the step) for the steady state and settling."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.shape != y.shape or t.ndim != 1 or len(t) < 3:
        raise ValueError("t and y must be 1-D arrays of the same length (>= 3)")
    on = t >= t_on
    if not on.any():
        raise ValueError(f"no samples after t_on = {t_on}")
    i0 = int(np.argmax(on))
    y0 = float(y[i0])
    step = target - y0
    if step == 0:
        raise ValueError("response starts at the target: no step")
    ts, ys = t[i0:], y[i0:]
    tail = ys[ts >= ts[-1] - tail_s]
    final = float(np.mean(tail))
    sse = abs(final - target) / abs(target if target != 0 else step) * 100.0
    progress = (ys - y0) / step  # 0 at start, 1 at target
    over = max(0.0, float(np.max(progress)) - 1.0) * 100.0

    def first_cross(level: float) -> float:
        idx = np.nonzero(progress >= level)[0]
        return float(ts[idx[0]]) if len(idx) else math.nan

    rise = first_cross(0.9) - first_cross(0.1)
    outside = np.nonzero(np.abs(progress - 1.0) > band)[0]
    if len(outside) == 0:
        settle = 0.0
    elif outside[-1] == len(ts) - 1:
        settle = math.nan  # never settled within the run
    else:
        settle = float(ts[outside[-1] + 1] - ts[0])
    return StepMetrics(sse, over, rise, settle, y0, final)
