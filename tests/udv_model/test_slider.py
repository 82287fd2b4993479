"""COM slider electromechanics, Eq. 1-4: exact ZOH against the continuous model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import expm
from udv_model.params import DEFAULT_SLIDER, SliderParams

from udv_model import paper, slider

AX = DEFAULT_SLIDER.x


def _rk4(state, u, duration, n, params):
    s = np.array(state, float)
    h = duration / n
    for _ in range(n):
        k1 = slider.derivatives(s, u, params)
        k2 = slider.derivatives(s + 0.5 * h * k1, u, params)
        k3 = slider.derivatives(s + 0.5 * h * k2, u, params)
        k4 = slider.derivatives(s + h * k3, u, params)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def test_b0_and_eq4_coefficients():
    assert AX.b0 == pytest.approx(paper.SLIDER_B0, rel=1e-12)
    A, B = slider.state_space(AX)
    assert A[1, 1] == pytest.approx(-AX.Bz / AX.J)
    assert B[1, 0] == pytest.approx(AX.Ka * AX.Kt * AX.r_g / AX.J)
    d = slider.derivatives([0.0, 0.2], 10.0, AX)
    assert d == pytest.approx([0.2, -AX.a * 0.2 + 0.08 * 10.0])


@pytest.mark.parametrize("dt", [0.001, 0.01, 0.1])
@pytest.mark.parametrize("u", [-24.0, -3.0, 5.0, 24.0])
def test_zoh_step_matches_fine_rk4(dt, u):
    x0 = np.array([0.01, -0.05])
    exact = slider.step(x0, u, dt, AX)
    fine = _rk4(x0, u, dt, 200, AX)
    assert exact == pytest.approx(fine, rel=1e-10, abs=1e-14)


def test_zoh_over_many_steps_matches_rk4_and_not_euler():
    x0 = np.array([-0.2, 0.0])
    s = x0.copy()
    for _ in range(50):
        s = slider.step(s, 12.0, 0.02, AX)
    assert s == pytest.approx(_rk4(x0, 12.0, 1.0, 2000, AX), rel=1e-10)
    # Forward Euler with the same step differs visibly (position).
    e = x0.copy()
    for _ in range(50):
        e = e + 0.02 * slider.derivatives(e, 12.0, AX)
    assert abs(e[0] - s[0]) > 1e-3


@pytest.mark.parametrize("dt", [1e-4, 0.005, 0.3, 2.0])
def test_zoh_matrices_equal_matrix_exponential(dt):
    A, B = slider.state_space(AX)
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2:] = A, B
    E = expm(M * dt)
    Ad, Bd = slider.zoh_matrices(AX, dt)
    assert Ad == pytest.approx(E[:2, :2], rel=1e-12, abs=1e-15)
    assert Bd == pytest.approx(E[:2, 2:], rel=1e-12, abs=1e-18)


def test_zoh_small_damping_limit_is_double_integrator():
    ax = dataclasses.replace(AX, Bz=0.0)
    Ad, Bd = slider.zoh_matrices(ax, 0.1)
    assert Ad == pytest.approx(np.array([[1, 0.1], [0, 1]]), abs=1e-15)
    assert Bd[:, 0] == pytest.approx([0.08 * 0.005, 0.08 * 0.1], rel=1e-12)
    # Continuity across the series/closed-form switch.
    for Bz in (1e-9, 1e-8):
        axb = dataclasses.replace(AX, Bz=Bz)
        for dt in (0.9e-3 / axb.a, 1.1e-3 / axb.a):
            _, Bd = slider.zoh_matrices(axb, dt)
            x = axb.a * dt
            series = dt**2 * sum((-x) ** k / math.factorial(k + 2) for k in range(12))
            assert Bd[0, 0] == pytest.approx(0.08 * series, rel=1e-12)


def test_step_composition():
    x0 = np.array([0.05, 0.1])
    two = slider.step(slider.step(x0, 7.0, 0.05, AX), 7.0, 0.05, AX)
    assert two == pytest.approx(slider.step(x0, 7.0, 0.1, AX), rel=1e-13)


def test_voltage_saturation():
    x0 = np.array([0.0, 0.0])
    assert slider.step(x0, 1000.0, 0.1, AX) == pytest.approx(slider.step(x0, 24.0, 0.1, AX))
    assert slider.step(x0, -1e6, 0.1, AX) == pytest.approx(slider.step(x0, -24.0, 0.1, AX))
    assert slider.step(x0, 10.0, 0.1, AX)[1] < slider.step(x0, 24.0, 0.1, AX)[1]
    assert slider.saturate([30.0, -30.0, 3.0], AX) == pytest.approx([24.0, -24.0, 3.0])
    assert slider.derivatives(x0, 100.0, AX)[1] == pytest.approx(0.08 * 24.0)


def test_top_speed_and_time_constant():
    # Velocity under full voltage tends to b0 u_max / a with time constant 1/a.
    v_inf = AX.top_speed
    assert v_inf == pytest.approx(0.08 * 24 / AX.a)
    ax = dataclasses.replace(AX, hard_stop=100.0, soft_limit=99.0)
    s = slider.step([0.0, 0.0], 24.0, 1.0 / AX.a, ax)
    assert s[1] == pytest.approx(v_inf * (1 - np.exp(-1)), rel=1e-12)


@pytest.mark.parametrize("u", [24.0, -24.0])
def test_end_stops(u):
    hard = AX.hard_stop
    s = np.array([0.0, 0.0])
    positions, velocities = [], []
    for _ in range(300):  # 3 s at full voltage: far more than the stroke
        s = slider.step(s, u, 0.01, AX)
        positions.append(s[0])
        velocities.append(s[1])
        assert abs(s[0]) <= hard
    assert s[0] == pytest.approx(np.sign(u) * hard, abs=0)
    assert s[1] == 0.0
    # It reaches the stop at a speed well below the asymptotic top speed.
    assert max(np.abs(velocities)) < np.sqrt(2 * AX.max_acceleration * hard) + 1e-9
    # Reversing the voltage moves it off the stop.
    s2 = slider.step(s, -u, 0.01, AX)
    assert abs(s2[0]) < hard and np.sign(s2[1]) == -np.sign(u)


def test_end_stop_keeps_velocity_pointing_away():
    s = slider.step([0.349, 1.0], -24.0, 0.05, AX)
    assert s[0] == AX.hard_stop and s[1] == 0.0
    s = slider.step([0.35, -0.5], 0.0, 0.01, AX)
    assert s[0] < 0.35 and s[1] < 0


def test_two_axes_vectorised_equals_separate():
    ax_y = dataclasses.replace(DEFAULT_SLIDER.y, Bz=3e-4, hard_stop=0.2, soft_limit=0.18)
    params = SliderParams(x=AX, y=ax_y)
    state = np.array([[0.1, 0.2], [-0.15, -0.1]])
    u = np.array([30.0, -10.0])
    both = slider.step(state, u, 0.2, params)
    assert both[0] == pytest.approx(slider.step(state[0], u[0], 0.2, AX))
    assert both[1] == pytest.approx(slider.step(state[1], u[1], 0.2, ax_y))
    d = slider.derivatives(state, u, params)
    assert d[1] == pytest.approx(slider.derivatives(state[1], u[1], ax_y))


def test_fig9_move_is_feasible_in_table5_time():
    # Bang-bang over 0.289 m takes 2 sqrt(d/a_max) < the Fuzzy-PID settling time.
    t_min = 2 * np.sqrt(abs(paper.SLIDER_X_AT_K_DESIRED) / AX.max_acceleration)
    assert t_min < paper.TABLE5["fuzzy-pid"]["settling_time_s"]


def test_negative_dt_rejected():
    with pytest.raises(ValueError):
        slider.step([0, 0], 0, -0.1, AX)


@pytest.mark.parametrize("dt", [1e-3, 5e-3, 0.05])
def test_zoh_float_path_equals_array_path(dt):
    """ZohStepper.step_one (the plant's per-step path) is step, end stops and saturation included."""
    ax_y = dataclasses.replace(DEFAULT_SLIDER.y, Bz=3e-4, hard_stop=0.2, soft_limit=0.18)
    params = SliderParams(x=AX, y=ax_y)
    both = slider.ZohStepper(params, dt)
    one = slider.ZohStepper(AX, dt)
    rng = np.random.default_rng(5)
    cases = [(0.349, 1.0, 30.0), (-0.349, -1.0, -30.0), (0.35, -0.5, 0.0), (-0.2, 0.3, -5.0)]
    cases += [tuple(v) for v in np.column_stack([rng.uniform(-0.36, 0.36, 200), rng.uniform(-1, 1, 200),
                                                 rng.uniform(-40, 40, 200)])]
    for y, v, u in cases:
        for axis in (0, 1):
            ref = slider.step(np.array([[y, v], [y, v]]), np.array([u, u]), dt, params)[axis]
            assert both.step_one(float(y), float(v), float(u), axis) == tuple(ref)
        assert one.step_one(float(y), float(v), float(u)) == tuple(slider.step([y, v], u, dt, AX))


def test_limit_voltage_is_the_lower_computers_last_line_in_order():
    ax = DEFAULT_SLIDER.x
    assert slider.limit_voltage(0.0, 0.0, 3.0, ax) == (3.0, ())
    assert slider.limit_voltage(0.0, 0.0, math.nan, ax) == (0.0, ("non_finite_voltage",))
    assert slider.limit_voltage(0.0, 0.0, -math.inf, ax) == (0.0, ("non_finite_voltage",))
    assert slider.limit_voltage(0.0, 0.0, 1e3, ax) == (ax.u_max, ("voltage_clamped",))
    assert slider.limit_voltage(0.0, 0.0, -1e3, ax) == (-ax.u_max, ("voltage_clamped",))
    # The switch off applies nothing and is no intervention; the rail guard still brakes.
    assert slider.limit_voltage(0.0, 0.0, 5.0, ax, enabled=False) == (0.0, ())
    fast = (ax.soft_limit - 0.01, 1.0)  # 1 m/s toward the rail end, 1 cm from the soft limit
    assert slider.limit_voltage(*fast, 0.0, ax, enabled=False) == (-ax.u_max, ("rail_brake",))
    assert slider.limit_voltage(*fast, 1e3, ax) == (-ax.u_max, ("voltage_clamped", "rail_brake"))
    assert slider.limit_voltage(ax.soft_limit, 0.0, 2.0, ax) == (0.0, ("soft_limit",))
    assert slider.limit_voltage(ax.soft_limit, 0.0, -2.0, ax) == (-2.0, ())  # back inside: allowed
