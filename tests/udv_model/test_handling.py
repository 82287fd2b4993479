"""Section 6.2 fixed-steering-angle test (Eq. 38-41) and the Eq. 41 unit fix."""

from __future__ import annotations

import numpy as np
import pytest
from udv_model.params import DEFAULT_VEHICLE

from udv_model import handling, paper, vehicle

V = DEFAULT_VEHICLE
G = paper.GRAVITY
Y_D = paper.SLIDER_X_AT_K_DESIRED


@pytest.fixture(scope="module")
def tests_15m():
    """Simulated tests on the paper's 15 m circle, both slider positions."""
    return {y: handling.circular_test(V, y) for y in (0.0, Y_D)}


def test_eq38_eq39():
    assert handling.turn_radius(10.0, 0.5) == pytest.approx(20.0)
    assert handling.lateral_acceleration(10.0, 0.5) == pytest.approx(5.0)
    u, r = np.array([3.0, 6.0]), np.array([0.2, 0.3])
    R = handling.turn_radius(u, r)
    assert handling.lateral_acceleration(u, r) == pytest.approx(u * u / R)


def test_eq40_is_in_degrees():
    d = handling.slip_angle_difference_deg(R=20.0, R0=15.0, L=1.2)
    assert d == pytest.approx(57.3 * 1.2 * (1 / 15 - 1 / 20))
    assert handling.slip_angle_difference_deg(15.0, 15.0, 1.2) == 0.0


def test_printed_eq41_is_573_times_the_stability_factor():
    ad_deg, ay = 0.5, 2.0
    printed = handling.stability_factor_eq41_as_printed(ad_deg, ay, V.L)
    fixed = handling.stability_factor_from_slip_difference(ad_deg, ay, V.L)
    assert printed == pytest.approx(paper.DEG_PER_RAD_EQ40 * fixed, rel=1e-12)
    assert fixed == pytest.approx(np.deg2rad(ad_deg) / (ay * V.L), rel=1e-3)


@pytest.mark.parametrize("y", [0.0, -0.15, Y_D])
def test_corrected_eq41_exact_for_linear_model(y):
    """delta = L/R0 held: every steady point of Eq. 5 gives K exactly."""
    K = vehicle.stability_factor(y)
    R0 = paper.CIRCLE_RADIUS_M
    delta = V.L / R0  # kinematic radius R0 = L/delta
    u = np.linspace(2.0, 9.0, 8)
    r = np.array([vehicle.steady_state(ui, delta, y)[1] for ui in u])
    R, ay = handling.turn_radius(u, r), handling.lateral_acceleration(u, r)
    ad = handling.slip_angle_difference_deg(R, R0, V.L)
    k = handling.stability_factor_from_slip_difference(ad, ay, V.L)
    assert k == pytest.approx(np.full_like(u, K), rel=1e-10)


def test_circular_test_procedure(tests_15m):
    res = tests_15m[Y_D]
    assert res.R0 == pytest.approx(paper.CIRCLE_RADIUS_M, rel=2e-3)
    assert res.radius[0] == res.R0 and res.alpha_diff_deg[0] == 0.0
    assert np.all(np.diff(res.lateral_accel) <= paper.CIRCLE_AY_STEP_MAX + 1e-9)
    assert res.lateral_accel[-1] == pytest.approx(paper.CIRCLE_AY_MAX, rel=0.02)
    assert np.all(np.diff(res.radius) > 0)  # understeer: the circle widens
    assert np.all(res.alpha_diff_deg[1:] > 0)


@pytest.mark.parametrize("y", [0.0, Y_D])
def test_eq41_recovers_K_on_wide_circle(y):
    """Corrected Eq. 41, fitted below 0.3 g, recovers Eq. 8's K within 2 %."""
    res = handling.circular_test(V, y, R0=60.0, u0=4.0)
    fit = handling.fit_stability_factor(res.alpha_diff_deg, res.lateral_accel, V.L)
    assert fit.n_points >= 5
    assert fit.K == pytest.approx(vehicle.stability_factor(y), rel=0.02)


def test_eq41_recovers_desired_K_on_paper_circle(tests_15m):
    res = tests_15m[Y_D]
    fit = handling.fit_stability_factor(res.alpha_diff_deg, res.lateral_accel, V.L)
    assert fit.n_points == 6
    assert fit.K == pytest.approx(paper.K_DESIRED, rel=0.02)
    # The fitted intercept is the lowest-speed offset -K L a_y0 (Eq. 40 with
    # the measured R0).
    assert fit.intercept_deg == pytest.approx(
        -paper.DEG_PER_RAD_EQ40 * fit.K * V.L * res.lateral_accel[0], rel=0.02)


def test_15m_circle_bias_is_the_cos_delta_projection(tests_15m):
    """At delta = 4.6 deg the front force's lateral share is F1 cos(delta):
    the test measures m/L^2 (b/(C1 cos delta) - a/C2), 3.5 % above K at y=0."""
    res = tests_15m[0.0]
    a, b = vehicle.axle_distances(0.0)
    k_eff = V.m / V.L**2 * (b / (V.C1 * np.cos(res.delta)) - a / V.C2)
    fit = handling.fit_stability_factor(res.alpha_diff_deg, res.lateral_accel, V.L)
    assert fit.K == pytest.approx(k_eff, rel=1e-3)
    assert fit.K == pytest.approx(paper.K_UNCONTROLLED, rel=0.04)


def test_fit_uses_only_points_below_03g(tests_15m):
    res = tests_15m[Y_D]
    K = paper.K_DESIRED
    all_pts = handling.fit_stability_factor(res.alpha_diff_deg, res.lateral_accel, V.L,
                                            max_lateral_accel=np.inf)
    lin = handling.fit_stability_factor(res.alpha_diff_deg, res.lateral_accel, V.L)
    assert all_pts.n_points == len(res.speed) > lin.n_points
    assert all_pts.K > 1.03 * K  # the tyre nonlinearity above 0.3 g
    assert abs(lin.K / K - 1) < 0.02
    # Per-point corrected Eq. 41 with the kinematic R0 = L/delta is flat below
    # 0.3 g and rises above it (Fig. 12(a)).
    ad = handling.slip_angle_difference_deg(res.radius, V.L / res.delta, V.L)
    k = handling.stability_factor_from_slip_difference(ad, res.lateral_accel, V.L)
    below = res.lateral_accel < 0.3 * G
    assert np.ptp(k[below]) < 1e-6 * K
    assert k[-1] > 1.05 * k[0]


def test_left_and_right_turns_agree(tests_15m):
    left = tests_15m[Y_D]
    right = handling.circular_test(V, Y_D, direction=-1)
    assert right.delta == -left.delta
    assert np.all(right.yaw_rate < 0)
    assert right.lateral_accel == pytest.approx(left.lateral_accel, rel=1e-9)
    assert right.alpha_diff_deg == pytest.approx(left.alpha_diff_deg, rel=1e-9, abs=1e-12)
    assert right.alpha_diff_plant_deg == pytest.approx(left.alpha_diff_plant_deg, rel=1e-9)


def test_fit_through_origin_and_errors():
    ay = np.array([0.5, 1.0, 1.5, 2.0, 4.0])
    ad = paper.DEG_PER_RAD_EQ40 * 0.002 * V.L * ay
    ad[-1] *= 1.5  # above 0.3 g: ignored
    f = handling.fit_stability_factor(ad, ay, V.L, fit_intercept=False)
    assert f.K == pytest.approx(0.002, rel=1e-12) and f.n_points == 4 and f.intercept_deg == 0.0
    f = handling.fit_stability_factor(ad + 0.1, -ay, V.L)  # right turns: |a_y|
    assert f.K == pytest.approx(0.002, rel=1e-12) and f.intercept_deg == pytest.approx(0.1)
    with pytest.raises(ValueError):
        handling.fit_stability_factor(ad[:1], ay[:1], V.L)


def test_circular_test_speeds_plan():
    K, delta = paper.K_DESIRED, 0.08
    u = handling.circular_test_speeds(K, V.L, delta, u0=2.0)
    ay = u * u * delta / (V.L * (1 + K * u * u))  # linear model
    assert ay[0] == pytest.approx(4 * delta / (V.L * (1 + 4 * K)))
    assert np.all(np.diff(ay) <= 0.5 + 1e-9) and ay[-1] == pytest.approx(5.0)
    with pytest.raises(ValueError):
        handling.circular_test_speeds(0.1, V.L, 0.08, u0=2.0)
    with pytest.raises(ValueError):
        handling.circular_test(V, direction=0)
