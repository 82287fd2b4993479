"""ADRC of section 4.2-3: discrete ESO stability, observer convergence, TD, SEF, anti-windup."""

import math

import numpy as np
import pytest

from udv_model import paper, slider
from udv_model.params import DEFAULT_SLIDER
from udv_walking_ctrl.adrc import (
    Adrc,
    AdrcParams,
    AdrcParamsY,
    TrackingDifferentiator,
    eso_error_matrix,
    eso_gains,
    euler_eso_error_matrix,
    fhan,
    sef_closed_loop_matrix,
    sef_gains,
)

DT = 1e-3  # the 1 kHz control rate
AXIS = DEFAULT_SLIDER.x
AXES = [pytest.param(AdrcParams(), id="X"), pytest.param(AdrcParamsY(), id="Y")]


def _char_poly(M):
    """Characteristic polynomial coefficients from trace, principal minors and
    determinant (no eigenvalue solver: the triple root is ill-conditioned)."""
    c2 = sum(M[i, i] * M[j, j] - M[i, j] * M[j, i] for i in range(3) for j in range(i + 1, 3))
    return np.array([1.0, -np.trace(M), c2, -np.linalg.det(M)])


def test_parameters_are_the_papers():
    assert (AdrcParams().omega_o, AdrcParams().omega_c, AdrcParams().b0) == (
        paper.ADRC_X_OMEGA_O, paper.ADRC_X_OMEGA_C, paper.SLIDER_B0)
    assert (AdrcParamsY().omega_o, AdrcParamsY().omega_c, AdrcParamsY().b0) == (
        paper.ADRC_Y_OMEGA_O, paper.ADRC_Y_OMEGA_C, paper.SLIDER_B0)
    c = Adrc(AdrcParamsY(), DT)
    assert (c.kp, c.kd) == sef_gains(paper.ADRC_Y_OMEGA_C, DT)  # Eq. 37's poles, sampled


@pytest.mark.parametrize("rate_hz", [100.0, 200.0, 500.0, 1000.0, 10000.0])
@pytest.mark.parametrize("wc", [paper.ADRC_X_OMEGA_C, paper.ADRC_Y_OMEGA_C])
def test_sef_poles_are_exp_minus_wc_dt_at_any_rate_while_the_continuous_gains_fail_above_wc_dt_1(rate_hz, wc):
    """The sampled SEF loop's characteristic polynomial is (z - exp(-wc dt))^2. With the
    continuous gains (wc^2, 2 wc) it is stable only for wc dt < 1: at 200 Hz, the real-time
    default, the X loop has a pole at -1 and the Y loop one at -1.70 (the soak's chatter)."""
    dt = 1.0 / rate_hz
    p = math.exp(-wc * dt)
    M = sef_closed_loop_matrix(*sef_gains(wc, dt), dt)
    np.testing.assert_allclose([np.trace(M), np.linalg.det(M)], [2 * p, p * p], rtol=0, atol=1e-12)
    assert max(abs(np.linalg.eigvals(M))) < 1.0
    rho = max(abs(np.linalg.eigvals(sef_closed_loop_matrix(wc * wc, 2 * wc, dt))))
    a = wc * dt
    if a < 1.0 - 1e-9:
        assert rho < 1.0
    else:
        assert rho >= 1.0 - 1e-9
    if rate_hz == 200.0:
        assert rho == pytest.approx(1.0 if wc == paper.ADRC_X_OMEGA_C else 1.7, abs=0.01)


def test_sef_gains_tend_to_the_continuous_ones():
    wc = paper.ADRC_X_OMEGA_C
    np.testing.assert_allclose(sef_gains(wc, 1e-8), [wc * wc, 2 * wc], rtol=1e-5)  # error ~ wc dt
    kp, kd = sef_gains(wc, DT)  # 1 kHz: 18 % and 13 % below
    assert kp / wc ** 2 == pytest.approx(0.822, abs=1e-3) and kd / (2 * wc) == pytest.approx(0.866, abs=1e-3)


def test_the_walk_at_200_hz_does_not_chatter():
    """The library walk at the real-time default rate: the voltage never swings by more than
    20 V from one step to the next with a sign change (with the continuous SEF gains 84 % of
    the X steps and 98 % of the Y steps did, at +-24 V)."""
    from udv_supervisor.walk_loop import run_walking

    tr = run_walking("vufc-adrc-kmeans", duration=3.0, seed=0, dt=1.0 / 200)
    u = tr.u
    flips = (np.sign(u[1:]) * np.sign(u[:-1]) < 0) & (np.abs(np.diff(u, axis=0)) > 20.0)
    assert not flips.any() and np.abs(u).max() < 12.0


@pytest.mark.parametrize("p", AXES)
def test_discrete_eso_poles_are_exp_minus_w0_dt_inside_the_unit_circle(p):
    M = eso_error_matrix(p.omega_o, DT)
    beta = math.exp(-p.omega_o * DT)
    # Characteristic polynomial is exactly (z - beta)^3 ...
    np.testing.assert_allclose(_char_poly(M), np.poly([beta] * 3), rtol=0, atol=1e-12)
    # ... and the eigenvalues lie inside the unit circle.
    eig = np.linalg.eigvals(M)
    assert np.all(np.abs(eig) < 1.0)
    np.testing.assert_allclose(np.abs(eig), beta, atol=1e-4)
    # The error decays: M^k -> 0.
    assert np.abs(np.linalg.matrix_power(M, 60)).max() < 1e-12


@pytest.mark.parametrize("rate_hz", [100.0, 250.0, 500.0, 1000.0, 10000.0])
def test_discrete_eso_is_stable_at_any_rate_while_forward_euler_is_not(rate_hz):
    """Documented contrast: forward Euler's poles are 1 - w0 dt. At 1 kHz they
    are 0 (X) and -0.2 (Y), inside the circle but not exp(-w0 dt); at 500 Hz
    the Y observer (w0 dt = 2.4) is unstable. The current observer is not."""
    dt = 1.0 / rate_hz
    for w0 in (paper.ADRC_X_OMEGA_O, paper.ADRC_Y_OMEGA_O):
        rho = max(abs(np.linalg.eigvals(eso_error_matrix(w0, dt))))
        assert rho < 1.0
        np.testing.assert_allclose(_char_poly(euler_eso_error_matrix(w0, dt)),
                                   np.poly([1.0 - w0 * dt] * 3), rtol=1e-9, atol=1e-9)
        euler_stable = abs(1.0 - w0 * dt) < 1.0
        assert euler_stable == (w0 * dt < 2.0)
    if rate_hz == 1000.0:
        assert 1.0 - paper.ADRC_X_OMEGA_O * dt == pytest.approx(0.0)
        assert 1.0 - paper.ADRC_Y_OMEGA_O * dt == pytest.approx(-0.2)
    if rate_hz == 500.0:
        M = euler_eso_error_matrix(paper.ADRC_Y_OMEGA_O, dt)
        assert np.abs(np.linalg.matrix_power(M, 60)).max() > 1e6  # diverges


def test_current_observer_gains_tend_to_the_continuous_ones():
    w0 = paper.ADRC_X_OMEGA_O
    dt = 1e-7
    l1, l2, l3 = eso_gains(w0, dt)
    np.testing.assert_allclose([l1 / dt, l2 / dt, l3 / dt], [3 * w0, 3 * w0 ** 2, w0 ** 3], rtol=1e-3)


@pytest.mark.parametrize("p", AXES)
def test_eso_converges_to_state_and_constant_total_disturbance(p):
    """Open loop on the slider plant with a constant unknown voltage offset d:
    y'' = -a y' + b0 (u + d) = f + b0 u with f = -a y' + b0 d."""
    c = Adrc(p, DT)
    d = -3.0  # V, unknown to the controller
    u = 6.0
    s = np.array([0.0, 0.0])
    c.reset(0.0)
    for _ in range(1500):
        c.step(0.0, s[0])           # ESO update with y(k) and last period's voltage
        c.notify_applied(u)         # open loop: the plant gets u, not the SEF's output
        s = slider.step(s, u + d, DT, AXIS)
    c.step(0.0, s[0])
    z1, z2, z3 = c.z
    f_true = -AXIS.a * s[1] + AXIS.b0 * d
    assert abs(s[1]) > 0.1  # the slider is moving: a real test of z2 and z3
    assert z1 == pytest.approx(s[0], abs=1e-9)
    assert z2 == pytest.approx(s[1], abs=1e-5)
    assert z3 == pytest.approx(f_true, abs=1e-3)
    assert abs(f_true) > 0.3


@pytest.mark.parametrize("p", AXES)
def test_closed_loop_step_reaches_target_without_hitting_the_rail(p):
    c = Adrc(p, DT, u_max=AXIS.u_max)
    s = np.array([0.0, 0.0])
    target = 0.2
    t_profile = 2.0 * np.sqrt(target / p.td_r)  # the TD's bang-bang profile at r
    ys = []
    for _ in range(int(1.6 * t_profile / DT)):
        out = c.step(target, s[0])
        assert abs(out.u) <= AXIS.u_max
        s = slider.step(s, out.u, DT, AXIS)
        ys.append(s[0])
    ys = np.array(ys)
    assert ys[-1] == pytest.approx(target, abs=1e-6)
    assert ys.max() < target + 1e-3                 # < 0.5 % overshoot
    assert np.abs(ys).max() < AXIS.soft_limit       # never near the rail
    t_settle = np.argmax(np.abs(ys - target) < 2e-3) * DT
    assert t_settle < 1.35 * t_profile
    assert np.abs(np.diff(ys[-200:])).max() < 1e-7  # at rest


def test_closed_loop_rejects_a_constant_disturbance():
    c = Adrc(AdrcParams(), DT)
    s = np.array([0.0, 0.0])
    for _ in range(3000):
        out = c.step(0.1, s[0])
        s = slider.step(s, out.u + 4.0, DT, AXIS)  # +4 V unknown offset
    assert s[0] == pytest.approx(0.1, abs=1e-6)
    assert out.u == pytest.approx(-4.0, abs=1e-3)


def test_td_tracks_a_step_with_bounded_acceleration():
    r, h0 = 1.0, 0.005
    td = TrackingDifferentiator(r, h0, DT)
    target = 0.1
    rd1, rd2 = [], []
    for _ in range(2000):
        a, b = td.step(target)
        rd1.append(a)
        rd2.append(b)
    rd1, rd2 = np.array(rd1), np.array(rd2)
    acc = np.diff(np.concatenate([[0.0], rd2])) / DT
    assert np.abs(acc).max() <= r * (1 + 1e-9)
    assert rd1[-1] == pytest.approx(target, abs=1e-9) and abs(rd2[-1]) < 1e-9
    assert rd1.max() < target * (1 + 1e-3)
    # With |y''| <= r from rest, reaching 90 % takes at least sqrt(2 * 0.09 / r).
    t90 = np.argmax(rd1 >= 0.9 * target) * DT
    assert math.sqrt(2 * 0.9 * target / r) <= t90 < 2 * math.sqrt(target / r) + 0.05


def test_fhan_drives_toward_the_target_from_both_sides():
    # Eq. 28 as printed lacks sgn(v); without it one side would be pushed away.
    assert fhan(-0.1, 0.0, 1.0, 0.005) == 1.0   # below the target: accelerate up
    assert fhan(0.1, 0.0, 1.0, 0.005) == -1.0
    assert fhan(0.0, 0.0, 1.0, 0.005) == 0.0


@pytest.mark.parametrize("p", AXES)
def test_saturated_voltage_feeds_the_observer(p):
    """A huge reference step (TD made almost transparent) saturates the SEF;
    the observer, fed the saturated voltage, keeps estimating the real plant.
    Fed the unsaturated u0 (~1e3 V), z3 would have to explain the missing
    b0 * (u0 - u_max) ~ 80 m/s^2 as disturbance."""
    p = type(p)(td_r=1e4, td_h0=DT)
    c = Adrc(p, DT)
    s = np.array([0.0, 0.0])
    n_sat = 0
    worst = np.zeros(3)
    for _ in range(600):
        out = c.step(0.15, s[0])
        n_sat += out.saturated
        assert abs(out.u) == pytest.approx(min(abs(out.u), AXIS.u_max))
        u_applied = c.u_applied
        assert u_applied == out.u
        s_new = slider.step(s, out.u, DT, AXIS)
        f_true = -AXIS.a * s[1]
        worst = np.maximum(worst, np.abs([out.z1 - s[0], out.z2 - s[1], out.z3 - f_true]))
        s = s_new
    assert n_sat > 100
    assert np.abs(s[0]) < AXIS.hard_stop  # no end-stop impact in this window
    assert worst[0] < 1e-4 and worst[1] < 5e-3 and worst[2] < 0.2


def test_notify_applied_is_what_the_observer_predicts_with():
    c = Adrc(AdrcParams(), DT)
    c.step(0.0, 0.0)
    c.notify_applied(0.0)
    c.step(0.0, 0.0)
    assert c.z == (0.0, 0.0, 0.0)  # zero applied, no motion: nothing to explain
    c.notify_applied(10.0)
    c.step(0.0, 0.0)
    assert c.z[2] < -0.1  # 10 V applied but no motion: a disturbance opposes it


def test_bad_inputs_raise():
    c = Adrc(AdrcParams(), DT)
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError):
            c.step(bad, 0.0)
        with pytest.raises(ValueError):
            c.step(0.0, bad)
    with pytest.raises(ValueError):
        Adrc(AdrcParams(), 0.0)
    with pytest.raises(ValueError):
        Adrc(AdrcParams(omega_o=-1.0), DT)


@pytest.mark.parametrize("rate_hz", [200.0, 1000.0])
def test_restart_on_a_moving_slider_is_bumpless_from_its_measured_state(rate_hz):
    """The mission's walk starts with the X slider still coasting (8.4 mm/s) from its centring.
    Reset at rest, the observer reads that motion as a disturbance and the paper's gains (omega_o
    1000 rad/s, b0 0.08) answer with full-scale voltage; reset from the measured state, the start
    is smooth."""
    dt = 1.0 / rate_hz
    x0, v0 = 0.0006, 0.0084

    def first_steps(reset_v0: float) -> np.ndarray:
        c = Adrc(AdrcParams(), dt, u_max=AXIS.u_max)
        c.reset(x0, reset_v0)
        s = np.array([x0, v0])
        us = []
        for _ in range(int(0.1 * rate_hz)):
            out = c.step(x0, s[0])
            s = slider.step(s, out.u, dt, AXIS)
            us.append(out.u)
        return np.abs(np.array(us))

    assert first_steps(0.0).max() == AXIS.u_max        # at rest: saturated
    assert first_steps(v0).max() < 0.1 * AXIS.u_max    # from the measured state: smooth
    c = Adrc(AdrcParams(), dt)
    c.reset(x0, v0)
    # Set one period before the first sample, so that the first prediction is x0.
    assert c.z == (x0 - v0 * dt, v0, 0.0) and (c.td.rd1, c.td.rd2) == (x0 - v0 * dt, v0)
    with pytest.raises(ValueError, match="finite"):
        c.reset(0.0, math.nan)
