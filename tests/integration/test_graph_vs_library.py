"""The node graph in lockstep and the library loop agree (real processes, DDS).

Both run the same cores in the same order on the same seed; the graph only
adds serialisation. A rate of 200 Hz keeps the suite fast; the agreement
does not depend on it.
"""

import math

import numpy as np
import pytest

from udv_model.params import DEFAULT_VEHICLE
from udv_msgs_py import convert
from udv_sim_bridge.plant import PlantParams
from udv_sim_bridge.scenarios import by_name, segment_faults
from udv_steering_ctrl.controller import SteeringParams
from rosutil import assert_sliders_on_rail
from udv_supervisor import bagtools
from udv_supervisor.launcher import LaunchConfig, launch
from udv_supervisor.loop import run

pytestmark = pytest.mark.integration
RATE = 200.0


def _library(scenario: str, seed: int):
    return run(by_name(scenario, DEFAULT_VEHICLE.L), seed=seed,
               steering=SteeringParams(control_rate_hz=RATE), plant=PlantParams(control_rate_hz=RATE, seed=seed))


def _graph(scenario: str, seed: int, bag, **layout):
    res = launch(LaunchConfig(scenario, seed=seed, record=bag, control_rate_hz=RATE, timeout_s=240, **layout))
    assert res.ok, f"launch failed: {res.returncodes}, logs in {res.log_dir}"
    return bagtools.summarize(bag)


def test_steady_turn_K_trajectory_matches_library_loop(tmp_path):
    seed = 11
    s = _graph("steady-turn", seed, tmp_path / "bag")
    assert_sliders_on_rail([[s.slider_x_min, 0.0], [s.slider_x_max, 0.0]], "steady-turn graph")
    lib = _library("steady-turn", seed)
    assert s.mode_sequence == lib.mode_sequence() == [4, 3, 1]
    sc = by_name("steady-turn", DEFAULT_VEHICLE.L)
    assert segment_faults(sc.segments, 4, s.mode_changes) == []
    # The same steps as the library's (the recorded time is to the millisecond).
    assert [dst for _t, dst in s.mode_changes] == [dst for _t, _n, _s, dst in lib.transitions]
    assert [t for t, _dst in s.mode_changes] == pytest.approx([t for t, _n, _s, _d in lib.transitions], abs=1e-6)
    assert len(s.K_t) > 0.5 * RATE * 5  # Q1 for more than 5 s
    idx = np.searchsorted(lib.t, s.K_t - 1e-9)
    assert np.allclose(lib.t[idx], s.K_t, atol=1e-9)
    rel = np.abs(s.K - lib.K[idx]) / lib.K[idx]
    assert rel.max() < 0.01, f"graph and library differ by up to {rel.max():.3%}"
    # The run itself reached the target: K within 1 % of 0.0024.
    assert abs(s.K_after - 0.0024) / 0.0024 < 0.01


@pytest.fixture(scope="module")
def mission_bags(tmp_path_factory):
    """The mission on seed 3: with a process per node, composed (``--compose``) and in one
    process (``--single-process``)."""
    root = tmp_path_factory.mktemp("mission")
    layouts = {"separate": {}, "composed": {"compose": True}, "single": {"single_process": True}}
    return {c: (root / c, _graph("mission", 3, root / c, **kw)) for c, kw in layouts.items()}


def test_mission_mode_sequence_and_recording(mission_bags):
    bag, s = mission_bags["separate"]
    assert s.mode_sequence == [4, 3, 1, 3, 4, 2, 4]
    assert [t.split()[0] for t in s.transitions] == ["S43", "S31", "S13", "S34", "S42", "S24"]
    # From the bag's start, which is sim time 0 in lockstep.
    assert s.transition_times_s == pytest.approx([t for t, _dst in s.mode_changes], abs=1e-9)
    assert segment_faults(by_name("mission", DEFAULT_VEHICLE.L).segments, 4, s.mode_changes) == []
    assert abs(s.K_after - 0.0024) / 0.0024 < 0.01
    # Every contract topic is in the bag, with the control topics at one message per step.
    steps = int(round(by_name("mission", DEFAULT_VEHICLE.L).duration * RATE))
    assert s.counts["/udv/slider/voltage_cmd"] == steps
    assert s.counts["/clock"] == steps
    assert s.counts["/udv/cmd_drive"] == steps
    assert s.counts["/udv/gait/clock"] == steps
    assert s.counts["/udv/walking_ctrl/zmp_measured"] == int(round(6.0 * RATE))  # 6 s of walking
    assert s.counts["/udv/mode_transitions"] == 6
    got = bagtools.read_topics(bag, ["/udv/slider/joint_states", "/udv/slider/drive_status"])
    sl = got["/udv/slider/joint_states"]
    assert len(sl) == steps
    assert_sliders_on_rail([list(m.position) for _ns, m in sl], "mission graph")
    # The lower computer announces its stop on its last step, and on that one only.
    stopping = [convert.drive_status_from_msg(m).stopping for _ns, m in got["/udv/slider/drive_status"]]
    assert len(stopping) == steps and stopping[-1] and not any(stopping[:-1])


@pytest.mark.parametrize("layout", ["composed", "single"])
def test_composed_processes_run_the_same_mission(mission_bags, layout):
    """Composed, the onboard nodes share one process (with ``--single-process``, the sim bridge
    and the driver too) and the supervisor switches the controllers through the same lifecycle
    services in it: the run is the same, message for message, on the topics that carry the
    control (the process layout changes only the speed).

    The walk included: an activated controller answers only the steps after its activation
    step (``ControllerNode.answers``), so the step at which it is activated, whose sensors
    race the activation request, can no longer shift the pairing of its commands by one."""
    topics = ["/udv/slider/voltage_cmd", "/udv/steering_ctrl/slider_cmd", "/udv/walking_ctrl/slider_cmd",
              "/udv/slider/joint_states"]
    a = bagtools.read_topics(mission_bags["separate"][0], topics)
    b = bagtools.read_topics(mission_bags[layout][0], topics)
    steps = int(round(by_name("mission", DEFAULT_VEHICLE.L).duration * RATE))
    assert len(a["/udv/slider/voltage_cmd"]) == len(b["/udv/slider/voltage_cmd"]) == steps
    for t in topics:
        da = [list(m.position if t.endswith("joint_states") else m.data) for _ns, m in a[t]]
        db = [list(m.position if t.endswith("joint_states") else m.data) for _ns, m in b[t]]
        assert da and da == db, t
    for s in (mission_bags["separate"][1], mission_bags[layout][1]):
        assert s.mode_sequence == [4, 3, 1, 3, 4, 2, 4]
        assert s.transitions[4] == "S42 Q4->Q2 t=22.715"


def test_mission_walk_is_the_library_walk(mission_bags):
    """The mission walks after driving: the sliders come to the walk from a steady turn and their
    centring, not from rest as in ``udv sim walking``. The walk must still be the library's walk
    (same plant, seed and rate) up to the few tenths of a millimetre the centring leaves: a
    hand-over that the plant or the ADRC takes for a jump (it was: 0.15 m of ZMP error and
    +-24 V at the first steps) fails this."""
    from udv_supervisor.walk_loop import run_walking

    bag, _s = mission_bags["separate"]
    d = bagtools.read_topics(bag, ["/udv/walking_ctrl/zmp_desired", "/udv/walking_ctrl/zmp_measured"])
    zd = np.array([[m.point.x, m.point.y] for _ns, m in d["/udv/walking_ctrl/zmp_desired"]])
    zm = np.array([[m.point.x, m.point.y] for _ns, m in d["/udv/walking_ctrl/zmp_measured"]])
    lib = run_walking("vufc-adrc-kmeans", duration=6.0, seed=3, dt=1.0 / RATE)
    assert zd.shape == lib.zmp_d.shape
    np.testing.assert_allclose(zd, lib.zmp_d, atol=1e-12)  # the same gait plan, sample for sample
    e, e_lib = np.abs(zm - zd), np.abs(lib.zmp - lib.zmp_d)
    np.testing.assert_allclose(e.max(0), e_lib.max(0), rtol=0.10)
    np.testing.assert_allclose(np.sqrt((e ** 2).mean(0)), np.sqrt((e_lib ** 2).mean(0)), rtol=0.05)
    np.testing.assert_allclose(e[:20], e_lib[:20], atol=2e-3)  # the first steps, where it went wrong


def _observed_launch(cfg: LaunchConfig, timeout: float) -> tuple[list, str]:
    """Launch ``cfg`` with an observer in this process reading only the arbitrated command
    (deep enough to keep every message); the commands' values and the one process's log,
    which ends by saying how many messages were handed on inside
    (:func:`_handed_on`)."""
    import threading

    from rclpy.qos import QoSProfile

    from rosutil import Probe
    from udv_msgs_py.topics import topic

    t = topic("voltage_cmd")
    probe = Probe("udv_test_observer")
    got: list = []
    deep = QoSProfile(depth=20_000, reliability=t.qos_profile.reliability, durability=t.qos_profile.durability)
    probe.node.create_subscription(t.msg_class, t.name, lambda m: got.append(list(m.data)), deep)
    out: dict = {}
    run = threading.Thread(target=lambda: out.update(res=launch(cfg)))
    try:
        run.start()
        probe.spin_until(lambda: not run.is_alive(), timeout=timeout)
        probe.spin_for(0.5)
    finally:
        run.join()
        probe.close()
    res = out["res"]
    assert res.ok, f"launch failed: {res.returncodes}, logs in {res.log_dir}"
    return got, (res.log_dir / "udv_graph.log").read_text()


def _handed_on(log: str) -> int:
    return int(log.split(" messages handed on inside the process")[0].rsplit(" ", 1)[1])


def test_one_process_unrecorded_hands_its_messages_on_inside_and_runs_the_same_mission(mission_bags):
    """Unrecorded, the one process's messages that no other process reads go from node to node
    without the middleware (``shared_readers.LocalPublisher``): the sensors, ``/clock``, the
    driver's command, the controllers' requests. An observer here reads the arbitrated command,
    which therefore goes through DDS, and it is the recorded five-process run's, message for
    message: the loop closed inside the process is the same loop."""
    cfg = LaunchConfig("mission", seed=3, record=None, control_rate_hz=RATE, timeout_s=240, single_process=True)
    got, log = _observed_launch(cfg, timeout=300)
    steps = int(round(by_name("mission", DEFAULT_VEHICLE.L).duration * RATE))
    assert _handed_on(log) >= 10 * steps  # /clock, nine sensor messages and the driver's command a step
    name = "/udv/slider/voltage_cmd"
    ref = [list(m.data) for _ns, m in bagtools.read_topics(mission_bags["separate"][0], [name])[name]]
    # The observer is no part of the run's start gate: it has the commands from when it met the
    # supervisor's writer on, which a fresh clone's CI found 0.37 s of sim time into the run (this
    # layout runs about four times the wall clock). They must reach back before Q1, so that
    # both controllers' steps are compared.
    t_q1 = next(t for t, dst in mission_bags["separate"][1].mode_changes if dst == 1)
    assert len(ref) == steps and len(got) > steps - t_q1 * RATE, (len(got), steps)
    assert got == ref[len(ref) - len(got):]


def test_one_process_in_real_time_hands_its_messages_on_inside_and_never_holds():
    """Real time, one process, unrecorded: the sim bridge's timer publishes each step, and what
    no other process reads is handed on when its tick returns (``ReaderHub.guard`` on the
    timers). An observer reads the arbitrated command (through DDS); every sensor step has
    one, the supervisor never enters its safe state (a step whose messages stayed queued would
    leave it stale), and the process's log counts the messages handed on inside."""
    cfg = LaunchConfig("steady-turn", seed=3, record=None, realtime=True, control_rate_hz=RATE, duration_s=8.0,
                       timeout_s=120, single_process=True)
    got, log = _observed_launch(cfg, timeout=150)
    assert _handed_on(log) >= 8 * 0.9 * 8.0 * RATE  # eight of the step's sensor messages, most steps
    assert "safe state" not in log
    assert "S31: Q3 -> Q1" in log  # the steering controller took over: its requests came through
    assert len(got) > 0.9 * 8.0 * RATE
    assert all(math.isfinite(v) and abs(v) <= 24.0 for c in got for v in c)
