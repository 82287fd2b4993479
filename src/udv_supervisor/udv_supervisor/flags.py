"""Input flags U of the upper-level hybrid automaton (paper section 4.1, item (3)).

``U = (STdelta, STux, STthetadot, STydot)``; the paper defines each flag as
"the signal is non-zero".  Measured signals are never exactly zero, so
:class:`FlagDetector` turns them into flags with, per flag,

* an ON threshold and a lower OFF threshold on the absolute value
  (hysteresis): a flag that is off turns on when ``|x| >= on``; a flag that is
  on turns off when ``|x| < off``; a value in between keeps the flag as it is;
* a debounce time: a raw change must persist, at every sample, for
  ``debounce_s`` seconds of *signal* time (the timestamps passed to
  :meth:`FlagDetector.update`) before the flag follows it.  A glitch shorter
  than that never reaches the automaton.

Signals (section 6.1 names the sensors):

* ``STdelta``   from ``|delta|``, the front wheel angle [rad] (steering encoder);
* ``STux``      from ``|u_x|``, the driving speed [m/s] (hub-motor encoders);
* ``STthetadot`` from ``max_i |theta_dot_i|`` [rad/s] (leg joint encoders);
* ``STydot``    see below: a demand flag, not a measurement.

Reading of STydot
-----------------
The guards into the controlled modes, ``G(S31)``, ``G(S42)`` and ``G(S41)``,
ask for ``STydot = 1``.  But in ``Q3`` and ``Q4`` the sliders are held (the
invariants say ``STydot = 0`` there), so a *measured* slider speed could never
become non-zero before a controlled mode has been entered: read literally, the
controlled modes would be unreachable.  The faithful reading is therefore:

    ``STydot = 1`` means "slider motion under control is demanded and
    possible": the slider drive is enabled (the operator's stability-control
    switch is on) AND the slider drive is healthy (it reports no fault:
    ``DriveStatus.fault``, a hard stop; a stale encoder never gets this far,
    the supervisor node's safe state takes over first).

It is passed in as two booleans (:attr:`Signals.slider_enabled`,
:attr:`Signals.slider_healthy`), not thresholded; the detector still applies
the debounce to it, so a one-sample encoder dropout does not drop the flag.
A consequence: the paper's ``Inv(Q3)`` and ``Inv(Q4)`` (``STydot = 0``) read
"sliders not moving" and do not hold whenever the stability control is merely
*enabled* in those modes; see :func:`udv_supervisor.automaton.invariant_holds`.

The detector starts with every flag off, as ``Init`` (section 4.1, item (5)).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, fields
from typing import Optional, Union

from udv_model.config import param

__all__ = ["Flags", "FlagThresholds", "Signals", "FlagDetector"]


@dataclass(frozen=True)
class Flags:
    """The input vector ``U = (STdelta, STux, STthetadot, STydot)`` (section 4.1 (3))."""

    st_delta: bool = False
    st_ux: bool = False
    st_thetadot: bool = False
    st_ydot: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, str) or value not in (0, 1):
                raise ValueError(f"{f.name} must be a boolean, got {value!r}")
            object.__setattr__(self, f.name, bool(value))

    def as_tuple(self) -> tuple[bool, bool, bool, bool]:
        """``(STdelta, STux, STthetadot, STydot)``."""
        return (self.st_delta, self.st_ux, self.st_thetadot, self.st_ydot)

    def __str__(self) -> str:
        bits = "".join("1" if b else "0" for b in self.as_tuple())
        return f"U(delta,ux,thetadot,ydot)={bits}"

    @classmethod
    def all_combinations(cls) -> Iterator["Flags"]:
        """The 16 possible flag vectors, in binary order (STdelta is the MSB)."""
        for bits in range(16):
            yield cls(bool(bits & 8), bool(bits & 4), bool(bits & 2), bool(bits & 1))


@dataclass(frozen=True)
class FlagThresholds:
    """Hysteresis thresholds on ``|signal|`` and the debounce time; the supervisor's
    ``core.flags.*`` parameters (declared here, once, with their ranges and units).

    The OFF threshold must be strictly below the ON threshold; all values finite and
    ``>= 0``.  Call :meth:`validate` (the :class:`FlagDetector` does).
    """

    delta_on: float = param(0.005, "STdelta goes to 1 above this |front-wheel angle|", lo=0.0, hi=0.5, unit="rad")
    delta_off: float = param(0.002, "STdelta goes back to 0 below this |front-wheel angle|", lo=0.0, hi=0.5, unit="rad")
    u_x_on: float = param(0.3, "STux goes to 1 above this |speed|", lo=0.0, hi=10.0, unit="m/s")
    u_x_off: float = param(0.1, "STux goes back to 0 below this |speed|", lo=0.0, hi=10.0, unit="m/s")
    theta_dot_on: float = param(0.05, "STthetadot goes to 1 above this max |leg joint speed|", lo=0.0, hi=10.0, unit="rad/s")
    theta_dot_off: float = param(0.02, "STthetadot goes back to 0 below this", lo=0.0, hi=10.0, unit="rad/s")
    #: Applied to all four flags, STydot included.
    debounce_s: float = param(0.2, "a raw flag change must persist this long", lo=0.0, hi=5.0, unit="s")

    def validate(self) -> "FlagThresholds":
        """Raise ``ValueError`` naming the first bad field; return ``self``."""
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{f.name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{f.name} must be finite, got {value!r}")
            if value < 0.0:
                raise ValueError(f"{f.name} must be >= 0, got {value!r}")
        for name in ("delta", "u_x", "theta_dot"):
            on = getattr(self, f"{name}_on")
            off = getattr(self, f"{name}_off")
            if not off < on:
                raise ValueError(
                    f"{name}_off ({off!r}) must be < {name}_on ({on!r})"
                )
        return self


@dataclass(frozen=True)
class Signals:
    """One sample of the measured signals the flags are derived from.

    ``theta_dot`` is either one joint speed or the speeds of all leg joints
    (the flag uses ``max_i |theta_dot_i|``).  ``slider_enabled`` is the
    operator's stability-control switch; ``slider_healthy`` says the slider
    drive reports no fault (``SupervisorCore.signals``: ``not drive.fault``).
    """

    delta: float = 0.0
    u_x: float = 0.0
    theta_dot: Union[float, Sequence[float]] = 0.0
    slider_enabled: bool = False
    slider_healthy: bool = True

    def theta_dot_max_abs(self) -> float:
        """``max_i |theta_dot_i|``; ``ValueError`` for an empty joint list."""
        if isinstance(self.theta_dot, Iterable):
            values = [float(v) for v in self.theta_dot]
            if not values:
                raise ValueError("theta_dot is an empty joint list")
            # NaN must not vanish inside max(): check first.
            if not all(map(math.isfinite, values)):
                bad = next(v for v in values if not math.isfinite(v))
                raise ValueError(f"theta_dot contains a non-finite value: {bad!r}")
            return max(map(abs, values))
        return abs(float(self.theta_dot))


class _Channel:
    """Hysteresis + debounce for one flag."""

    __slots__ = ("state", "pending_since")

    def __init__(self) -> None:
        self.state = False
        self.pending_since: Optional[float] = None

    def step(self, t: float, raw: bool, debounce_s: float) -> None:
        if raw == self.state:
            self.pending_since = None
            return
        if self.pending_since is None:
            self.pending_since = t
        if t - self.pending_since >= debounce_s:
            self.state = raw
            self.pending_since = None


def _raw_from_hysteresis(state: bool, magnitude: float, on: float, off: float) -> bool:
    if state:
        return not magnitude < off
    return magnitude >= on


class FlagDetector:
    """Turns :class:`Signals` samples into :class:`Flags` (section 4.1 (3)).

    All flags start off (``Init``).  :meth:`update` must be called with
    non-decreasing timestamps; a timestamp going backwards, a non-finite
    timestamp and a non-finite signal raise ``ValueError`` and leave the
    detector unchanged (the caller is expected to reject such samples first).
    """

    def __init__(self, thresholds: FlagThresholds = FlagThresholds()) -> None:
        self._th = thresholds.validate()
        self._delta = _Channel()
        self._ux = _Channel()
        self._thetadot = _Channel()
        self._ydot = _Channel()
        self._t_last: Optional[float] = None

    @property
    def thresholds(self) -> FlagThresholds:
        """The validated thresholds."""
        return self._th

    @property
    def flags(self) -> Flags:
        """The current (debounced) flags."""
        return Flags(self._delta.state, self._ux.state, self._thetadot.state, self._ydot.state)

    @property
    def last_time(self) -> Optional[float]:
        """Timestamp of the last accepted sample, ``None`` before the first."""
        return self._t_last

    def reset(self) -> None:
        """Back to ``Init``: every flag off, no time seen."""
        for ch in (self._delta, self._ux, self._thetadot, self._ydot):
            ch.state = False
            ch.pending_since = None
        self._t_last = None

    def update(self, t: float, signals: Signals) -> Flags:
        """Feed one sample taken at ``t`` [s]; return the flags after it."""
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"timestamp must be finite, got {t!r}")
        if self._t_last is not None and t < self._t_last:
            raise ValueError(f"timestamp went backwards: {t!r} < {self._t_last!r}")
        delta = abs(float(signals.delta))
        u_x = abs(float(signals.u_x))
        if not math.isfinite(delta):
            raise ValueError(f"delta must be finite, got {signals.delta!r}")
        if not math.isfinite(u_x):
            raise ValueError(f"u_x must be finite, got {signals.u_x!r}")
        theta_dot = signals.theta_dot_max_abs()
        if not math.isfinite(theta_dot):
            raise ValueError(f"theta_dot must be finite, got {signals.theta_dot!r}")
        ydot_raw = bool(signals.slider_enabled) and bool(signals.slider_healthy)

        th = self._th
        db = th.debounce_s
        self._delta.step(
            t, _raw_from_hysteresis(self._delta.state, delta, th.delta_on, th.delta_off), db
        )
        self._ux.step(t, _raw_from_hysteresis(self._ux.state, u_x, th.u_x_on, th.u_x_off), db)
        self._thetadot.step(
            t,
            _raw_from_hysteresis(
                self._thetadot.state, theta_dot, th.theta_dot_on, th.theta_dot_off
            ),
            db,
        )
        self._ydot.step(t, ydot_raw, db)
        self._t_last = t
        return self.flags
