"""Linear 2-DOF model (Eq. 5-8), in the style of opendbc's vehicle_model tests."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from udv_model.params import DEFAULT_SLIDER, DEFAULT_VEHICLE, make_vehicle

from udv_model import paper, vehicle

V = DEFAULT_VEHICLE
SPEEDS = [1.0, 3.0, 8.0, 15.0, 25.0, 40.0]
SLIDERS = [-0.33, -0.289, -0.1, 0.0, 0.15, 0.33]


def test_stability_factor_paper_points():
    assert vehicle.stability_factor(0.0) == pytest.approx(paper.K_UNCONTROLLED, abs=1e-9, rel=1e-9)
    assert vehicle.stability_factor(paper.SLIDER_X_AT_K_DESIRED) == pytest.approx(
        paper.K_DESIRED, abs=1e-9, rel=1e-9)


def test_com_moves_forward_for_negative_slider_and_raises_K():
    a, b = vehicle.axle_distances(-0.289)
    assert a < V.a0 and b > V.b0 and a + b == pytest.approx(V.L)
    assert vehicle.com_shift(-0.289) == pytest.approx(0.289 * 30 / 200)
    ks = vehicle.stability_factor(np.array(SLIDERS))
    assert np.all(np.diff(ks) < 0)  # slider toward the rear lowers K
    # At the rear soft limit the vehicle oversteers.
    assert vehicle.stability_factor(DEFAULT_SLIDER.x.soft_limit) < 0


def test_stability_factor_matches_printed_eq8_with_negative_k():
    # Eq. 8 literally, with Yu's negative k1, k2.
    for y in SLIDERS:
        a, b = vehicle.axle_distances(y)
        k1, k2 = -V.C1, -V.C2
        printed = V.m / V.L**2 * (a / k2 - b / k1)
        assert vehicle.stability_factor(y) == pytest.approx(printed, rel=1e-12)


def test_characteristic_speed():
    assert vehicle.characteristic_speed(paper.K_DESIRED) * 3.6 == pytest.approx(73.485, abs=1e-3)
    assert vehicle.characteristic_speed(paper.K_UNCONTROLLED) * 3.6 > 105.0
    with pytest.raises(ValueError):
        vehicle.characteristic_speed(0.0)
    with pytest.raises(ValueError):
        vehicle.critical_speed(0.001)
    assert vehicle.critical_speed(-0.0025) == pytest.approx(20.0)


def test_yaw_rate_gain_peaks_at_characteristic_speed():
    K = paper.K_DESIRED
    u_ch = vehicle.characteristic_speed(K)
    u = np.linspace(1, 60, 5901)
    g = vehicle.yaw_rate_gain(u, K, V.L)
    assert u[np.argmax(g)] == pytest.approx(u_ch, abs=0.01)
    # At u_ch the gain is half the neutral-steer gain.
    assert vehicle.yaw_rate_gain(u_ch, K, V.L) == pytest.approx(0.5 * u_ch / V.L, rel=1e-12)
    assert vehicle.yaw_rate_gain(10.0, 0.0, V.L) == pytest.approx(10.0 / V.L)


@pytest.mark.parametrize("K", [-0.003, 0.0, paper.K_UNCONTROLLED, paper.K_DESIRED, 0.01])
def test_slider_for_stability_factor_round_trip(K):
    y = vehicle.slider_for_stability_factor(K)
    assert vehicle.stability_factor(y) == pytest.approx(K, abs=1e-15)
    assert vehicle.slider_for_stability_factor(vehicle.stability_factor(0.123)) == pytest.approx(0.123)


def test_slider_for_desired_K_is_paper_displacement():
    y = vehicle.slider_for_stability_factor(paper.K_DESIRED)
    assert y == pytest.approx(paper.SLIDER_X_AT_K_DESIRED, abs=1e-12)


def test_inverse_with_unequal_stiffness():
    v = make_vehicle(C2=1.3 * DEFAULT_VEHICLE.C1)
    for y in SLIDERS:
        assert vehicle.slider_for_stability_factor(vehicle.stability_factor(y, v), v) == \
            pytest.approx(y, abs=1e-12)


def test_axle_loads():
    for y in SLIDERS:
        Fz1, Fz2 = vehicle.axle_loads(y)
        a, b = vehicle.axle_distances(y)
        assert Fz1 + Fz2 == pytest.approx(V.m * V.g)
        assert Fz1 * a == pytest.approx(Fz2 * b)  # moment balance about the COM


@pytest.mark.parametrize("u", SPEEDS)
@pytest.mark.parametrize("y", SLIDERS)
def test_dyn_ss_sol_against_yaw_rate(u, y):
    """The state-space steady state equals Eq. 7's closed form."""
    delta = 0.02
    vy, r = vehicle.steady_state(u, delta, y)
    K = vehicle.stability_factor(y)
    assert r == pytest.approx(vehicle.yaw_rate_gain(u, K, V.L) * delta, rel=1e-10)
    assert vy / u == pytest.approx(vehicle.sideslip_gain(u, y) * delta, rel=1e-9, abs=1e-14)


def _eq5(u, a, b, yaw_sign):
    """Eq. 5 with Yu's negative k's; ``yaw_sign`` is the sign in front of
    ``b**2 k2`` in the yaw-damping term (+1 correct, -1 as printed)."""
    k1, k2 = -V.C1, -V.C2
    A = np.array([
        [(k1 + k2) / (V.m * u), (a * k1 - b * k2) / (V.m * u) - u],
        [(a * k1 - b * k2) / (V.Iz * u), (a * a * k1 + yaw_sign * b * b * k2) / (V.Iz * u)],
    ])
    B = np.array([-k1 / V.m, -a * k1 / V.Iz])
    return A, B


def test_state_space_is_eq5():
    # The yaw moment is a F1 - b F2 = ... + (a^2 k1 + b^2 k2) r/u: the printed
    # "a^2 k1 - b^2 k2" of Eq. 5/6 is a typo (it would not give Eq. 7).
    u, y = 12.0, -0.2
    a, b = vehicle.axle_distances(y)
    A, B = vehicle.state_space(u, y)
    A5, B5 = _eq5(u, a, b, +1)
    assert A == pytest.approx(A5, rel=1e-12)
    assert B[:, 0] == pytest.approx(B5, rel=1e-12)
    r_eq7 = vehicle.yaw_rate_gain(u, vehicle.stability_factor(y), V.L) * 0.01
    Ap, Bp = _eq5(u, a, b, -1)
    r_printed = np.linalg.solve(Ap, -Bp * 0.01)[1]
    assert abs(r_printed / r_eq7 - 1) > 0.05


def test_eq7_middle_form_has_m_over_L_squared():
    """Eq. 7's middle form prints ``m/L (a/k2 - b/k1)`` where Eq. 8 has ``m/L**2``: with ``m/L``
    the term has units s^2/m, not K's s^2/m^2, and the gain it gives is not the state space's
    steady state (docs/parameters.md, section 8). ``m/L**2`` is."""
    u, y, delta = 25.0, -0.15, 0.01  # K u^2 about 0.8: the factor L (1.2 m) shows in the gain
    a, b = vehicle.axle_distances(y)
    k1, k2 = -V.C1, -V.C2
    _, r = vehicle.steady_state(u, delta, y)
    as_eq8 = V.m / V.L ** 2 * (a / k2 - b / k1)
    as_printed = V.m / V.L * (a / k2 - b / k1)
    assert as_eq8 == pytest.approx(vehicle.stability_factor(y), rel=1e-12)
    assert r == pytest.approx((u / V.L) / (1 + as_eq8 * u * u) * delta, rel=1e-10)
    assert as_printed / as_eq8 == pytest.approx(V.L) and abs(V.L - 1.0) > 0.1
    assert abs(((u / V.L) / (1 + as_printed * u * u) * delta) / r - 1) > 0.05


def test_linear_model_stable_when_understeering():
    for u in SPEEDS:
        A, _ = vehicle.state_space(u, 0.0)
        assert np.all(np.linalg.eigvals(A).real < 0)
    # Oversteer beyond the critical speed is unstable.
    y = 0.33
    u_crit = vehicle.critical_speed(vehicle.stability_factor(y))
    A, _ = vehicle.state_space(1.2 * u_crit, y)
    assert np.max(np.linalg.eigvals(A).real) > 0
    A, _ = vehicle.state_space(0.8 * u_crit, y)
    assert np.max(np.linalg.eigvals(A).real) < 0


def test_round_trip_curvature():
    for u in SPEEDS:
        for K in (paper.K_UNCONTROLLED, paper.K_DESIRED, -0.001):
            kappa = 1 / 37.0
            d = vehicle.steer_from_curvature(kappa, u, K, V.L)
            assert vehicle.curvature_from_steer(d, u, K, V.L) == pytest.approx(kappa, rel=1e-12)
            # Consistent with the yaw rate gain: r = u kappa.
            assert vehicle.yaw_rate_gain(u, K, V.L) * d == pytest.approx(u * kappa, rel=1e-12)


def test_steady_state_steer_radius_and_lateral_accel_agree():
    K, u, R = paper.K_DESIRED, 10.0, 15.0
    d1 = vehicle.steady_state_steer(u, K, V.L, radius=R)
    d2 = vehicle.steady_state_steer(u, K, V.L, lateral_accel=u * u / R)
    assert d1 == pytest.approx(d2, rel=1e-12)
    assert d1 == pytest.approx(V.L / R + K * V.L * u * u / R, rel=1e-12)
    with pytest.raises(ValueError):
        vehicle.steady_state_steer(u, K, V.L)


def test_steady_slip_angles_difference_is_K_L_ay():
    ay = 0.3 * paper.GRAVITY
    for y in SLIDERS:
        a1, a2 = vehicle.steady_slip_angles(ay, y)
        assert a2 - a1 == pytest.approx(vehicle.stability_factor(y) * V.L * ay, rel=1e-10, abs=1e-15)
    # Section 5.1's 0.3 g turn: about 2 degrees of slip on each axle.
    a1, a2 = vehicle.steady_slip_angles(ay, 0.0)
    assert math.degrees(-a1) == pytest.approx(2.10, abs=0.01)
    assert math.degrees(-a2) == pytest.approx(1.90, abs=0.01)


@pytest.mark.parametrize("u", [2.0, 10.0, 30.0])
def test_discrete_matches_continuous(u):
    A, B = vehicle.state_space(u, -0.289)
    dt = 0.01
    Ad, Bd = vehicle.discretize(A, B, dt)
    x = np.array([0.1, -0.05])
    delta = 0.03
    xd = x.copy()
    for _ in range(100):
        xd = Ad @ xd + Bd[:, 0] * delta
    sol = solve_ivp(lambda t, s: A @ s + B[:, 0] * delta, (0, 1.0), x, rtol=1e-11, atol=1e-13)
    assert xd == pytest.approx(sol.y[:, -1], rel=1e-7, abs=1e-10)
    # Steady state of the discrete system equals the continuous one.
    xs = np.linalg.solve(np.eye(2) - Ad, Bd[:, 0] * delta)
    assert xs == pytest.approx(vehicle.steady_state(u, delta, -0.289), rel=1e-9)


def test_state_space_rejects_non_positive_speed():
    with pytest.raises(ValueError):
        vehicle.state_space(0.0)


def test_a_float_slider_position_gives_the_array_paths_value_as_a_float():
    """The steering controller's per-step call keeps to plain floats; arrays broadcast as before."""
    ys = np.linspace(-0.3, 0.3, 61)
    K_arr = vehicle.stability_factor(ys)
    for y, k in zip(ys.tolist(), K_arr.tolist()):
        K = vehicle.stability_factor(y)
        assert type(K) is float and K == k
        a, b = vehicle.axle_distances(y)
        assert type(a) is float and (a, b) == tuple(float(v) for v in vehicle.axle_distances(np.array(y)))
