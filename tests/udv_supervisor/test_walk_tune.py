"""``udv sim walking --tune``: the grid runs what it says, ranks best first, and its
parameter block reads back as the same parameters."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from udv_model import config
from udv_model.config import ParameterError
from udv_sim_bridge.node import SimBridgeParams
from udv_supervisor import cli, walk_tune
from udv_supervisor.walk_compare import extra_metrics
from udv_supervisor.walk_loop import run_walking
from udv_walking_ctrl.controller import WalkingParams


def test_apply_sets_both_axes_and_refuses_what_it_does_not_know():
    base = WalkingParams()
    p = walk_tune.apply(base, {"gain": 2.0, "k_y": 0.15, "td_r": 0.5, "kp": 600.0, "ki": 3.0, "kd": 10.0})
    assert (p.vufc_x.k_e, p.vufc_x.k_ec) == (2 * base.vufc_x.k_e, 2 * base.vufc_x.k_ec)
    assert (p.vufc_y.k_e, p.vufc_y.k_ec) == (2 * base.vufc_y.k_e, 2 * base.vufc_y.k_ec)
    assert p.vufc_x.k_y == p.vufc_y.k_y == 0.15
    assert p.adrc_x.td_r == p.adrc_y.td_r == 0.5
    assert (p.pid.kp, p.pid.ki, p.pid.kd) == (600.0, 3.0, 10.0)
    assert p.adrc_x.omega_o == base.adrc_x.omega_o  # the paper's bandwidths are not tuned
    with pytest.raises(ValueError, match="unknown grid parameter"):
        walk_tune.apply(base, {"omega_o": 10.0})
    with pytest.raises(ValueError, match="k_y"):  # 1.5 k_y beyond the rail
        walk_tune.apply(base, {"k_y": 0.3})


def test_every_grid_point_is_valid():
    for controller, grid in walk_tune.GRIDS.items():
        for name, values in grid.items():
            for v in values:
                walk_tune.apply(replace(WalkingParams(), controller=controller), {name: v})


def test_tune_runs_each_point_on_each_seed_and_ranks_best_first():
    grid = {"kp": (20.0, 2000.0), "ki": (10.0,), "kd": (0.7,)}
    points = walk_tune.tune("pid", seeds=(0, 1), duration=1.0, grid=grid, workers=1)
    assert len(points) == 2
    assert points[0].score <= points[1].score
    assert {p.values["kp"] for p in points} == {20.0, 2000.0}
    assert points[0].mean != points[1].mean  # the gains reach the controller
    p = points[1]
    direct = []
    for seed in (0, 1):
        tr = run_walking("pid", duration=1.0, seed=seed, dt=p.params.dt, params=p.params)
        direct.append({**tr.metrics, **extra_metrics(tr)})
    for k in walk_tune.COLUMNS:
        assert np.isfinite(p.mean[k])  # a support transition inside the window: every measure defined
        assert p.mean[k] == pytest.approx(sum(d[k] for d in direct) / 2, rel=1e-12)


def test_parallel_and_serial_runs_agree():
    grid = {"gain": (1.0, 4.0), "k_y": (0.2,), "td_r": (0.05,)}
    serial = walk_tune.tune("vufc-adrc", seeds=(3,), duration=0.8, grid=grid, workers=1)
    parallel = walk_tune.tune("vufc-adrc", seeds=(3,), duration=0.8, grid=grid, workers=2)
    assert [p.values for p in serial] == [p.values for p in parallel]
    for a, b in zip(serial, parallel):
        assert [a.mean[k] for k in walk_tune.COLUMNS] == [b.mean[k] for k in walk_tune.COLUMNS]


def test_cli_tune_json_and_its_block_reads_back(tmp_path, capsys):
    assert cli.main(["sim", "walking", "--tune", "vufc-adrc-kmeans", "--seeds", "0", "--duration", "0.2",
                     "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    n = 1
    for v in walk_tune.GRIDS["vufc-adrc-kmeans"].values():
        n *= len(v)
    assert len(out["points"]) == n
    scores = [p["score_m"] for p in out["points"]]
    assert scores == sorted(scores)
    f = tmp_path / "best.yaml"
    f.write_text(yaml.safe_dump(out["best"]))
    params, _ = cli.walking_setup(str(f), "vufc-adrc-kmeans")
    best = out["points"][0]["values"]
    assert params == walk_tune.apply(replace(WalkingParams(), controller="vufc-adrc-kmeans"), best)


def test_cli_tune_text_prints_the_ranking_and_a_block_of_doubles(capsys):
    assert cli.main(["sim", "walking", "--tune", "pid", "--seeds", "1", "--duration", "0.2", "--top", "2"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert [r.split("|")[1].strip() for r in rows] == ["1", "2"]  # --top 2
    block = yaml.safe_load(out[out.index("udv_walking_ctrl:"):])
    gains = block["udv_walking_ctrl"]["ros__parameters"]["pid"]
    assert set(gains) == {"kp", "ki", "kd"}
    assert all(type(v) is float for v in gains.values())  # ROS 2 double parameters refuse integers


@pytest.mark.parametrize("argv, says", [
    (["--tune", "fuzzy-pid"], "must be one of"),
    (["--tune", "pid", "--seeds", "a"], "comma-separated integers"),
    (["--tune", "pid", "--top", "0"], "--top must be at least 1"),
    (["--tune", "pid", "--compare"], "separate runs"),
])
def test_cli_tune_bad_arguments(argv, says, capsys):
    assert cli.main(["sim", "walking", *argv]) == 2
    assert says in capsys.readouterr().err


PARAM_FILES = sorted((Path(__file__).resolve().parents[2] / "docs" / "params").glob("*.yaml"))


@pytest.mark.parametrize("path", PARAM_FILES, ids=lambda p: p.name)
def test_shipped_parameter_files_load_as_the_nodes_read_them(path):
    """Each file in docs/params drives ``udv sim walking --params`` and ``udv launch --params``:
    it builds the library loop's parameters and the sim bridge's, and names only real parameters."""
    params, dist = cli.walking_setup(str(path), "vufc-adrc-kmeans")
    params.validate()
    bridge = config.build(SimBridgeParams, config.load_yaml(str(path), "udv_sim_bridge"))
    assert bridge.walk == dist
    if "paper_zmp" in path.name:
        assert dist.slider_zmp == "displacement"
    if "quasi_static" in path.name:
        assert dist.push_rate_hz == dist.ground_step_m == dist.joint_error_rad == 0.0


def test_bad_slider_zmp_names_the_parameter(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("udv_sim_bridge:\n  ros__parameters:\n    walk:\n      slider_zmp: static\n")
    with pytest.raises(ParameterError, match="slider_zmp"):
        cli.walking_setup(str(f), "pid")
