"""The supervisor node's step bookkeeping, in-process (no executor): what releases a step."""

import time

import rclpy


def test_the_next_sensor_step_releases_a_step_whose_command_is_overdue():
    """Real time: a step waiting for the controller in charge longer than ``command_wait_s`` is
    released (held, counted as ``missing_command``) when the next sensor step comes, before
    that step is queued; the watchdog timer (every 10 ms) is for when no step comes."""
    from udv_supervisor.node import SupervisorNode

    rclpy.init(args=["--ros-args", "-p", "command_wait_s:=0.002"])
    try:
        node = SupervisorNode()
        node.active = "steering"
        node.pending.append((1_000_000, None, "steering"))
        node._process()
        assert node.wait_since is not None and node.steps == 0  # waits for the steering request
        node._on_frame(2_000_000, None, ["imu: a bad reading"])
        assert node.steps == 0 and len(node.pending) == 2  # not overdue yet: both wait
        node.wait_since -= 0.01  # 10 ms waited: beyond command_wait_s
        node._on_frame(3_000_000, None, ["imu: a bad reading"])
        assert node.diag.rejected["missing_command"] == 1 and node.steps == 1 and node.held_steps == 1
        assert [p[0] for p in node.pending] == [2_000_000, 3_000_000] and node.wait_since is not None
        assert node.wait_since > time.monotonic() - 0.005  # the next step's wait starts afresh
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def _endpoint(gid: int, node: str = "udv_steering_ctrl"):
    from types import SimpleNamespace

    return SimpleNamespace(node_name=node, node_namespace="/", endpoint_gid=[gid] * 16 + [0] * 8)


def test_a_respawned_controller_beside_its_old_endpoints_is_held_not_a_conflict():
    """A killed controller's endpoints stay listed until its DDS lease runs out. A new instance
    showing up beside them replaces the one in charge (lost, activated again); the old endpoints
    are no second instance (no conflict), but the requests are held until they are gone. Listed
    for longer than ``replaced_expiry_s``, they are a second instance after all."""
    from types import SimpleNamespace

    from udv_model.signals import SliderCommand
    from udv_supervisor.node import CONTROLLERS, SupervisorNode

    rclpy.init(args=["--ros-args", "-p", "replaced_expiry_s:=5.0"])
    try:
        node = SupervisorNode()
        listing = {name: [] for name in CONTROLLERS}
        node.writer_watch = {n: SimpleNamespace(get=lambda now, n=n: listing[n]) for n in CONTROLLERS}

        def step(k: int) -> None:
            node.queues["steering"].append(SliderCommand((1.0, 0.0)))
            node.pending.append((k * 1_000_000, None, "steering"))
            node._process()

        listing["steering"] = [_endpoint(1)]
        node._check_writers()
        node.active = "steering"
        assert node.alive["steering"] and node.extra_writers["steering"] == []
        step(1)
        assert node.untrusted_steps == 0 and node.steps == 1

        listing["steering"] = [_endpoint(1), _endpoint(2)]  # respawned; the old endpoints linger
        published, publish = [], node.diag.publish
        node.diag.publish = lambda level, message=None, **kw: (published.append(message),
                                                               publish(level, message, **kw))
        node._check_writers()
        assert "udv_steering_ctrl replaced: sliders held" in published  # not "silent": it publishes
        assert node.active is None and node.lost_events == 1  # the new instance starts inactive
        assert node.extra_writers["steering"] == [] and node.core.conflicts == 0
        assert node.lingering["steering"] == (f"/udv_steering_ctrl gid={'01' * 16}",)
        assert node.diag.values["replaced_writers./udv/steering_ctrl/slider_cmd"] == node.lingering["steering"][0]
        node.active = "steering"  # activated again
        step(2)
        assert node.untrusted_steps == 1  # held: the request could be the old instance's
        node._check_writers()  # still listed, within the expiry: no conflict
        assert node.core.conflicts == 0 and node.lost_events == 1

        listing["steering"] = [_endpoint(2)]  # the old lease ran out
        node._check_writers()
        assert node.lingering["steering"] == () and node.active == "steering"
        step(3)
        assert node.untrusted_steps == 1 and node.steps == 3

        # Another replacement whose old endpoints stay past the expiry: a second instance.
        listing["steering"] = [_endpoint(2), _endpoint(3)]
        node._check_writers()
        assert node.lost_events == 2 and node.core.conflicts == 0 and node.lingering["steering"]
        node.expiring["steering"] = {g: t - 6.0 for g, t in node.expiring["steering"].items()}
        node._check_writers()
        assert node.lingering["steering"] == () and node.core.conflicts == 1
        (extra,) = node.extra_writers["steering"]
        assert extra.startswith("udv_steering_ctrl (instance 2) gid=")
        assert node.lost_events == 2  # the one in charge is not taken for replaced again
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_a_publisher_whose_node_stays_unknown_is_a_second_publisher():
    """A writer the ROS graph never gives a node name (no ROS node: a plain DDS application in
    the domain) is reported once it has been unknown for longer than ``unknown_writer_s``; one
    whose node comes in time (a ROS node's name comes within milliseconds) is never reported."""
    from types import SimpleNamespace

    from udv_msgs_py.writers import UNKNOWN_NODE
    from udv_supervisor.node import CONTROLLERS, SupervisorNode

    rclpy.init(args=["--ros-args", "-p", "unknown_writer_s:=0.5"])
    try:
        node = SupervisorNode()
        listing = {name: [] for name in CONTROLLERS}
        node.writer_watch = {n: SimpleNamespace(get=lambda now, n=n: listing[n]) for n in CONTROLLERS}
        published, publish = [], node.diag.publish
        node.diag.publish = lambda level, message=None, **kw: (published.append(message),
                                                               publish(level, message, **kw))
        listing["steering"] = [_endpoint(1), _endpoint(7, UNKNOWN_NODE)]
        node._check_writers()
        assert node.alive["steering"] and node.extra_writers["steering"] == [] and node.core.conflicts == 0
        node.unknown_since["steering"] = {g: t - 0.4 for g, t in node.unknown_since["steering"].items()}
        node._check_writers()  # unknown for 0.4 s: not yet
        assert node.extra_writers["steering"] == []
        node.unknown_since["steering"] = {g: t - 0.2 for g, t in node.unknown_since["steering"].items()}
        node._check_writers()  # 0.6 s (the same list: the watch's, unchanged)
        assert node.extra_writers["steering"] == [f"(no ROS node known) gid={'07' * 16}"]
        assert node.core.conflicts == 1 and "unexpected publisher on /udv/steering_ctrl/slider_cmd" in published
        node._check_writers()
        assert node.core.conflicts == 1  # reported once
        listing["steering"] = [_endpoint(1)]  # gone
        node._check_writers()
        assert node.extra_writers["steering"] == [] and node.unknown_since["steering"] == {}
        # The walking controller's own new endpoint, unknown for a moment and then named: nothing.
        listing["walking"] = [_endpoint(5, UNKNOWN_NODE)]
        node._check_writers()
        listing["walking"] = [_endpoint(5, "udv_walking_ctrl")]
        node._check_writers()
        assert node.extra_writers["walking"] == [] and node.alive["walking"] and node.core.conflicts == 1
        assert node.unknown_since["walking"] == {}
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_a_matched_event_of_a_request_reader_marks_its_publisher_list_changed():
    """The supervisor's request readers pass their matched events to the topic's PublisherWatch
    (a writer that replaced another leaves the count of matched writers as it was)."""
    from rclpy.executors import SingleThreadedExecutor

    from udv_msgs_py.topics import topic
    from udv_supervisor.node import SupervisorNode

    rclpy.init()
    try:
        node = SupervisorNode()
        other = rclpy.create_node("udv_test_writer")
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        calls = []
        node.writer_watch["walking"].changed = calls.append  # the instance's, looked up at each event
        t = topic("walking_cmd")
        pub = other.create_publisher(t.msg_class, t.name, t.pub_qos)
        t0 = time.monotonic()
        while not calls and time.monotonic() - t0 < 10.0:
            ex.spin_once(timeout_sec=0.05)
        assert calls and calls[0].current_count == 1 and pub.get_subscription_count() >= 1
        ex.shutdown()
        other.destroy_node()
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_a_look_at_the_same_list_in_the_same_state_reuses_the_verdict(monkeypatch):
    """``_check_writers`` classifies a request topic's list again only when the list (a new one
    from the watch) or what the verdict depends on (GIDs seen, alive, expiring) changed."""
    from types import SimpleNamespace

    from udv_msgs_py import writers
    from udv_supervisor.node import CONTROLLERS, SupervisorNode

    calls = []
    classify = writers.classify
    monkeypatch.setattr(writers, "classify", lambda infos, *a: calls.append(infos) or classify(infos, *a))
    rclpy.init()
    try:
        node = SupervisorNode()
        listing = {name: [] for name in CONTROLLERS}
        node.writer_watch = {n: SimpleNamespace(get=lambda now, n=n: listing[n]) for n in CONTROLLERS}
        listing["steering"] = [_endpoint(1)]
        for _ in range(4):
            node._check_writers()
        # The first look finds it (seen, alive change), the second confirms, the rest reuse.
        assert sum(c is listing["steering"] for c in calls) == 2 and node.alive["steering"]
        listing["steering"] = []  # killed: a new list
        node._check_writers()
        node._check_writers()
        assert sum(c is listing["steering"] for c in calls) == 2 and not node.alive["steering"]
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_a_lifecycle_call_to_a_controller_seen_gone_or_replaced_is_abandoned_at_once():
    """A controller killed while its activation request is in flight never answers; once the
    supervisor sees it gone (no publisher) or replaced (a new instance), the call counts as failed
    there and then, not after ``lifecycle_timeout_s``, and the held step goes out."""
    from types import SimpleNamespace

    from lifecycle_msgs.msg import Transition
    from rclpy.task import Future

    from udv_model.signals import HOLD
    from udv_supervisor.node import CONTROLLERS, SupervisorNode

    rclpy.init(args=["--ros-args", "-p", "lifecycle_timeout_s:=600.0"])
    try:
        node = SupervisorNode()
        listing = {name: [] for name in CONTROLLERS}
        node.writer_watch = {n: SimpleNamespace(get=lambda now, n=n: listing[n]) for n in CONTROLLERS}
        held, reasons, reject = [], [], node.diag.reject
        node.cmd_pub = SimpleNamespace(publish=held.append)
        node.diag.reject = lambda what, why: (reasons.append(why), reject(what, why))
        for gone, why in (([], "is gone"), ([_endpoint(1), _endpoint(2)], "was replaced")):
            listing["steering"] = [_endpoint(1)]
            node.seen_gids["steering"] = frozenset()
            node._check_writers()
            assert node.alive["steering"]
            fut = Future()
            node.busy = True
            node.lc_call = (fut, time.monotonic(), "steering", Transition.TRANSITION_ACTIVATE, [], "steering", HOLD)
            node._check_writers()  # still there: the call goes on
            assert node.lc_call is not None and node.busy
            sent = len(held)
            reasons.clear()
            listing["steering"] = gone
            node._check_writers()
            assert node.lc_call is None and not node.busy and node.active is None
            assert reasons == [f"udv_steering_ctrl {why} while transition 3 was in flight",
                               "activating udv_steering_ctrl failed: sliders hold"]
            assert len(held) == sent + 1  # the held step went out
            fut.set_result(SimpleNamespace(success=True))  # a late answer no longer counts
            assert node.active is None
            node.expiring["steering"].clear()
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
