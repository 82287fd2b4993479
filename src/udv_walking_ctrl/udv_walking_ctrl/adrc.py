"""Linear ADRC of one COM slider axis (paper section 4.2-3, Eq. 19-37).

Plant (Eq. 4, 19): ``y'' = f + b0 u`` with ``f`` the total disturbance (the
viscous term ``-Bz/J y'`` and anything the model omits) and ``b0`` the input
coefficient (``paper.SLIDER_B0`` = 0.08 on both axes, section 5.2). One
control period runs, in this order:

1. **Tracking differentiator** (Eq. 27-28): the desired displacement ``y_d``
   from the fuzzy controller is smoothed into ``rd1`` (tracking signal) and
   ``rd2`` (its derivative) by Han's time-optimal ``fhan``, forward-Euler in
   time exactly as Eq. 27 prints it. ``|rd2(k+1) - rd2(k)| <= r dt``: the
   reference never asks for more acceleration than the speed factor ``r``.
   Eq. 28 as printed omits ``sgn(v)`` in the branch ``|v| > p0``
   (``w = rd2 + (w0 - p)/2``); Han's fhan, and any working TD, has
   ``w = rd2 + sgn(v) (w0 - p)/2``, which is implemented (without the sign a
   reference below the target would be driven away from it).
2. **Linear extended state observer** (Eq. 20-26): ``z -> [y, y', f]``.
3. **State error feedback** (Eq. 29, 37): ``u = kp (rd1 - z1) + kd (rd2 - z2)``
   with ``kp = wc^2``, ``kd = 2 wc`` and ``u0 = (u - z3)/b0``, saturated to
   ``+-u_max``. The *saturated* voltage (or the one the caller reports with
   :meth:`Adrc.notify_applied`, e.g. after a soft-limit cut) is what the
   observer is fed on the next period: the observer models the plant, so it
   must see the input the plant got (anti-windup of the ESO; fed the
   unsaturated value, ``z3`` would absorb the missing acceleration as a huge
   fake disturbance and the loop would wind up).

ESO discretisation (why not forward Euler)
------------------------------------------
The paper gives the continuous observer, poles at ``-w0`` (Eq. 25-26,
``L = [3 w0, 3 w0^2, w0^3]``), with ``w0 = 1000`` (X) and ``1200`` rad/s (Y)
(section 5.2). At the 1 kHz control rate ``w0 dt = 1`` and ``1.2``: the
observer is as fast as the sampling, and the discretisation decides whether it
works. Forward Euler, ``z += dt (A z + B u + L (y - z1))``, has the error
matrix ``I + dt (A - L C)`` with the triple eigenvalue ``1 - w0 dt``: 0 for X
and -0.2 for Y at 1 kHz. That is still inside the unit circle, but it is no
longer an approximation of the continuous observer (a non-positive real pole
alternates sign each sample; the continuous pole maps to ``exp(-w0 dt)`` =
0.37 / 0.30), and it leaves the unit circle for ``w0 dt > 2``: the Y observer
at 500 Hz, or ``w0 > 2000`` rad/s at 1 kHz, is unstable. See
:func:`euler_eso_error_matrix`.

This module therefore implements the **discrete current observer** of
Miklosovic, Radke and Gao ("Discrete implementation and generalization of the
extended state observer", ACC 2006; also the form used by ``pyadrc``). The
extended model (Eq. 20, ``f`` piecewise constant) is discretised exactly under
a zero-order hold,

    Ad = [[1, T, T^2/2], [0, 1, T], [0, 0, 1]],   Bd = b0 [T^2/2, T, 0]^T,

and every period the prediction is corrected with the *current* measurement:

    z-  = Ad z(k-1) + Bd u(k-1)             (predict, applied voltage)
    z   = z- + Lc (y(k) - z-_1)             (correct with y(k))

so the estimation error obeys ``e(k) = (I - Lc C) Ad e(k-1)``. With
``beta = exp(-w0 T)`` (the continuous poles ``-w0`` mapped by ``z = e^{sT}``)
the gains

    Lc = [1 - beta^3,  3/(2T) (1 - beta)^2 (1 + beta),  (1 - beta)^3 / T^2]

make the characteristic polynomial of ``(I - Lc C) Ad`` exactly
``(z - beta)^3`` (:func:`eso_error_matrix`; the tests check it). Since
``0 < beta < 1`` for every ``w0 > 0`` and ``T > 0``, the observer is stable at
*any* sampling rate, and as ``T -> 0`` the gains tend to the continuous
``L = [3 w0, 3 w0^2, w0^3]`` times ``T`` (Eq. 26). Using ``y(k)`` rather than
``y(k-1)`` also removes the one-sample delay of the predictor form.

The state-error feedback (Eq. 29, 37) acts on the same ZOH double
integrator that the observer compensates the plant to, ``y'' = b0 u0``. The
paper's continuous gains ``kp = wc^2, kd = 2 wc`` put the closed loop's poles
at ``-wc`` (double); sampled, with ``a = wc T``, its characteristic polynomial
is ``z^2 - (2 - a^2/2 - 2a) z + (1 - 2a + a^2/2)``, which Jury's test gives
stable only for ``a < 1`` (``1 + trace + det = 4 - 4a``). At 1 kHz
``a = 0.2 / 0.25``; at 200 Hz, the real-time default, ``a = 1.0`` for X (a
pole at ``z = -1``) and ``1.25`` for Y (a pole at ``-1.70``): the sliders
chattered at +-24 V from one step to the next (seen in a soak, 100 Hz
bang-bang; the ZMP barely showed it). So the SEF gains are placed like the
observer's, the continuous poles mapped by ``z = e^{sT}``: with
``p = exp(-wc T)`` the state feedback ``[kp, kd]`` on the ZOH double integrator
has the characteristic polynomial ``(z - p)^2`` when

    kp = (1 - p)^2 / T^2,   kd = (1 - p)(3 + p) / (2T)      (:func:`sef_gains`)

(trace ``2 - kp T^2/2 - kd T = 2p``, determinant ``1 - kd T + kp T^2/2 = p^2``),
stable at every rate, and tending to ``wc^2, 2 wc`` as ``T -> 0``. At 1 kHz
they are 18 % and 13 % below the continuous ones for X (``a = 0.2``); the
continuous gains' poles there are 0.854 and 0.726 instead of 0.819 twice.

The paper does not give the TD's ``r`` and ``h0``; the defaults are argued
next to ``_TD_R`` and ``_TD_H0`` below. All arithmetic in :meth:`Adrc.step`
is plain Python on floats (a few microseconds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from udv_model import paper
from udv_model.config import param
from udv_model.params import DEFAULT_SLIDER

__all__ = [
    "Adrc",
    "AdrcOutput",
    "AdrcParams",
    "AdrcParamsY",
    "TrackingDifferentiator",
    "eso_error_matrix",
    "eso_gains",
    "eso_model",
    "euler_eso_error_matrix",
    "fhan",
]

#: TD speed factor default [m/s^2]: the bound on the smoothed target's
#: acceleration. The battery's acceleration moves the ZMP too (Eq. 15: by
#: ``-(m_s/M)(z_b/g) y''``, 1.9 cm per m/s^2; the cart-table zero of
#: ``udv_model.humanoid.slider_zmp_transfer``), so a fast slider fights its own
#: correction: 0.05 m/s^2 keeps that term under 1 mm (a 0.1 m move takes
#: about 2.8 s), and measured over seeds 0-2 of ``udv sim walking`` it gives a
#: lower RMS ZMP error than 0.2 or 1.0 (docs/parameters.md, section 14).
_TD_R = 0.05
#: TD filter factor default [s]: 5 control periods at 1 kHz.
_TD_H0 = 0.005


@dataclass(frozen=True)
class AdrcParams:
    """ADRC gains of one axis; the defaults are the X axis of section 5.2."""

    omega_o: float = param(paper.ADRC_X_OMEGA_O, "ESO bandwidth w0 (section 5.2)",
                           lo=1.0, hi=1e5, unit="rad/s", tunable=True)
    omega_c: float = param(paper.ADRC_X_OMEGA_C, "controller bandwidth wc: the sampled loop's two poles at "
                           "exp(-wc dt) (sef_gains; kp = wc^2, kd = 2 wc of Eq. 37 as dt -> 0)",
                           lo=0.1, hi=1e4, unit="rad/s", tunable=True)
    b0: float = param(paper.SLIDER_B0, "input coefficient b0 = Ka Kt rg / J (Eq. 19, section 5.2)",
                      lo=1e-6, hi=1e3, unit="m/(s^2 V)", tunable=True)
    td_r: float = param(_TD_R, "tracking-differentiator speed factor r: acceleration bound of the smoothed "
                        "reference (Eq. 28; not in the paper; small, as the battery's acceleration "
                        "moves the ZMP the wrong way)",
                        lo=1e-3, hi=1e4, unit="m/s^2", tunable=True)
    td_h0: float = param(_TD_H0, "tracking-differentiator filter factor h0 (Eq. 28; >= the control period)",
                         lo=1e-5, hi=1.0, unit="s", tunable=True)

    def validate(self) -> None:
        """Raise ``ValueError`` unless every gain and TD factor is positive and finite."""
        for name in ("omega_o", "omega_c", "b0", "td_r", "td_h0"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"AdrcParams.{name} must be positive and finite, got {v!r}")


@dataclass(frozen=True)
class AdrcParamsY(AdrcParams):
    """ADRC gains of the Y axis (section 5.2: w0 = 1200, wc = 250, b0 = 0.08)."""

    omega_o: float = param(paper.ADRC_Y_OMEGA_O, "ESO bandwidth w0 (section 5.2)",
                           lo=1.0, hi=1e5, unit="rad/s", tunable=True)
    omega_c: float = param(paper.ADRC_Y_OMEGA_C, "controller bandwidth wc: the sampled loop's two poles at "
                           "exp(-wc dt) (sef_gains; kp = wc^2, kd = 2 wc of Eq. 37 as dt -> 0)",
                           lo=0.1, hi=1e4, unit="rad/s", tunable=True)


class AdrcOutput(NamedTuple):
    """One ADRC period: voltage, smoothed reference, observer state."""

    u: float  #: saturated voltage [V]
    rd1: float  #: TD tracking signal [m]
    rd2: float  #: TD derivative [m/s]
    z1: float  #: estimated displacement [m]
    z2: float  #: estimated velocity [m/s]
    z3: float  #: estimated total disturbance f [m/s^2]
    saturated: bool  #: the unsaturated u0 exceeded +-u_max, or was not finite (then u = 0)


# ---------------------------------------------------------------------------
# matrices (for analysis and tests; the hot path uses the scalars)
# ---------------------------------------------------------------------------
def eso_model(b0: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact ZOH discretisation ``(Ad, Bd, C)`` of the extended model Eq. 20."""
    _check_dt(dt)
    Ad = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    Bd = b0 * np.array([0.5 * dt * dt, dt, 0.0])
    C = np.array([1.0, 0.0, 0.0])
    return Ad, Bd, C


def eso_gains(omega_o: float, dt: float) -> tuple[float, float, float]:
    """Current-observer gains ``Lc`` placing all three poles at ``exp(-w0 dt)``."""
    _check_dt(dt)
    if not (math.isfinite(omega_o) and omega_o > 0.0):
        raise ValueError(f"omega_o must be positive and finite, got {omega_o!r}")
    beta = math.exp(-omega_o * dt)
    ob = 1.0 - beta
    return (1.0 - beta ** 3, 1.5 * ob * ob * (1.0 + beta) / dt, ob ** 3 / (dt * dt))


def sef_gains(omega_c: float, dt: float) -> tuple[float, float]:
    """State-error feedback gains ``(kp, kd)`` placing the sampled loop's two poles at
    ``exp(-wc dt)`` (module docstring); ``(wc^2, 2 wc)`` in the limit ``dt -> 0`` (Eq. 37)."""
    _check_dt(dt)
    if not (math.isfinite(omega_c) and omega_c > 0.0):
        raise ValueError(f"omega_c must be positive and finite, got {omega_c!r}")
    p = math.exp(-omega_c * dt)
    op = 1.0 - p
    return (op * op / (dt * dt), op * (3.0 + p) / (2.0 * dt))


def sef_closed_loop_matrix(kp: float, kd: float, dt: float) -> np.ndarray:
    """``Ad - Bd [kp, kd]`` of the ZOH double integrator ``y'' = u`` (the plant the
    observer leaves the SEF, with ``b0`` divided out): its eigenvalues are the loop's poles."""
    _check_dt(dt)
    Ad = np.array([[1.0, dt], [0.0, 1.0]])
    Bd = np.array([0.5 * dt * dt, dt])
    return Ad - np.outer(Bd, [kp, kd])


def eso_error_matrix(omega_o: float, dt: float) -> np.ndarray:
    """Discrete observer error matrix ``(I - Lc C) Ad``: ``e(k) = M e(k-1)``.

    Its eigenvalues are all ``exp(-omega_o dt)``, inside the unit circle for
    every ``omega_o, dt > 0``.
    """
    Ad, _, C = eso_model(1.0, dt)
    Lc = np.asarray(eso_gains(omega_o, dt))
    return (np.eye(3) - np.outer(Lc, C)) @ Ad


def euler_eso_error_matrix(omega_o: float, dt: float) -> np.ndarray:
    """Error matrix ``I + dt (A - L C)`` of the forward-Euler ESO, for contrast.

    ``L = [3 w0, 3 w0^2, w0^3]`` (Eq. 26); the eigenvalues are ``1 - w0 dt``
    (triple): unstable for ``w0 dt > 2``.
    """
    _check_dt(dt)
    w = omega_o
    A_LC = np.array([[-3.0 * w, 1.0, 0.0], [-3.0 * w * w, 0.0, 1.0], [-w ** 3, 0.0, 0.0]])  # Eq. 23
    return np.eye(3) + dt * A_LC


def fhan(x1: float, x2: float, r: float, h0: float) -> float:
    """Han's time-optimal synthesis function ``fst`` of Eq. 28.

    ``x1 = rd1 - y_d``, ``x2 = rd2``; returns an acceleration in ``[-r, r]``.
    """
    p = r * h0
    p0 = h0 * p
    v = x1 + h0 * x2
    if v > p0:
        w = x2 + 0.5 * (math.sqrt(p * p + 8.0 * r * v) - p)
    elif v < -p0:
        w = x2 - 0.5 * (math.sqrt(p * p - 8.0 * r * v) - p)
    else:
        w = x2 + v / h0
    if w > p:
        return -r
    if w < -p:
        return r
    return -r * w / p


class TrackingDifferentiator:
    """Discrete fastest tracking differentiator, Eq. 27-28."""

    def __init__(self, r: float, h0: float, dt: float) -> None:
        _check_dt(dt)
        for name, v in (("r", r), ("h0", h0)):
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"tracking differentiator {name} must be positive and finite, got {v!r}")
        self.r = float(r)
        self.h0 = float(h0)
        self.dt = float(dt)
        self.rd1 = 0.0
        self.rd2 = 0.0

    def reset(self, y0: float = 0.0, v0: float = 0.0) -> None:
        """Restart the tracking signal at ``rd1 = y0`` [m] and its derivative at ``rd2 = v0`` [m/s]."""
        self.rd1 = float(y0)
        self.rd2 = float(v0)

    def step(self, y_desired: float) -> tuple[float, float]:
        """Advance one period toward ``y_desired``; returns ``(rd1, rd2)``."""
        rd1 = self.rd1
        rd2 = self.rd2
        self.rd1 = rd1 + self.dt * rd2
        self.rd2 = rd2 + self.dt * fhan(rd1 - y_desired, rd2, self.r, self.h0)
        return self.rd1, self.rd2


class Adrc:
    """Linear ADRC of one slider axis: TD + discrete current ESO + SEF.

    ``step(y_desired, y_measured)`` once per control period ``dt``; the
    returned voltage is the one the plant is assumed to receive unless the
    caller reports another with :meth:`notify_applied` before the next step.
    """

    def __init__(self, params: AdrcParams, dt: float,
                 u_max: float = DEFAULT_SLIDER.x.u_max) -> None:
        _check_dt(dt)
        params.validate()
        if not (math.isfinite(u_max) and u_max > 0.0):
            raise ValueError(f"u_max must be positive and finite, got {u_max!r}")
        self.dt = float(dt)
        self.u_max = float(u_max)
        self.td = TrackingDifferentiator(params.td_r, params.td_h0, dt)
        self._hdt2 = 0.5 * dt * dt
        self._gains(params)
        self.reset()

    def _gains(self, params: AdrcParams) -> None:
        dt = self.dt
        self.params = params
        self._l1, self._l2, self._l3 = eso_gains(params.omega_o, dt)
        self.kp, self.kd = sef_gains(params.omega_c, dt)  # the poles of (s + wc)^2, sampled
        b0 = params.b0
        self._b0 = b0
        self._inv_b0 = 1.0 / b0
        self._bd1 = b0 * self._hdt2
        self._bd2 = b0 * dt

    def retune(self, params: AdrcParams) -> None:
        """New bandwidths, ``b0`` and TD factors from the next step on, the state kept: the
        tracked reference ``(rd1, rd2)``, the estimated displacement and velocity, and the
        estimated acceleration ``z3 + b0 u`` (Eq. 20: y'' = f + b0 u), so a new ``b0`` moves the
        disturbance estimate by ``(b0_old - b0_new) u`` rather than reading its own change as a
        disturbance."""
        params.validate()
        if params.td_h0 < self.dt:  # as WalkingParams.validate
            raise ValueError(f"td_h0 = {params.td_h0!r} s is below the control period {self.dt!r} s")
        self._z3 += (self._b0 - params.b0) * self._u
        self.td.r, self.td.h0 = float(params.td_r), float(params.td_h0)
        self._gains(params)

    @property
    def z(self) -> tuple[float, float, float]:
        """Observer state ``(z1, z2, z3)``."""
        return (self._z1, self._z2, self._z3)

    @property
    def u_applied(self) -> float:
        """The voltage the observer will assume was applied last period."""
        return self._u

    def reset(self, y0: float = 0.0, v0: float = 0.0) -> None:
        """Restart from the slider's state (displacement ``y0``, velocity ``v0``, by default at
        rest) with no disturbance estimate.

        Bumpless: the observer and the tracked target both start in that state. An observer
        started at rest on a moving slider reads the motion as a disturbance: with the paper's
        omega_o = 1000 rad/s and b0 = 0.08, 8 mm/s at the start put the X slider into +-24 V
        bang-bang for the first steps of a walk (the mission's, where the slider still coasts
        from its centring). ``(y0, v0)`` is the state at the first step's sample; the observer
        and the target are set one period before it (``y0 - v0 dt``), so that their first
        prediction is ``y0`` and the first innovation is zero."""
        y0, v0 = float(y0), float(v0)
        if not (math.isfinite(y0) and math.isfinite(v0)):
            raise ValueError(f"ADRC reset state must be finite, got y0={y0!r}, v0={v0!r}")
        before = y0 - v0 * self.dt
        self.td.reset(before, v0)
        self._z1 = before
        self._z2 = v0
        self._z3 = 0.0
        self._u = 0.0

    def notify_applied(self, u: float) -> None:
        """Report the voltage actually applied this period (after any external
        limit): the observer's next prediction uses it."""
        u = float(u)
        if not math.isfinite(u):
            raise ValueError(f"applied voltage must be finite, got {u!r}")
        self._u = u

    def step(self, y_desired: float, y_measured: float) -> AdrcOutput:
        """One control period: TD on ``y_desired`` [m] (Eq. 27-28), ESO corrected with ``y_measured``
        [m] (module docstring), SEF voltage (Eq. 29) saturated to ``+-u_max`` [V] (0 if NaN). The
        observer's next prediction uses that voltage unless :meth:`notify_applied` reports another.
        ``ValueError`` on non-finite input."""
        y_desired = float(y_desired)
        y = float(y_measured)
        if not (math.isfinite(y_desired) and math.isfinite(y)):
            raise ValueError(f"ADRC inputs must be finite, got y_desired={y_desired!r}, "
                             f"y_measured={y!r}")
        rd1, rd2 = self.td.step(y_desired)
        # ESO: predict with last period's applied voltage, correct with y(k).
        dt = self.dt
        z1, z2, z3 = self._z1, self._z2, self._z3
        u_prev = self._u
        p1 = z1 + dt * z2 + self._hdt2 * z3 + self._bd1 * u_prev
        p2 = z2 + dt * z3 + self._bd2 * u_prev
        err = y - p1
        z1 = p1 + self._l1 * err
        z2 = p2 + self._l2 * err
        z3 = z3 + self._l3 * err
        self._z1, self._z2, self._z3 = z1, z2, z3
        # SEF (Eq. 29, 37), saturated.
        u0 = (self.kp * (rd1 - z1) + self.kd * (rd2 - z2) - z3) * self._inv_b0
        um = self.u_max
        saturated = False
        if u0 > um:
            u0 = um
            saturated = True
        elif u0 < -um:
            u0 = -um
            saturated = True
        elif math.isnan(u0):  # NaN from an overflowed state: command nothing
            u0 = 0.0
            saturated = True
        self._u = u0
        return AdrcOutput(u0, rd1, rd2, z1, z2, z3, saturated)


def _check_dt(dt: float) -> None:
    if not (math.isfinite(dt) and dt > 0.0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
