"""udv sim walking --compare: the claims are evaluated on the numbers, not assumed."""

import json
import warnings

import pytest

from udv_supervisor import cli, walk_compare
from udv_supervisor.walk_compare import AVERAGED, WORST, Comparison


def _metrics(scale: float, level_max: int) -> dict:
    m = {k: scale for k in AVERAGED}
    m.update({k: level_max for k in WORST})
    return m


def test_claims_follow_the_numbers():
    good = Comparison((0,), 6.0, mean={"pid": _metrics(3.0, 5), "vufc-adrc": _metrics(2.0, 4),
                                       "vufc-adrc-kmeans": _metrics(1.0, 3)})
    held = {c: h for c, h, _ in good.claims()}
    assert len(held) == 11
    assert all(h for c, h in held.items() if "0.037" not in c)
    bad = Comparison((0,), 6.0, mean={"pid": _metrics(1.0, 5), "vufc-adrc": _metrics(2.0, 4),
                                      "vufc-adrc-kmeans": _metrics(3.0, 4)})
    assert not any(h for c, h, _ in bad.claims() if "0.037" not in c)
    near = Comparison((0,), 6.0, mean={"pid": {**_metrics(1.0, 5), "zmp_x_max_error_m": 0.04},
                                       "vufc-adrc": _metrics(2.0, 4), "vufc-adrc-kmeans": _metrics(3.0, 4)})
    assert dict((c, h) for c, h, _ in near.claims())["PID's largest X error is the paper's 0.037 m (within 30 %)"]


def test_no_slider_overshoot_is_not_a_reduction():
    """Two overshoots under the floor: the claim does not hold, whichever is lower."""
    tiny = {"pid": _metrics(3.0, 5), "vufc-adrc": {**_metrics(2.0, 4), "slider_x_overshoot_pct": 0.0022},
            "vufc-adrc-kmeans": {**_metrics(1.0, 3), "slider_x_overshoot_pct": 0.0016}}
    claims = {c: (h, f) for c, h, f in Comparison((0,), 6.0, mean=tiny).claims()}
    held, figures = next(v for c, v in claims.items() if "X slider overshoot" in c)
    assert not held and "neither overshoots" in figures and "0.0022" in figures
    held, _ = next(v for c, v in claims.items() if "Y slider overshoot" in c)
    assert held  # 1.0 against 2.0 %: above the floor, and lower


def test_bias_and_mean_target_are_measured():
    """The mean signed error and the slider's mean target, against the trace by hand."""
    from udv_supervisor.walk_loop import run_walking

    tr = run_walking("vufc-adrc", duration=0.6, seed=2)
    m = walk_compare.extra_metrics(tr)
    e = tr.zmp[:, 0] - tr.zmp_d[:, 0]
    assert m["zmp_x_mean_error_m"] == pytest.approx(sum(e) / len(e))
    assert abs(m["zmp_x_mean_error_m"]) < m["zmp_x_rms_error_m"]
    assert m["slider_y_mean_target_m"] == pytest.approx(tr.target[:, 1].mean())
    pid = walk_compare.extra_metrics(run_walking("pid", duration=0.3, seed=2))
    assert pid["slider_x_mean_target_m"] != pid["slider_x_mean_target_m"]  # NaN: the PID has no target


def test_compare_runs_every_controller_and_plots(tmp_path):
    res = walk_compare.compare(seeds=(3,), duration=0.6)
    assert set(res.mean) == {"pid", "vufc-adrc", "vufc-adrc-kmeans"}
    for m in res.mean.values():
        assert 0.0 < m["zmp_x_rms_error_m"] <= m["zmp_x_max_error_m"]
        assert 0.0 <= m["level_share_1_2_x"] <= m["level_share_le_3_x"] <= 1.0
    assert "| zmp_x_rms_error_m |" in walk_compare.table(res)
    out = tmp_path / "fig10.png"
    walk_compare.plot(res, out)
    assert out.stat().st_size > 20_000


def test_cli_compare_json_and_bad_seeds(capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 0.4 s has no support transition: undefined, not a warning
        assert cli.main(["sim", "walking", "--compare", "--seeds", "1", "--duration", "0.4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["seeds"] == [1] and len(out["claims"]) == 11
    assert out["mean"]["pid"]["zmp_x_overshoot_pct"] is None
    assert out["mean"]["pid"]["zmp_x_max_error_m"] > 0
    assert cli.main(["sim", "walking", "--compare", "--seeds", "a,b"]) == 2
    assert "comma-separated" in capsys.readouterr().err
    with pytest.raises(ValueError):
        walk_compare.compare(seeds=())


def test_compare_uses_the_given_parameters_and_disturbances_for_every_controller():
    from dataclasses import replace

    from udv_sim_bridge.humanoid_plant import WalkDisturbances
    from udv_supervisor.walk_loop import run_walking
    from udv_walking_ctrl.controller import WalkingParams

    p = WalkingParams(control_rate_hz=250.0)
    d = replace(WalkDisturbances(), push_rate_hz=0.0, drift_force_n=0.0)
    res = walk_compare.compare((5,), 0.4, params=p, disturbances=d)
    for c in ("pid", "vufc-adrc", "vufc-adrc-kmeans"):
        lib = run_walking(c, duration=0.4, seed=5, dt=1 / 250.0, params=replace(p, controller=c), disturbances=d)
        assert res.mean[c]["zmp_x_max_error_m"] == lib.metrics["zmp_x_max_error_m"], c
        assert res.traces[c].t[1] == pytest.approx(1 / 250.0)
