"""The supervisor's pure step: flags, automaton, and slider-command arbitration.

One call per control step, in this order (the node and the library loop
both follow it, which is what makes them agree step for step):

1. ``decide(frame)``: the flags U from the measured signals, then at most
   one transition of the automaton H (section 4.1).
2. The controller that was active *before* this step's decision
   (``decision.expected``) has computed its command from the same frame.
3. ``arbitrate(decision, commands)``: the one command the lower computer
   gets. Only the controller of the current mode drives a slider; in Q3 and
   Q4 both sliders hold (0 V); on the step of a transition both hold, and the
   newly active controller starts, from a reset state, on the next step.
   A command from a controller that is not the active one is a conflict:
   it is ignored and counted.

STydot (the guards into Q1 and Q2) is read as "slider motion under control
is demanded and possible": the lower computer reports the slider drive as
enabled (the operator's stability-control switch is on) and free of faults.
See ``flags.py`` for why a measured slider speed cannot be the reading.

The safe state (:class:`SafeHold`): while a sensor topic the supervisor
reads is stale (silent or bad for longer than its timeout), the automaton
is not stepped (its guards would be evaluated on signals it does not have)
and both sliders hold at 0 V, as in Q4, whatever the mode; the mode itself
is kept. When every topic is fresh again the next step is decided as usual,
so the graph comes back through the automaton's own transitions (e.g. S14
to Q4 when the vehicle has stopped meanwhile, or staying in Q1, where the
steering controller restarts from a reset state).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from udv_model.config import param
from udv_model.params import DEFAULT_SLIDER, DEFAULT_VEHICLE
from udv_model.signals import HOLD, SensorFrame, SliderCommand
from udv_supervisor.automaton import Automaton, Transition, controller_for
from udv_supervisor.flags import FlagDetector, Flags, FlagThresholds, Signals
from udv_supervisor.modes import Mode


@dataclass(frozen=True)
class SupervisorParams:
    """Parameters of :class:`SupervisorCore`; the supervisor's ``core.*`` parameters."""

    flags: FlagThresholds = field(default_factory=FlagThresholds)
    wheel_radius: float = param(DEFAULT_VEHICLE.wheel_radius, "hub-motor wheel radius for u_x", lo=0.05, hi=1.0, unit="m")
    voltage_limit: float = param(DEFAULT_SLIDER.x.u_max, "slider voltage limit", lo=0.1, hi=100.0, unit="V")


@dataclass(frozen=True)
class Decision:
    """One step's :meth:`SupervisorCore.decide`: time [s], flags U, mode and transition (section 4.1)."""

    t: float
    flags: Flags
    mode: Mode
    transition: Transition | None
    #: Controller whose command for this step the arbiter waits for.
    expected: str | None
    #: Controller active from the next step on.
    active: str | None


@dataclass
class SupervisorCore:
    """The supervisor's pure step (module docstring): flags, automaton H (section 4.1), arbiter.

    ``conflicts`` counts commands from a controller that was not the expected one,
    ``rejected`` the expected controller's commands that were not two finite voltages within the limit."""

    params: SupervisorParams = field(default_factory=SupervisorParams)
    conflicts: int = 0
    rejected: int = 0

    def __post_init__(self) -> None:
        self.detector = FlagDetector(self.params.flags)
        self.automaton = Automaton()

    @property
    def mode(self) -> Mode:
        """The automaton's current mode."""
        return self.automaton.mode

    def signals(self, frame: SensorFrame, theta_dot: float | Sequence[float] = 0.0) -> Signals:
        """The signals the flags are derived from: front-wheel angle [rad], wheel speed u_x [m/s],
        ``theta_dot`` (the leg joint speeds [rad/s], or one, not in the frame) and the slider drive's state."""
        return Signals(delta=frame.steering.angle, u_x=frame.wheels.speed(self.params.wheel_radius),
                       theta_dot=theta_dot, slider_enabled=frame.drive.enabled,
                       slider_healthy=not frame.drive.fault)

    def decide(self, frame: SensorFrame, theta_dot: float | Sequence[float] = 0.0) -> Decision:
        """Step 1 (module docstring): the flags U from the frame, then at most one transition of H."""
        expected = controller_for(self.automaton.mode)
        flags = self.detector.update(frame.stamp, self.signals(frame, theta_dot))
        tr = self.automaton.step(frame.stamp, flags)
        return Decision(frame.stamp, flags, self.automaton.mode, tr, expected,
                        controller_for(self.automaton.mode))

    def arbitrate(self, decision: Decision, commands: dict[str, SliderCommand]) -> SliderCommand:
        """The command for the lower computer this step (see module doc)."""
        for name in commands:
            if name != decision.expected:
                self.conflicts += 1
        if decision.transition is not None or decision.expected is None:
            return HOLD
        cmd = commands.get(decision.expected)
        if cmd is None:
            return HOLD
        v = cmd.voltage
        if len(v) != 2 or not all(math.isfinite(x) and abs(x) <= self.params.voltage_limit for x in v):
            self.rejected += 1
            return HOLD
        return cmd


@dataclass
class SafeHold:
    """The supervisor's safe state: entered on stale sensors, left when all are fresh.

    Entered while the lower computer's newest step announced its stop
    (``DriveStatus.stopping``: the end of a simulated scenario), the hold is
    :attr:`planned`: the same 0 V and paused automaton, but the silence is the
    announced end, not a fault, so it is reported as such (INFO, OK) and not
    counted in :attr:`entries` (its events are ``"stopped"`` and, should the
    data come back, ``"resumed"``, not ``"enter"`` and ``"exit"``). A step after
    the announcement voids it: if that step still has stale topics, the hold
    becomes a fault's (``"enter"``)."""

    active: bool = False
    entries: int = 0
    recoveries: int = 0
    reason: str = ""
    #: The present hold began after an announced stop.
    planned: bool = False
    #: Holds that began after an announced stop.
    planned_stops: int = 0

    def update(self, stale: dict[str, float], names: dict[str, str] | None = None,
               stop_announced: bool = False) -> str | None:
        """Feed one step's stale topics (key -> age [s]) and whether the newest sensor step
        announced the lower computer's stop; ``"enter"``, ``"exit"``, ``"stopped"``,
        ``"resumed"`` (class docstring) or None."""
        if stale:
            names = names or {}
            self.reason = "stale " + ", ".join(f"{names.get(k, k)} ({age:.3f} s)" for k, age in sorted(stale.items()))
            if not self.active:
                self.active = True
                self.planned = stop_announced
                if stop_announced:
                    self.planned_stops += 1
                    return "stopped"
                self.entries += 1
                return "enter"
            if self.planned and not stop_announced:  # steps again, and still stale: a fault now
                self.planned = False
                self.entries += 1
                return "enter"
            return None
        if self.active:
            self.active = False
            if self.planned:
                self.planned = False
                return "resumed"
            self.recoveries += 1
            return "exit"
        return None
