"""The sim bridge node in-process (no executor spin of its own): what it stamps in real time."""

import time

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
