"""``udv sim walking``: the walking stability loop as a library loop (section 5.2).

Per control period: the plant's load cells give the measured ZMP (their
centre of pressure, as the paper's test does), the gait plan gives the
desired ZMP, the walking controller (``udv_walking_ctrl``) turns the error
into slider voltages, the plant moves the sliders and the legs one step.

Measures (README, "Walking"):

* ``zmp_{x,y}_max_error_m``: largest |ZMP - ZMP_d| over the run (measured ZMP);
* ``zmp_{x,y}_overshoot_pct``: at each support-phase transition, the largest
  excursion of the ZMP beyond the new desired ZMP within the next phase,
  as a share of the desired ZMP's change at that transition; the mean over
  transitions;
* ``zmp_{x,y}_steady_state_error_m``: mean |ZMP - ZMP_d| over the second half
  of every phase (after the transition transients);
* ``level_max_{x,y}``, ``level_share_1_2_{x,y}``: the stability levels;
* ``slider_{x,y}_overshoot_pct``: the largest excursion of the slider beyond
  its target (the ADRC's tracked desired displacement) as a share of the
  target's peak-to-peak range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from udv_model import load_cells
from udv_sim_bridge.humanoid_plant import HumanoidPlant, WalkDisturbances
from udv_walking_ctrl.controller import WalkingController, WalkingParams


@dataclass
class WalkTrace:
    """Per-step record of a walking run: time [s]; measured (COP), true and desired ZMP, slider and
    its target [m], stability levels, voltages [V], each ``(N, 2)``; the support phase of each
    step; ``metrics``: :func:`walking_metrics` once computed."""

    t: np.ndarray
    zmp: np.ndarray  # (N, 2) measured (COP)
    zmp_true: np.ndarray
    zmp_d: np.ndarray
    level: np.ndarray  # (N, 2)
    slider: np.ndarray  # (N, 2)
    target: np.ndarray  # (N, 2) slider target (NaN for pid)
    u: np.ndarray  # (N, 2)
    support: np.ndarray
    metrics: dict = field(default_factory=dict)


def run_walking(controller: str, duration: float = 6.0, seed: int = 0, dt: float = 1e-3,
                params: WalkingParams | None = None,
                disturbances: WalkDisturbances = WalkDisturbances()) -> WalkTrace:
    """Run ``controller`` for ``duration`` [s] at step ``dt`` [s] on the humanoid plant; the trace
    with its metrics. ``params``: the walking parameters (default: the defaults for ``controller``)."""
    params = params or WalkingParams(controller=controller, control_rate_hz=1.0 / dt)
    ctrl = WalkingController(params)
    plant = HumanoidPlant(duration, dt, seed, disturbances)
    n = int(round(duration / dt))
    rec = {k: np.zeros((n, 2)) for k in ("zmp", "zmp_true", "zmp_d", "level", "slider", "target", "u")}
    t = np.zeros(n)
    support = np.empty(n, dtype=object)
    for k in range(n):
        f = plant.observe()
        try:
            zmp = load_cells.centre_of_pressure(f.load_cells, f.cell_positions)
            ux, uy, tel = ctrl.step(f.t, f.zmp_desired, zmp, f.slider_position, f.slider_velocity)
        except ValueError:  # no ground contact or a bad reading: hold
            zmp, ux, uy, tel = (np.nan, np.nan), 0.0, 0.0, {}
        plant.step((ux, uy))
        t[k] = f.t
        rec["zmp"][k] = zmp
        rec["zmp_true"][k] = f.zmp_true
        rec["zmp_d"][k] = f.zmp_desired
        rec["level"][k] = (tel.get("level_x", 0), tel.get("level_y", 0))
        rec["slider"][k] = f.slider_position
        rec["target"][k] = ((tel.get("rd1_x", np.nan), tel.get("rd1_y", np.nan)) if controller != "pid"
                            else (np.nan, np.nan))
        rec["u"][k] = (ux, uy)
        support[k] = f.support
    tr = WalkTrace(t, rec["zmp"], rec["zmp_true"], rec["zmp_d"], rec["level"], rec["slider"],
                   rec["target"], rec["u"], support)
    tr.metrics = walking_metrics(tr, controller)
    return tr


def walking_metrics(tr: WalkTrace, controller: str) -> dict:
    """The measures of the module doc for one trace, with ``controller`` named."""
    out: dict = {"controller": controller}
    err = tr.zmp - tr.zmp_d
    change = np.nonzero(tr.support[1:] != tr.support[:-1])[0] + 1
    bounds = list(change) + [len(tr.t)]
    for i, ax in enumerate("xy"):
        e = err[:, i]
        out[f"zmp_{ax}_max_error_m"] = float(np.nanmax(np.abs(e)))
        overs, sse = [], []
        for a, b in zip(bounds[:-1], bounds[1:]):
            jump = tr.zmp_d[a, i] - tr.zmp_d[a - 1, i] if a > 0 else 0.0
            seg_d = tr.zmp_d[a:b, i]
            swing = float(np.ptp(tr.zmp_d[max(a - (b - a), 0):b, i]))
            ref = max(abs(jump), swing, 1e-3)
            dev = tr.zmp[a:b, i] - seg_d
            sign = np.sign(np.mean(np.diff(tr.zmp_d[max(a - 20, 0):min(a + 20, b), i]))) or 1.0
            overs.append(max(0.0, float(np.nanmax(sign * dev))) / ref * 100.0)
            half = a + (b - a) // 2
            sse.append(float(np.nanmean(np.abs(e[half:b]))))
        # No support transition in the run (shorter than a phase): undefined, NaN (null in --json).
        out[f"zmp_{ax}_overshoot_pct"] = float(np.mean(overs)) if overs else math.nan
        out[f"zmp_{ax}_steady_state_error_m"] = float(np.mean(sse)) if sse else math.nan
        lv = tr.level[:, i]
        lv = lv[lv > 0]
        out[f"level_max_{ax}"] = int(lv.max()) if len(lv) else 0
        out[f"level_share_1_2_{ax}"] = float(np.mean(lv <= 2)) if len(lv) else 0.0
        tgt = tr.target[:, i]
        if np.all(np.isnan(tgt)):
            out[f"slider_{ax}_overshoot_pct"] = float("nan")
        else:
            rng = max(float(np.nanmax(tgt) - np.nanmin(tgt)), 1e-6)
            out[f"slider_{ax}_overshoot_pct"] = float(np.nanmax(np.abs(tr.slider[:, i] - tgt))) / rng * 100.0
    return out
