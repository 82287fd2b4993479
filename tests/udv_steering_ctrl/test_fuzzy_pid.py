"""The Fuzzy-PID law: gain scheduling by Table 2, saturation, anti-windup."""

import math

import pytest

from udv_model import paper
from udv_steering_ctrl.fuzzy_pid import FuzzyPid, FuzzyPidGains


def test_fixed_pid_keeps_the_paper_initial_gains():
    pid = FuzzyPid(FuzzyPidGains(fuzzy=False), 1e-3)
    out = pid.step(-0.001)
    assert (out.kp, out.ki, out.kd) == (paper.FPID_KP0, paper.FPID_KI0, paper.FPID_KD0)


def test_fuzzy_gains_follow_table2_at_the_peaks():
    g = FuzzyPidGains()
    pid = FuzzyPid(g, 1e-3)
    # A large negative error at rest: Ke = NB, Kec = ZE -> dkp = PM (+10), dki = NM, dkd = ZE.
    out = pid.step(-0.1 / g.k_e * 1.5)  # beyond the universe: clipped to NB
    assert out.ke == paper.FPID_KE_UNIVERSE[0] and out.kec == 0.0
    assert out.kp == pytest.approx(paper.FPID_KP0 + 10.0)
    assert out.ki == pytest.approx(max(paper.FPID_KI0 - 2.0 / 3.0, 0.0))
    assert out.kd == pytest.approx(paper.FPID_KD0)
    # Zero error at rest: Ke = ZE, Kec = ZE -> ZE/ZE/NS.
    pid.reset()
    out = pid.step(0.0)
    assert (out.kp, out.ki) == (pytest.approx(paper.FPID_KP0), pytest.approx(paper.FPID_KI0))
    assert out.kd == pytest.approx(paper.FPID_KD0 - 5.0)


def test_output_saturates_and_integrator_does_not_wind_up():
    g = FuzzyPidGains(fuzzy=False, k_u=1000.0, integral_band=0.1)
    pid = FuzzyPid(g, 1e-3)
    for _ in range(2000):
        out = pid.step(-0.001)
    assert out.u == -g.u_max and out.saturated
    assert pid.integral == 0.0  # frozen while saturated in the error's direction


def test_integral_separation_and_clamp():
    g = FuzzyPidGains(fuzzy=False, integral_band=0.01, i_max=0.05)
    pid = FuzzyPid(g, 1e-3)
    for _ in range(100):
        pid.step(-0.05 / g.k_e)  # |Ke| = 0.05 > band: no integration
    assert pid.integral == 0.0
    for _ in range(200000):
        pid.step(-0.005 / g.k_e)
    assert pid.integral == pytest.approx(-g.i_max)


def test_non_finite_error_is_refused():
    pid = FuzzyPid(FuzzyPidGains(), 1e-3)
    with pytest.raises(ValueError, match="non-finite"):
        pid.step(math.nan)
    with pytest.raises(ValueError, match="dt"):
        FuzzyPid(FuzzyPidGains(), 0.0)
