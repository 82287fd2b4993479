"""The sim bridge node in-process (no executor spin of its own): what it stamps in real time."""

import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

from udv_msgs_py import cdr
from udv_msgs_py.topics import topic


def test_real_time_steps_are_stamped_with_the_system_clock():
    """In real time a step's stamp is ROS time, the system clock without /clock: read with
    time.time_ns (rclpy's Clock.now took 20 µs a tick), the same clock as the node's."""
    from udv_sim_bridge.node import SimBridgeNode

    rclpy.init(args=["--ros-args", "-p", "realtime:=true", "-p", "scenario:=steady-turn"])
    try:
        bridge = SimBridgeNode()
        other = rclpy.create_node("udv_test_listener")
        got = []
        t = topic("slider")
        other.create_subscription(t.msg_class, t.name, lambda data: got.append(cdr.cdr_stamp_ns(data)), t.qos_profile,
                                  raw=True)
        ex = SingleThreadedExecutor()
        ex.add_node(other)
        assert bridge._stamp_ns is time.time_ns
        bridge.timer.cancel()  # this test ticks by hand
        before = bridge.get_clock().now().nanoseconds
        end = time.monotonic() + 10.0
        while not got and time.monotonic() < end:
            bridge._realtime_tick()
            ex.spin_once(timeout_sec=0.05)
        after = bridge.get_clock().now().nanoseconds
        assert got and before <= got[0] <= after  # wall-clock ns, not the plant's sim time
        ex.shutdown()
        bridge.destroy_node()
        other.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_the_next_lockstep_step_waits_for_a_recorder_too_far_behind():
    """Back-pressure: the next step waits while the recorder's progress is more than
    ``recorder_lag_steps`` behind it; a progress report releases it, a recorder whose progress
    publisher is gone is not waited for, and a wait of ``recorder_wait_s`` ends the waiting for
    the rest of the run (the bag may then miss messages: the recorder counts them)."""
    from types import SimpleNamespace

    from udv_sim_bridge.node import SimBridgeNode

    rclpy.init(args=["--ros-args", "-p", "wait_for_recorder:=true", "-p", "scenario:=steady-turn",
                     "-p", "recorder_lag_steps:=100", "-p", "recorder_wait_s:=0.2"])
    try:
        bridge = SimBridgeNode()
        published = []
        bridge._publish_step = lambda: published.append(bridge.plant.k)
        bridge.started, bridge.last_step_msgs = True, [("never resent", b"")]  # a run under way
        bridge.step_first_wall = bridge.step_wall = time.monotonic() - 60.0  # its step long unanswered
        writers = [1]
        bridge.progress_sub = SimpleNamespace(get_publisher_count=lambda: writers[0])
        step_ns = bridge.plant.step_ns

        bridge.plant.k = 100  # exactly the lag: goes out
        bridge._next_step()
        assert published == [100] and bridge.recorder_wait_since is None
        bridge.plant.k = 101
        bridge._next_step()
        assert published == [100] and bridge.recorder_wait_since is not None and bridge.recorder_waits == 1
        bridge._check_stall()  # the stall timer: still behind, nothing resent or held
        assert published == [100] and bridge.resends == 0 and bridge.stall_holds == 0
        progress = topic("recorder_progress").msg_class()
        progress.clock.nanosec = 1 * step_ns
        bridge._on_recorder_progress(progress)  # the recorder reports step 1: released
        assert published == [100, 101] and bridge.recorder_wait_since is None
        assert bridge.recorder_waited_s > 0.0

        bridge.plant.k = 300
        writers[0] = 0  # the recorder is gone: no wait at all
        bridge._next_step()
        assert published[-1] == 300 and bridge.recorder_waits == 1

        writers[0] = 1  # frozen for good: waited for recorder_wait_s, then no more
        bridge.plant.k = 400
        bridge._next_step()
        assert published[-1] == 300 and bridge.recorder_waits == 2
        time.sleep(0.25)
        bridge._check_stall()
        assert published[-1] == 400 and bridge.recorder_given_up
        bridge.plant.k = 5000
        bridge._next_step()
        assert published[-1] == 5000 and bridge.recorder_waits == 2
        bridge.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_recorder_lag_steps_must_stay_below_the_publishers_history():
    """More lag than half the history could let a publisher drop what the recorder lacks, less
    than the recorder's reporting interval would wait for a report that never comes."""
    from udv_model.config import ParameterError
    from udv_sim_bridge.node import SimBridgeNode

    for bad in ("1001", "99"):
        rclpy.init(args=["--ros-args", "-p", f"recorder_lag_steps:={bad}"])
        try:
            with pytest.raises(ParameterError, match="recorder_lag_steps"):
                SimBridgeNode()
        finally:
            rclpy.try_shutdown()


def test_a_command_writer_that_names_no_node_stops_the_bridge_and_names_the_parameter():
    """The graph names a node /NAMESPACE/NAME: ``udv_supervisor`` (no slash) would never match and
    every command would be held for ever, so it is refused at start-up; empty is allowed."""
    from udv_model.config import ParameterError
    from udv_sim_bridge.node import SimBridgeNode

    for name, bad in (("command_writer", "udv_supervisor"), ("drive_writer", "/udv/"),
                      ("command_writer", "/udv supervisor")):
        rclpy.init(args=["--ros-args", "-p", f"{name}:={bad}"])
        try:
            with pytest.raises(ParameterError, match=f"parameter '{name}'"):
                SimBridgeNode()
        finally:
            rclpy.try_shutdown()
    for arg, good in (("''", ""), ("/robot1/udv_supervisor", "/robot1/udv_supervisor")):
        rclpy.init(args=["--ros-args", "-p", f"command_writer:={arg}"])
        try:
            node = SimBridgeNode()
            assert node.p.command_writer == good
            node.destroy_node()
        finally:
            rclpy.try_shutdown()


def test_stopped_in_real_time_the_bridge_announces_it_once_and_a_failing_last_step_does_not_break_the_stop():
    """``close`` (run_nodes calls it before destroying the node): in real time, before the
    scenario's end, one more step whose drive status says ``stopping``; a last step that fails
    is logged and the stop goes on; a finished run or a lockstep one publishes nothing more."""
    from udv_msgs_py import convert
    from udv_sim_bridge.node import SimBridgeNode

    rclpy.init(args=["--ros-args", "-p", "realtime:=true", "-p", "scenario:=steady-turn"])
    try:
        bridge = SimBridgeNode()
        bridge.timer.cancel()  # this test ticks by hand
        other = rclpy.create_node("udv_test_listener")
        got = []
        t = topic("drive_status")
        other.create_subscription(t.msg_class, t.name, lambda m: got.append(convert.drive_status_from_msg(m)),
                                  t.qos_profile)
        ex = SingleThreadedExecutor()
        ex.add_node(other)
        end = time.monotonic() + 10.0
        while not got and time.monotonic() < end:  # matched: a step arrives
            bridge._realtime_tick()
            ex.spin_once(timeout_sec=0.05)
        assert got and not got[-1].stopping
        n, steps = len(got), bridge.steps_done
        bridge.close()
        end = time.monotonic() + 5.0
        while len(got) == n and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert bridge.steps_done == steps + 1 and got[-1].stopping
        # A last step that fails: logged (no exception out of close), nothing published.
        bridge.plant.step = lambda *a: (_ for _ in ()).throw(RuntimeError("plant gone"))
        bridge.close()
        # Finished: nothing more.
        bridge.plant.step = lambda *a: pytest.fail("a finished run stepped again")
        bridge.finished = True
        bridge.close()
        ex.shutdown()
        bridge.destroy_node()
        other.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_in_lockstep_the_bridge_refuses_to_run_on_sim_time():
    """It publishes /clock: on sim time its start timer would wait for itself, and the run hung
    without a line in any log (a ``/**: use_sim_time: true`` in the user's file did it; the
    launcher now also gives it false)."""
    from udv_model.config import ParameterError
    from udv_sim_bridge.node import SimBridgeNode

    rclpy.init(args=["--ros-args", "-p", "use_sim_time:=true", "-p", "scenario:=steady-turn"])
    try:
        with pytest.raises(ParameterError, match="use_sim_time"):
            SimBridgeNode()
    finally:
        rclpy.try_shutdown()
    rclpy.init(args=["--ros-args", "-p", "use_sim_time:=true", "-p", "realtime:=true", "-p", "scenario:=steady-turn"])
    try:
        SimBridgeNode().destroy_node()  # in real time it may follow an outside /clock
    finally:
        rclpy.try_shutdown()
