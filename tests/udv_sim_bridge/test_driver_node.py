"""The scenario driver in real time: its scenario clock starts at the first sensor step."""

import time

import rclpy
from rclpy.executors import SingleThreadedExecutor

from udv_model.signals import SliderReading
from udv_msgs_py import convert
from udv_msgs_py.topics import topic


def test_real_time_driver_starts_its_clock_at_the_first_sensor_step_and_reads_it_raw():
    """Before the first slider message the driver plays t = 0; the message starts its scenario
    clock. Its reader takes the messages raw: a typed one converted every sensor message of a
    real-time run into a JointState for nothing but the first (19 % of a core at 1 kHz)."""
    from udv_sim_bridge.driver_node import DriverNode

    rclpy.init(args=["--ros-args", "-p", "realtime:=true", "-p", "rate_hz:=50.0"])
    try:
        driver = DriverNode()
        other = rclpy.create_node("udv_test_sensor")
        t = topic("slider")
        pub = other.create_publisher(t.msg_class, t.name, t.pub_qos)
        ex = SingleThreadedExecutor()
        ex.add_node(driver)
        ex.add_node(other)
        assert driver.first_step_sub.raw is True
        t_end = time.monotonic() + 0.3
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.02)
        assert driver.t0 is None and driver.count > 0  # publishing t = 0 meanwhile
        t_end = time.monotonic() + 10.0
        while driver.t0 is None and time.monotonic() < t_end:
            pub.publish(convert.slider_to_msg(1_000_000, SliderReading(0.001, (0.0, 0.0), (0.0, 0.0)), (1.0, 0.0)))
            ex.spin_once(timeout_sec=0.05)
        assert driver.t0 is not None and driver.t0 <= time.monotonic()
        ex.shutdown()
        driver.destroy_node()
        other.destroy_node()
    finally:
        rclpy.try_shutdown()
