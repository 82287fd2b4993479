"""The shared readers of a composed process: one DDS reader per topic, every node's callback served.

In-process rclpy graphs (no child processes): a hub node and two member
nodes, a publisher node, one executor.
"""

from __future__ import annotations

import contextlib
import time

import pytest
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock as ClockMsg

from udv_model.signals import ImuReading, SliderCommand
from udv_msgs_py import cdr, convert, frames, shared_readers
from udv_msgs_py.topics import topic


@contextlib.contextmanager
def _graph(with_hub: bool, sim_time=(True, True), executor: str = "single"):
    """Members ``a`` and ``b`` (``use_sim_time`` each as given), a publisher node, maybe a hub;
    spun by rclpy's SingleThreadedExecutor or (``"events"``) the EventsExecutor the launcher uses."""
    rclpy.init()
    hub = shared_readers.ReaderHub(shared_readers.hub_node("udv_test_hub")) if with_hub else None
    shared_readers.install(hub)
    members = [rclpy.create_node(f"udv_test_member_{n}",
                                 parameter_overrides=[Parameter("use_sim_time", value=st)])
               for n, st in zip("ab", sim_time)]
    talker = rclpy.create_node("udv_test_talker")
    ex = SingleThreadedExecutor() if executor == "single" else EventsExecutor()
    for n in ([hub.node] if hub else []) + members + [talker]:
        ex.add_node(n)
    if hub:
        hub.start(ex)  # as run_nodes does once the nodes are built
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
        msg = ClockMsg()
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
        good = ClockMsg()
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
    msg = ClockMsg()
    msg.clock.sec, msg.clock.nanosec = 7, 8
    data = serialize_message(msg)
    assert shared_readers.clock_ns(data) == 7_000_000_008
    with pytest.raises(Exception):
        shared_readers.clock_ns(b"\x00\x07garbage!")  # XCDR2 and too short: rclpy refuses it


# -- delivery inside the process (LocalPublisher, ReaderHub.deliver) ---------------------------

def _cmd(k: int) -> bytes:
    """A serialized Float64MultiArray slider command whose first value is ``k``."""
    return serialize_message(convert.slider_cmd_to_msg(SliderCommand((float(k), 0.0))))


def _value(data: bytes) -> float:
    return cdr.float64_multi_array(data).data[0]


def test_a_member_s_message_reaches_the_process_readers_without_the_middleware():
    """The hub's reader is the topic's only reader: the published bytes object itself is handed
    to every member's callback, once, in order; with the hub's delivery off the same messages
    come through the middleware (new bytes objects), equally once and in order."""
    t = topic("voltage_cmd")
    with _graph(True) as (hub, (a, b), _talker, ex):
        got = []
        shared_readers.subscribe(b, t, got.append)
        pub = shared_readers.publisher(a, t)
        assert isinstance(pub, shared_readers.LocalPublisher) and pub.get_subscription_count() == 1
        assert pub.topic_name == t.name  # the rest is rclpy's publisher
        with pytest.raises(AttributeError):
            pub._missing  # noqa: B018 (its own fields are never looked up on rclpy's)
        sent = [_cmd(k) for k in range(5)]
        for data in sent:
            pub.publish(data)
        assert _spin_until(ex, lambda: len(got) == 5)
        assert all(g is s for g, s in zip(got, sent))
        hub.local = False
        again = [_cmd(k) for k in range(5, 10)]
        for data in again:
            pub.publish(data)
        assert _spin_until(ex, lambda: len(got) == 10)
        ex.spin_once(timeout_sec=0.05)
        assert [_value(d) for d in got] == list(range(10)) and len(got) == 10
        assert not any(g is s for g, s in zip(got[5:], again))


def test_with_another_reader_the_message_is_published_and_the_hub_still_gets_each_once():
    """A reader that is not the hub's (another node's own, as another process's would be) gets
    the messages from the middleware; the members get each exactly once, before and after it
    came."""
    t = topic("voltage_cmd")
    with _graph(True) as (hub, (a, b), talker, ex):
        got, other = [], []
        shared_readers.subscribe(b, t, got.append)
        pub = shared_readers.publisher(a, t)
        for k in range(3):
            pub.publish(_cmd(k))
        assert _spin_until(ex, lambda: len(got) == 3)
        talker.create_subscription(t.msg_class, t.name, other.append, t.qos_profile, raw=True)
        assert pub.get_subscription_count() == 2
        for k in range(3, 8):
            pub.publish(_cmd(k))
        assert _spin_until(ex, lambda: len(got) == 8 and len(other) == 5)
        ex.spin_once(timeout_sec=0.05)
        assert [_value(d) for d in got] == list(range(8))
        assert [_value(d) for d in other] == list(range(3, 8))


def test_typed_messages_go_through_the_middleware():
    t = topic("voltage_cmd")
    with _graph(True) as (hub, (a, b), _talker, ex):
        got = []
        shared_readers.subscribe(b, t, got.append)
        shared_readers.publisher(a, t).publish(convert.slider_cmd_to_msg(SliderCommand((4.0, 0.0))))
        assert _spin_until(ex, lambda: len(got) == 1) and _value(got[0]) == 4.0
        assert not hub.queue


def test_what_a_callback_delivers_is_handed_on_after_it_returns():
    """No reader runs inside the publishing callback: a member's callback that publishes two
    messages returns before either is handed on, and the readers' own publishes follow them."""
    t_in, t_out, t_next = topic("walking_cmd"), topic("voltage_cmd"), topic("steering_cmd")
    with _graph(True) as (hub, (a, b), talker, ex):
        log = []
        out, nxt = shared_readers.publisher(a, t_out), shared_readers.publisher(b, t_next)

        def on_in(data):
            log.append("in")
            out.publish(_cmd(1))
            log.append("published 1")
            out.publish(_cmd(2))
            log.append("returns")

        def on_out(data):
            log.append(f"out {_value(data):g}")
            nxt.publish(_cmd(10 + _value(data)))

        shared_readers.subscribe(a, t_in, on_in)
        shared_readers.subscribe(b, t_out, on_out)
        shared_readers.subscribe(a, t_next, lambda d: log.append(f"next {_value(d):g}"))
        talker.create_publisher(t_in.msg_class, t_in.name, t_in.pub_qos).publish(_cmd(0))  # from outside
        assert _spin_until(ex, lambda: len(log) == 7)
        assert log == ["in", "published 1", "returns", "out 1", "out 2", "next 11", "next 12"]


CHAIN_MAX = 200_000


@pytest.mark.parametrize("executor", ["single", "events"])
def test_a_chain_of_deliveries_lets_the_executor_run_between_slices(executor):
    """Two members answering each other inside the process (a lockstep graph does) never
    return to the executor by themselves; the hub hands on DRAIN_MAX messages at a time, so
    a timer still fires in the chain, and the chain goes on after it."""
    t_ping, t_pong = topic("walking_cmd"), topic("voltage_cmd")
    with _graph(True, executor=executor) as (hub, (a, b), _talker, ex):
        rounds, ticks = [0], []
        ping, pong = shared_readers.publisher(a, t_ping), shared_readers.publisher(b, t_pong)

        def on_ping(data):
            rounds[0] += 1
            if len(ticks) < 3 and rounds[0] < CHAIN_MAX:  # the chain ends at the third tick
                pong.publish(data)

        shared_readers.subscribe(b, t_ping, on_ping)
        shared_readers.subscribe(a, t_pong, ping.publish)
        a.create_timer(0.02, lambda: ticks.append(rounds[0]), clock=Clock(clock_type=ClockType.STEADY_TIME))
        hub.guard_nodes([a, b])
        ping.publish(_cmd(0))  # outside any callback: an executor task starts the chain
        assert _spin_until(ex, lambda: len(ticks) >= 3)
        assert 3 * shared_readers.DRAIN_MAX < rounds[0] < CHAIN_MAX
        assert 0 < ticks[0] < ticks[1] < ticks[2]  # the chain ran on between the ticks


def test_a_reader_s_exception_leaves_the_delivery_working():
    t = topic("voltage_cmd")
    with _graph(True) as (hub, (a, b), _talker, ex):
        got = []

        def reader(data):
            if _value(data) == 1.0:
                raise RuntimeError("reader failed")
            got.append(_value(data))

        shared_readers.subscribe(b, t, reader)
        pub = shared_readers.publisher(a, t)
        pub.publish(_cmd(1))
        with pytest.raises(RuntimeError, match="reader failed"):
            _spin_until(ex, lambda: False, timeout=2.0)
        assert hub.depth == 0
        pub.publish(_cmd(2))
        assert _spin_until(ex, lambda: got == [2.0])


def test_the_delivery_inside_the_process_is_switched_off_by_the_environment(monkeypatch):
    monkeypatch.setenv("UDV_LOCAL_DELIVERY", "0")
    with _graph(True) as (hub, _members, _talker, _ex):
        assert hub.local is False


def test_without_a_hub_a_member_gets_the_rclpy_publisher():
    with _graph(False) as (_hub, (a, _b), _talker, _ex):
        pub = shared_readers.publisher(a, topic("voltage_cmd"))
        assert type(pub).__name__ == "Publisher"


@pytest.mark.parametrize("with_hub, executor", [(True, "single"), (True, "events"), (False, "events")])
def test_the_matched_event_tells_a_writer_that_replaced_another(with_hub, executor):
    """``on_matched`` is called at each match and unmatch of a writer: also when one writer
    replaced another and the reader's count of matched writers stayed the same."""
    t = topic("steering_cmd")
    with _graph(with_hub, executor=executor) as (hub, (a, _b), talker, ex):
        events = []
        sub = shared_readers.subscribe(a, t, lambda d: None, on_matched=events.append)
        first = talker.create_publisher(t.msg_class, t.name, t.pub_qos)
        assert _spin_until(ex, lambda: events and events[-1].total_count == 1)
        talker.destroy_publisher(first)
        second = talker.create_publisher(t.msg_class, t.name, t.pub_qos)
        assert _spin_until(ex, lambda: events[-1].total_count == 2 and sub.get_publisher_count() == 1)
        assert second.get_subscription_count() == 1
        if with_hub:  # a later member's matched callback needs the event on the shared reader
            hub.subscribe(topic("imu"), lambda d: None)  # made without it...
            with pytest.raises(ValueError, match="matched event"):
                hub.subscribe(topic("imu"), lambda d: None, on_matched=events.append)  # ...then asked for
