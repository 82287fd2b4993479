"""Upper-level decision controller: the hybrid automaton H = (X, Q, U, Y, Init, Inv, S, G).

Paper section 4.1.  ``X = (delta, u_x, theta_dot_i, y_dot)`` lives in the
signals that :class:`udv_supervisor.flags.FlagDetector` turns into the inputs
``U`` (:class:`~udv_supervisor.flags.Flags`); ``Q`` is
:class:`~udv_supervisor.modes.Mode`; the output ``Y = Q``; ``Init = Q4``.

Transitions ``S`` and guards ``G`` (item (7), (8), Fig. 7) -- exactly these
eight, no others::

    S13  Q1 -> Q3   STdelta = 0
    S31  Q3 -> Q1   STdelta = 1 and STydot = 1
    S24  Q2 -> Q4   STthetadot = 0
    S42  Q4 -> Q2   STthetadot = 1 and STydot = 1
    S34  Q3 -> Q4   STux = 0
    S43  Q4 -> Q3   STux = 1
    S14  Q1 -> Q4   STux = 0
    S41  Q4 -> Q1   STux = 1 and STdelta = 1 and STydot = 1

Checking for a transition (:func:`check_transition`) is separate from running
the mode's controller (:func:`controller_for`), as in upkie's spine and
lipm_walking_controller: one step evaluates the guards out of the current
mode, applies at most one transition, and the caller then runs the (new)
mode's controller.

Priority where several guards out of one mode hold at once
------------------------------------------------------------
The paper does not say; this module uses a fixed order (:data:`PRIORITY`):

* ``Q1``: ``S14`` before ``S13``.  Stopped and straightened at once: go to
  ``Q4`` directly (its invariant is the one that holds), not through ``Q3``.
  Stopping dominates because K (Eq. 7) is meaningless at ``u_x = 0``.
* ``Q3``: ``S34`` before ``S31``.  Stopped while the wheel is turned: park,
  do not start steering control of a vehicle that is not moving (same reason).
* ``Q4``: ``S41`` before ``S43``.  ``G(S41)`` implies ``G(S43)``; the more
  specific guard wins, so a start in a turn with stability control available
  goes ``Q4 -> Q1`` directly instead of ``Q4 -> Q3 -> Q1``.
* ``Q4`` conflict, ``G(S42)`` together with ``G(S43)`` (and possibly
  ``G(S41)``), i.e. ``STux = STthetadot = STydot = 1``: the wheels turn and the
  leg joints move at once, which is physically inconsistent (the vehicle is
  either in the vehicular or in the humanoid configuration).  The automaton
  *stays in Q4* (no transition, sliders hold) and reports the conflict
  (:func:`is_conflict`, :attr:`Automaton.conflict`); as soon as one of the
  flags drops, the remaining guard fires.  The rule is general: a conflict is
  two enabled guards whose targets lie in different configurations
  (vehicular ``{Q1, Q3}`` vs humanoid ``{Q2}``).  With ``STydot = 0`` only
  ``G(S43)`` holds and the automaton goes to ``Q3`` as the paper says (the
  sliders hold in ``Q3`` just as in ``Q4``).

Invariants and their gaps
-------------------------
:func:`invariant_holds` implements ``Inv(Q)`` (item (6)) literally, for
diagnostics only: the automaton never uses it to decide.  ``G`` does not
cover every way out of an invariant, so the automaton can sit in a mode
whose invariant is violated with no guard enabled:

* ``Q3`` with ``STdelta = 1, STydot = 0`` (a turn with the stability control
  switched off or the slider drive faulted): ``Inv(Q3)`` is violated, neither
  ``S31`` nor ``S34`` fires; the vehicle stays in ``Q3`` and turns
  *uncontrolled* (sliders hold).
* ``Q1`` with ``STydot = 0`` (stability control switched off, or slider fault,
  mid-turn) or ``STthetadot = 1``; ``Q2`` with ``STydot = 0`` or ``STux = 1``:
  the mode is kept and the controller keeps being selected; the lower level
  must cope with an unavailable slider.
* Under the STydot reading of :mod:`udv_supervisor.flags` (demand/possible,
  not measured slider speed), ``Inv(Q3)``/``Inv(Q4)``'s ``STydot = 0`` fails
  whenever stability control is merely enabled; :func:`invariant_violations`
  lists the offending flags so that diagnostics can tell these cases apart.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from typing import Optional

from .flags import Flags
from .modes import INIT, Mode

__all__ = [
    "Transition",
    "GUARDS",
    "PRIORITY",
    "INVARIANTS",
    "enabled_transitions",
    "is_conflict",
    "check_transition",
    "invariant_holds",
    "invariant_violations",
    "controller_for",
    "Automaton",
]


class Transition(enum.Enum):
    """The switching set ``S`` (section 4.1 (7)); value is ``(source, target)``."""

    S13 = (Mode.Q1, Mode.Q3)
    S31 = (Mode.Q3, Mode.Q1)
    S24 = (Mode.Q2, Mode.Q4)
    S42 = (Mode.Q4, Mode.Q2)
    S34 = (Mode.Q3, Mode.Q4)
    S43 = (Mode.Q4, Mode.Q3)
    S41 = (Mode.Q4, Mode.Q1)
    S14 = (Mode.Q1, Mode.Q4)

    def __init__(self, source: Mode, target: Mode) -> None:
        self.source: Mode = source
        self.target: Mode = target

    def guard(self, flags: Flags) -> bool:
        """``G(S)`` evaluated on the flags (section 4.1 (8))."""
        return GUARDS[self](flags)

    def __str__(self) -> str:
        return f"{self.name}({self.source.name}->{self.target.name})"


#: The guard conditions ``G`` (section 4.1 (8)), exactly as printed.
GUARDS: Mapping[Transition, Callable[[Flags], bool]] = {
    Transition.S13: lambda f: not f.st_delta,
    Transition.S31: lambda f: f.st_delta and f.st_ydot,
    Transition.S24: lambda f: not f.st_thetadot,
    Transition.S42: lambda f: f.st_thetadot and f.st_ydot,
    Transition.S34: lambda f: not f.st_ux,
    Transition.S43: lambda f: f.st_ux,
    Transition.S14: lambda f: not f.st_ux,
    Transition.S41: lambda f: f.st_ux and f.st_delta and f.st_ydot,
}

#: Outgoing transitions of each mode, highest priority first (module docstring).
PRIORITY: Mapping[Mode, tuple[Transition, ...]] = {
    Mode.Q1: (Transition.S14, Transition.S13),
    Mode.Q2: (Transition.S24,),
    Mode.Q3: (Transition.S34, Transition.S31),
    Mode.Q4: (Transition.S41, Transition.S43, Transition.S42),
}

#: ``Inv(Q)`` (section 4.1 (6)) as the one flag vector each mode admits.
INVARIANTS: Mapping[Mode, Flags] = {
    Mode.Q1: Flags(st_delta=True, st_ux=True, st_thetadot=False, st_ydot=True),
    Mode.Q2: Flags(st_delta=False, st_ux=False, st_thetadot=True, st_ydot=True),
    Mode.Q3: Flags(st_delta=False, st_ux=True, st_thetadot=False, st_ydot=False),
    Mode.Q4: Flags(st_delta=False, st_ux=False, st_thetadot=False, st_ydot=False),
}

# Configuration a mode belongs to; None for Q4, which both share.
_CONFIGURATION: Mapping[Mode, Optional[str]] = {
    Mode.Q1: "vehicular",
    Mode.Q3: "vehicular",
    Mode.Q2: "humanoid",
    Mode.Q4: None,
}

_CONTROLLERS: Mapping[Mode, Optional[str]] = {
    Mode.Q1: "steering",
    Mode.Q2: "walking",
    Mode.Q3: None,
    Mode.Q4: None,
}


def _check_args(mode: Mode, flags: Flags) -> Mode:
    if not isinstance(flags, Flags):
        raise TypeError(f"flags must be Flags, got {type(flags).__name__}")
    return Mode(mode)


def enabled_transitions(mode: Mode, flags: Flags) -> tuple[Transition, ...]:
    """Every transition out of ``mode`` whose guard holds, in priority order."""
    mode = _check_args(mode, flags)
    return tuple(tr for tr in PRIORITY[mode] if tr.guard(flags))


def is_conflict(mode: Mode, flags: Flags) -> bool:
    """True when enabled guards lead into different configurations.

    Only possible from ``Q4`` with ``STux = STthetadot = STydot = 1``.
    """
    configs = {_CONFIGURATION[tr.target] for tr in enabled_transitions(mode, flags)}
    configs.discard(None)
    return len(configs) > 1


def check_transition(mode: Mode, flags: Flags) -> Optional[Transition]:
    """The transition to take from ``mode`` under ``flags``, or ``None``.

    The highest-priority enabled guard of :data:`PRIORITY`; ``None`` when no
    guard holds or on a conflict (:func:`is_conflict`).  Pure function.
    """
    enabled = enabled_transitions(mode, flags)
    if not enabled or is_conflict(mode, flags):
        return None
    return enabled[0]


def invariant_violations(mode: Mode, flags: Flags) -> tuple[str, ...]:
    """Names of the flags that disagree with ``Inv(mode)`` (empty when it holds)."""
    mode = _check_args(mode, flags)
    expected = INVARIANTS[mode]
    names = ("st_delta", "st_ux", "st_thetadot", "st_ydot")
    return tuple(
        n for n in names if getattr(flags, n) != getattr(expected, n)
    )


def invariant_holds(mode: Mode, flags: Flags) -> bool:
    """``(x, u) in Inv(mode)`` (section 4.1 (6)); diagnostics only."""
    return not invariant_violations(mode, flags)


def controller_for(mode: Mode) -> Optional[str]:
    """Lower-level controller run in ``mode``: Q1 "steering", Q2 "walking", else None.

    ``None`` means no controller runs and the COM sliders hold (Q3, Q4).
    """
    return _CONTROLLERS[Mode(mode)]


class Automaton:
    """The running hybrid automaton: current mode, one step per flag sample.

    Starts in ``Init = Q4`` unless told otherwise.  :meth:`step` applies at
    most one transition and records it with its time in :attr:`history`.
    """

    def __init__(self, initial: Mode = INIT) -> None:
        self._initial = Mode(initial)
        self._mode = self._initial
        self._history: list[tuple[float, Transition]] = []
        self._t_last: Optional[float] = None
        self._flags: Optional[Flags] = None
        self._conflict = False

    @property
    def mode(self) -> Mode:
        """Current mode; also the output ``Y = Q``."""
        return self._mode

    @property
    def controller(self) -> Optional[str]:
        """:func:`controller_for` of the current mode."""
        return controller_for(self._mode)

    @property
    def history(self) -> tuple[tuple[float, Transition], ...]:
        """Every transition taken, as ``(t, transition)``, oldest first."""
        return tuple(self._history)

    @property
    def flags(self) -> Optional[Flags]:
        """Flags of the last step, ``None`` before the first."""
        return self._flags

    @property
    def conflict(self) -> bool:
        """True when the last step met conflicting guards and stayed."""
        return self._conflict

    @property
    def invariant_ok(self) -> Optional[bool]:
        """``Inv`` of the current mode under the last flags (``None`` before a step)."""
        if self._flags is None:
            return None
        return invariant_holds(self._mode, self._flags)

    def modes_visited(self) -> list[Mode]:
        """The initial mode followed by the target of every transition taken."""
        return [self._initial] + [tr.target for _, tr in self._history]

    def reset(self, initial: Optional[Mode] = None) -> None:
        """Back to ``initial`` (default: the constructor's), history cleared."""
        if initial is not None:
            self._initial = Mode(initial)
        self._mode = self._initial
        self._history.clear()
        self._t_last = None
        self._flags = None
        self._conflict = False

    def step(self, t: float, flags: Flags) -> Optional[Transition]:
        """Evaluate the guards out of the current mode at time ``t`` [s].

        Takes at most one transition (the one :func:`check_transition`
        returns) and returns it, or ``None``.  ``t`` must be finite and not
        earlier than the previous step's (``ValueError``).
        """
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"timestamp must be finite, got {t!r}")
        if self._t_last is not None and t < self._t_last:
            raise ValueError(f"timestamp went backwards: {t!r} < {self._t_last!r}")
        transition = check_transition(self._mode, flags)
        self._conflict = is_conflict(self._mode, flags)
        self._t_last = t
        self._flags = flags
        if transition is not None:
            self._mode = transition.target
            self._history.append((t, transition))
        return transition
