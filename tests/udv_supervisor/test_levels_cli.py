"""udv levels train: the data set of section 4.2-1 and a loadable, ordered levels file."""

import numpy as np

from udv_sim_bridge.walk_data import training_data
from udv_supervisor import cli
from udv_walking_ctrl.levels import load_levels


def test_training_data_shape_determinism_and_physics():
    e, ec = training_data(n_steps=40, samples_per_step=10, seed=3)
    assert e.shape == ec.shape == (400, 2)
    assert np.all(np.isfinite(e)) and np.all(np.isfinite(ec))
    e2, _ = training_data(n_steps=40, samples_per_step=10, seed=3)
    assert np.array_equal(e, e2)
    assert np.abs(e).max() < 0.3  # ZMP deviations of centimetres, not a falling robot


def test_cli_writes_ordered_levels(tmp_path, capsys):
    out = tmp_path / "levels.json"
    assert cli.main(["levels", "train", "--samples", "3000", "--seed", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Table 1" in text and "L5" in text
    lv = load_levels(out)
    for axis in ("x", "y"):
        c = np.asarray(lv.centres(axis))
        norm = np.sqrt(0.7 * c[:, 0] ** 2 + 0.3 * c[:, 1] ** 2)
        assert np.all(np.diff(norm) > 0)  # L1 very stable ... L5 destabilised
    assert cli.main(["levels", "train", "--samples", "10", "--out", str(out)]) == 2


def test_training_data_is_eq15_of_the_delayed_plan_when_undisturbed():
    """With every disturbance at zero, each sample is Eq. 15 of the plan
    (joints late by the servo delay) on the whole time grid, minus the ideal
    ZMP, taken at ten instants per step: the kinematics evaluated only at the
    sampled instants and their second-difference neighbours gives the same
    numbers as on the whole grid."""
    from udv_model import gait, humanoid, paper
    from udv_sim_bridge.humanoid_plant import WalkDisturbances

    d = WalkDisturbances(push_rate_hz=0.0, push_force_n=0.0, ground_step_m=0.0, joint_error_rad=0.0,
                         com_offset_m=0.0, drift_force_n=0.0)
    dt, spw = 0.005, 20
    e, ec = training_data(n_steps=spw, samples_per_step=10, seed=0, dt=dt, steps_per_walker=spw,
                          disturbances=d)
    step_s = paper.WALK_SINGLE_SUPPORT_S + paper.WALK_DOUBLE_SUPPORT_S
    delay = round(d.servo_delay_s / dt)
    plan = gait.plan(spw * step_s + (delay + 4) * dt, dt)
    n = len(plan.t)
    j = np.maximum(np.arange(n) - delay, 0)
    pos = humanoid.link_com_positions(plan.hip, plan.joints_right[j], plan.joints_left[j], plan.params)
    acc = np.empty_like(pos)
    acc[1:-1] = (pos[2:] - 2 * pos[1:-1] + pos[:-2]) / dt**2
    acc[0], acc[-1] = acc[1], acc[-2]
    e_full = humanoid.zmp(pos, acc, humanoid.link_masses(plan.params)) - plan.zmp_desired
    si = np.round((np.arange(spw * 10) * step_s / 10 + (delay + 2) * dt) / dt).astype(int)
    np.testing.assert_allclose(e, e_full[si], rtol=0, atol=1e-12)
    np.testing.assert_allclose(ec, e_full[si] - e_full[np.maximum(si - 12, 0)], rtol=0, atol=1e-12)
    assert np.abs(e).max() > 1e-3  # the delay alone moves the ZMP off the ideal: not a trivial zero
