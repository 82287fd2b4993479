"""The walking library loop: safe commands, determinism, the JSON contract.

Section 5.2's comparisons are not reproduced yet (README, "Walking"); these
tests hold what already must be true of every run.
"""

import json

import numpy as np
import pytest

from udv_model.params import DEFAULT_SLIDER
from udv_sim_bridge.humanoid_plant import HumanoidPlant, WalkDisturbances
from udv_supervisor import cli
from udv_supervisor.walk_loop import run_walking


QUIET = WalkDisturbances(push_rate_hz=0.0, ground_step_m=0.0, joint_error_rad=0.0, load_cell_noise_n=0.0,
                         com_offset_m=0.0, drift_force_n=0.0)


@pytest.fixture(scope="module")
def kmeans_run():
    return run_walking("vufc-adrc-kmeans", duration=1.5, seed=4)


def test_commands_are_finite_within_limits_and_sliders_stay_on_the_rail(kmeans_run):
    tr = kmeans_run
    assert np.all(np.isfinite(tr.u)) and np.all(np.abs(tr.u) <= DEFAULT_SLIDER.x.u_max)
    assert np.all(np.abs(tr.slider) < DEFAULT_SLIDER.x.soft_limit)
    assert set(np.unique(tr.level)) <= {0, 1, 2, 3, 4, 5}


def test_same_seed_same_run_other_seed_other_disturbances(kmeans_run):
    again = run_walking("vufc-adrc-kmeans", duration=1.5, seed=4)
    assert np.array_equal(again.zmp, kmeans_run.zmp, equal_nan=True)
    other = run_walking("vufc-adrc-kmeans", duration=1.5, seed=5)
    assert not np.array_equal(other.zmp, kmeans_run.zmp, equal_nan=True)


def test_measured_zmp_is_the_true_zmp_without_sensor_noise():
    quiet = QUIET
    p = HumanoidPlant(0.3, 1e-3, 0, quiet)
    from udv_model import load_cells

    for _ in range(200):
        f = p.observe()
        p.step((0.0, 0.0))
        cop = load_cells.centre_of_pressure(f.load_cells, f.cell_positions)
        assert cop == pytest.approx(f.zmp_true, abs=1e-9)  # true ZMP inside the sole: the COP is it


def test_the_slider_moves_the_zmp_by_its_mass_share():
    quiet = QUIET
    a, b = HumanoidPlant(0.5, 1e-3, 0, quiet), HumanoidPlant(0.5, 1e-3, 0, quiet)
    for _ in range(400):  # push b's X slider forward, then let it stop
        fa, fb = a.observe(), b.observe()
        a.step((0.0, 0.0))
        b.step((24.0 if fb.t < 0.1 else (-24.0 if fb.t < 0.185 else 0.0), 0.0))
    fa, fb = a.observe(), b.observe()
    shift = fb.zmp_true[0] - fa.zmp_true[0]
    share = DEFAULT_SLIDER.x.payload_mass / 200.0
    assert fb.slider_position[0] > 0.01
    assert shift == pytest.approx(share * fb.slider_position[0], rel=0.05)


@pytest.mark.parametrize("model", ["dynamic", "displacement"])
def test_slider_zmp_models_closed_form(model):
    """While the X slider accelerates, Eq. 15 moves the ZMP by
    ``(m_s/M) (y - (z_b/g) y'')`` (the cart-table term: the ZMP first goes the
    wrong way); the paper's step (4) (``slider_zmp = displacement``) by
    ``(m_s/M) y`` alone. Twin plants on the same seed, one slider driven."""
    from dataclasses import replace

    from udv_model import humanoid

    quiet = replace(QUIET, slider_zmp=model)
    a, b = HumanoidPlant(0.5, 1e-3, 0, quiet), HumanoidPlant(0.5, 1e-3, 0, quiet)
    hp = a.hp
    share = humanoid.slider_zmp_transfer(0.0, hp)
    z_b_over_g = (share - humanoid.slider_zmp_transfer(1.0, hp)) / share  # G(s) = share (1 - (z_b/g) s^2)
    pos, shifts = [], []
    for _ in range(60):  # 24 V from rest: the battery accelerates for the whole window
        fa, fb = a.observe(), b.observe()
        pos.append(fb.slider_position[0])
        shifts.append(fb.zmp_true[0] - fa.zmp_true[0])
        a.step((0.0, 0.0))
        b.step((24.0, 0.0))
    y, dz = np.array(pos), np.array(shifts)
    acc = (y[2:] - 2 * y[1:-1] + y[:-2]) / 1e-6  # the plant's own central difference, one sample late
    k = np.arange(20, 58)
    assert np.all(acc[k - 1] > 0.5)  # accelerating hard (the rated 1.92 m/s^2 at 24 V)
    expected = share * (y[k] - (z_b_over_g * acc[k - 1] if model == "dynamic" else 0.0))
    # the links' vertical accelerations while walking change the battery's share of the weight by a few per cent
    assert dz[k] == pytest.approx(expected, rel=0.05, abs=2e-5)
    if model == "dynamic":
        assert np.all(dz[k] < 0)  # the wrong way first: the RHP zero
    else:
        assert np.all(dz[k] > 0)


def test_unknown_slider_zmp_model_is_refused():
    from dataclasses import replace

    with pytest.raises(ValueError, match="slider_zmp"):
        HumanoidPlant(0.5, 1e-3, 0, replace(QUIET, slider_zmp="quasi"))


def test_cli_walking_json_keys(capsys):
    assert cli.main(["sim", "walking", "--controller", "pid", "--duration", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert tuple(out) == cli.WALK_KEYS and out["controller"] == "pid"
    assert out["slider_x_overshoot_pct"] is None  # the PID has no slider target
    assert cli.main(["sim", "walking", "--controller", "fuzzy-pid"]) == 2


def test_quasi_static_disturbances_closed_form():
    """A torso COM offset d moves the ZMP by (m_torso / M) d; a horizontal
    force F at height h by F h / (M g) (Eq. 15 with the external moment)."""
    from dataclasses import replace

    from udv_model import humanoid
    from udv_sim_bridge.humanoid_plant import TORSO

    def zmp_after(d: WalkDisturbances, n: int = 300) -> tuple[np.ndarray, HumanoidPlant]:
        p = HumanoidPlant(0.5, 1e-3, 7, d)
        for _ in range(n):
            f = p.observe()
            p.step((0.0, 0.0))
        return np.array(f.zmp_true), p

    base, _ = zmp_after(QUIET)
    off, p = zmp_after(replace(QUIET, com_offset_m=0.05))
    m = humanoid.link_masses()
    assert np.all(np.abs(p.com_offset) > 0) and np.all(np.abs(p.com_offset) <= 0.05)
    # the links' vertical accelerations while walking change the torso's share
    # of the weight by a few per cent: 10 % tolerance (and the sign is exact)
    assert off - base == pytest.approx(m[TORSO] / m.sum() * p.com_offset, rel=0.1)
    dr, p = zmp_after(replace(QUIET, drift_force_n=40.0))
    F = p.drift[p.k - 1]
    assert np.abs(F).max() > 1.0
    assert dr - base == pytest.approx(F * QUIET.push_height_m / (m.sum() * 9.81), rel=0.1)


def test_cli_gait_fig5_and_walking_fig13(tmp_path, capsys):
    f5 = tmp_path / "fig5.png"
    assert cli.main(["gait", "--plot", str(f5), "--cycles", "1"]) == 0
    assert "inside the support polygon" in capsys.readouterr().out
    f13 = tmp_path / "fig13.png"
    assert cli.main(["sim", "walking", "--duration", "0.6", "--plot-zmp", str(f13)]) == 0
    for f in (f5, f13):
        assert f.stat().st_size > 20_000


PARAMS_YAML = """
udv_sim_bridge:
  ros__parameters:
    walk:
      push_rate_hz: 0.0
      ground_step_m: 0.0
      joint_error_rad: 0.0
udv_walking_ctrl:
  ros__parameters:
    control_rate_hz: 500.0
    controller: pid          # --controller wins
    vufc_x:
      k_y: 0.15
    sensor:
      grace_s: 1.0           # the node's own: accepted, unused by the library loop
"""


def test_cli_walking_params_file_is_read_as_the_graph_reads_it(tmp_path, capsys):
    """``--params`` gives the loop the walking controller's section and the sim bridge's walk.*
    disturbances of one ROS 2 parameter file (the one ``udv launch walk --params`` would take)."""
    from dataclasses import replace

    from udv_walking_ctrl.controller import WalkingParams
    from udv_walking_ctrl.vufc import VufcParams

    f = tmp_path / "p.yaml"
    f.write_text(PARAMS_YAML)
    assert cli.main(["sim", "walking", "--duration", "0.5", "--json", "--params", str(f)]) == 0
    out = json.loads(capsys.readouterr().out)
    p = WalkingParams(control_rate_hz=500.0, vufc_x=VufcParams(k_y=0.15))
    d = replace(WalkDisturbances(), push_rate_hz=0.0, ground_step_m=0.0, joint_error_rad=0.0)
    lib = run_walking("vufc-adrc-kmeans", duration=0.5, seed=0, dt=1 / 500.0, params=p, disturbances=d).metrics
    assert out["controller"] == "vufc-adrc-kmeans"
    assert out["zmp_x_max_error_m"] == lib["zmp_x_max_error_m"]
    assert out["zmp_y_steady_state_error_m"] == lib["zmp_y_steady_state_error_m"]
    assert cli.main(["sim", "walking", "--duration", "0.5", "--json"]) == 0  # without: the defaults
    assert json.loads(capsys.readouterr().out)["zmp_x_max_error_m"] != out["zmp_x_max_error_m"]


@pytest.mark.parametrize("text, names", [
    ("udv_sim_bridge:\n  ros__parameters:\n    walk:\n      push_rat_hz: 1.0\n", "push_rat_hz"),
    ("udv_walking_ctrl:\n  ros__parameters:\n    vufc_x:\n      k_e: -1.0\n", "k_e"),
    ("udv_walking_ctrl:\n  ros__parameters:\n    cotroller: pid\n", "cotroller"),
])
def test_cli_walking_bad_params_file_names_the_parameter(tmp_path, capsys, text, names):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    assert cli.main(["sim", "walking", "--duration", "0.2", "--params", str(f)]) == 2
    assert names in capsys.readouterr().err
    assert cli.main(["sim", "walking", "--compare", "--seeds", "0", "--duration", "0.2", "--params", str(f)]) == 2

