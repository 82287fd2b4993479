"""Section 2: whole control steps, and the ADRC beside pyadrc.

* Steering (Q1): :class:`udv_steering_ctrl.controller.SteeringController`
  with ``pid`` and ``fuzzy-pid`` on a steady turn's sensor frames.
* Walking (Q2): :class:`udv_walking_ctrl.controller.WalkingController` with
  ``pid``, ``vufc-adrc`` and ``vufc-adrc-kmeans`` (level grading) on noisy
  ZMP errors, both axes per step.
* The ADRC of one slider axis alone (:class:`udv_walking_ctrl.adrc.Adrc`:
  TD + discrete current ESO + SEF) beside pyadrc's ``StateSpace`` (discrete
  linear ADRC, order 2, same observer form) with the same bandwidths
  (section 5.2, X axis: w0 = 1000, wc = 200 rad/s, b0 = 0.08) on the same
  plant: the slider's ZOH model (:func:`udv_model.slider.zoh_matrices`)
  tracking a 0.05 m step. Each controller first runs its own closed loop; its
  recorded measurements are then replayed into a fresh controller, so only
  the controller call is timed and the replay reproduces the loop exactly.
"""

from __future__ import annotations

import numpy as np

from udv_supervisor.bench import Peer, Row, time_per_call

#: Targets of issue 6.
VUFC_STEP_S = 50e-6

_ADRC_STEP_M = 0.05


def _steering_frames(n: int) -> list:
    from udv_model.signals import (DriveStatus, ImuReading, SensorFrame, SliderReading, SteeringReading,
                                   WheelReading)

    return [SensorFrame(k * 1e-3, ImuReading(k * 1e-3, 0.2, 0.0, 2.9), WheelReading(k * 1e-3, (0.0,) * 4, (60.0,) * 4),
                        SteeringReading(k * 1e-3, 0.02), SliderReading(k * 1e-3, (-0.1 * k / n, 0.0), (0.0, 0.0)),
                        DriveStatus(k * 1e-3, True)) for k in range(n)]


def bench_controllers(n: int = 2000, repeats: int = 5) -> list[Row]:
    """Rows for the whole steering and walking steps."""
    from udv_steering_ctrl.controller import SteeringController, SteeringParams
    from udv_walking_ctrl.controller import WalkingController, WalkingParams

    rows = []
    frames = [(f,) for f in _steering_frames(n)]
    for ctrl in ("pid", "fuzzy-pid"):
        c = SteeringController(SteeringParams(controller=ctrl))
        med, sp, wall = time_per_call(c.step, frames, repeats=repeats, setup=c.reset)
        rows.append(Row(2, f"steering step, {ctrl}", med, "s", sp, extra={"wall_s": wall}))
    rng = np.random.default_rng(1)
    args = [(k * 1e-3, (0.0, 0.0), tuple(rng.normal(0, 0.02, 2)), tuple(rng.normal(0, 0.05, 2)))
            for k in range(n)]
    for ctrl in ("pid", "vufc-adrc", "vufc-adrc-kmeans"):
        w = WalkingController(WalkingParams(controller=ctrl))
        med, sp, wall = time_per_call(w.step, args, repeats=repeats, setup=w.reset)
        target = f"< {VUFC_STEP_S * 1e6:g} µs" if ctrl == "vufc-adrc-kmeans" else ""
        rows.append(Row(2, f"walking step (2 axes), {ctrl}", med, "s", sp, target=target,
                        met=(med < VUFC_STEP_S) if target else None, extra={"wall_s": wall}))
    return rows


def _closed_loop(control, n: int, dt: float) -> tuple[list[float], list[float]]:
    """Run ``u = control(y, r)`` on the X slider plant; returns the measured
    positions and the voltages."""
    from udv_model.params import DEFAULT_SLIDER
    from udv_model.slider import zoh_matrices

    Ad, Bd = zoh_matrices(DEFAULT_SLIDER.x, dt)
    a11, a12, a21, a22 = (float(v) for v in Ad.ravel())
    b1, b2 = (float(v) for v in np.ravel(Bd))
    umax = DEFAULT_SLIDER.x.u_max
    y = v = 0.0
    ys, us = [], []
    for _ in range(n):
        ys.append(y)
        u = control(y, _ADRC_STEP_M)
        u = umax if u > umax else -umax if u < -umax else u
        us.append(u)
        y, v = a11 * y + a12 * v + b1 * u, a21 * y + a22 * v + b2 * u
    return ys, us


def bench_adrc(n: int = 2000, repeats: int = 5) -> list[Row]:
    """The ADRC part alone beside pyadrc (one row); at least 3 s of loop,
    so that both have settled on the step."""
    n = max(n, 3000)
    from udv_model.params import DEFAULT_SLIDER
    from udv_walking_ctrl.adrc import Adrc, AdrcParams

    dt = 1e-3
    p = AdrcParams()
    umax = DEFAULT_SLIDER.x.u_max

    def ours_factory():
        return Adrc(p, dt, umax)

    ctl = ours_factory()
    ys, _ = _closed_loop(lambda y, r: ctl.step(r, y).u, n, dt)
    args = [(_ADRC_STEP_M, y) for y in ys]
    holder = {}

    def reset_ours() -> None:
        holder["c"] = ours_factory()

    def step_ours(r: float, y: float) -> None:
        holder["c"].step(r, y)

    med, sp, wall = time_per_call(step_ours, args, repeats=repeats, setup=reset_ours)
    err_ours = abs(ys[-1] - _ADRC_STEP_M)
    try:
        import pyadrc
    except ImportError:
        peer = Peer("pyadrc", None, "s", note="not installed (make bench installs it)")
        return [Row(2, "ADRC of one axis (TD + ESO + SEF)", med, "s", sp, [peer],
                    target="no slower than pyadrc", met=None)]

    def fac():
        return pyadrc.StateSpace(order=2, delta=dt, b0=p.b0, w_cl=p.omega_c, k_eso=p.omega_o / p.omega_c,
                                 m_lim=(-umax, umax))

    state = {"c": fac(), "u": 0.0}

    def ctl_py(y: float, r: float) -> float:
        state["u"] = state["c"](y, state["u"], r)
        return state["u"]

    ys_py, _ = _closed_loop(ctl_py, n, dt)
    args_py = [(y, _ADRC_STEP_M) for y in ys_py]

    def reset_py() -> None:
        state["c"] = fac()
        state["u"] = 0.0

    med_py, sp_py, wall_py = time_per_call(ctl_py, args_py, repeats=repeats, setup=reset_py)
    err_py = abs(ys_py[-1] - _ADRC_STEP_M)
    peer = Peer("pyadrc 0.6.1 StateSpace (ESO + SEF, no TD)", med_py, "s", sp_py, med_py / med,
                f"|error| after {n * dt:g} s: ours {err_ours:.1e} m, pyadrc {err_py:.1e} m")
    return [Row(2, "ADRC of one axis (TD + ESO + SEF), X slider plant", med, "s", sp, [peer],
                target="no slower than pyadrc", met=med <= med_py,
                extra={"final_error_m": err_ours, "pyadrc_final_error_m": err_py,
                       "wall_s": {"ours": wall, "pyadrc": wall_py}})]


def bench_steps(n: int = 2000, repeats: int = 5) -> list[Row]:
    """All of section 2."""
    return bench_controllers(n, repeats) + bench_adrc(n, repeats)
