"""``udv launch walk`` (node graph, lockstep, real processes over DDS) against
``run_walking`` (the library loop) on the same seed and rate.

Both run the same humanoid plant from its first sample with the walking
controller starting from a reset state at the gait's first step; the graph
only adds serialisation, the supervisor's arbitration and the gait clock.
So the ZMPs, slider voltages and slider positions agree to float precision,
and every walking voltage reaches the sliders through
``/udv/slider/voltage_cmd`` (one command path). 200 Hz keeps the test short.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rosutil import assert_sliders_on_rail
from udv_model.params import DEFAULT_VEHICLE
from udv_msgs_py import convert
from udv_sim_bridge.scenarios import by_name, segment_faults
from udv_supervisor import bagtools
from udv_supervisor.cli import walking_setup
from udv_supervisor.launcher import LaunchConfig, launch
from udv_supervisor.walk_loop import run_walking
from udv_walking_ctrl.stepper import STATE_LABELS

pytestmark = pytest.mark.integration
RATE = 200.0
SEED = 5
PAPER_ZMP = Path(__file__).resolve().parents[2] / "docs" / "params" / "walk_paper_zmp.yaml"
TOPICS = ["/udv/walking_ctrl/zmp_measured", "/udv/walking_ctrl/zmp_desired", "/udv/walking_ctrl/state",
          "/udv/walking_ctrl/slider_cmd", "/udv/slider/voltage_cmd", "/udv/gait/clock",
          "/udv/slider/joint_states", "/udv/mode_transitions", "/udv/legs/joint_states"]


@pytest.mark.parametrize("params_file", [None, PAPER_ZMP], ids=["defaults", "paper-zmp-model"])
def test_walk_graph_matches_library_loop(tmp_path, params_file):
    """With the defaults, and with a parameter file that changes the plant's ZMP model and
    the controllers' gains: the file reaches the sim bridge and the walking node in the graph
    as it reaches the library loop."""
    bag = tmp_path / "bag"
    res = launch(LaunchConfig("walk", params_file=params_file, seed=SEED, record=bag, control_rate_hz=RATE,
                              timeout_s=240))
    assert res.ok, f"launch failed: {res.returncodes}, logs in {res.log_dir}"
    if params_file is None:
        lib = run_walking("vufc-adrc-kmeans", duration=6.0, seed=SEED, dt=1.0 / RATE)
    else:
        params, dist = walking_setup(str(params_file), "vufc-adrc-kmeans")
        assert dist.slider_zmp == "displacement"
        lib = run_walking("vufc-adrc-kmeans", duration=6.0, seed=SEED, dt=1.0 / RATE,
                          params=replace(params, control_rate_hz=RATE), disturbances=dist)
    n = len(lib.t)
    d = bagtools.read_topics(bag, TOPICS)

    # Modes: parked, walking (entered from the leg joints' motion), parked; each in the
    # scenario's segment of it.
    assert [m.data.split()[0] for _, m in d["/udv/mode_transitions"]] == ["S42", "S24"]
    changes = [(r.t, r.target) for r in (convert.transition_from_text(m.data) for _, m in d["/udv/mode_transitions"])]
    assert segment_faults(by_name("walk", DEFAULT_VEHICLE.L).segments, 4, changes) == []

    # The gait clock: n walking steps in a row, at consecutive plan samples.
    clock = [m for _, m in d["/udv/gait/clock"]]
    steps = len(clock)
    assert steps == int(round(7.8 * RATE))
    walking = np.array([m.source == "walking" for m in clock])
    idx = np.nonzero(walking)[0]
    assert len(idx) == n and np.all(np.diff(idx) == 1)
    plan_ns = np.array([m.time_ref.sec * 10**9 + m.time_ref.nanosec for m in clock])[idx]
    assert np.all(np.diff(plan_ns) == int(1e9 / RATE))

    # The walking node: ZMPs and voltages as in the library loop.
    zm = np.array([[m.point.x, m.point.y] for _, m in d["/udv/walking_ctrl/zmp_measured"]])
    zd = np.array([[m.point.x, m.point.y] for _, m in d["/udv/walking_ctrl/zmp_desired"]])
    assert zm.shape == zd.shape == (n, 2)
    np.testing.assert_allclose(zd, lib.zmp_d, rtol=0, atol=1e-12)
    np.testing.assert_allclose(zm, lib.zmp, rtol=0, atol=1e-9)
    state = np.array([m.data for _, m in d["/udv/walking_ctrl/state"]])
    cmd = np.array([m.data for _, m in d["/udv/walking_ctrl/slider_cmd"]])
    walk_rows = state[:, STATE_LABELS.index("walking")] == 1.0
    assert walk_rows.sum() == n and np.all(state[walk_rows, STATE_LABELS.index("ok")] == 1.0)
    np.testing.assert_allclose(cmd[walk_rows], lib.u, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(cmd[~walk_rows], 0.0)  # active but the gait clock idle: hold
    lv = state[walk_rows][:, [STATE_LABELS.index("level_x"), STATE_LABELS.index("level_y")]]
    np.testing.assert_array_equal(lv, lib.level)

    # One command path: the supervisor forwards exactly those voltages; 0 V elsewhere.
    volts = np.array([m.data for _, m in d["/udv/slider/voltage_cmd"]])
    assert len(volts) == steps
    np.testing.assert_allclose(volts[idx], lib.u, rtol=0, atol=1e-9)
    others = np.ones(steps, bool)
    others[idx] = False
    np.testing.assert_array_equal(volts[others], 0.0)
    slider = np.array([list(m.position) for _, m in d["/udv/slider/joint_states"]])
    np.testing.assert_allclose(slider[idx], lib.slider, rtol=0, atol=1e-9)
    assert_sliders_on_rail(slider, "walking graph")

    # The legs moved before Q2 (gait initiation): that is what STthetadot saw.
    legs = np.array([list(m.velocity) for _, m in d["/udv/legs/joint_states"]])
    assert np.abs(legs[: idx[0]]).max() > 0.05
