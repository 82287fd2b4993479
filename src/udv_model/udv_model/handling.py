"""Section 6.2: the fixed-steering-angle circular test, Eq. 38-41.

Eq. 41 as printed, ``K = (alpha1 - alpha2)/(a_y L)``, is fed by Eq. 40 which
gives ``alpha1 - alpha2`` in DEGREES (the factor 57.3); used literally that
makes ``K`` 57.3 times too large. From the steady-state steer relation at the
fixed angle ``delta = L/R0``::

    delta = L/R (1 + K u**2) = L/R + K L a_y      (a_y = u**2/R)
    =>  L (1/R0 - 1/R) = K L a_y

and Eq. 40 is ``alpha1 - alpha2 = 57.3 L (1/R0 - 1/R)`` in degrees, so

    K = (alpha1 - alpha2)[rad] / (a_y L) = (alpha1 - alpha2)[deg] / (57.3 a_y L).

:func:`stability_factor_from_slip_difference` implements the corrected form.
Here ``alpha1 - alpha2`` is the paper's magnitude difference, positive for
understeer in either turn direction (in the signed Eq. 5 convention of
:mod:`udv_model.single_track` it equals ``sign(r) (alpha2 - alpha1)``).

The identity is exact for linear tyres when ``R0 = L/delta`` (the kinematic
radius; delta is measured in the test). When ``R0`` is instead the radius
measured at the lowest test speed ``u0``, every point is offset by
``K L a_y0``; :func:`fit_stability_factor` with an intercept removes it.

On the nonlinear plant (:mod:`udv_model.single_track`) the front force acts
along the steered wheel, so the test measures
``K_eff = m/L**2 (b/(C1 cos delta) - a/C2)`` rather than Eq. 8's ``K``. On the
paper's 15 m circle (``delta`` about 4.6 deg with L = 1.2 m) that is 1.5 %
high at K = 0.0024 and 3.5 % high at K = 0.00097 (``b - a`` is small, so a
0.3 % larger front slip is a large share of ``alpha1 - alpha2``); on a 60 m
circle both are within 0.3 %.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from udv_model import paper, single_track, vehicle
from udv_model.params import DEFAULT_VEHICLE, VehicleParams

__all__ = [
    "CircularTestResult",
    "StabilityFit",
    "circular_test",
    "circular_test_speeds",
    "fit_stability_factor",
    "lateral_acceleration",
    "slip_angle_difference_deg",
    "stability_factor_eq41_as_printed",
    "stability_factor_from_slip_difference",
    "turn_radius",
]

DEG = paper.DEG_PER_RAD_EQ40


def turn_radius(u_x: ArrayLike, yaw_rate: ArrayLike) -> np.ndarray | float:
    """Eq. 38: ``R = u_x/omega_r`` [m]."""
    return np.asarray(u_x, float) / np.asarray(yaw_rate, float)


def lateral_acceleration(u_x: ArrayLike, yaw_rate: ArrayLike) -> np.ndarray | float:
    """Eq. 39: ``a_y = u_x omega_r`` [m/s^2]."""
    return np.asarray(u_x, float) * np.asarray(yaw_rate, float)


def slip_angle_difference_deg(R: ArrayLike, R0: ArrayLike, L: float) -> np.ndarray | float:
    """Eq. 40: ``alpha1 - alpha2 = 57.3 L (1/R0 - 1/R)`` [deg]."""
    return DEG * L * (1.0 / np.asarray(R0, float) - 1.0 / np.asarray(R, float))


def stability_factor_eq41_as_printed(alpha_diff: ArrayLike, lateral_accel: ArrayLike,
                                     L: float) -> np.ndarray | float:
    """Eq. 41 literally, ``(alpha1 - alpha2)/(a_y L)``. With Eq. 40's degrees
    this is 57.3 times the stability factor; kept for comparison only."""
    return np.asarray(alpha_diff, float) / (np.asarray(lateral_accel, float) * L)


def stability_factor_from_slip_difference(alpha_diff_deg: ArrayLike, lateral_accel: ArrayLike,
                                          L: float) -> np.ndarray | float:
    """Corrected Eq. 41: ``K = (alpha1 - alpha2)[deg]/(57.3 a_y L)`` [s^2/m^2]."""
    return np.asarray(alpha_diff_deg, float) / (DEG * np.asarray(lateral_accel, float) * L)


@dataclass(frozen=True)
class StabilityFit:
    """Least-squares ``alpha1 - alpha2 [deg] = 57.3 K L a_y + intercept``."""

    K: float  #: stability factor [s^2/m^2]
    intercept_deg: float  #: [deg]; 0 when fitted through the origin
    n_points: int  #: points used (|a_y| below the limit)


def fit_stability_factor(alpha_diff_deg: ArrayLike, lateral_accel: ArrayLike, L: float, *,
                         max_lateral_accel: float | None = None,
                         fit_intercept: bool = True) -> StabilityFit:
    """Fit ``K`` over the points with ``|a_y| < max_lateral_accel`` (default
    0.3 g: the paper evaluates K "before the lateral acceleration of 0.3g")."""
    if max_lateral_accel is None:
        max_lateral_accel = paper.TYRE_LINEAR_LIMIT_G * paper.GRAVITY
    ad = np.asarray(alpha_diff_deg, float).ravel()
    ay = np.abs(np.asarray(lateral_accel, float).ravel())
    keep = ay < max_lateral_accel
    need = 2 if fit_intercept else 1
    if keep.sum() < need:
        raise ValueError(f"need at least {need} points below {max_lateral_accel!r} m/s^2")
    x = DEG * L * ay[keep]
    cols = [x, np.ones_like(x)] if fit_intercept else [x]
    coef, *_ = np.linalg.lstsq(np.stack(cols, axis=1), ad[keep], rcond=None)
    return StabilityFit(K=float(coef[0]),
                        intercept_deg=float(coef[1]) if fit_intercept else 0.0,
                        n_points=int(keep.sum()))


def circular_test_speeds(K: float, L: float, delta: float, *, u0: float,
                         ay_step: float = paper.CIRCLE_AY_STEP_MAX,
                         ay_max: float = paper.CIRCLE_AY_MAX) -> np.ndarray:
    """Speeds of the test: ``u0``, then lateral accelerations rising by
    ``ay_step`` up to ``ay_max`` (planned with the linear model,
    ``u**2 = a_y L/(delta - K L a_y)``)."""
    ay0 = u0 * u0 * delta / (L * (1.0 + K * u0 * u0))
    first = np.ceil(ay0 / ay_step + 1e-9) * ay_step
    targets = np.concatenate([[ay0], np.arange(first, ay_max + 1e-9, ay_step)])
    denom = delta - K * L * targets
    if np.any(denom <= 0):
        raise ValueError("planned lateral acceleration needs a larger steering angle")
    return np.sqrt(targets * L / denom)


@dataclass(frozen=True)
class CircularTestResult:
    """Steady points of a simulated fixed-steering-angle test (one direction)."""

    delta: float  #: fixed front wheel angle [rad]
    speed: np.ndarray  #: u_x [m/s]
    yaw_rate: np.ndarray  #: omega_r [rad/s]
    radius: np.ndarray  #: Eq. 38 [m]
    lateral_accel: np.ndarray  #: Eq. 39 [m/s^2]
    R0: float  #: radius measured at the lowest speed [m]
    alpha_diff_deg: np.ndarray  #: Eq. 40 with the measured R0 [deg]
    alpha_diff_plant_deg: np.ndarray  #: the plant's own sign(r)(alpha2 - alpha1) [deg]


def circular_test(params: VehicleParams = DEFAULT_VEHICLE, slider_x: float = 0.0, *,
                  R0: float = paper.CIRCLE_RADIUS_M, u0: float = 2.0,
                  direction: int = 1, ay_step: float = paper.CIRCLE_AY_STEP_MAX,
                  ay_max: float = paper.CIRCLE_AY_MAX, settle_time: float = 4.0,
                  dt: float = 0.005) -> CircularTestResult:
    """Simulate section 6.2's test on the nonlinear plant.

    The wheel angle is fixed so that the lowest speed ``u0`` runs on a circle
    of ``R0`` (linear model); each speed is simulated from straight running
    for ``settle_time`` s and the final (steady) ``u_x``, ``omega_r`` are
    "measured". ``direction`` +1 turns left, -1 right.
    """
    if direction not in (1, -1):
        raise ValueError("direction must be +1 or -1")
    K = float(vehicle.stability_factor(slider_x, params))
    L = params.L
    delta = float(vehicle.steer_from_curvature(1.0 / R0, u0, K, L))
    speeds = circular_test_speeds(K, L, delta, u0=u0, ay_step=ay_step, ay_max=ay_max)
    inputs = single_track.Inputs(speeds, direction * delta, slider_x)
    s = single_track.simulate(single_track.initial_state(speeds), inputs, settle_time, dt, params)
    u, r = s[:, single_track.UX], s[:, single_track.R]
    radius = np.abs(turn_radius(u, r))
    ay = np.abs(lateral_acceleration(u, r))
    a1, a2 = single_track.slip_angles(s, inputs, params)
    plant = np.rad2deg(np.sign(r) * (a2 - a1))
    return CircularTestResult(delta=direction * delta, speed=u, yaw_rate=r, radius=radius,
                              lateral_accel=ay, R0=float(radius[0]),
                              alpha_diff_deg=slip_angle_difference_deg(radius, radius[0], L),
                              alpha_diff_plant_deg=plant)
