"""Loop-period and latency statistics for the real-time loops (pure, no rclpy).

:class:`LoopStats` takes the wall time of each loop iteration (one control
step handled) and keeps the recent periods; :class:`LatencyStats` takes one
latency per step (sensor stamp to command out). Both keep a fixed window of
the most recent samples in a preallocated ring buffer, so adding a sample is
O(1) and allocation-free, and :meth:`summary` (called at the diagnostics rate,
1 Hz) computes mean, p99 and max over that window. Overrun counts are totals
since the start.

An *overrun* is a period longer than ``overrun_factor`` times the nominal
period: a step that came (or was handled) that much later than the clock
demands. The figures are reported on ``/diagnostics`` by
:class:`udv_msgs_py.node_tools.Diagnostics.timing`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class _Window:
    """The last ``size`` float samples."""

    def __init__(self, size: int) -> None:
        if size < 1:
            raise ValueError(f"window size must be at least 1, got {size}")
        self.buf = np.empty(size)
        self.size = size
        self.i = 0
        self.count = 0  # samples ever added

    def add(self, x: float) -> None:
        self.buf[self.i] = x
        self.i = (self.i + 1) % self.size
        self.count += 1

    def values(self) -> np.ndarray:
        return self.buf[: min(self.count, self.size)]

    def clear(self) -> None:
        self.i = 0
        self.count = 0


@dataclass(frozen=True)
class Summary:
    """Statistics of one window, in seconds (NaN where there are no samples)."""

    n: int  # samples in the window
    total: int  # samples since the start
    mean: float
    p99: float
    max: float
    min: float

    def as_ms(self, prefix: str) -> dict[str, str]:
        """Key-values for ``/diagnostics`` (milliseconds, three decimals)."""
        def ms(x: float) -> str:
            return "nan" if math.isnan(x) else f"{1e3 * x:.3f}"
        return {f"{prefix}.mean_ms": ms(self.mean), f"{prefix}.p99_ms": ms(self.p99),
                f"{prefix}.max_ms": ms(self.max), f"{prefix}.min_ms": ms(self.min),
                f"{prefix}.samples": str(self.total)}


def percentile(v: np.ndarray, q: float) -> float:
    """``np.percentile(v, q)`` (its default, linear interpolation between the two samples around
    rank ``q / 100 * (n - 1)``) from one partial sort of those two ranks. On a window of 2000: 4 µs
    against 42 µs for ``np.percentile``'s general machinery (back to back); in each node's 1 Hz
    diagnostics, on the control loop's thread, the percentiles took over half of the tick (the sim
    bridge's: 0.4 of 0.68 ms under cProfile, one-process graph at 1 kHz)."""
    n = len(v)
    if n == 0:
        raise ValueError("percentile of no samples")
    rank = q / 100.0 * (n - 1)
    lo = int(math.floor(rank))
    hi = min(lo + 1, n - 1)
    part = np.partition(v, (lo, hi))
    a, b = float(part[lo]), float(part[hi])
    return a + (b - a) * (rank - lo)


def _summary(w: _Window) -> Summary:
    v = w.values()
    if len(v) == 0:
        nan = float("nan")
        return Summary(0, w.count, nan, nan, nan, nan)
    return Summary(len(v), w.count, float(v.mean()), percentile(v, 99), float(v.max()), float(v.min()))


class LoopStats:
    """Periods between successive iterations of a loop of nominal ``period_s``."""

    def __init__(self, period_s: float, window: int = 2000, overrun_factor: float = 1.5) -> None:
        if not (period_s > 0 and math.isfinite(period_s)):
            raise ValueError(f"loop period must be positive and finite, got {period_s}")
        if not overrun_factor > 1.0:
            raise ValueError(f"overrun_factor must exceed 1, got {overrun_factor}")
        self.period_s = period_s
        self.limit_s = overrun_factor * period_s
        self.w = _Window(window)
        self.last: float | None = None
        self.overruns = 0

    def tick(self, t_s: float) -> None:
        """One iteration at monotonic time ``t_s`` [s]."""
        if self.last is not None:
            dt = t_s - self.last
            self.w.add(dt)
            if dt > self.limit_s:
                self.overruns += 1
        self.last = t_s

    def restart(self) -> None:
        """Forget the last tick (e.g. after the loop was paused on purpose)."""
        self.last = None

    def summary(self) -> Summary:
        """Statistics of the periods in the window [s]."""
        return _summary(self.w)

    def as_values(self, prefix: str = "loop_period") -> dict[str, str]:
        """The period's figures as ``/diagnostics`` key-values under ``prefix``
        (:meth:`Summary.as_ms`), with the nominal period [ms] and the overruns (total and
        percent of the periods)."""
        s = self.summary()
        vals = s.as_ms(prefix)
        vals[f"{prefix}.nominal_ms"] = f"{1e3 * self.period_s:.3f}"
        vals[f"{prefix}.overruns"] = str(self.overruns)
        vals[f"{prefix}.overrun_pct"] = f"{100.0 * self.overruns / s.total:.3f}" if s.total else "nan"
        return vals


class LatencyStats:
    """Latencies (e.g. sensor stamp to command publication), one per step.

    A negative latency can only come from clocks that disagree (two hosts
    without time synchronisation); it is kept, and ``min`` shows it.
    """

    def __init__(self, window: int = 2000) -> None:
        self.w = _Window(window)

    def add(self, latency_s: float) -> None:
        """One latency [s]; a non-finite one is left out."""
        if math.isfinite(latency_s):
            self.w.add(latency_s)

    def summary(self) -> Summary:
        """Statistics of the latencies in the window [s]."""
        return _summary(self.w)

    def as_values(self, prefix: str = "latency") -> dict[str, str]:
        """The latency's figures as ``/diagnostics`` key-values under ``prefix``
        (:meth:`Summary.as_ms`)."""
        return self.summary().as_ms(prefix)


class RealTimeFactor:
    """Simulated seconds per wall second between successive :meth:`update` calls: how much of
    the wall clock's speed a real-time simulation held (1.0: on time). An rclpy timer that
    fires late skips the periods it missed, so a loop that cannot keep its rate runs slower
    than the wall clock instead of catching up; this is how far."""

    def __init__(self) -> None:
        self.last: tuple[float, float] | None = None

    def update(self, sim_s: float, wall_s: float) -> float | None:
        """The factor since the last call (None on the first call, or when no wall time passed)."""
        last, self.last = self.last, (sim_s, wall_s)
        if last is None or not wall_s > last[1]:
            return None
        return (sim_s - last[0]) / (wall_s - last[1])
