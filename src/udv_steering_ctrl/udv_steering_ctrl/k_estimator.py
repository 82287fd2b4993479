"""Stability factor K estimated from measurement once the turn is steady.

Paper section 3.1, Eq. 7: in a steady turn the yaw-rate gain is

    omega_r / delta = (u_x / L) / (1 + K u_x^2)

so, with the IMU yaw rate ``omega_r``, the hub-encoder speed ``u_x`` and the
steering-encoder front wheel angle ``delta`` (section 6.1 sensors),

    K = (u_x delta / (L omega_r) - 1) / u_x^2.

This is the fixed-steering-angle method of section 6.2 solved for K through
Eq. 7 rather than through Eq. 40-41; it is valid only where the tyres are
linear, ``|a_y| = |u_x omega_r| < 0.3 g`` (Eq. 39, section 6.2).

Steadiness: over a sliding window of ``window_s`` seconds, the peak-to-peak
variation of ``omega_r``, ``u_x`` and ``delta`` must each stay below its
tolerance (Eq. 7 needs ``du_y/dt = 0`` and ``d omega_r/dt = 0``, Eq. 6); the
window-mean speed and ``|yaw rate|`` must exceed minimum values, and the
largest ``|u_x omega_r|`` in the window must stay below ``max_lateral_accel``.
The estimate is computed from the window means (averaging is the low-pass).

Why a minimum speed: the measured quantity is the understeer ratio
``r = u_x delta / (L omega_r) = 1 + K u_x^2``, and ``K = (r - 1) / u_x^2``.
An error ``dr`` in the ratio (relative error of delta, omega_r or u_x, times
``r``) becomes ``dK = dr / u_x^2``.  With K = 0.0024 s^2/m^2 (section 5.1), at
6 m/s ``K u_x^2 = 0.086`` and a 1 % ratio error costs 12 % of K; at 2 m/s
``K u_x^2 = 0.0096`` and the same 1 % error costs 100 % of K.  Below a few
m/s the estimate is noise.  The minimum yaw rate keeps the division by
``omega_r`` away from zero (a straight line has no K information).

Also rejected: ``delta`` and ``omega_r`` of opposite signs, which Eq. 7 only
allows beyond the critical speed of an oversteering vehicle (``K u_x^2 < -1``,
no steady state exists) and in practice means a sign-convention mismatch
between the steering encoder and the IMU.  Reverse driving is not handled
(``u_x`` must exceed the positive minimum).

Pure Python; no ROS imports.  The wheelbase L is a constructor argument.
"""

from __future__ import annotations

import enum
import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple, Optional

from udv_model import config
from udv_model.config import param

__all__ = ["GRAVITY", "KEstimatorParams", "Reason", "KEstimate", "KEstimator", "k_from_steady_state"]

#: Standard gravity [m/s^2].
GRAVITY = 9.81


def k_from_steady_state(omega_r: float, u_x: float, delta: float, wheelbase: float) -> float:
    """Eq. 7 solved for K: ``(u_x delta / (L omega_r) - 1) / u_x^2`` [s^2/m^2]."""
    return (u_x * delta / (wheelbase * omega_r) - 1.0) / (u_x * u_x)


@dataclass(frozen=True)
class KEstimatorParams:
    """Parameters of :class:`KEstimator`; the steering node's ``estimator.*`` parameters.

    None is the paper's. The tolerances lie above what the sensor noise alone spans over a
    window: 50 samples (0.5 s at the steering node's 100 Hz ``estimator_rate_hz``) of a
    Gaussian span about 4.5 sigma, for the simulated IMU's yaw rate (sigma 0.002 rad/s,
    ``udv_sim_bridge.plant.NoiseParams``) 0.009 rad/s against the tolerance's 0.02, for the
    steering encoder (1e-4 rad) 4.5e-4 rad against 0.005; so a steady turn is judged steady
    and a turn still settling is not. The minimum speed and yaw rate follow from the error
    propagation in the module docstring; the lateral-acceleration limit is section 6.2's
    linear range."""

    window_s: float = param(0.5, "sliding window the turn must be steady over", lo=0.01, hi=60.0, unit="s")
    omega_r_tol: float = param(0.02, "largest peak-to-peak yaw rate in the window", lo=1e-6, hi=10.0, unit="rad/s")
    u_x_tol: float = param(0.1, "largest peak-to-peak wheel speed in the window", lo=1e-6, hi=10.0, unit="m/s")
    delta_tol: float = param(0.005, "largest peak-to-peak front-wheel angle in the window", lo=1e-6, hi=1.0,
                             unit="rad")
    min_u_x: float = param(3.0, "smallest window-mean speed (K ill-conditioned below: module docstring)",
                           lo=0.1, hi=100.0, unit="m/s")
    min_omega_r: float = param(0.05, "smallest window-mean yaw rate magnitude (a straight line has no K)", lo=1e-4, hi=10.0,
                               unit="rad/s")
    max_lateral_accel: float = param(0.3 * GRAVITY, "largest lateral acceleration u_x omega_r in the window: the "
                                     "tyres' linear range, 0.3 g (section 6.2)", lo=0.1, hi=50.0, unit="m/s^2")
    min_samples: int = param(5, "fewest samples a window must hold to be judged", lo=2, hi=1_000_000)

    def validate(self) -> "KEstimatorParams":
        """Raise ``ValueError`` (``ParameterError``) naming the first field outside its declared
        type and range, the same rule a parameter file meets (``config.check``); return ``self``."""
        config.check(self)
        return self


class Reason(str, enum.Enum):
    """Why the last update did (``STEADY``) or did not give an estimate."""

    STEADY = "steady"
    FILLING_WINDOW = "filling window"
    TOO_FEW_SAMPLES = "too few samples in window"
    SPEED_TOO_LOW = "speed below minimum"
    YAW_RATE_TOO_LOW = "yaw rate below minimum"
    LATERAL_ACCEL_TOO_HIGH = "lateral acceleration above linear range"
    DELTA_NOT_STEADY = "steering angle not steady"
    SPEED_NOT_STEADY = "speed not steady"
    YAW_RATE_NOT_STEADY = "yaw rate not steady"
    SIGN_MISMATCH = "steering angle and yaw rate of opposite signs"

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class KEstimate:
    """Result of one :meth:`KEstimator.update`.

    ``k`` is the estimate [s^2/m^2] or ``None`` when the turn is not steady;
    ``reason`` says why (a :class:`Reason`, which is a ``str``) and ``detail``
    adds the numbers.  The window means are reported when available.
    """

    k: Optional[float]
    reason: Reason
    detail: str = ""
    omega_r: Optional[float] = None
    u_x: Optional[float] = None
    delta: Optional[float] = None
    lateral_accel: Optional[float] = None

    @property
    def steady(self) -> bool:
        """Whether the update gave an estimate (``k`` is not ``None``)."""
        return self.k is not None


class _Sample(NamedTuple):
    t: float
    omega_r: float
    u_x: float
    delta: float


class KEstimator:
    """Sliding-window steady-state K estimator (section 3.1 Eq. 7, section 6.2).

    ``update(t, omega_r, u_x, delta)`` takes one synchronised sample:
    ``t`` [s] non-decreasing, ``omega_r`` [rad/s] IMU yaw rate, ``u_x`` [m/s]
    wheel speed, ``delta`` [rad] front wheel angle, with the same sign
    convention for ``delta`` and ``omega_r`` (positive left).
    """

    def __init__(self, wheelbase: float, params: KEstimatorParams = KEstimatorParams()) -> None:
        if isinstance(wheelbase, bool) or not isinstance(wheelbase, (int, float)):
            raise ValueError(f"wheelbase must be a number, got {wheelbase!r}")
        if not math.isfinite(wheelbase) or wheelbase <= 0.0:
            raise ValueError(f"wheelbase must be finite and > 0, got {wheelbase!r}")
        self._L = float(wheelbase)
        self._p = params.validate()
        self._buf: deque[_Sample] = deque()
        self._last = KEstimate(None, Reason.FILLING_WINDOW, "no sample yet")

    @property
    def wheelbase(self) -> float:
        """Wheelbase L used in Eq. 7 [m]."""
        return self._L

    @property
    def params(self) -> KEstimatorParams:
        """The validated parameters."""
        return self._p

    @property
    def last(self) -> KEstimate:
        """Result of the last update."""
        return self._last

    @property
    def estimate(self) -> Optional[float]:
        """K of the last update, ``None`` when not steady."""
        return self._last.k

    @property
    def reason(self) -> Reason:
        """Reason of the last update."""
        return self._last.reason

    def reset(self) -> None:
        """Forget the window."""
        self._buf.clear()
        self._last = KEstimate(None, Reason.FILLING_WINDOW, "reset")

    def update(self, t: float, omega_r: float, u_x: float, delta: float) -> KEstimate:
        """Add one sample; return the estimate over the window ending at ``t``.

        Non-finite inputs and a timestamp going backwards raise ``ValueError``
        without changing the window.
        """
        values = {"t": t, "omega_r": omega_r, "u_x": u_x, "delta": delta}
        for name, v in values.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                try:
                    v = float(v)  # numpy scalars
                except (TypeError, ValueError):
                    raise ValueError(f"{name} must be a number, got {v!r}") from None
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v!r}")
        t = float(t)
        if self._buf and t < self._buf[-1].t:
            raise ValueError(f"timestamp went backwards: {t!r} < {self._buf[-1].t!r}")
        buf = self._buf
        buf.append(_Sample(t, float(omega_r), float(u_x), float(delta)))
        # Keep the shortest tail that still spans window_s.
        while len(buf) >= 2 and t - buf[1].t >= self._p.window_s:
            buf.popleft()
        self._last = self._evaluate()
        return self._last

    # ------------------------------------------------------------------
    def _evaluate(self) -> KEstimate:
        p = self._p
        buf = self._buf
        span = buf[-1].t - buf[0].t
        if span < p.window_s:
            return KEstimate(None, Reason.FILLING_WINDOW, f"window spans {span:.3f} s < {p.window_s} s")
        n = len(buf)
        if n < p.min_samples:
            return KEstimate(None, Reason.TOO_FEW_SAMPLES, f"{n} < {p.min_samples} samples")
        om = [s.omega_r for s in buf]
        ux = [s.u_x for s in buf]
        de = [s.delta for s in buf]
        om_m = math.fsum(om) / n
        ux_m = math.fsum(ux) / n
        de_m = math.fsum(de) / n
        ay_max = max(abs(a * b) for a, b in zip(ux, om))
        means = dict(omega_r=om_m, u_x=ux_m, delta=de_m, lateral_accel=ay_max)

        def reject(reason: Reason, detail: str) -> KEstimate:
            return KEstimate(None, reason, detail, **means)

        if ux_m < p.min_u_x:
            return reject(Reason.SPEED_TOO_LOW, f"mean u_x {ux_m:.3f} < {p.min_u_x} m/s")
        if abs(om_m) < p.min_omega_r:
            return reject(
                Reason.YAW_RATE_TOO_LOW, f"mean |omega_r| {abs(om_m):.4f} < {p.min_omega_r} rad/s"
            )
        if ay_max >= p.max_lateral_accel:
            return reject(
                Reason.LATERAL_ACCEL_TOO_HIGH,
                f"max |u_x omega_r| {ay_max:.3f} >= {p.max_lateral_accel:.3f} m/s^2",
            )
        for reason, series, tol, unit in (
            (Reason.DELTA_NOT_STEADY, de, p.delta_tol, "rad"),
            (Reason.SPEED_NOT_STEADY, ux, p.u_x_tol, "m/s"),
            (Reason.YAW_RATE_NOT_STEADY, om, p.omega_r_tol, "rad/s"),
        ):
            ptp = max(series) - min(series)
            if ptp >= tol:
                return reject(reason, f"peak-to-peak {ptp:.4g} >= {tol} {unit}")
        if de_m * om_m <= 0.0:
            return reject(
                Reason.SIGN_MISMATCH, f"mean delta {de_m:.4g} rad, mean omega_r {om_m:.4g} rad/s"
            )
        k = k_from_steady_state(om_m, ux_m, de_m, self._L)
        return KEstimate(k, Reason.STEADY, f"K over {n} samples, {span:.3f} s", **means)
