"""Nonlinear single-track plant and tyre: agreement with the linear model
for small inputs, departure above 0.3 g."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from udv_model.params import DEFAULT_VEHICLE

from udv_model import paper, tyre, vehicle
from udv_model import single_track as st

V = DEFAULT_VEHICLE
G = paper.GRAVITY
F_LIN = V.tyre_linear_limit_g


# ---------------------------------------------------------------- tyre
FZ = 1000.0
C = V.C1


def _force(alpha):
    return tyre.lateral_force(alpha, C, FZ, V.mu, F_LIN)


def test_tyre_linear_below_limit_and_sign():
    alpha_lin = F_LIN * FZ / C
    a = np.linspace(-alpha_lin, alpha_lin, 101)
    assert _force(a) == pytest.approx(-C * a, rel=1e-14, abs=1e-12)
    assert _force(0.01) < 0 < _force(-0.01)


def test_tyre_c1_continuous_monotone_and_bounded():
    alpha_lin = F_LIN * FZ / C
    eps = 1e-7
    left, right = _force(alpha_lin - eps), _force(alpha_lin + eps)
    assert abs(right - left) < 2 * C * eps * 1.0001  # continuous
    k = tyre.cornering_stiffness(np.array([alpha_lin - eps, alpha_lin + eps]), C, FZ, V.mu, F_LIN)
    assert k == pytest.approx([C, C], rel=1e-5)  # continuous slope
    a = np.linspace(0, 1.5, 20001)
    f = -_force(a)
    assert np.all(np.diff(f) > 0)
    assert np.all(f < V.mu * FZ)
    assert f[-1] > 0.999 * V.mu * FZ
    # Finite-difference slope equals the analytic one above the limit.
    a0 = 2 * alpha_lin
    fd = -(_force(a0 + 1e-6) - _force(a0 - 1e-6)) / 2e-6
    assert fd == pytest.approx(tyre.cornering_stiffness(a0, C, FZ, V.mu, F_LIN), rel=1e-6)
    # Bends at once above the limit: 5 % more slip than linear at 0.45 Fz.
    ratio = -tyre.slip_angle_for_force(0.45 * FZ, C, FZ, V.mu, F_LIN) / (0.45 * FZ / C)
    assert 1.03 < ratio < 1.07


def test_tyre_inverse_round_trip():
    a = np.array([-0.5, -0.1, -0.02, 0.0, 0.01, 0.035, 0.2, 0.8])
    back = tyre.slip_angle_for_force(_force(a), C, FZ, V.mu, F_LIN)
    assert back == pytest.approx(a, rel=1e-9, abs=1e-12)
    assert np.isnan(tyre.slip_angle_for_force(V.mu * FZ, C, FZ, V.mu, F_LIN))
    with pytest.raises(ValueError):
        tyre.lateral_force(0.1, C, FZ, 0.2, 0.3)


# ---------------------------------------------------------------- plant
def test_derivatives_equal_linear_model_for_small_states():
    u, y = 15.0, -0.289
    a, _ = vehicle.axle_distances(y)
    A, B = vehicle.state_space(u, y)
    rng = np.random.default_rng(7)
    for _ in range(20):
        vy, r, d = rng.normal(size=3) * [0.02, 0.01, 0.002]
        x = st.initial_state(u, vy, r)
        # Straight wheels: identical to Eq. 5 to rounding.
        dx = st.derivatives(x, st.Inputs(u, 0.0, y))
        assert dx[[st.VY, st.R]] == pytest.approx(A @ [vy, r], rel=1e-12, abs=1e-15)
        assert dx[st.UX] == 0.0 and dx[st.PSI] == r
        # Steered: differs from Eq. 5 only by the front force's cos(delta).
        dx = st.derivatives(x, st.Inputs(u, d, y))
        lin = A @ [vy, r] + B[:, 0] * d
        F1 = -V.C1 * ((vy + a * r) / u - d)
        assert dx[st.VY] - lin[0] == pytest.approx(F1 * (np.cos(d) - 1) / V.m, rel=1e-6, abs=1e-15)
        assert dx[st.R] - lin[1] == pytest.approx(a * F1 * (np.cos(d) - 1) / V.Iz, rel=1e-6, abs=1e-15)


@pytest.mark.parametrize("y", [0.0, paper.SLIDER_X_AT_K_DESIRED])
@pytest.mark.parametrize("u", [5.0, 15.0, 25.0])
def test_simulated_steady_state_matches_eq7(u, y):
    K = vehicle.stability_factor(y)
    delta = 0.05 * G * V.L / u**2 * (1 + K * u * u)  # a_y about 0.05 g
    s = st.simulate(st.initial_state(u), st.Inputs(u, delta, y), 6.0, 0.01)
    gain = s[st.R] / delta
    assert gain == pytest.approx(vehicle.yaw_rate_gain(u, K, V.L), rel=5e-3)
    assert abs(st.lateral_acceleration(s, st.Inputs(u, delta, y))) < 0.3 * G
    # The steady-state solver finds the same point.
    ss = st.steady_state(u, delta, y)
    assert ss[st.R] == pytest.approx(s[st.R], rel=1e-6)


def test_transient_matches_linear_model():
    u, y, delta = 12.0, 0.0, 0.01
    A, B = vehicle.state_space(u, y)
    Ad, Bd = vehicle.discretize(A, B, 0.005)
    x = np.zeros(2)
    s = st.initial_state(u)
    inputs = st.Inputs(u, delta, y)
    for _ in range(200):
        x = Ad @ x + Bd[:, 0] * delta
        s = st.step(s, inputs, 0.005)
        assert s[[st.VY, st.R]] == pytest.approx(x, rel=2e-3, abs=1e-6)


def test_departs_from_linear_above_03g():
    """Fixed wheel angle (section 6.2): alpha1 - alpha2 per unit a_y is constant
    below 0.3 g and grows above it."""
    y, R0, u0 = 0.0, 15.0, 2.0
    K = vehicle.stability_factor(y)
    a, b = vehicle.axle_distances(y)
    delta = vehicle.steady_state_steer(u0, K, V.L, radius=R0)
    targets = np.array([0.1, 0.25, 0.45]) * G
    speeds = np.sqrt(targets * V.L / (delta - K * V.L * targets))
    inputs = st.Inputs(speeds, delta, y)
    s = st.simulate(st.initial_state(speeds), inputs, 5.0, 0.005)
    a1, a2 = st.slip_angles(s, inputs)
    ay = st.lateral_acceleration(s, inputs)
    assert np.abs(st.derivatives(s, inputs)[:, [st.VY, st.R]]).max() < 1e-9  # steady
    assert ay[1] < 0.3 * G < ay[2] and ay[2] == pytest.approx(0.45 * G, rel=0.02)
    per_ay = (a2 - a1) / ay
    # Linear tyres: exactly m/L^2 (b/(C1 cos delta) - a/C2) L, the cos(delta)
    # being the front force's projection (3.5 % above K L at this delta).
    k_eff = V.m / V.L**2 * (b / (V.C1 * np.cos(delta)) - a / V.C2)
    assert per_ay[:2] == pytest.approx([k_eff * V.L] * 2, rel=1e-9)
    assert per_ay[0] == pytest.approx(K * V.L, rel=0.04)
    assert per_ay[2] > 1.03 * per_ay[1]


def test_yaw_rate_saturates_beyond_grip():
    u = 12.0
    deltas = np.array([0.02, 0.05, 0.08, 0.1])
    s = st.simulate(st.initial_state(np.full(4, u)), st.Inputs(u, deltas, 0.0), 6.0, 0.005)
    ay = s[:, st.UX] * s[:, st.R]
    assert np.all(np.diff(ay) > 0)
    slope = np.diff(ay) / np.diff(deltas)
    assert np.all(np.diff(slope) < 0) and slope[-1] < 0.5 * slope[0]
    assert ay[-1] < V.mu * G


def test_speed_tracking_and_prescribed_speed():
    s = st.simulate(st.initial_state(5.0), st.Inputs(10.0, 0.0), V.speed_time_constant, 0.001)
    assert s[st.UX] == pytest.approx(10.0 - 5.0 * np.exp(-1), rel=1e-6)
    vp = dataclasses.replace(V, speed_time_constant=0.0)
    s = st.step(st.initial_state(5.0), st.Inputs(10.0, 0.0), 0.01, vp)
    assert s[st.UX] == 10.0
    assert s[st.PX] == pytest.approx(0.1)


def test_odometry_on_a_circle_and_imu():
    u, y = 8.0, 0.0
    K = vehicle.stability_factor(y)
    R = 20.0
    delta = vehicle.steady_state_steer(u, K, V.L, radius=R)
    ss = st.steady_state(u, delta, y)
    inputs = st.Inputs(u, delta, y)
    r = ss[st.R]
    T = 2 * np.pi / r  # one full circle
    n = 2000
    s = st.simulate(ss, inputs, T, T / n)
    assert s[st.PSI] == pytest.approx(2 * np.pi, rel=1e-9)
    assert np.hypot(s[st.PX], s[st.PY]) < 1e-6  # back to the start
    # IMU at the COM in a steady turn measures the centripetal u r, no a_x.
    ax, ay = st.imu_accelerations(ss, inputs)
    assert ay == pytest.approx(u * r, rel=1e-9)
    assert ax == pytest.approx(-ss[st.VY] * r, abs=1e-12)
    # An IMU 0.5 m behind the COM also sees -r^2 * (-0.5) forward.
    ax2, ay2 = st.imu_accelerations(ss, inputs, lever_arm=(-0.5, 0.0))
    assert ax2 - ax == pytest.approx(0.5 * r * r, rel=1e-9)
    assert ay2 == pytest.approx(ay, abs=1e-9)


def test_small_speed_guard():
    s = st.initial_state(0.0, 0.1, 0.2)
    d = st.derivatives(s, st.Inputs(0.0, 0.3))
    assert np.all(np.isfinite(d))
    a1, _ = st.slip_angles(s, st.Inputs(0.0, 0.3))
    assert a1 == pytest.approx((0.1 + V.a0 * 0.2) / V.min_slip_speed - 0.3)


def test_steady_state_fails_beyond_grip():
    with pytest.raises(RuntimeError):
        st.steady_state(20.0, 0.3)


# ---------------------------------------------------------------- the plant's float path
def _states(n: int, seed: int = 3) -> np.ndarray:
    """Random states and inputs across the linear range, the bend and beyond grip."""
    rng = np.random.default_rng(seed)
    s = np.column_stack([rng.uniform(0.0, 15.0, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n),
                         rng.uniform(-4, 4, n), rng.uniform(-50, 50, n), rng.uniform(-50, 50, n)])
    u = np.column_stack([rng.uniform(0.0, 15.0, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.33, 0.33, n)])
    return s, u


def test_tyre_float_path_equals_array_path():
    alphas = np.concatenate([np.linspace(-0.5, 0.5, 2001), [0.0, -0.0, F_LIN * FZ / C, -F_LIN * FZ / C]])
    for a in alphas:  # math.expm1 and NumPy's may differ in the last bit
        assert tyre.lateral_force_one(float(a), C, FZ, V.mu, F_LIN) == pytest.approx(float(_force(a)), rel=1e-15)
    assert math.copysign(1.0, tyre.lateral_force_one(0.0, C, FZ, V.mu, F_LIN)) == -1.0  # -0.0, as the array path
    assert math.isnan(tyre.lateral_force_one(math.nan, C, FZ, V.mu, F_LIN))
    with pytest.raises(ValueError):
        tyre.lateral_force_one(0.1, C, -1.0, V.mu, F_LIN)
    with pytest.raises(ValueError):
        tyre.lateral_force_one(0.1, C, FZ, 0.2, F_LIN)


@pytest.mark.parametrize("params", [V, dataclasses.replace(V, speed_time_constant=0.0)])
def test_float_path_equals_array_path(params):
    """derivatives_one / step_one / imu_accelerations_one are the array functions, term for term."""
    states, inputs = _states(300)
    for s, (spd, d, y) in zip(states, inputs):
        inp = st.Inputs(float(spd), float(d), float(y))
        assert st.derivatives_one(tuple(s), inp, params) == pytest.approx(st.derivatives(s, inp, params),
                                                                         rel=1e-13, abs=1e-12)
        assert st.step_one(tuple(s), inp, 1e-3, params) == pytest.approx(st.step(s, inp, 1e-3, params),
                                                                         rel=1e-13, abs=1e-12)
        ax, ay = st.imu_accelerations(s, inp, params, lever_arm=(0.3, -0.1))
        assert st.imu_accelerations_one(tuple(s), inp, params, lever_arm=(0.3, -0.1)) == pytest.approx(
            (float(ax), float(ay)), rel=1e-13, abs=1e-12)


def test_float_path_trajectory_equals_array_path():
    """A 2 s manoeuvre through the grip limit, stepped both ways."""
    a = st.initial_state(speed=2.0)
    b = tuple(a)
    for k in range(2000):
        inp = st.Inputs(2.0 + k * 0.006, 0.3 * math.sin(k * 0.004), -0.3 * math.sin(k * 0.002))
        a = st.step(a, inp, 1e-3)
        b = st.step_one(b, inp, 1e-3)
    assert abs(float(a[st.R])) > 1.0  # well into the nonlinear range
    assert b == pytest.approx(a, rel=1e-12, abs=1e-12)
