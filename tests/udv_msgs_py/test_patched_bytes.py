"""The patched serializations are the messages convert builds, for rclpy and rosbags."""

from __future__ import annotations

import math
import random

import pytest
from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_typestore

from udv_model.signals import SliderCommand
from udv_msgs_py import cdr, convert
from udv_msgs_py.patched_bytes import DriveCmdBytes, PointBytes, SliderCmdBytes, TelemetryBytes
from udv_msgs_py.topics import topic


def test_every_command_decodes_to_the_message_convert_builds():
    t = topic("voltage_cmd")
    store = get_typestore(Stores.ROS2_JAZZY)
    write = SliderCmdBytes()
    rng = random.Random(5)
    cases = [(0.0, 0.0), (-0.0, 12.0), (-12.0, 1e-300)] + [(rng.uniform(-12, 12), rng.uniform(-12, 12))
                                                           for _ in range(200)]
    for u in cases:
        data = write(SliderCommand(u))
        want = convert.slider_cmd_to_msg(SliderCommand(u))
        got = deserialize_message(data, t.msg_class)
        assert got == want, u
        assert [math.copysign(1, v) for v in got.data] == [math.copysign(1, v) for v in u]  # -0.0 kept
        assert tuple(store.deserialize_cdr(data, t.type_name).data) == u  # a strict reader takes it
        assert cdr.float64_multi_array(data).data == u


def test_the_bytes_of_one_command_do_not_change_with_the_next():
    write = SliderCmdBytes()
    first = write(SliderCommand((1.0, 2.0)))
    write(SliderCommand((3.0, 4.0)))
    assert cdr.float64_multi_array(first).data == (1.0, 2.0)


def test_telemetry_arrays_decode_to_the_labelled_message_convert_builds():
    from udv_steering_ctrl.controller import STATE_LABELS as STEERING
    from udv_walking_ctrl.stepper import STATE_LABELS as WALKING

    t = topic("steering_state")
    store = get_typestore(Stores.ROS2_JAZZY)
    rng = random.Random(6)
    for labels in (STEERING, WALKING):
        write = TelemetryBytes(labels)
        for _ in range(50):
            values = [rng.uniform(-1e3, 1e3) for _ in labels]
            data = write(values)
            assert deserialize_message(data, t.msg_class) == convert.float_array(values, labels)
            assert list(store.deserialize_cdr(data, t.type_name).data) == values
        nan = write([math.nan] * len(labels))  # "not steady": the telemetry's NaN goes out as it is
        assert all(math.isnan(v) for v in cdr.float64_multi_array(nan).data)
        with pytest.raises(ValueError, match="values for an array of"):
            write([0.0] * (len(labels) + 1))


def test_zmp_points_decode_to_the_message_convert_builds():
    t = topic("zmp_desired")
    store = get_typestore(Stores.ROS2_JAZZY)
    for frame in ("odom", "", "a_longer_frame_name"):
        write = PointBytes(frame)
        for ns, xy in ((0, (0.0, 0.0)), (1_500_000_001, (0.1, -0.05)), (29_800_000_000, (-1e-9, 3.25))):
            data = write(ns, xy)
            assert deserialize_message(data, t.msg_class) == convert.zmp_to_msg(ns, xy, frame), (frame, ns)
            got = store.deserialize_cdr(data, t.type_name)
            assert (got.point.x, got.point.y, got.point.z) == (*xy, 0.0)
            assert cdr.cdr_stamp_ns(data) == ns


def test_drive_commands_decode_to_the_message_convert_builds():
    from udv_model.signals import DriveCommand

    t = topic("cmd_drive")
    store = get_typestore(Stores.ROS2_JAZZY)
    write = DriveCmdBytes()
    for c in (DriveCommand(0.0, 0.0, False), DriveCommand(8.33, 0.0612, True), DriveCommand(-1.5, -0.3, False)):
        data = write(c)
        assert deserialize_message(data, t.msg_class) == convert.drive_cmd_to_msg(c), c
        assert tuple(store.deserialize_cdr(data, t.type_name).data) == (c.speed, c.front_wheel_angle,
                                                                        1.0 if c.slider_enable else 0.0)


def test_ground_truth_decodes_to_the_odometry_convert_builds():
    """The sim bridge's ground truth as patched bytes: the message convert builds, for rclpy
    and for rosbags, for any state (yaw on both sides of pi, negative speeds)."""
    from udv_msgs_py.patched_bytes import OdometryBytes

    t = topic("ground_truth")
    store = get_typestore(Stores.ROS2_JAZZY)
    write = OdometryBytes()
    rng = random.Random(7)
    states = [(0.0,) * 6, (8.0, -0.3, 0.25, 3.5, 120.0, -40.0)] + [
        tuple(rng.uniform(-50, 50) for _ in range(6)) for _ in range(100)]
    for k, state in enumerate(states):
        ns = 1_000_000 * k + 7
        data = write(ns, state)
        want = convert.odometry_to_msg(ns, state)
        assert deserialize_message(data, t.msg_class) == want, state
        got = store.deserialize_cdr(data, t.type_name)
        assert (got.pose.pose.position.x, got.pose.pose.position.y) == (state[4], state[5])
        assert (got.pose.pose.orientation.z, got.pose.pose.orientation.w) == (
            math.sin(state[3] / 2), math.cos(state[3] / 2))
        assert (got.twist.twist.linear.x, got.twist.twist.linear.y, got.twist.twist.angular.z) == state[:3]
        assert got.header.frame_id == "odom" and got.child_frame_id == "base_link"
        assert cdr.cdr_stamp_ns(data) == ns
