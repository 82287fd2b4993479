"""The pure parts of ``udv replay`` / ``udv resim``: windows, activity, comparison."""

from __future__ import annotations

import math

import pytest

from udv_supervisor.replay import ReplayOptions, validate
from udv_supervisor.resim import activity, compare, nearest_step

MS = 1_000_000
STEPS = [k * 5 * MS for k in range(10)]  # 200 Hz


def test_nearest_step_within_half_a_period():
    assert nearest_step(STEPS, 10 * MS, 2 * MS) == 2
    assert nearest_step(STEPS, 11 * MS, 2 * MS) == 2
    assert nearest_step(STEPS, 14 * MS, 2 * MS) == 3
    assert nearest_step(STEPS, 100 * MS, 2 * MS) is None
    assert nearest_step([], 0, 1) is None


def test_activity_is_the_steps_after_entering_up_to_leaving():
    # Q3 -> Q1 decided on the step at 10 ms, Q1 -> Q3 on the step at 30 ms:
    # the steering controller answers 15..30 ms (the supervisor activates it
    # after the entering step and still expects it on the leaving step).
    act = activity(STEPS, 3, [(10 * MS, 1), (30 * MS, 3)], "steering")
    assert [s // MS for s, a in zip(STEPS, act) if a] == [15, 20, 25, 30]
    assert not any(activity(STEPS, 3, [(10 * MS, 1), (30 * MS, 3)], "walking"))
    assert all(activity(STEPS, 1, [], "steering"))  # a bag that starts in Q1


def test_compare_exact_and_changed():
    rec = {1: [1.0, 0.0], 2: [2.0, 0.0], 3: [3.0, math.nan]}
    same = compare("/x", rec, {k: list(v) for k, v in rec.items()}, ["a", "b"])
    assert same.identical and same.max_abs == 0.0 and same.rms == 0.0 and same.compared == 3
    new = {1: [1.0, 0.0], 2: [2.5, 0.0], 4: [0.0, 0.0]}
    d = compare("/x", rec, new, ["a", "b"])
    assert not d.identical and d.compared == 2 and d.only_recorded == 1 and d.only_resim == 1
    assert d.max_abs == pytest.approx(0.5) and d.per_field["a"][0] == pytest.approx(0.5)
    assert d.rms == pytest.approx(math.sqrt(0.25 / 4))
    assert d.per_field["b"] == (0.0, 0.0)
    assert compare("/x", {1: [1.0]}, {1: [1.0, 2.0]}).max_abs == math.inf  # a changed layout


@pytest.mark.parametrize("kw", [{"rate": 0.0}, {"rate": -1.0}, {"start_s": -1.0}, {"duration_s": 0.0},
                                {"clock_hz": -5.0}])
def test_replay_rejects_bad_options(kw, tmp_path):
    with pytest.raises(ValueError):
        validate(ReplayOptions(tmp_path, **kw))


def _tiny_bag(path):
    """/clock and /udv/imu at 0..0.9 s, /udv/mode at 0 and 0.5 s, via rosbags."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    Time = store.types["builtin_interfaces/msg/Time"]
    Clock = store.types["rosgraph_msgs/msg/Clock"]
    UInt8 = store.types["std_msgs/msg/UInt8"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c_clock = w.add_connection("/clock", Clock.__msgtype__, typestore=store)
        c_mode = w.add_connection("/udv/mode", UInt8.__msgtype__, typestore=store)
        for k in range(10):
            ns = k * 100 * MS
            w.write(c_clock, ns, store.serialize_cdr(Clock(clock=Time(sec=0, nanosec=ns)), Clock.__msgtype__))
        for ns, m in ((0, 4), (500 * MS, 3)):
            w.write(c_mode, ns, store.serialize_cdr(UInt8(data=m), UInt8.__msgtype__))
    return path


def test_replay_window_and_topic_selection(tmp_path):
    from udv_supervisor.bagtools import BagError
    from udv_supervisor.replay import BagSource, select

    bag = _tiny_bag(tmp_path / "bag")
    with BagSource(bag) as src:
        assert (src.start_ns, src.end_ns) == (0, 900 * MS)
        conns, t0, t1 = select(src, ReplayOptions(bag))
        assert [c.topic for c in conns] == ["/udv/mode"] and (t0, t1) == (0, 900 * MS + 1)  # never /clock
        _c, t0, t1 = select(src, ReplayOptions(bag, start_s=0.2, duration_s=0.5))
        assert (t0, t1) == (200 * MS, 700 * MS)
        assert [ns for _c, ns, _r in src.messages({"/udv/mode"}, t0, t1)] == [500 * MS]
        for kw, needle in (({"topics": ["/nope"]}, "not in the bag"), ({"topics": ["/clock"]}, "published by the player"),
                           ({"start_s": 5.0}, "past the bag's end")):
            with pytest.raises(BagError, match=needle):
                select(src, ReplayOptions(bag, **kw))
        from udv_supervisor.replay import qos_for
        from rclpy.qos import DurabilityPolicy

        assert qos_for(conns[0]).durability == DurabilityPolicy.TRANSIENT_LOCAL  # from the contract


def test_the_player_finds_the_other_writers_of_its_topics():
    """``other_writers``: every writer but the player's own one per topic, a second player
    included; topics that have none are left out. ``live_graph_error`` names them and the way out."""
    from types import SimpleNamespace

    from udv_msgs_py.writers import UNKNOWN_NODE
    from udv_supervisor.replay import UNNAMED, live_graph_error, other_writers

    def ep(name, ns="/"):
        return SimpleNamespace(node_name=name, node_namespace=ns)

    infos = {"/udv/imu": [ep("udv_replay"), ep("udv_sim_bridge")],
             "/clock": [ep("udv_replay"), ep("udv_sim_bridge"), ep("udv_replay")],
             "/udv/mode": [ep("udv_replay")],
             "/udv/wheels/joint_states": [ep("udv_sim_bridge", "/robot2")]}
    others = other_writers(infos)
    assert others == {"/udv/imu": ["/udv_sim_bridge"], "/clock": ["/udv_replay", "/udv_sim_bridge"],
                      "/udv/wheels/joint_states": ["/robot2/udv_sim_bridge"]}
    assert other_writers({"/udv/mode": infos["/udv/mode"]}) == {}
    # A writer whose node the graph has not learned yet is named as such, not as rmw's placeholder.
    assert other_writers({"/udv/imu": [ep("udv_replay"), ep(UNKNOWN_NODE, "_NODE_NAMESPACE_UNKNOWN_")]}) == \
        {"/udv/imu": [UNNAMED]}
    text = live_graph_error(others, 5)
    assert text.startswith("ROS_DOMAIN_ID 5 has a live graph: other nodes publish /clock (/udv_replay, /udv_sim_bridge); "
                           "/udv/imu (/udv_sim_bridge); /udv/wheels/joint_states (/robot2/udv_sim_bridge)")
    assert "--force" in text and "--topics" in text
