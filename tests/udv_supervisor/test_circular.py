"""Section 6.2 in simulation: K by Eq. 41 before and after control, u_ch."""

import pytest

from udv_model import paper
from udv_supervisor.circular import run_circular_test


@pytest.fixture(scope="module")
def result():
    # One run per direction and case (the CLI does three), coarser steps: same physics.
    return run_circular_test(seed=1, control_rate_hz=100.0, t_step=2.5, runs_per_direction=1, substeps=2)


def test_K_before_and_after_control(result):
    assert result.K_before == pytest.approx(paper.K_UNCONTROLLED, rel=0.06)
    assert result.K_after == pytest.approx(paper.K_DESIRED, rel=0.03)
    assert result.slider_x_after == pytest.approx(paper.SLIDER_X_AT_K_DESIRED, abs=0.005)


def test_characteristic_speeds(result):
    j = result.as_json()
    assert j["characteristic_speed_kmh_before"] > paper.CHARACTERISTIC_SPEED_BEFORE_MIN_KMH
    assert j["characteristic_speed_kmh_after"] == pytest.approx(paper.CHARACTERISTIC_SPEED_AFTER_KMH, abs=4.0)


def test_understeer_and_tyre_nonlinearity_above_0_3g(result):
    for controlled in (False, True):
        pts = sorted(result._sel(controlled), key=lambda p: p.lateral_accel)
        assert all(p.alpha_diff_deg >= -1e-3 for p in pts)  # understeer throughout (Fig. 12a)
        lin = [p for p in pts if p.lateral_accel < 0.3 * 9.81]
        slope = lin[-1].alpha_diff_deg / lin[-1].lateral_accel
        top = pts[-1]
        assert top.alpha_diff_deg > 1.02 * slope * top.lateral_accel  # bends up above 0.3 g
    assert len({p.direction for p in result.points}) == 2  # left and right


def test_every_run_was_in_its_mode(result):
    # Without control the automaton stays in Q3; with control it reaches Q1 in each run (or the
    # run measured the uncontrolled vehicle).
    assert result.mode_faults == []
    assert result.runs_per_direction == 1
    assert "1 run left + 1 right" in result.text() and "each run in its own" in result.text()
