"""Bad input to the walking node: held at 0 V, counted, diagnosed, never a crash.

One real ``udv_walking_ctrl`` process, activated through its lifecycle
service, is fed one step at a time from a probe node (load cells, slider
encoders, gait clock, matched by stamp). Start-up errors (levels file
missing or malformed) stop the node with a message naming the parameter.
"""

import math
import subprocess

import pytest

from rosutil import activate, diag_values, node_process
from udv_model.signals import SliderReading
from udv_msgs_py import convert
from udv_msgs_py.topics import topic
from udv_sim_bridge.humanoid_plant import HumanoidPlant
from udv_supervisor.launcher import executable
from udv_walking_ctrl.stepper import STATE_LABELS

pytestmark = pytest.mark.integration
RATE = 200.0
PARAMS = {"control_rate_hz": str(RATE), "gait_horizon_s": "2.0"}


def test_walking_ctrl_holds_on_bad_input(probe, tmp_path):
    out = probe.collect(topic("walking_cmd"))
    state = probe.collect(topic("walking_state"))
    diags = probe.collect(topic("diagnostics"))
    pubs = {k: probe.pub(topic(k)) for k in ("load_cells", "slider", "gait_clock")}
    plant = HumanoidPlant(1.0, 1.0 / RATE, seed=0)
    frames = []
    for _ in range(12):
        frames.append((plant.k, plant.observe()))
        plant.step((0.0, 0.0))
    # step -> what is wrong with it (none: a good walking step)
    bad = {2: "nan_cell", 3: "short_cells", 4: "flight", 5: "slider_inf", 6: "beyond_plan", 7: "bad_source",
           8: "negative_cell"}
    with node_process("udv_walking_ctrl", PARAMS, tmp_path / "walk.log") as proc:
        activate(probe, "udv_walking_ctrl")
        probe.spin_for(0.3)
        for i in range(12):
            ns = 1_000_000_000 + i * 5_000_000
            k, f = frames[i]
            forces = [float(v) for v in f.load_cells]
            what = bad.get(i)
            walking = i != 0  # step 0: the gait clock is idle
            plan_ns = k * 5_000_000
            if what == "nan_cell":
                forces[1] = math.nan
            elif what == "short_cells":
                forces = forces[:7]
            elif what == "flight":
                forces = [0.0] * 8
            elif what == "negative_cell":
                forces[0] = -1000.0
            elif what == "beyond_plan":
                plan_ns = 50 * 10**9
            cells = convert.load_cells_to_msg(ns, [0.0] * 8)
            cells.effort = forces
            pubs["load_cells"].publish(cells)
            pos = (math.inf, 0.0) if what == "slider_inf" else f.slider_position
            sl = convert.slider_to_msg(ns, SliderReading(ns * 1e-9, (0.0, 0.0), (0.0, 0.0)))
            sl.position = [float(p) for p in pos]
            pubs["slider"].publish(sl)
            clk = convert.gait_clock_to_msg(ns, walking, plan_ns)
            if what == "bad_source":
                clk.source = "jogging"
            pubs["gait_clock"].publish(clk)
            assert probe.spin_until(lambda: len(out) > i, 10), f"no command for step {i} ({what})"
        assert proc.poll() is None, "the walking node died"
        assert len(out) == 12  # one command per step, bad or not: lockstep never stalls
        for m in out:
            assert len(m.data) == 2 and all(math.isfinite(v) and abs(v) <= 24.0 for v in m.data)
        assert list(out[0].data) == [0.0, 0.0]  # idle gait clock: hold
        for i in bad:
            assert list(out[i].data) == [0.0, 0.0], f"step {i} ({bad[i]}) was not held"
        good = [i for i in range(1, 12) if i not in bad]
        assert any(abs(out[i].data[0]) + abs(out[i].data[1]) > 0 for i in good)
        assert probe.spin_until(lambda: len(state) >= 12, 5)
        ok = STATE_LABELS.index("ok")
        assert [state[i].data[ok] for i in good] == [1.0] * len(good)
        assert all(state[i].data[ok] == 0.0 for i in bad)
        assert probe.spin_until(
            lambda: diag_values(diags, "udv_walking_ctrl").get("rejected.control_step") == "2", 5)  # flight, beyond the plan
        vals = diag_values(diags, "udv_walking_ctrl")
        # nan, short and negative cells; infinite slider; unknown clock source: rejected on parsing
        assert vals["rejected.load_cells"] == "3" and vals["rejected.slider"] == "1"
        assert vals["rejected.gait_clock"] == "1"
        levels = [int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else st.level for arr in diags for st in arr.status if st.name == "udv_walking_ctrl"]
        assert max(levels) >= 1  # WARN on the rejections


def _start_fails(extra: dict, tmp_path) -> str:
    args = [executable("udv_walking_ctrl"), "--ros-args"]
    for k, v in {**PARAMS, **extra}.items():
        args += ["-p", f"{k}:={v}"]
    try:
        res = subprocess.run(args, capture_output=True, text=True, timeout=60, start_new_session=True)
    except subprocess.TimeoutExpired:  # pragma: no cover - the node should have exited
        pytest.fail("the walking node did not stop on a bad start-up parameter")
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    return res.stderr


def test_levels_file_missing_or_malformed_stops_the_node(tmp_path):
    err = _start_fails({"levels_file": str(tmp_path / "nope.json")}, tmp_path)
    assert "levels_file" in err and "nope.json" in err
    bad = tmp_path / "bad.json"
    bad.write_text("{ not json")
    err = _start_fails({"levels_file": str(bad)}, tmp_path)
    assert "levels_file" in err
    err = _start_fails({"controller": "fuzzy"}, tmp_path)
    assert "controller" in err


def test_supervisor_takes_thetadot_from_the_leg_encoders_and_holds_on_bad_legs(probe, tmp_path):
    """Moving legs (and the switch on) take the supervisor Q4 -> Q2; a bad leg message holds that step."""
    from udv_model.signals import DriveStatus, ImuReading, SteeringReading, WheelReading

    out = probe.collect(topic("voltage_cmd"))
    modes = probe.collect(topic("mode"))
    diags = probe.collect(topic("diagnostics"))
    pubs = {k: probe.pub(topic(k)) for k in ("imu", "wheels", "steering", "slider", "drive_status", "legs")}
    params = {"leg_encoders": "true", "lifecycle_timeout_s": "0.2", "core.flags.debounce_s": "0.02"}
    with node_process("udv_supervisor", params, tmp_path / "sup.log") as proc:
        assert probe.spin_until(lambda: probe.node.count_subscribers(topic("legs").name) >= 1, 30)
        probe.spin_for(0.5)
        n = 30
        for k in range(n):
            ns = (k + 1) * 5_000_000
            t = ns * 1e-9
            pubs["imu"].publish(convert.imu_to_msg(ns, ImuReading(t, 0.0, 0.0, 0.0)))
            pubs["wheels"].publish(convert.wheels_to_msg(ns, WheelReading(t, (0.0,) * 4, (0.0,) * 4)))
            pubs["steering"].publish(convert.steering_to_msg(ns, SteeringReading(t, 0.0)))
            pubs["slider"].publish(convert.slider_to_msg(ns, SliderReading(t, (0.0, 0.0), (0.0, 0.0))))
            pubs["drive_status"].publish(convert.drive_status_to_msg(ns, DriveStatus(t, True)))
            vel = [0.5] * 12
            if k == 20:
                vel[3] = math.nan
            pubs["legs"].publish(convert.legs_to_msg(ns, [0.0] * 12, vel))
            assert probe.spin_until(lambda: len(out) > k, 10), f"no command for step {k}"
        assert proc.poll() is None
        assert probe.spin_until(lambda: modes and modes[-1].data == 2, 5), [m.data for m in modes]
        # No walking controller answers here: Q2 without one holds the sliders, never a stall.
        assert all(list(m.data) == [0.0, 0.0] for m in out) and len(out) == n
        assert probe.spin_until(lambda: diag_values(diags, "udv_supervisor").get("rejected.legs") == "1", 5)
