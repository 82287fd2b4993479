"""Scenarios: what the driver does over time, and how long a run lasts.

A scenario is a pure function of time, ``drive(t) -> DriveCommand``, plus an
initial speed. The driver node publishes it on ``/udv/cmd_drive``; the
library loop calls it directly. Both therefore feed the plant the same
inputs at the same step.

* ``steady-turn`` (section 5.1): a steady turn at 0.3 g; the stability
  control switch goes on during the turn.
* ``mission``: park, straight, steady turn, straight, park, walk, park
  (Q4, Q3, Q1, Q3, Q4, Q2, Q4).
* ``walk`` (section 5.2 through the graph): the robot stands in the humanoid
  state, the lower computer brings the legs into the gait's first posture
  (the leg joints move: Q4 -> Q2), walks 6 s on the gait plan, stops (Q4).
* ``circular-test`` (section 6.2): fixed front-wheel angle on a 15 m circle,
  speed raised so that a_y grows by at most 0.5 m/s^2 per step up to 5 m/s^2,
  left and right, three runs each, without and then with control.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

from udv_model import paper
from udv_model.signals import DriveCommand

#: Speed of the section 5.1 steady turn [m/s] (54 km/h; chosen, the paper
#: gives only a_y = 0.3 g). Radius u^2/a_y = 76.5 m.
STEADY_TURN_SPEED = 15.0


def smoothstep(t: float, t0: float, t1: float) -> float:
    """0 before t0, 1 after t1, C1-smooth cubic in between."""
    if t <= t0:
        return 0.0
    if t >= t1:
        return 1.0
    s = (t - t0) / (t1 - t0)
    return s * s * (3.0 - 2.0 * s)


def steady_state_angle(speed: float, lateral_acc: float, K: float, L: float) -> float:
    """Front-wheel angle for a steady turn (Eq. 7 solved for delta)."""
    radius = speed * speed / lateral_acc
    return L / radius * (1.0 + K * speed * speed)


@dataclass(frozen=True)
class Segment:
    """A named phase of a scenario and the mode the automaton is to be in by its end.

    The contract (:func:`segment_faults`): within ``[t0, t1)`` the automaton changes mode at
    most once, into ``expected_mode``, and is in it at ``t1``. The entry takes what the
    flags' debounce and the driver's ramps take, so a segment may begin in the mode before."""

    name: str
    t0: float
    t1: float
    expected_mode: int


def segment_faults(segments: tuple[Segment, ...], first_mode: int,
                   transitions: list[tuple[float, int]]) -> list[str]:
    """How a run's mode timeline breaks its scenario's segments (:class:`Segment`); empty when
    it keeps every one. ``first_mode``: the mode of the run's first step; ``transitions``:
    ``(t, target mode)`` in time order, ``t`` the step time the supervisor took it at."""
    faults = []
    for s in segments:
        mode = first_mode
        for t, target in transitions:
            if t > s.t0:
                break
            mode = target
        seen = [mode] + [target for t, target in transitions if s.t0 < t < s.t1]
        if seen[-1] != s.expected_mode or len(seen) > 2:
            faults.append(f"{s.name} ({s.t0:g}-{s.t1:g} s): modes {' -> '.join(f'Q{m}' for m in seen)}, "
                          f"expected to end in Q{s.expected_mode} after at most one transition")
    return faults


@dataclass(frozen=True)
class WalkSchedule:
    """When the lower computer plays the gait (humanoid state).

    From ``t_humanoid`` the robot is in the humanoid configuration (standing,
    legs at the parked posture, the soles carry the weight); at ``t_init``
    the gait initiation moves the legs to the gait's first posture over
    ``init_duration`` (this joint motion is what raises STthetadot); from
    ``t_gait`` the gait plan plays for ``walk_duration``; then the legs stop.
    """

    t_humanoid: float
    t_init: float
    init_duration: float
    walk_duration: float

    @property
    def t_gait(self) -> float:
        """When the gait plan starts playing [s]: the end of the gait initiation."""
        return self.t_init + self.init_duration

    @property
    def t_stop(self) -> float:
        """When the legs stop [s]: the end of the walk."""
        return self.t_gait + self.walk_duration

    def validate(self) -> None:
        """Raise ValueError unless ``0 <= t_humanoid <= t_init`` and both durations are positive."""
        if not (0.0 <= self.t_humanoid <= self.t_init and self.init_duration > 0.0 and self.walk_duration > 0.0):
            raise ValueError(f"walk schedule needs 0 <= t_humanoid <= t_init and positive durations, got {self}")


@dataclass(frozen=True)
class Scenario:
    """A scenario (module docstring): the driver's input ``drive(t)`` over ``duration`` [s] from
    ``initial_speed`` [m/s], and the segments its mode timeline must keep."""

    name: str
    duration: float
    drive: Callable[[float], DriveCommand]
    initial_speed: float = 0.0
    segments: tuple[Segment, ...] = ()
    #: Time the stability-control switch goes on (for the Table 5 metrics).
    control_on: float | None = None
    meta: dict = field(default_factory=dict)
    #: Humanoid state and gait, or None for a vehicular-only run.
    walk: WalkSchedule | None = None


def steady_turn(L: float, K0: float = paper.K_UNCONTROLLED, t_on: float = 3.0,
                duration: float = 9.0, speed: float = STEADY_TURN_SPEED) -> Scenario:
    """Section 5.1: already at speed, steer into a 0.3 g turn, then switch on."""
    delta = steady_state_angle(speed, paper.STEADY_TURN_LATERAL_G * paper.GRAVITY, K0, L)

    def drive(t: float) -> DriveCommand:
        return DriveCommand(speed, delta * smoothstep(t, 0.5, 1.5), t >= t_on)

    return Scenario("steady-turn", duration, drive, initial_speed=speed, control_on=t_on,
                    segments=(Segment("straight", 0.0, 0.5, 3), Segment("turn, control off", 1.5, t_on, 3),
                              Segment("turn, control on", t_on, duration, 1)),
                    meta={"speed": speed, "front_wheel_angle": delta})


def mission(L: float, K0: float = paper.K_UNCONTROLLED, speed: float = STEADY_TURN_SPEED,
            walk_duration: float = 6.0) -> Scenario:
    """Park, straight, steady turn (controlled), straight, park, walk (controlled), park.

    The modes Q4, Q3, Q1, Q3, Q4, Q2, Q4. After the second park the robot is
    in the humanoid configuration (the transformation itself is not
    modelled: it happens while parked); the stability-control switch goes
    on again, the gait initiation moves the legs (Q4 -> Q2), the robot walks
    ``walk_duration`` seconds and stops (Q2 -> Q4).
    """
    delta = steady_state_angle(speed, paper.STEADY_TURN_LATERAL_G * paper.GRAVITY, K0, L)
    t_go, t_turn, t_unturn, t_stop, t_park = 1.0, 6.0, 12.0, 15.0, 21.0
    # 1.5 s standing: the lower computer centres the sliders (deformable.py).
    sched = WalkSchedule(t_humanoid=t_park, t_init=t_park + 1.5, init_duration=0.5, walk_duration=walk_duration)
    t_end = sched.t_stop + 0.8

    def drive(t: float) -> DriveCommand:
        v = speed * (smoothstep(t, t_go, t_go + 4.0) - smoothstep(t, t_stop, t_stop + 4.0))
        d = delta * (smoothstep(t, t_turn, t_turn + 0.8) - smoothstep(t, t_unturn, t_unturn + 0.8))
        return DriveCommand(v, d, t_turn <= t < t_unturn + 0.8 or t >= sched.t_humanoid)

    return Scenario("mission", t_end, drive, control_on=t_turn, walk=sched,
                    segments=(Segment("park", 0.0, t_go, 4), Segment("straight", t_go, t_turn, 3),
                              Segment("steady turn", t_turn, t_unturn, 1),
                              Segment("straight", t_unturn, t_stop, 3), Segment("park", t_stop + 4.0, t_park, 4),
                              Segment("walk", sched.t_gait, sched.t_stop, 2),
                              Segment("park (standing)", sched.t_stop + 0.3, t_end, 4)),
                    meta={"speed": speed, "front_wheel_angle": delta, "walk_duration": walk_duration})


def walk(L: float, t_init: float = 0.5, init_duration: float = 0.5, walk_duration: float = 6.0,
         t_after: float = 0.8) -> Scenario:
    """Standing humanoid: gait initiation, ``walk_duration`` s of walking (Q2), stop (Q4).

    The stability-control switch is on throughout; the wheels stand still.
    ``L`` is unused (same signature as the other scenarios).
    """
    sched = WalkSchedule(0.0, t_init, init_duration, walk_duration)
    sched.validate()
    end = sched.t_stop + t_after

    def drive(t: float) -> DriveCommand:
        return DriveCommand(0.0, 0.0, True)

    return Scenario("walk", end, drive, control_on=0.0, walk=sched,
                    segments=(Segment("park (standing)", 0.0, t_init, 4),
                              Segment("walk", sched.t_gait, sched.t_stop, 2),
                              Segment("park (standing)", sched.t_stop + 0.3, end, 4)),
                    meta={"walk_duration": walk_duration})


@dataclass(frozen=True)
class CircularPlan:
    """Speed schedule of the fixed-steering-angle test (section 6.2)."""

    direction: int  # +1 left, -1 right
    delta: float
    speeds: tuple[float, ...]
    t_step: float
    t_measure: float


def circular_plan(L: float, K: float, direction: int, t_step: float = 4.0,
                  t_measure: float = 1.0, u_min: float = 2.0) -> CircularPlan:
    """Speeds whose linear-model a_y rises by 0.5 m/s^2 per step to 5 m/s^2.

    delta is fixed at L/R0 (1 + K u_min^2): the 15 m circle at the lowest
    stable speed u_min. For each target a_y the speed solves
    a_y = u^2 delta / (L (1 + K u^2)).
    """
    r0 = paper.CIRCLE_RADIUS_M
    delta = L / r0 * (1.0 + K * u_min * u_min)
    n = int(round(paper.CIRCLE_AY_MAX / paper.CIRCLE_AY_STEP_MAX))
    speeds = [u_min]
    for j in range(1, n + 1):
        ay = j * paper.CIRCLE_AY_STEP_MAX
        speeds.append(math.sqrt(ay * L / (delta - K * L * ay)))
    return CircularPlan(direction, direction * delta, tuple(speeds), t_step, t_measure)


def circular_test(L: float, K_plan: float = paper.K_UNCONTROLLED, t_step: float = 4.0,
                  runs_per_direction: int = paper.CIRCLE_RUNS_PER_DIRECTION) -> Scenario:
    """Three left and three right runs without control, then the same with control
    (``runs_per_direction``: fewer, for a shorter test)."""
    if runs_per_direction < 1:
        raise ValueError(f"runs_per_direction must be >= 1, got {runs_per_direction}")
    runs = []
    for controlled in (False, True):
        for direction in (+1, -1):
            for _ in range(runs_per_direction):
                runs.append((controlled, circular_plan(L, K_plan, direction, t_step)))
    settle = 3.0  # control on, slider settles, before the first measurement
    run_len = settle + t_step * len(runs[0][1].speeds)
    segments = []
    for i, (controlled, plan) in enumerate(runs):
        t0 = i * run_len
        segments.append(Segment(f"{'with' if controlled else 'without'} control, "
                                f"{'left' if plan.direction > 0 else 'right'}", t0, t0 + run_len,
                                1 if controlled else 3))

    def drive(t: float) -> DriveCommand:
        i = min(int(t // run_len), len(runs) - 1)
        controlled, plan = runs[i]
        tr = t - i * run_len
        j = max(0, min(int((tr - settle) // plan.t_step), len(plan.speeds) - 1)) if tr > settle else 0
        return DriveCommand(plan.speeds[j], plan.delta, controlled)

    return Scenario("circular-test", run_len * len(runs), drive, initial_speed=runs[0][1].speeds[0],
                    segments=tuple(segments), meta={"runs": runs, "run_len": run_len, "settle": settle})


def by_name(name: str, L: float) -> Scenario:
    """The scenario ``name`` (one of SCENARIOS) with its defaults, for the wheelbase ``L`` [m];
    ValueError for another name."""
    table = {"steady-turn": steady_turn, "mission": mission, "circular-test": circular_test, "walk": walk}
    if name not in table:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(table)}")
    return table[name](L)


SCENARIOS = ("steady-turn", "mission", "circular-test", "walk")
