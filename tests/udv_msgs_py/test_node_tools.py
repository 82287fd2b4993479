"""StepSync groups a step's messages whatever order they arrive in."""

import pytest

from udv_msgs_py.node_tools import StepSync


def test_step_sync_completes_only_full_steps_in_any_order():
    done = []
    s = StepSync(("a", "b", "c"), lambda ns, parts: done.append((ns, dict(parts))))
    s.add("b", 10, 1)
    s.add("a", 20, 2)  # a newer step starts before step 10 completes
    s.add("c", 10, 3)
    s.add("a", 10, 4)
    assert done == [(10, {"b": 1, "c": 3, "a": 4})]
    s.add("c", 20, 5)
    s.add("b", 20, 6)
    assert done[-1] == (20, {"a": 2, "c": 5, "b": 6})


def test_step_sync_drops_stale_partial_steps_and_late_parts():
    done = []
    s = StepSync(("a", "b"), lambda ns, parts: done.append(ns))
    s.add("a", 10, 0)  # step 10 never completes
    s.add("a", 20, 0)
    s.add("b", 20, 0)
    assert done == [20] and s.dropped == 1
    s.add("b", 10, 0)  # too late: step 10 was dropped
    assert done == [20] and s.late == 1


class _FakePub:
    """A publisher whose writer side matches its readers after ``match_after`` polls."""

    topic_name = "/udv/cmd_drive"

    def __init__(self, match_after: int | None) -> None:
        self.polls = 0
        self.match_after = match_after
        self.sent: list = []
        self.matched_when_sent: list[int] = []

    def get_subscription_count(self) -> int:
        self.polls += 1
        return 2 if self.match_after is not None and self.polls > self.match_after else 1

    def publish(self, msg) -> None:
        self.sent.append(msg)
        self.matched_when_sent.append(self.get_subscription_count())


class _FakeNode:
    def __init__(self) -> None:
        self.warnings: list[str] = []

    listed = ("udv_sim_bridge", "udv_recorder")  # readers known to the graph

    def get_subscriptions_info_by_topic(self, name):
        from types import SimpleNamespace

        return [SimpleNamespace(node_name=n) for n in self.listed]

    def get_logger(self):
        node = self

        class _L:
            def warning(self, m):
                node.warnings.append(m)
        return _L()


def test_first_publish_waits_until_every_known_reader_has_matched():
    from udv_msgs_py.node_tools import hold_first_publish, readers_unmatched

    node, pub = _FakeNode(), _FakePub(match_after=20)
    assert readers_unmatched(node, pub) == 1
    hold_first_publish(node, pub)
    pub.publish("step 0")
    assert pub.sent == ["step 0"] and pub.matched_when_sent == [2]  # held until the recorder matched
    assert pub.polls > 20 and not node.warnings
    polls = pub.polls
    pub.publish("step 1")  # from the second message on: no polling before the send
    assert pub.sent == ["step 0", "step 1"] and pub.polls == polls + 1


def test_first_publish_goes_out_after_the_timeout_with_a_warning():
    from udv_msgs_py.node_tools import hold_first_publish

    node, pub = _FakeNode(), _FakePub(match_after=None)  # e.g. a reader with an incompatible QoS
    hold_first_publish(node, pub, timeout_s=0.02)
    pub.publish("step 0")
    assert pub.sent == ["step 0"]
    assert len(node.warnings) == 1 and "/udv/cmd_drive" in node.warnings[0] and "1 known reader" in node.warnings[0]


def test_first_publish_waits_for_a_named_reader_the_graph_does_not_list_yet():
    """The writer's side may not know the recorder at all yet (no reader listed, none matched):
    with ``readers`` it waits until the graph lists the recorder's reader and it is matched."""
    from udv_msgs_py.node_tools import hold_first_publish

    node, pub = _FakeNode(), _FakePub(match_after=0)
    node.listed = ("udv_sim_bridge",)  # the recorder not discovered yet: nothing looks unmatched
    polls = {"n": 0}
    real = node.get_subscriptions_info_by_topic

    def listing(name):
        polls["n"] += 1
        if polls["n"] > 30:
            node.listed = ("udv_sim_bridge", "udv_recorder")
        return real(name)

    node.get_subscriptions_info_by_topic = listing
    hold_first_publish(node, pub, readers="udv_recorder")
    pub.publish("step 0")
    assert polls["n"] > 30 and pub.sent == ["step 0"] and not node.warnings
    node2, pub2 = _FakeNode(), _FakePub(match_after=0)
    node2.listed = ("udv_sim_bridge",)
    hold_first_publish(node2, pub2, timeout_s=0.02, readers="udv_recorder")
    pub2.publish("step 0")
    assert pub2.sent == ["step 0"] and "no reader of udv_recorder known" in node2.warnings[0]


def test_spin_under_the_events_executor_fires_timers_raises_and_ends_at_shutdown():
    """``spin`` drives the EventsExecutor through ``spin_until_future_complete`` on a future
    that never completes (many events per call): timers on both clocks still fire, a
    callback's exception ends the spin as ``spin_once`` did (a node's ``Finished``), and a
    context shutdown ends it (``run_nodes`` takes ``ExternalShutdownException`` as a clean stop)."""
    import threading
    import time

    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.executors import ExternalShutdownException

    from udv_msgs_py.node_tools import spin

    class Stop(Exception):
        pass

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("udv_test_spin", context=ctx)
        from rclpy.experimental import EventsExecutor

        ex = EventsExecutor(context=ctx)  # what make_executor() builds, on this test's own context
        ex.add_node(node)
        ticks = {"ros": 0, "steady": 0}

        def ros_tick() -> None:
            ticks["ros"] += 1

        def steady_tick() -> None:
            ticks["steady"] += 1
            if ticks["steady"] == 20:
                raise Stop()

        node.create_timer(0.005, ros_tick)
        node.create_timer(0.005, steady_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        t0 = time.monotonic()
        try:
            spin(ex)
            raise AssertionError("spin returned without the callback's exception")
        except Stop:
            pass
        assert ticks["steady"] == 20 and ticks["ros"] >= 10
        assert time.monotonic() - t0 < 5.0
        threading.Timer(0.3, lambda: rclpy.try_shutdown(context=ctx)).start()
        t0 = time.monotonic()
        try:
            spin(ex)  # ends once the context is shut down, as SingleThreadedExecutor.spin() does
        except ExternalShutdownException:
            pass
        assert time.monotonic() - t0 < 2.0
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize("kind", ["events", "single"])
def test_finish_ends_the_spin_with_nothing_raised(kind):
    """A node's run ends by :func:`finish` from a callback: ``spin`` returns normally under
    either executor, so no exception passes through the executor (the EventsExecutor logs
    one at FATAL with its traceback: every run's end read as a crash). Callbacks due in the
    same pass may still run; the spin then ends."""
    import time

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from udv_msgs_py.node_tools import finish, spin

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("udv_test_finish", context=ctx)
        if kind == "events":
            from rclpy.experimental import EventsExecutor

            ex = EventsExecutor(context=ctx)
        else:
            ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ticks = []

        def tick() -> None:
            ticks.append(time.monotonic())
            if len(ticks) == 5:
                finish()

        node.create_timer(0.01, tick)
        t0 = time.monotonic()
        spin(ex)  # returns: nothing raised
        assert 5 <= len(ticks) <= 6
        assert time.monotonic() - t0 < 5.0
        assert rclpy.ok(context=ctx)  # the context is left to run_nodes' clean shutdown
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_finish_outside_a_spin_raises_finished():
    """Before a spin has started (a node built with nothing left to run), there is no spin to
    end: ``finish`` raises :class:`Finished`, which ``run_nodes`` takes as a clean exit."""
    from udv_msgs_py.node_tools import Finished, finish

    with pytest.raises(Finished):
        finish()


def _busy_node(kind: str, build_s: float = 0.0, *extra: str, env: dict | None = None):
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = {**os.environ, "UDV_EXECUTOR": kind, "PYTHONUNBUFFERED": "1", **(env or {})}
    return subprocess.Popen([sys.executable, str(Path(__file__).with_name("busy_node.py")), str(build_s), *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def _wait_for_line(proc, text: str, timeout_s: float = 30.0) -> list[str]:
    import select
    import time

    lines: list[str] = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        ready, _, _ = select.select([proc.stdout], [], [], 0.2)
        if ready:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if text in line:
                return lines
    raise AssertionError(f"no {text!r} from the node: {''.join(lines)}")


@pytest.mark.parametrize("kind, sig", [("events", "SIGINT"), ("single", "SIGINT"), ("events", "SIGTERM")])
def test_a_stop_signal_in_the_middle_of_a_callback_ends_the_process_cleanly(kind, sig):
    """SIGINT or SIGTERM while a callback runs: the callback completes, the spin ends, the
    node is closed while the context is still valid, and the process exits with 0, with no
    FATAL and no traceback. Under rclpy's own handler the context was shut down at once:
    the running callback's publish failed ("publisher's context is invalid") and the
    EventsExecutor logged it at FATAL with a traceback, and ``close()`` found the context gone."""
    import signal

    proc = _busy_node(kind)
    try:
        out = _wait_for_line(proc, "spinning")
        import time

        time.sleep(0.3)
        proc.send_signal(getattr(signal, sig))
        rest, _ = proc.communicate(timeout=20)
        out = "".join(out) + rest
        assert proc.returncode == 0, out
        assert "FATAL" not in out and "Traceback" not in out and "Error occurred" not in out, out
        assert "context valid: True" in out, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_a_stop_signal_while_the_nodes_are_built_stops_the_process_at_once():
    """A signal before the spin (a node still in its constructor) has no spin to end: it
    stops the process there, as before, instead of waiting for the nodes to be built."""
    import signal
    import time

    proc = _busy_node("events", build_s=20.0)
    try:
        _wait_for_line(proc, "building")
        time.sleep(0.3)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=15)
        assert time.monotonic() - t0 < 10.0, out
        assert proc.returncode == 0 and "spinning" not in out and "Traceback" not in out, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_a_node_whose_teardown_hangs_says_where_and_exits():
    """After the stop, a teardown that never ends (here the node's own ``close``; once in CI,
    somewhere in a controller's) is bounded by the stop watchdog: every thread's stack goes to
    the log, naming where it hung, and the process exits with 1, not at the launcher's kill
    35 s later with nothing said."""
    import signal
    import time

    proc = _busy_node("events", 0.0, "hang", env={"UDV_STOP_HANG_S": "2"})
    try:
        _wait_for_line(proc, "spinning")
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        out, _ = proc.communicate(timeout=30)
        assert proc.returncode == 1, out
        assert time.monotonic() - t0 < 15.0, out
        assert "Timeout" in out and "in close" in out, out
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


class _GraphNode:
    """The graph calls PublisherWatch makes, on a list of (node name, gid) writers."""

    def __init__(self) -> None:
        self.writers: list[tuple[str, int]] = [("udv_steering_ctrl", 1)]
        self.lists = 0
        self.resolved: list[str] = []

    def resolve_topic_name(self, name):
        return "/remapped" + name

    def count_publishers(self, name):
        self.resolved.append(name)
        return len(self.writers)

    def get_publishers_info_by_topic(self, name):
        from types import SimpleNamespace

        self.lists += 1
        return [SimpleNamespace(node_name=n, gid=g) for n, g in self.writers]


def test_publisher_watch_lists_again_only_when_the_writers_may_have_changed():
    from udv_msgs_py.node_tools import UNKNOWN_NODE, PublisherWatch

    node = _GraphNode()
    w = PublisherWatch(node, "/udv/steering_cmd", full_every_s=1.0)
    first = w.get(0.0)
    assert [i.gid for i in first] == [1] and node.lists == 1
    for t in (0.1, 0.2, 0.9):  # nothing changed: the same list, no graph query
        assert w.get(t) is first
    assert node.lists == 1 and node.resolved[-1] == "/remapped/udv/steering_cmd"
    node.writers.append(("rogue", 2))  # a second writer: the count tells
    assert [i.node_name for i in w.get(0.95)] == ["udv_steering_ctrl", "rogue"] and node.lists == 2
    node.writers = [("udv_steering_ctrl", 3)]  # one replaced by another of the same number...
    node.writers.append(("rogue", 2))
    assert [i.gid for i in w.get(1.5)] == [1, 2]  # ...is not seen before full_every_s
    assert [i.gid for i in w.get(1.96)] == [3, 2] and node.lists == 3
    node.writers = [(UNKNOWN_NODE, 4)]  # not known yet: listed at every look until it is
    w.get(2.0)
    w.get(2.1)
    assert node.lists == 5
    node.writers = [("udv_steering_ctrl", 4)]
    w.get(2.2)
    w.get(2.3)
    assert node.lists == 6 and w.queries == 6


def test_publisher_watch_can_tell_a_change_by_the_readers_matched_writers():
    """``count`` (a subscription's matched writers) replaces the graph's count, which walks the
    whole graph cache: the graph is then only listed, never counted."""
    from udv_msgs_py.node_tools import PublisherWatch

    node = _GraphNode()
    matched = [1]
    w = PublisherWatch(node, "/udv/steering_cmd", full_every_s=1.0, count=lambda: matched[0])
    first = w.get(0.0)
    assert w.get(0.5) is first and node.lists == 1
    node.writers.append(("rogue", 2))
    assert w.get(0.6) is first  # listed by the graph, not matched yet: seen at the next list...
    matched[0] = 2
    assert [i.gid for i in w.get(0.7)] == [1, 2] and node.lists == 2  # ...or once matched
    matched[0] = 1  # the graph still lists two: listed at every look while the numbers differ
    w.get(0.8)
    w.get(0.9)
    assert node.lists == 4 and node.resolved == []


def test_publisher_watch_lists_again_after_a_matched_event():
    """A writer that replaced another between two looks leaves the count as it was; the caller's
    reader's matched event (``changed``) makes the next look list the writers again, once."""
    from udv_msgs_py.node_tools import PublisherWatch

    node = _GraphNode()
    w = PublisherWatch(node, "/udv/steering_cmd", full_every_s=1.0, count=lambda: 1)
    assert [i.gid for i in w.get(0.0)] == [1]
    node.writers = [("rogue", 2)]  # the controller's writer gone, a rogue's come: still one
    assert [i.gid for i in w.get(0.1)] == [1] and node.lists == 1
    w.changed(object())  # the matched status is passed, and not needed
    assert [i.gid for i in w.get(0.2)] == [2] and node.lists == 2
    w.get(0.3)
    assert node.lists == 2


def test_callback_times_wraps_every_callback_and_keeps_what_it_returns_and_raises(tmp_path):
    import json
    from types import SimpleNamespace

    from udv_msgs_py.node_tools import CallbackTimes, hold_first_publish

    calls = []

    def boom():
        raise RuntimeError("x")

    sub = SimpleNamespace(topic_name="/udv/imu", callback=lambda data: calls.append(data) or 7)
    timer = SimpleNamespace(timer_period_ns=1_000_000, callback=boom)
    pub = _FakePub(match_after=None)
    held = _FakePub(match_after=0)  # behind hold_first_publish: its publishes after the hold are timed
    hold_first_publish(_FakeNode(), held)
    node = SimpleNamespace(subscriptions=[sub], timers=[timer], publishers=[pub, held], get_name=lambda: "n")
    times = CallbackTimes()
    assert times.wrap([node]) == 4
    assert sub.callback(b"abc") == 7 and calls == [b"abc"]
    with pytest.raises(RuntimeError):
        timer.callback()
    pub.publish("m")
    for k in range(3):
        held.publish(k)
    assert pub.sent == ["m"] and held.sent == [0, 1, 2]
    assert [r[2] for r in times.records] == ["n:/udv/imu", "n:timer1000", "n:publish:/udv/cmd_drive"] + \
        ["n:publish:/udv/cmd_drive"] * 3
    assert all(d >= 0.0 for _t, d, _n in times.records)
    times.write(str(tmp_path / "t.json"))
    assert len(json.loads((tmp_path / "t.json").read_text())) == 6


def test_callback_times_from_the_environment(tmp_path, monkeypatch):
    from types import SimpleNamespace

    from udv_msgs_py.node_tools import CallbackTimes

    node = SimpleNamespace(subscriptions=[], timers=[], publishers=[_FakePub(None)], get_name=lambda: "n")
    monkeypatch.delenv("UDV_CALLBACK_TIMES", raising=False)
    assert CallbackTimes.from_env([node], "a+b") is None
    monkeypatch.setenv("UDV_CALLBACK_TIMES", str(tmp_path / "new"))
    times = CallbackTimes.from_env([node], "a+b")
    assert times.path == str(tmp_path / "new" / "a+b.callbacks.json") and (tmp_path / "new").is_dir()
    node.publishers[0].publish("x")
    assert [r[2] for r in times.records] == ["n:publish:/udv/cmd_drive"]
    times.write()
    assert (tmp_path / "new" / "a+b.callbacks.json").exists()


def test_diagnostics_reach_a_typed_reader_with_every_value():
    """Diagnostics.publish writes the array as bytes: a typed reader gets the status, its level,
    the node's values, the step timing and the rejection counts; the stamp is the node's clock."""
    import time

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor

    from udv_msgs_py.node_tools import Diagnostics
    from udv_msgs_py.topics import topic

    rclpy.init()
    try:
        node = rclpy.create_node("udv_test_diagnostics")
        got: list = []
        t = topic("diagnostics")
        node.create_subscription(DiagnosticArray, t.name, got.append, t.qos_profile)
        diag = Diagnostics(node, "udv_test_diag", hardware_id="hw1")
        diag.timing(0.001, realtime=False)
        diag.values.update({"mode": "Q1", "unicode": "ΔK 0.0024"})
        diag.reject("imu", "stamp went backwards")  # publishes a WARN
        before = node.get_clock().now().nanoseconds
        diag.publish(DiagnosticStatus.ERROR, "sliders held")
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        end = time.monotonic() + 10.0
        while len(got) < 2 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        assert len(got) == 2
        warn, err = got[0].status[0], got[1].status[0]
        assert (warn.level, warn.message) == (DiagnosticStatus.WARN, "rejected imu: stamp went backwards")
        assert (err.name, err.hardware_id, err.level, err.message) == ("udv_test_diag", "hw1", DiagnosticStatus.ERROR,
                                                                        "sliders held")
        kv = {v.key: v.value for v in err.values}
        assert kv["mode"] == "Q1" and kv["unicode"] == "ΔK 0.0024"
        assert kv["rejected_total"] == "1" and kv["rejected.imu"] == "1"
        assert kv["last_rejection"] == "imu: stamp went backwards"
        assert set(diag.step_timing.values()) <= set(kv)
        stamp = got[1].header.stamp.sec * 1_000_000_000 + got[1].header.stamp.nanosec
        assert before <= stamp <= node.get_clock().now().nanoseconds
        ex.remove_node(node)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_a_caught_exit_leaves_no_watchdog_running():
    """``exit_process`` in a process that goes on (a test of a node's ``main`` catches its
    ``SystemExit``) arms nothing: the watchdog waits for the interpreter's exit. Armed at once,
    it killed the test session 20 s later, in the middle of another test."""
    import subprocess
    import sys

    code = ("import sys, time\nfrom udv_msgs_py import node_tools\nnode_tools.STOP_HANG_S = 0.5\n"
            "try:\n    node_tools.exit_process(0)\nexcept SystemExit:\n    pass\n"
            "time.sleep(1.5)\nprint('still here', flush=True)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "still here" in out.stdout, out.stdout + out.stderr


def test_profiled_writes_a_profile_only_when_asked(tmp_path, monkeypatch):
    """UDV_PROFILE_DIR (README, *Performance*): the call's stats in DIR/NAME.prof, also when it
    raises; without it the call runs as it is and nothing is written."""
    import pstats

    from udv_msgs_py.node_tools import profiled

    def work(n):
        return sum(range(n))

    monkeypatch.delenv("UDV_PROFILE_DIR", raising=False)
    assert profiled("p", work, 10) == 45 and not list(tmp_path.iterdir())
    monkeypatch.setenv("UDV_PROFILE_DIR", str(tmp_path / "prof"))
    assert profiled("udv_a+udv_b", work, 1000) == 499500
    stats = pstats.Stats(str(tmp_path / "prof" / "udv_a+udv_b.prof"))
    assert any(fn[2] == "work" for fn in stats.stats)

    def fails():
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError, match="stop"):
        profiled("udv_recorder", fails)
    assert (tmp_path / "prof" / "udv_recorder.prof").stat().st_size > 0


def test_handle_each_counts_what_it_took_and_hands_a_fault_on():
    """A fault ends the batch (the rest stays for the next call) and goes to ``on_error``."""
    from udv_msgs_py.node_tools import handle_each

    items = iter([(b"a", {}), (b"b", {}), (b"c", {}), (b"d", {})])
    got, errors = [], []

    def handle(raw, _info):
        if raw == b"b":
            raise ValueError("bad")
        got.append(raw)

    assert handle_each(items, handle, errors.append) == 2  # a, and b on which it failed
    assert got == [b"a"] and [str(e) for e in errors] == ["bad"]
    assert handle_each(items, handle, errors.append) == 2 and got == [b"a", b"c", b"d"]  # the rest
    assert len(errors) == 1

    def failing_take():
        yield b"x", {}
        raise RuntimeError("InvalidHandle")

    assert handle_each(failing_take(), handle, errors.append) == 1 and str(errors[-1]) == "InvalidHandle"
