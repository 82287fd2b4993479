"""The shared readers of a composed process: one DDS reader per topic, every node's callback served.

In-process rclpy graphs (no child processes): a hub node and two member
nodes, a publisher node, one executor.
"""

from __future__ import annotations

import contextlib
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from udv_model.signals import ImuReading
from udv_msgs_py import convert, frames, shared_readers
from udv_msgs_py.topics import topic


@contextlib.contextmanager
def _graph(with_hub: bool, sim_time=(True, True)):
    """Members ``a`` and ``b`` (``use_sim_time`` each as given), a publisher node, maybe a hub."""
    rclpy.init()
    hub = shared_readers.ReaderHub(shared_readers.hub_node("udv_test_hub")) if with_hub else None
    shared_readers.install(hub)
    members = [rclpy.create_node(f"udv_test_member_{n}",
                                 parameter_overrides=[Parameter("use_sim_time", value=st)])
               for n, st in zip("ab", sim_time)]
    talker = rclpy.create_node("udv_test_talker")
    ex = SingleThreadedExecutor()
    for n in ([hub.node] if hub else []) + members + [talker]:
        ex.add_node(n)
    try:
        yield hub, members, talker, ex
    finally:
        shared_readers.install(None)
        ex.shutdown()
        for n in members + [talker] + ([hub.node] if hub else []):
            n.destroy_node()
        rclpy.try_shutdown()


def _spin_until(ex, cond, timeout: float = 10.0) -> bool:
    t0 = time.monotonic()
    while not cond() and time.monotonic() - t0 < timeout:
        ex.spin_once(timeout_sec=0.01)
    return cond()


def _matched(ex, pub, n: int) -> None:
    assert _spin_until(ex, lambda: pub.get_subscription_count() >= n), pub.get_subscription_count()
    ex.spin_once(timeout_sec=0.05)
    assert pub.get_subscription_count() == n  # no more readers than that come


@pytest.mark.parametrize("with_hub, readers", [(True, 1), (False, 2)])
def test_two_nodes_read_a_topic_through_one_reader_and_both_get_every_message(with_hub, readers):
    t = topic("imu")
    with _graph(with_hub) as (hub, (a, b), talker, ex):
        got = {"a": [], "b": []}
        shared_readers.subscribe(a, t, got["a"].append)
        shared_readers.subscribe(b, t, got["b"].append)
        pub = talker.create_publisher(t.msg_class, t.name, t.pub_qos)
        _matched(ex, pub, readers)
        sent = [serialize_message(convert.imu_to_msg(k * 1_000_000, ImuReading(k * 1e-3, 0.1 * k, 0.0, 0.0)))
                for k in range(1, 6)]
        for data in sent:
            pub.publish(data)
        assert _spin_until(ex, lambda: len(got["a"]) == len(got["b"]) == len(sent))
        for who in "ab":
            assert [frames.cdr_stamp_ns(d) for d in got[who]] == [k * 1_000_000 for k in range(1, 6)], who
        if with_hub:
            assert got["a"][0] is got["b"][0]  # one take, handed to both
            assert [i.node_name for i in talker.get_subscriptions_info_by_topic(t.name)] == ["udv_test_hub"]


def test_a_topic_subscribed_with_another_contract_row_is_refused():
    from dataclasses import replace

    with _graph(True) as (hub, (a, b), _talker, _ex):
        t = topic("imu")
        hub.subscribe(t, lambda d: None)
        with pytest.raises(ValueError, match="/udv/imu"):
            hub.subscribe(replace(t, qos="clock"), lambda d: None)


def test_the_time_sources_share_one_clock_reader_and_every_clock_follows_it():
    c = topic("clock")
    with _graph(True, sim_time=(True, False)) as (hub, (a, b), talker, ex):
        assert hub.share_clock([a, b]) == 1  # b is on the wall clock: left alone
        pub = talker.create_publisher(c.msg_class, c.name, c.pub_qos)
        _matched(ex, pub, 1)  # a's own time source gave up its reader
        wall = b.get_clock().now().nanoseconds
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = 12, 345
        pub.publish(msg)
        assert _spin_until(ex, lambda: a.get_clock().now().nanoseconds == 12_000_000_345)
        assert b.get_clock().now().nanoseconds >= wall  # still the wall clock


def test_without_a_hub_each_time_source_keeps_its_own_reader():
    c = topic("clock")
    with _graph(False) as (_hub, (a, b), talker, ex):
        pub = talker.create_publisher(c.msg_class, c.name, c.pub_qos)
        _matched(ex, pub, 2)


def test_a_bad_clock_message_is_ignored_and_the_clocks_keep_their_time():
    c = topic("clock")
    with _graph(True) as (hub, (a, b), talker, ex):
        hub.share_clock([a, b])
        pub = talker.create_publisher(c.msg_class, c.name, c.pub_qos)
        _matched(ex, pub, 1)
        good = Clock()
        good.clock.sec = 3
        pub.publish(good)
        assert _spin_until(ex, lambda: a.get_clock().now().nanoseconds == 3_000_000_000)
        negative = serialize_message(good)[:4] + (-5).to_bytes(4, "little", signed=True) + bytes(4)
        for data in (negative, b"\x00\x07garbage!", b"\x00\x01\x00\x00"):
            hub._on_clock(data)  # what the reader's callback gets: no exception
        assert a.get_clock().now().nanoseconds == b.get_clock().now().nanoseconds == 3_000_000_000


def test_the_nodes_of_a_process_decode_a_shared_message_once(monkeypatch):
    """The second reader of the same bytes object gets the first one's message; new bytes,
    even equal ones, are read again."""
    from udv_msgs_py import cdr

    calls = []
    real = cdr.DECODERS["sensor_msgs/msg/Imu"]
    monkeypatch.setitem(cdr.DECODERS, "sensor_msgs/msg/Imu", lambda d: calls.append(d) or real(d))
    monkeypatch.setattr(frames, "_DECODERS", {})
    t = topic("imu")
    first, second = frames.decoder(t), frames.decoder(t)
    assert first is second
    data = serialize_message(convert.imu_to_msg(7, ImuReading(7e-9, 0.5, 0.0, 0.0)))
    a, b = first(data), second(data)
    assert a is b and len(calls) == 1 and a.angular_velocity.z == 0.5
    again = first(bytes(bytearray(data)))  # equal bytes, another object: another message
    assert again == a and again is not a and len(calls) == 2


def test_each_node_s_remaps_decide_which_reader_it_shares():
    """A remap for the process moves every member's reader; one for a node moves that node's
    only. The hub takes no arguments itself, so nothing is remapped twice."""
    rclpy.init(args=["x", "--ros-args", "-r", "udv_test_member_a:/udv/imu:=/udv/imu_a",
                     "-r", "/udv/wheels/joint_states:=/udv/w"])
    hub = shared_readers.ReaderHub(shared_readers.hub_node("udv_test_hub"))
    shared_readers.install(hub)
    try:
        a, b = rclpy.create_node("udv_test_member_a"), rclpy.create_node("udv_test_member_b")
        for n in (a, b):
            for key in ("imu", "wheels"):
                shared_readers.subscribe(n, topic(key), lambda d: None)
        assert {k: len(v[1]) for k, v in hub.readers.items()} == {"/udv/imu_a": 1, "/udv/imu": 1, "/udv/w": 2}
        assert sorted(s.topic_name for s in hub.node.subscriptions) == ["/udv/imu", "/udv/imu_a", "/udv/w"]
        a.destroy_node()
        b.destroy_node()
    finally:
        shared_readers.install(None)
        hub.node.destroy_node()
        rclpy.try_shutdown()


def test_clock_ns_reads_the_bytes_and_leaves_other_encapsulations_to_rclpy():
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = 7, 8
    data = serialize_message(msg)
    assert shared_readers.clock_ns(data) == 7_000_000_008
    with pytest.raises(Exception):
        shared_readers.clock_ns(b"\x00\x07garbage!")  # XCDR2 and too short: rclpy refuses it
