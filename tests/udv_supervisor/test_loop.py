"""The library loop reproduces section 5.1: Fuzzy-PID settles K at 0.0024 and beats the PID."""

import json

import pytest

from udv_model import paper
from udv_supervisor import cli


@pytest.fixture(scope="module")
def runs():
    return {c: cli.run_steering(c, seed=0) for c in ("pid", "fuzzy-pid")}


def test_steady_turn_reaches_q1_only_after_the_switch(runs):
    tr, _m, t_on = runs["fuzzy-pid"]
    assert tr.mode_sequence() == [4, 3, 1]
    # Switch at 3 s; the lower computer reports it with the next step's sensors,
    # then the 0.2 s debounce (2 control periods of 1 ms in all).
    assert 3.2 < t_on <= 3.2 + 0.002 + 1e-9
    before = tr.K[tr.t < t_on]
    assert abs(before.max() - paper.K_UNCONTROLLED) < 1e-6  # uncontrolled in Q3: slider centred


def test_each_phase_of_the_steady_turn_ends_in_its_mode(runs):
    from udv_model.params import DEFAULT_VEHICLE
    from udv_sim_bridge.scenarios import segment_faults, steady_turn

    for name, (tr, _m, _t) in runs.items():
        changes = [(t, dst) for t, _n, _s, dst in tr.transitions]
        assert segment_faults(steady_turn(DEFAULT_VEHICLE.L).segments, int(tr.mode[0]), changes) == [], name


def test_fuzzy_pid_settles_at_the_desired_K_with_the_slider_near_fig9(runs):
    tr, m, _ = runs["fuzzy-pid"]
    assert abs(m.final - paper.K_DESIRED) / paper.K_DESIRED < 0.01
    assert tr.slider_x[-1] == pytest.approx(paper.SLIDER_X_AT_K_DESIRED, abs=0.005)
    assert abs(tr.slider_x).max() < 0.33  # never beyond the soft limit


def test_sliders_stay_off_the_hard_stop_with_either_controller(runs):
    from udv_model.params import DEFAULT_SLIDER

    for name, (tr, _m, _t) in runs.items():
        assert max(abs(x) for x in tr.slider_x) < DEFAULT_SLIDER.x.soft_limit, name


def test_fuzzy_pid_beats_pid_on_overshoot_rise_and_settling(runs):
    p, f = runs["pid"][1], runs["fuzzy-pid"][1]
    assert f.overshoot_pct < p.overshoot_pct
    assert f.rise_time_s < p.rise_time_s
    assert f.settling_time_s < p.settling_time_s


def test_cli_json_keys(capsys):
    assert cli.main(["sim", "steering", "--controller", "pid", "--json", "--duration", "5"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"controller", "K_initial", "K_final", "slider_x_final_m", "steady_state_error_pct",
                        "overshoot_pct", "rise_time_s", "settling_time_s"}
    assert out["controller"] == "pid"


def test_cli_bad_parameter_file_names_the_problem(tmp_path, capsys):
    f = tmp_path / "p.yaml"
    f.write_text("udv_steering_ctrl:\n  ros__parameters:\n    gains:\n      k_u: -1.0\n")
    assert cli.main(["sim", "steering", "--params", str(f)]) == 2
    assert "gains.k_u" in capsys.readouterr().err


def test_one_parameter_file_for_the_graph_and_the_library_loop(tmp_path):
    """The library loop reads a node's file as the node does: the steering node's own parameters
    (sensor.*, use_sim_time) are accepted, the sim bridge's plant.* and the supervisor's core.*
    reach the plant and the automaton, ``/**`` applies where declared, and a misspelt name is
    refused naming the file and the node. ``udv circular-test --params`` had ignored its file."""
    from udv_model.config import ParameterError
    from udv_supervisor.circular import run_circular_test
    from udv_supervisor.loop import params_from_file

    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n    control_rate_hz: 500.0\n"
                 "udv_steering_ctrl:\n  ros__parameters:\n    sensor:\n      grace_s: 0.5\n    gains:\n      k_u: 40.0\n"
                 "udv_sim_bridge:\n  ros__parameters:\n    realtime: false\n    plant:\n      noise:\n        yaw_rate: 0.004\n"
                 "udv_supervisor:\n  ros__parameters:\n    core:\n      flags:\n        debounce_s: 0.3\n")
    steering, supervisor, plant = params_from_file(str(f), seed=4)
    assert steering.gains.k_u == 40.0 and steering.control_rate_hz == 500.0
    assert plant.noise.yaw_rate == 0.004 and plant.seed == 4 and plant.control_rate_hz == 500.0
    assert supervisor.flags.debounce_s == 0.3
    f2 = tmp_path / "typo.yaml"
    f2.write_text("udv_steering_ctrl:\n  ros__parameters:\n    gains:\n      k_uu: 40.0\n")
    for call in (lambda: params_from_file(str(f2)), lambda: run_circular_test(params_file=str(f2))):
        with pytest.raises(ParameterError, match="typo.yaml, udv_steering_ctrl: unknown parameter.*gains.k_uu"):
            call()
