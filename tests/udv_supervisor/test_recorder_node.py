"""The recorder node in-process: one executor wake-up records what is queued on every topic."""

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rosbags.highlevel import AnyReader

from udv_msgs_py.topics import topic
from udv_supervisor import recorder_node
from udv_supervisor.recorder_node import wait_after_wake


def _queue_and_wake(tmp_path, sent: dict[str, int], rec=None):
    """A recorder and a publisher in this process: ``sent[k]`` messages on topic ``k``, all in
    the recorder's reader history, then spun to the first wake-up that records one of them.
    Returns the recorder (``rec``, else a new one), the publishing node and the executor."""
    rec = rec or recorder_node.RecorderNode()
    pub_node = rclpy.create_node("udv_test_publisher")
    pubs = {k: pub_node.create_publisher(topic(k).msg_class, topic(k).name, topic(k).pub_qos) for k in sent}
    ex = SingleThreadedExecutor()
    ex.add_node(rec)
    ready = topic("recorder_ready").name
    for _ in range(200):  # the recorder's own ready message (its first timer tick) recorded first
        ex.spin_once(timeout_sec=0.01)
        if rec.counts[ready]:
            break
    assert rec.counts[ready] == 1
    for k, p in pubs.items():
        for _ in range(200):  # the recorder's reader matched (discovery in this process)
            if p.get_subscription_count() > 0:
                break
            ex.spin_once(timeout_sec=0.01)
        assert p.get_subscription_count() > 0, k
    for k, n in sent.items():
        for i in range(n):
            msg = topic(k).msg_class()
            if k == "slider":
                msg.name, msg.position = ["slider_x", "slider_y"], [0.001 * i, 0.0]
            else:
                msg.data = [1.0, 0.0, float(i)]
            pubs[k].publish(msg)
    for k, p in pubs.items():  # every message is in the recorder's reader history
        assert p.wait_for_all_acked(Duration(seconds=10.0)), k
    # Spun until the first wake-up that records one of them (a message of another topic, the
    # recorder's /diagnostics, may be the one that wakes it).
    names = [topic(k).name for k in sent]
    for _ in range(100):
        rec.took = rec.behind = False
        ex.spin_once(timeout_sec=0.05)
        if any(rec.counts[n] for n in names):
            break
    return rec, pub_node, ex


def _close(rec, pub_node, ex) -> None:
    rec.close()
    ex.shutdown()
    rec.destroy_node()
    pub_node.destroy_node()


def test_one_wake_up_records_what_is_queued_on_every_topic(tmp_path):
    """An executor wake-up costs more than recording a message (a wait set of every
    subscription and QoS event, built each time): the callback that one message wakes takes
    what is queued on every topic, not only on its own, and nothing is lost or recorded twice."""
    sent = {"slider": 5, "cmd_drive": 7}
    rclpy.init(args=["--ros-args", "-p", f"output:={tmp_path / 'bag'}"])
    try:
        rec, pub_node, ex = _queue_and_wake(tmp_path, sent)
        assert {k: rec.counts[topic(k).name] for k in sent} == sent  # both topics, in that one wake-up
        assert rec.took and not rec.behind
        for _ in range(3):
            ex.spin_once(timeout_sec=0.05)  # nothing left that a later wake-up would record again
        assert {k: rec.counts[topic(k).name] for k in sent} == sent
        _close(rec, pub_node, ex)
    finally:
        rclpy.try_shutdown()
    with AnyReader([tmp_path / "bag"]) as r:
        for k, n in sent.items():
            conns = [c for c in r.connections if c.topic == topic(k).name]
            msgs = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conns)]
            assert len(msgs) == n, k
            if k == "cmd_drive":
                assert [m.data[2] for m in msgs] == [float(i) for i in range(n)]  # in order, once each


def test_a_wake_up_that_leaves_messages_queued_marks_the_recorder_behind(tmp_path, monkeypatch):
    """At most TAKE_BATCH a topic per wake-up; a topic that gave that many may hold more, so
    the recorder does not wait ``batch_s`` before the next wake-up, which takes the rest."""
    monkeypatch.setattr(recorder_node, "TAKE_BATCH", 3)
    rclpy.init(args=["--ros-args", "-p", f"output:={tmp_path / 'bag'}"])
    try:
        rec, pub_node, ex = _queue_and_wake(tmp_path, {"slider": 5})
        name = topic("slider").name
        # a batch of 3, and the message that woke the callback when it was the slider's
        assert rec.counts[name] in (3, 4) and rec.took and rec.behind
        assert wait_after_wake(rec.took, rec.behind, 0.005) == 0.0
        for _ in range(100):
            rec.took = rec.behind = False
            ex.spin_once(timeout_sec=0.05)
            if rec.counts[name] == 5:
                break
        assert rec.counts[name] == 5 and rec.took and not rec.behind  # the rest, fewer than a batch
        assert wait_after_wake(rec.took, rec.behind, 0.005) == 0.005
        _close(rec, pub_node, ex)
    finally:
        rclpy.try_shutdown()


def test_the_recorder_waits_only_after_a_wake_up_that_emptied_the_queues():
    assert wait_after_wake(took=True, behind=False, batch_s=0.005) == 0.005
    assert wait_after_wake(took=False, behind=False, batch_s=0.005) == 0.0  # a timer's wake-up
    assert wait_after_wake(took=True, behind=True, batch_s=0.005) == 0.0
    assert wait_after_wake(took=True, behind=False, batch_s=0.0) == 0.0



class _Log:
    """A logger that keeps the recorder's errors."""

    def __init__(self, logger) -> None:
        self.errors: list[str] = []
        self.warning, self.info = logger.warning, logger.info

    def error(self, msg: str, **_kw) -> None:
        self.errors.append(msg)


def test_a_fault_in_the_recording_is_logged_and_the_other_topics_are_recorded(tmp_path):
    """A message that raises in the recording is lost: the recorder says so (until session 27
    it passed silently, and one raising in the callback's own call stopped the executor) and
    records the other topics' queues and the rest of its own on the next wake-up."""
    rclpy.init(args=["--ros-args", "-p", f"output:={tmp_path / 'bag'}"])
    try:
        rec = recorder_node.RecorderNode()
        log = _Log(rec.get_logger())
        rec.get_logger = lambda: log
        record, bad, faults = rec._record, topic("cmd_drive").name, []

        def failing(t, raw, info):
            if t.name == bad and not faults:  # its first message, whichever call takes it
                faults.append(raw)
                raise ValueError("injected")
            record(t, raw, info)

        rec._record = failing
        rec, pub_node, ex = _queue_and_wake(tmp_path, {"slider": 5, "cmd_drive": 7}, rec)
        for _ in range(100):
            if rec.counts[bad] == 6:
                break
            ex.spin_once(timeout_sec=0.05)
        assert rec.counts[topic("slider").name] == 5 and rec.counts[bad] == 6  # one of 7 lost, and said
        assert len(faults) == 1 and len(log.errors) == 1 and "injected" in log.errors[0] and bad in log.errors[0]
        _close(rec, pub_node, ex)
    finally:
        rclpy.try_shutdown()
