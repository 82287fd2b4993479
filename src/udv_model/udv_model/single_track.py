"""Nonlinear single-track (bicycle) plant of the vehicular state.

State (last axis, length 6; leading axes are a batch):
``[u_x, v_y, r, psi, X, Y]`` = longitudinal and lateral velocity at the COM in
the body frame (m/s), yaw rate (rad/s), heading (rad) and position of the COM
in the world frame (m). Inputs (:class:`Inputs`): commanded speed (m/s),
front wheel angle ``delta`` (rad) and X slider position ``y_x`` (m, positive
toward the rear, see :mod:`udv_model.params`).

Dynamics (Eq. 5 with nonlinear tyres)::

    alpha1 = (v_y + a r)/u - delta,  alpha2 = (v_y - b r)/u
    m (v_y' + u_x r) = F1 cos(delta) + F2
    Iz r'            = a F1 cos(delta) - b F2
    u_x'             = (u_cmd - u_x)/tau     (hub-motor speed loop; tau = 0: held)

``u = max(u_x, min_slip_speed)`` guards the slip angles at small speed.
``F1``, ``F2`` come from :func:`udv_model.tyre.lateral_force` with the static
axle loads at the current slider position, so small-slip cornering stiffness
is exactly the linear model's ``C1``, ``C2``. The slider is quasi-static (its
own momentum and the shift of the body reference point are neglected), the
longitudinal component ``-F1 sin(delta)`` is assumed compensated by the speed
loop, and lateral load transfer is not modelled (single track).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from udv_model import tyre, vehicle
from udv_model.params import DEFAULT_VEHICLE, VehicleParams

__all__ = [
    "N_STATES",
    "PSI",
    "PX",
    "PY",
    "UX",
    "VY",
    "Inputs",
    "R",
    "axle_forces",
    "derivatives",
    "derivatives_one",
    "imu_accelerations",
    "imu_accelerations_one",
    "initial_state",
    "lateral_acceleration",
    "simulate",
    "slip_angles",
    "steady_state",
    "step",
    "step_one",
]

UX, VY, R, PSI, PX, PY = range(6)
N_STATES = 6


class Inputs(NamedTuple):
    """Plant inputs, each a float or an array broadcasting with the batch."""

    speed: float  #: commanded longitudinal speed [m/s]
    delta: float  #: front wheel angle [rad], > 0 turns left
    slider_x: float = 0.0  #: X slider position [m]


def initial_state(speed: float = 0.0, v_y: float = 0.0, r: float = 0.0,
                  psi: float = 0.0, x: float = 0.0, y: float = 0.0) -> np.ndarray:
    """A state vector (all keyword values broadcast to a batch if arrays)."""
    parts = np.broadcast_arrays(*(np.asarray(v, float) for v in (speed, v_y, r, psi, x, y)))
    return np.stack(parts, axis=-1)


def _slip_speed(u_x, params: VehicleParams):
    return np.maximum(u_x, params.min_slip_speed)


def slip_angles(state: ArrayLike, inputs: Inputs,
                params: VehicleParams = DEFAULT_VEHICLE) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Axle slip angles ``(alpha1, alpha2)`` [rad], Eq. 5 sign convention."""
    s = np.asarray(state, float)
    a, b = vehicle.axle_distances(inputs.slider_x, params)
    u = _slip_speed(s[..., UX], params)
    vy, r = s[..., VY], s[..., R]
    alpha1 = (vy + a * r) / u - np.asarray(inputs.delta, float)
    alpha2 = (vy - b * r) / u
    return alpha1, alpha2


def axle_forces(state: ArrayLike, inputs: Inputs,
                params: VehicleParams = DEFAULT_VEHICLE) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Lateral axle forces ``(F1, F2)`` [N] in the wheel frames (+y = left)."""
    alpha1, alpha2 = slip_angles(state, inputs, params)
    Fz1, Fz2 = vehicle.axle_loads(inputs.slider_x, params)
    f = params.tyre_linear_limit_g
    F1 = tyre.lateral_force(alpha1, params.C1, Fz1, params.mu, f)
    F2 = tyre.lateral_force(alpha2, params.C2, Fz2, params.mu, f)
    return F1, F2


def derivatives(state: ArrayLike, inputs: Inputs, params: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray:
    """Time derivative of the state (same shape as ``state``)."""
    s = np.asarray(state, float)
    ux, vy, r, psi = s[..., UX], s[..., VY], s[..., R], s[..., PSI]
    a, b = vehicle.axle_distances(inputs.slider_x, params)
    F1, F2 = axle_forces(s, inputs, params)
    cd = np.cos(np.asarray(inputs.delta, float))
    vy_dot = (F1 * cd + F2) / params.m - ux * r
    r_dot = (a * F1 * cd - b * F2) / params.Iz
    if params.speed_time_constant > 0:
        ux_dot = (np.asarray(inputs.speed, float) - ux) / params.speed_time_constant
    else:
        ux_dot = np.zeros_like(ux)
    cp, sp = np.cos(psi), np.sin(psi)
    out = np.broadcast_arrays(ux_dot, vy_dot, r_dot, r,
                              ux * cp - vy * sp, ux * sp + vy * cp)
    return np.stack(out, axis=-1)


def step(state: ArrayLike, inputs: Inputs, dt: float, params: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray:
    """One classic RK4 step of ``dt`` seconds with the inputs held.

    With ``speed_time_constant == 0`` the speed is set to the command first.
    """
    s = np.array(state, float)
    if params.speed_time_constant == 0:
        s[..., UX] = inputs.speed
    k1 = derivatives(s, inputs, params)
    k2 = derivatives(s + 0.5 * dt * k1, inputs, params)
    k3 = derivatives(s + 0.5 * dt * k2, inputs, params)
    k4 = derivatives(s + dt * k3, inputs, params)
    return s + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


# ---------------------------------------------------------------- one vehicle, plain floats
# The plant steps one vehicle a thousand times a simulated second; NumPy's cost per call on
# six-element arrays was most of its step (263 us of RK4 against about 25 us here). These are
# the functions above, term for term, on a state tuple (tests hold them to the array versions).

def derivatives_one(state: Sequence[float], inputs: Inputs,
                    params: VehicleParams = DEFAULT_VEHICLE) -> tuple[float, ...]:
    """:func:`derivatives` of one state ``(u_x, v_y, r, psi, X, Y)``, as a tuple."""
    ux, vy, r, psi = state[0], state[1], state[2], state[3]
    d = params.slider_ratio * inputs.slider_x
    a, b = params.a0 + d, params.b0 - d
    u = max(ux, params.min_slip_speed)
    delta = inputs.delta
    alpha1 = (vy + a * r) / u - delta
    alpha2 = (vy - b * r) / u
    w = params.m * params.g / params.L
    f = params.tyre_linear_limit_g
    F1 = tyre.lateral_force_one(alpha1, params.C1, w * b, params.mu, f)
    F2 = tyre.lateral_force_one(alpha2, params.C2, w * a, params.mu, f)
    cd = math.cos(delta)
    vy_dot = (F1 * cd + F2) / params.m - ux * r
    r_dot = (a * F1 * cd - b * F2) / params.Iz
    tau = params.speed_time_constant
    ux_dot = (inputs.speed - ux) / tau if tau > 0 else 0.0
    cp, sp = math.cos(psi), math.sin(psi)
    return (ux_dot, vy_dot, r_dot, r, ux * cp - vy * sp, ux * sp + vy * cp)


def step_one(state: Sequence[float], inputs: Inputs, dt: float,
             params: VehicleParams = DEFAULT_VEHICLE) -> tuple[float, ...]:
    """:func:`step` (classic RK4) of one state, as a tuple."""
    s = tuple(float(v) for v in state)
    if params.speed_time_constant == 0:
        s = (float(inputs.speed),) + s[1:]
    h = 0.5 * dt
    k1 = derivatives_one(s, inputs, params)
    k2 = derivatives_one(tuple(x + h * k for x, k in zip(s, k1)), inputs, params)
    k3 = derivatives_one(tuple(x + h * k for x, k in zip(s, k2)), inputs, params)
    k4 = derivatives_one(tuple(x + dt * k for x, k in zip(s, k3)), inputs, params)
    c = dt / 6.0
    return tuple(x + c * (q1 + 2.0 * q2 + 2.0 * q3 + q4) for x, q1, q2, q3, q4 in zip(s, k1, k2, k3, k4))


def imu_accelerations_one(state: Sequence[float], inputs: Inputs,
                          params: VehicleParams = DEFAULT_VEHICLE,
                          lever_arm: tuple[float, float] = (0.0, 0.0)) -> tuple[float, float]:
    """:func:`imu_accelerations` of one state."""
    d = derivatives_one(state, inputs, params)
    ux, vy, r = state[0], state[1], state[2]
    px, py = lever_arm
    r_dot = d[R]
    return (d[UX] - vy * r - r_dot * py - r * r * px,
            d[VY] + ux * r + r_dot * px - r * r * py)


def simulate(state: ArrayLike, inputs: Inputs, duration: float, dt: float,
             params: VehicleParams = DEFAULT_VEHICLE, *,
             record: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Integrate ``duration`` seconds with constant inputs.

    Returns the final state, or ``(times, states)`` with ``record=True``.
    """
    n = round(duration / dt)
    s = np.array(state, float)
    hist = [s] if record else None
    for _ in range(n):
        s = step(s, inputs, dt, params)
        if record:
            hist.append(s)
    if record:
        return np.arange(n + 1) * dt, np.stack(hist)
    return s


def lateral_acceleration(state: ArrayLike, inputs: Inputs,
                         params: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray | float:
    """``a_y = v_y' + u_x r`` at the COM [m/s^2]."""
    s = np.asarray(state, float)
    d = derivatives(s, inputs, params)
    return d[..., VY] + s[..., UX] * s[..., R]


def imu_accelerations(state: ArrayLike, inputs: Inputs, params: VehicleParams = DEFAULT_VEHICLE,
                      lever_arm: tuple[float, float] = (0.0, 0.0),
                      ) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Body-frame horizontal accelerations ``(a_x, a_y)`` [m/s^2] an IMU at
    ``lever_arm = (x, y)`` from the COM (x forward, y left) measures.

    ``a_P = a_COM + r' e_z x p - r**2 p`` with ``a_COM = (u' - v_y r, v_y' + u r)``.
    """
    s = np.asarray(state, float)
    d = derivatives(s, inputs, params)
    ux, vy, r = s[..., UX], s[..., VY], s[..., R]
    px, py = lever_arm
    r_dot = d[..., R]
    ax = d[..., UX] - vy * r - r_dot * py - r * r * px
    ay = d[..., VY] + ux * r + r_dot * px - r * r * py
    return ax, ay


def steady_state(speed: float, delta: float, slider_x: float = 0.0,
                 params: VehicleParams = DEFAULT_VEHICLE) -> np.ndarray:
    """Steady turn ``[u_x, v_y, r, 0, 0, 0]`` of the nonlinear plant (root of
    ``v_y' = r' = 0``), started from the linear solution.

    Raises ``RuntimeError`` if there is none (beyond the grip limit).
    """
    inputs = Inputs(speed, delta, slider_x)
    x0 = vehicle.steady_state(max(speed, params.min_slip_speed), delta, slider_x, params)

    def resid(x):
        d = derivatives(initial_state(speed, x[0], x[1]), inputs, params)
        return [d[VY], d[R]]

    from scipy.optimize import root  # here, not at the top: 0.5 s of every node's start-up

    sol = root(resid, x0, method="hybr", options={"xtol": 1e-12})
    if np.max(np.abs(resid(sol.x))) > 1e-8:
        raise RuntimeError(f"no steady turn at speed={speed!r}, delta={delta!r}: {sol.message}")
    return initial_state(speed, sol.x[0], sol.x[1])
