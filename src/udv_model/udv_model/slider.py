"""COM slider electromechanics, Eq. 1-4: ``y'' = -a y' + b0 u``.

``a = Bz/J`` and ``b0 = Ka Kt r_g/J`` come from :class:`SliderAxisParams`.
The state of one axis is ``[y, y']`` (m, m/s); for the two-axis mechanism
(:class:`SliderParams`) it is a ``(2, 2)`` array whose rows are the X and Y
axes. Voltages are saturated to ``+-u_max``.

:func:`step` discretises exactly under a zero-order hold (closed-form matrix
exponential of the 2x2 system) and enforces the rail's hard end stops: a
step that would leave the rail ends at the stop, and the velocity is zeroed
if it points into the stop (a plastic impact). :func:`derivatives` is the
pure continuous-time Eq. 4 (with voltage saturation, without end stops).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from udv_model.params import SliderAxisParams, SliderParams

__all__ = [
    "axis_constants",
    "derivatives",
    "limit_voltage",
    "rail_guard",
    "saturate",
    "state_space",
    "step",
    "zoh_matrices",
]

Params = SliderAxisParams | SliderParams

#: Below this |a dt| the ZOH integrals use their Taylor series.
_SERIES_LIMIT = 1e-3


def axis_constants(params: Params) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(a, b0, u_max, hard_stop)`` as arrays: shape ``()`` for one axis,
    ``(2,)`` (X, Y) for :class:`SliderParams`."""
    axes = params.axes if isinstance(params, SliderParams) else None
    if axes is None:
        p = params
        return (np.asarray(p.a, float), np.asarray(p.b0, float),
                np.asarray(p.u_max, float), np.asarray(p.hard_stop, float))
    return (np.array([p.a for p in axes]), np.array([p.b0 for p in axes]),
            np.array([p.u_max for p in axes]), np.array([p.hard_stop for p in axes]))


def saturate(u: ArrayLike, params: Params) -> np.ndarray | float:
    """Clip the voltage to ``+-u_max`` (per axis)."""
    _, _, u_max, _ = axis_constants(params)
    return np.clip(np.asarray(u, float), -u_max, u_max)


def state_space(params: SliderAxisParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``x' = A x + B u`` of one axis, ``x = [y, y']``."""
    A = np.array([[0.0, 1.0], [0.0, -params.a]])
    B = np.array([[0.0], [params.b0]])
    return A, B


def _phi(a: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``e = exp(-a dt)``, ``phi1 = int_0^dt e^{-a s} ds``,
    ``phi2 = int_0^dt (dt - s) e^{-a s} ds``; exact also for ``a -> 0``."""
    a = np.asarray(a, float)
    x = a * dt
    small = np.abs(x) < _SERIES_LIMIT
    a_safe = np.where(small, 1.0, a)
    e = np.exp(-x)
    phi1 = np.where(small, dt * (1.0 - x / 2.0 + x * x / 6.0 - x ** 3 / 24.0),
                    -np.expm1(-x) / a_safe)
    phi2 = np.where(small, dt * dt * (0.5 - x / 6.0 + x * x / 24.0 - x ** 3 / 120.0),
                    (dt - phi1) / a_safe)
    return e, phi1, phi2


def zoh_matrices(params: SliderAxisParams, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation ``x[k+1] = Ad x[k] + Bd u[k]`` of one axis."""
    if dt < 0:
        raise ValueError(f"dt must be >= 0, got {dt!r}")
    e, phi1, phi2 = (float(v) for v in _phi(params.a, dt))
    Ad = np.array([[1.0, phi1], [0.0, e]])
    Bd = params.b0 * np.array([[phi2], [phi1]])
    return Ad, Bd


def derivatives(state: ArrayLike, u: ArrayLike, params: Params) -> np.ndarray:
    """``[y', y'']`` of Eq. 4 with the voltage saturated (no end stops).

    ``state``: ``(..., 2)`` for one axis, ``(2, 2)`` for both axes.
    """
    a, b0, _, _ = axis_constants(params)
    s = np.asarray(state, float)
    u_sat = saturate(u, params)
    v = s[..., 1]
    return np.stack([v, -a * v + b0 * u_sat], axis=-1)


class ZohStepper:
    """:func:`step` with the ZOH constants of one ``dt`` computed once (the
    plants call it every control period; the arithmetic is :func:`step`'s)."""

    __slots__ = ("a", "b0", "u_max", "hard", "e", "phi1", "phi2", "dt", "_one")

    def __init__(self, params: Params, dt: float) -> None:
        if dt < 0:
            raise ValueError(f"dt must be >= 0, got {dt!r}")
        self.dt = dt
        self.a, self.b0, self.u_max, self.hard = axis_constants(params)
        self.e, self.phi1, self.phi2 = _phi(self.a, dt)
        cols = [np.atleast_1d(c) for c in (self.u_max, self.b0, self.hard, self.phi1, self.phi2, self.e)]
        self._one = tuple(tuple(float(c[i]) for c in cols) for i in range(len(cols[0])))

    def step(self, state: ArrayLike, u: ArrayLike) -> np.ndarray:
        """:func:`step` with this stepper's ``dt`` and constants: ``[y, y']`` after ``dt`` (Eq. 4)."""
        s = np.asarray(state, float)
        u_sat = np.clip(np.asarray(u, float), -self.u_max, self.u_max)
        b0, hard = self.b0, self.hard
        y, v = s[..., 0], s[..., 1]
        y_new = y + self.phi1 * v + b0 * self.phi2 * u_sat
        v_new = self.e * v + b0 * self.phi1 * u_sat
        hi = y_new >= hard
        lo = y_new <= -hard
        y_new = np.where(hi, hard, np.where(lo, -hard, y_new))
        v_new = np.where(hi & (v_new > 0), 0.0, v_new)
        v_new = np.where(lo & (v_new < 0), 0.0, v_new)
        return np.stack([y_new, v_new], axis=-1)

    def step_one(self, y: float, v: float, u: float, axis: int | None = None) -> tuple[float, float]:
        """:meth:`step` of one axis in plain floats: ``(y, v)`` after ``dt``.

        ``axis`` (0 = X, 1 = Y) picks the axis when the stepper holds both."""
        u_max, b0, hard, phi1, phi2, e = self._one[0 if axis is None else axis]
        u_sat = min(max(u, -u_max), u_max)
        y_new = y + phi1 * v + b0 * phi2 * u_sat
        v_new = e * v + b0 * phi1 * u_sat
        if y_new >= hard:
            return hard, (0.0 if v_new > 0 else v_new)
        if y_new <= -hard:
            return -hard, (0.0 if v_new < 0 else v_new)
        return y_new, v_new


def step(state: ArrayLike, u: ArrayLike, dt: float, params: Params) -> np.ndarray:
    """Advance ``dt`` seconds with ``u`` held (ZOH), saturated, with end stops.

    Exact for Eq. 4 while the slider stays off the stops. A position beyond
    ``+-hard_stop`` is clamped to the stop and a velocity pointing into the
    stop is set to zero. (:class:`ZohStepper` caches the constants of one dt.)
    """
    return ZohStepper(params, dt).step(state, u)


def rail_guard(position: float, velocity: float, u: float, axis: SliderAxisParams,
               margin: float = 0.8) -> tuple[float, str | None]:
    """The lower computer's rail protection for one axis: ``(u, reason)``.

    Eq. 4 has no brake: at 0 V the slider coasts ``v/a`` further (0.5 m at
    1 m/s), so cutting the voltage at the soft limit is not enough. The
    guard limits the speed toward a rail end to what full reverse voltage
    can still stop before the soft limit,
    ``v_allowed = sqrt(2 * margin * b0 * u_max * d)`` with ``d`` the distance
    left to the soft limit; faster than that it brakes with ``-u_max``. At
    or beyond the soft limit, no voltage pushing further out is applied.
    ``reason`` is None when ``u`` passes unchanged.
    """
    direction = 1.0 if velocity > 0 else -1.0 if velocity < 0 else 0.0
    if direction != 0.0:
        d = axis.soft_limit - direction * position
        v_allowed = (2.0 * margin * axis.b0 * axis.u_max * max(d, 0.0)) ** 0.5
        if abs(velocity) > v_allowed:
            return -direction * axis.u_max, "rail_brake"
    if (position >= axis.soft_limit and u > 0) or (position <= -axis.soft_limit and u < 0):
        return 0.0, "soft_limit"
    return u, None


def limit_voltage(position: float, velocity: float, u: float, axis: SliderAxisParams,
                  enabled: bool = True) -> tuple[float, tuple[str, ...]]:
    """The lower computer's last line of defence on one axis's voltage command: ``(u, reasons)``.

    A non-finite ``u`` becomes 0, one beyond ``u_max`` is clamped to it; with the stability
    switch off (``enabled`` False) no control voltage is applied; then :func:`rail_guard`, which
    brakes even with the switch off. ``reasons`` names each intervention in that order
    (``non_finite_voltage``, ``voltage_clamped``, ``rail_brake`` / ``soft_limit``), empty when
    ``u`` passed unchanged (the switch off is no intervention)."""
    why: tuple[str, ...] = ()
    if not math.isfinite(u):
        u, why = 0.0, ("non_finite_voltage",)
    elif abs(u) > axis.u_max:
        u, why = math.copysign(axis.u_max, u), ("voltage_clamped",)
    if not enabled:
        u = 0.0
    u, guard = rail_guard(position, velocity, u, axis)
    if guard is not None:
        why += (guard,)
    return u, why
