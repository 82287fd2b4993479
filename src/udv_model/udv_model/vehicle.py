"""Linear 2-DOF (lateral + yaw) vehicular-state model, Eq. 5-8.

Sign conventions (``docs/parameters.md``):

* positive cornering stiffnesses ``C1 = -k1``, ``C2 = -k2`` [N/rad per axle];
* slip angles as in Eq. 5, ``alpha1 = beta + a r/u - delta``,
  ``alpha2 = beta - b r/u``, lateral axle forces ``F = -C alpha``;
* states ``x = [v_y, r]`` (lateral velocity m/s, yaw rate rad/s), input the
  front wheel angle ``delta`` [rad]; left turns have ``delta, r > 0``;
* slider X position ``y_x`` [m], positive toward the rear: the COM moves
  ``-(m_s/m) y_x`` forward, ``a = a0 + (m_s/m) y_x``, ``b = b0 - (m_s/m) y_x``.

``K = m/L**2 (b/C1 - a/C2)`` (Eq. 8 with ``k = -C``) is linear in ``y_x``,
which makes :func:`slider_for_stability_factor` closed-form.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from udv_model.params import DEFAULT_VEHICLE, VehicleParams

__all__ = [
    "axle_distances",
    "axle_loads",
    "characteristic_speed",
    "com_shift",
    "critical_speed",
    "curvature_from_steer",
    "discretize",
    "sideslip_gain",
    "slider_for_stability_factor",
    "stability_factor",
    "stability_factor_from_geometry",
    "state_space",
    "steady_slip_angles",
    "steady_state",
    "steady_state_steer",
    "steer_from_curvature",
    "yaw_rate_gain",
]


def com_shift(y_x: ArrayLike, params: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray | float:
    """Forward COM displacement caused by the X slider at ``y_x`` [m]."""
    return -params.slider_ratio * np.asarray(y_x, float)


def axle_distances(y_x: ArrayLike,
                   params: VehicleParams = DEFAULT_VEHICLE) -> tuple[np.ndarray | float, np.ndarray | float]:
    """``(a, b)``: COM to front and rear axle with the X slider at ``y_x`` [m]."""
    # A float stays a float (the steering controller's per-step call; numpy's scalar path took
    # a few µs), an array stays an array: the same arithmetic either way.
    d = params.slider_ratio * (y_x if type(y_x) is float else np.asarray(y_x, float))
    return params.a0 + d, params.b0 - d


def axle_loads(y_x: ArrayLike,
               params: VehicleParams = DEFAULT_VEHICLE) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Static axle loads ``(Fz1, Fz2) = (m g b/L, m g a/L)`` [N]."""
    a, b = axle_distances(y_x, params)
    w = params.m * params.g / params.L
    return w * b, w * a


def stability_factor_from_geometry(m: float, L: float, a: ArrayLike, b: ArrayLike,
                                   C1: float, C2: float) -> np.ndarray | float:
    """Eq. 8 with positive stiffnesses: ``K = m/L**2 (b/C1 - a/C2)`` [s^2/m^2]."""
    if type(a) is float and type(b) is float:
        return m / (L * L) * (b / C1 - a / C2)
    return m / (L * L) * (np.asarray(b, float) / C1 - np.asarray(a, float) / C2)


def stability_factor(y_x: ArrayLike, params: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray | float:
    """Stability factor ``K`` (Eq. 8) with the X slider at ``y_x`` [s^2/m^2]."""
    a, b = axle_distances(y_x, params)
    return stability_factor_from_geometry(params.m, params.L, a, b, params.C1, params.C2)


def slider_for_stability_factor(K: ArrayLike,
                                params: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray | float:
    """Inverse of :func:`stability_factor`: the slider X position giving ``K`` [m].

    ``K(y) = K(0) - (m_s/L**2) (1/C1 + 1/C2) y``. The result is not clipped
    to the rail; callers compare it with the slider's soft limit.
    """
    slope = -params.m_s / (params.L ** 2) * (1.0 / params.C1 + 1.0 / params.C2)
    return (np.asarray(K, float) - stability_factor(0.0, params)) / slope


def yaw_rate_gain(u_x: ArrayLike, K: float, L: float) -> np.ndarray | float:
    """Steady-state yaw rate gain ``r/delta = (u/L)/(1 + K u**2)`` [1/s] (Eq. 7)."""
    u = np.asarray(u_x, float)
    return (u / L) / (1.0 + K * u * u)


def characteristic_speed(K: float) -> float:
    """``sqrt(1/K)`` [m/s], where the yaw rate gain peaks (understeer, K > 0)."""
    if not K > 0:
        raise ValueError(f"characteristic speed needs K > 0 (understeer), got {K!r}")
    return math.sqrt(1.0 / K)


def critical_speed(K: float) -> float:
    """``sqrt(-1/K)`` [m/s], where the yaw rate gain diverges (oversteer, K < 0)."""
    if not K < 0:
        raise ValueError(f"critical speed needs K < 0 (oversteer), got {K!r}")
    return math.sqrt(-1.0 / K)


def steer_from_curvature(curvature: ArrayLike, u_x: ArrayLike, K: float, L: float) -> np.ndarray | float:
    """Steady-state front wheel angle for path curvature ``1/R`` at ``u_x``:
    ``delta = L/R (1 + K u**2)`` [rad]."""
    u = np.asarray(u_x, float)
    return L * np.asarray(curvature, float) * (1.0 + K * u * u)


def curvature_from_steer(delta: ArrayLike, u_x: ArrayLike, K: float, L: float) -> np.ndarray | float:
    """Inverse of :func:`steer_from_curvature`: ``1/R`` [1/m]."""
    u = np.asarray(u_x, float)
    return np.asarray(delta, float) / (L * (1.0 + K * u * u))


def steady_state_steer(u_x: ArrayLike, K: float, L: float, *, radius: ArrayLike | None = None,
                       lateral_accel: ArrayLike | None = None) -> np.ndarray | float:
    """Steady-state front wheel angle [rad] at speed ``u_x`` on a circle of
    ``radius`` or at ``lateral_accel``: ``delta = L/R + K L a_y``."""
    if (radius is None) == (lateral_accel is None):
        raise ValueError("give exactly one of radius and lateral_accel")
    u = np.asarray(u_x, float)
    if radius is not None:
        return steer_from_curvature(1.0 / np.asarray(radius, float), u, K, L)
    ay = np.asarray(lateral_accel, float)
    if np.any(u <= 0):
        raise ValueError("lateral_accel needs u_x > 0")
    return L * ay / (u * u) + K * L * ay


def steady_slip_angles(lateral_accel: ArrayLike, y_x: ArrayLike, params: VehicleParams = DEFAULT_VEHICLE,
                       ) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Linear steady-state axle slip angles ``(alpha1, alpha2)`` [rad] in the
    Eq. 5 sign convention (negative in a left turn): ``alpha1 = -m a_y b/(L C1)``,
    ``alpha2 = -m a_y a/(L C2)``. ``alpha2 - alpha1 = K L a_y``."""
    a, b = axle_distances(y_x, params)
    ay = np.asarray(lateral_accel, float)
    return (-params.m * ay * b / (params.L * params.C1),
            -params.m * ay * a / (params.L * params.C2))


def state_space(u_x: float, y_x: float = 0.0,
                params: VehicleParams = DEFAULT_VEHICLE) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``x' = A x + B delta`` of Eq. 5, ``x = [v_y, r]``."""
    if not u_x > 0:
        raise ValueError(f"u_x must be > 0, got {u_x!r}")
    a, b = (float(v) for v in axle_distances(y_x, params))
    m, Iz, C1, C2 = params.m, params.Iz, params.C1, params.C2
    A = np.array([
        [-(C1 + C2) / (m * u_x), -(a * C1 - b * C2) / (m * u_x) - u_x],
        [-(a * C1 - b * C2) / (Iz * u_x), -(a * a * C1 + b * b * C2) / (Iz * u_x)],
    ])
    B = np.array([[C1 / m], [a * C1 / Iz]])
    return A, B


def discretize(A: ArrayLike, B: ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation ``(Ad, Bd)`` via the augmented matrix exponential."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    n, k = B.shape
    M = np.zeros((n + k, n + k))
    M[:n, :n] = A
    M[:n, n:] = B
    from scipy.linalg import expm  # here, not at the top: 0.3 s of every node's start-up

    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]


def steady_state(u_x: float, delta: float, y_x: float = 0.0,
                 params: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray:
    """Steady ``[v_y, r]`` of the linear model for a constant ``delta``
    (``A x + B delta = 0``)."""
    A, B = state_space(u_x, y_x, params)
    return np.linalg.solve(A, -B[:, 0] * delta)


def sideslip_gain(u_x: ArrayLike, y_x: float = 0.0,
                  params: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray | float:
    """Steady-state ``beta/delta`` with ``beta = v_y/u_x`` (closed form):
    ``(b/L - m a u**2/(L**2 C2)) / (1 + K u**2)``."""
    a, b = axle_distances(y_x, params)
    u = np.asarray(u_x, float)
    L = params.L
    K = stability_factor(y_x, params)
    return (b / L - params.m * a * u * u / (L * L * params.C2)) / (1.0 + K * u * u)
