"""One walking-node step without ROS: gait clock + load cells + slider -> voltages.

The node (:mod:`udv_walking_ctrl.node`) is a thin adapter around
:class:`WalkingStepper`; tests drive the stepper directly.

Per step (the topic contract's gait clock convention,
``udv_msgs_py.topics.GAIT_CLOCK_CONVENTION``):

1. gait clock idle: no gait to stabilise, hold (0 V); the controller is
   reset at the next step on which the clock runs again;
2. the shared gait plan (:class:`GaitReference`) at the step's plan time
   gives the desired ZMP and where the eight load cells are;
3. the measured ZMP is their centre of pressure
   (:func:`udv_model.load_cells.centre_of_pressure`);
4. :meth:`WalkingController.step` turns the error into voltages.

Anything invalid (a plan time beyond the plan, all cells unloaded, a
non-finite value) holds that step at 0 V and names the reason; the
controller's state is kept, as the library loop
(:func:`udv_supervisor.walk_loop.run_walking`) does. The voltage handed
on is always finite and within the limit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from udv_model import gait, load_cells
from udv_walking_ctrl.controller import WalkingController, WalkingParams

#: Per-axis entries of the telemetry vector (``udv_msgs_py`` topic ``walking_state``).
AXIS_FIELDS = ("e", "ec", "level", "zeta", "xi", "gamma", "yd", "target", "u")
STATE_LABELS = ("plan_time", "walking", "ok") + tuple(f"{k}_{a}" for a in "xy" for k in AXIS_FIELDS)
_TEL = {"e": "e", "ec": "ec", "level": "level", "zeta": "zeta", "xi": "xi", "gamma": "gamma", "yd": "yd",
        "target": "rd1", "u": "u"}


class GaitReference:
    """The shared gait plan, read at a plan time: desired ZMP and cell positions."""

    def __init__(self, horizon_s: float, dt: float, plan: gait.GaitPlan | None = None) -> None:
        self.dt = dt
        self.plan = plan if plan is not None else gait.plan(horizon_s, dt)
        hp = self.plan.params
        self.sole = load_cells.Sole.of(hp)  # the humanoid plant's cells
        self.n = len(self.plan.t)

    def index(self, plan_time: float) -> int:
        """Plan sample of ``plan_time`` [s]; ``ValueError`` outside the plan."""
        if not math.isfinite(plan_time):
            raise ValueError(f"gait clock: plan time {plan_time!r} is not finite")
        k = int(round(plan_time / self.dt))
        if not 0 <= k < self.n:
            raise ValueError(f"gait clock: plan time {plan_time:.6g} s is outside the gait plan "
                             f"(0 .. {(self.n - 1) * self.dt:.6g} s; parameter gait_horizon_s)")
        return k

    def at(self, plan_time: float) -> tuple[tuple[float, float], tuple[tuple[float, float], ...]]:
        """``(zmp_desired (x, y), the eight cells' (x, y))`` at ``plan_time``."""
        k = self.index(plan_time)
        p = self.plan  # rows as floats (tolist): a numpy scalar costs about a µs in what follows
        zx, zy = p.zmp_desired[k].tolist()
        return (zx, zy), load_cells.cell_coordinates(p.sole_left[k].tolist(), p.sole_right[k].tolist(), self.sole)


@dataclass
class StepResult:
    """One :meth:`WalkingStepper.step`: voltages (X, Y) [V], whether walking and ok, the ZMPs [m],
    why it held (``error``) and the controller's telemetry."""

    u: tuple[float, float]
    walking: bool
    ok: bool
    plan_time: float = 0.0
    zmp_desired: tuple[float, float] | None = None
    zmp: tuple[float, float] | None = None
    error: str | None = None
    telemetry: dict = field(default_factory=dict)

    def state_vector(self) -> list[float]:
        """Telemetry in :data:`STATE_LABELS` order (NaN where not computed)."""
        out = [self.plan_time, 1.0 if self.walking else 0.0, 1.0 if self.ok else 0.0]
        for a in "xy":
            for k in AXIS_FIELDS:
                out.append(float(self.telemetry.get(f"{_TEL[k]}_{a}", math.nan)))
        return out


class WalkingStepper:
    """The walking node's step (module docstring)."""

    def __init__(self, params: WalkingParams, reference: GaitReference,
                 controller: WalkingController | None = None) -> None:
        self.p = params
        self.ref = reference
        self.ctrl = controller if controller is not None else WalkingController(params)
        self.walking = False

    def retune(self, params: WalkingParams) -> None:
        """New tunable parameters from the next step on (:meth:`WalkingController.retune`)."""
        self.ctrl.retune(params)
        self.p = params

    def reset(self) -> None:
        """Reset the controller; the next walking step counts as the gait's start."""
        self.ctrl.reset()
        self.walking = False

    def hold(self, why: str, walking: bool = False) -> StepResult:
        """A held step: 0 V, not ok, ``why`` as the error; the controller is not touched."""
        return StepResult((0.0, 0.0), walking, False, error=why)

    def step(self, walking: bool, plan_time: float, forces: Sequence[float] | np.ndarray,
             slider_pos: Sequence[float] | np.ndarray,
             slider_vel: Sequence[float] | np.ndarray | None = None) -> StepResult:
        """One step (module docstring): gait clock ``walking`` and ``plan_time`` [s], the eight
        load-cell ``forces`` [N], slider encoder position ``(x, y)`` [m] and velocity [m/s]
        (``None``: at rest). 0 V and ok while not walking; invalid input holds at 0 V with the
        reason in ``error``."""
        if not walking:
            self.walking = False
            return StepResult((0.0, 0.0), False, True)
        if not self.walking:  # the gait (re)starts: the controller starts from scratch
            self.ctrl.reset()
            self.walking = True
        res = StepResult((0.0, 0.0), True, False, plan_time=plan_time)
        try:
            res.zmp_desired, cells = self.ref.at(plan_time)
            res.zmp = load_cells.centre_of_pressure(forces, cells)
            ux, uy, tel = self.ctrl.step(plan_time, res.zmp_desired, res.zmp, slider_pos, slider_vel)
        except ValueError as exc:
            res.error = str(exc)
            return res
        lim = self.p.voltage_limit
        if not all(math.isfinite(v) and abs(v) <= lim for v in (ux, uy)):  # never expected: last guard
            res.error = f"controller output ({ux!r}, {uy!r}) V is not finite or beyond {lim:g} V"
            return res
        res.u, res.ok, res.telemetry = (ux, uy), True, tel
        return res
