"""The sim bridge's refilled step messages equal what the ``convert`` functions build."""

from __future__ import annotations

import functools
import random

import numpy as np
import pytest

from udv_model.signals import DriveStatus, ImuReading, SliderReading, SteeringReading, WheelReading
from udv_msgs_py import convert
from udv_sim_bridge.node import STEP_KEYS
from udv_sim_bridge.step_messages import KEYS, StepMessages


def _reading(rng: random.Random, k: int) -> dict:
    u = lambda: rng.uniform(-3.0, 3.0)  # noqa: E731
    t = k * 1e-3
    return {"imu": ImuReading(t, u(), u(), u(), u(), u(), 9.81 + u()),
            "wheels": WheelReading(t, tuple(u() for _ in range(4)), tuple(50 + u() for _ in range(4))),
            "steering": SteeringReading(t, u() * 0.1),
            "slider": SliderReading(t, (u() * 0.1, u() * 0.1), (u(), u())),
            "applied": (u() * 8, u() * 8),
            "drive": DriveStatus(t, rng.random() < 0.7, rng.random() < 0.2, stopping=rng.random() < 0.2),
            # the plant hands arrays (HumanoidObservation) for the legs and the cells
            "legs_p": np.array([u() for _ in convert.LEG_JOINT_NAMES]),
            "legs_v": np.array([u() for _ in convert.LEG_JOINT_NAMES]),
            "cells": np.array([200 + 10 * u() for _ in convert.CELL_NAMES]),
            "walking": rng.random() < 0.5, "plan_ns": rng.randrange(10**10)}


def test_the_keys_are_the_bridge_step():
    assert KEYS == STEP_KEYS


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_refilled_message_equals_the_one_convert_builds_step_after_step(seed):
    rng = random.Random(seed)
    sm = StepMessages()
    first = None
    for k in range(40):
        ns = k * 1_000_000 + (999_999_999 if k == 7 else 0) + (3 * 10**9 if k > 20 else 0)
        r = _reading(rng, k)
        got = sm.fill(ns, r["imu"], r["wheels"], r["steering"], r["slider"], r["applied"], r["drive"],
                      r["legs_p"], r["legs_v"], r["cells"], r["walking"], r["plan_ns"])
        want = [convert.imu_to_msg(ns, r["imu"]), convert.wheels_to_msg(ns, r["wheels"]),
                convert.steering_to_msg(ns, r["steering"]), convert.slider_to_msg(ns, r["slider"], r["applied"]),
                convert.drive_status_to_msg(ns, r["drive"]), convert.legs_to_msg(ns, r["legs_p"], r["legs_v"]),
                convert.load_cells_to_msg(ns, r["cells"]), convert.gait_clock_to_msg(ns, r["walking"], r["plan_ns"])]
        for key, g, w in zip(KEYS, got, want):
            assert g == w, f"step {k}: {key}\n{g}\n!=\n{w}"
        assert sm.clock_at(ns) == convert.clock_msg(ns)
        if first is None:
            first = got
        assert all(g is f for g, f in zip(got, first)), "the same message objects, refilled"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_patched_serialization_decodes_to_the_filled_message(seed):
    """StepBytes's bytes, read back by rclpy, are StepMessages's messages, step after step
    (the drive's and the gait clock's strings change with the readings)."""
    from rclpy.serialization import deserialize_message

    from udv_msgs_py.topics import topic
    from udv_sim_bridge.step_messages import StepBytes

    rng = random.Random(seed)
    sm, sb = StepMessages(), StepBytes()
    for k in range(60):
        ns = k * 1_000_000 + (999_999_999 if k == 7 else 0) + (3 * 10**9 if k > 20 else 0)
        r = _reading(rng, k)
        args = (ns, r["imu"], r["wheels"], r["steering"], r["slider"], r["applied"], r["drive"],
                r["legs_p"], r["legs_v"], r["cells"], r["walking"], r["plan_ns"])
        for key, data, msg in zip(KEYS, sb.fill(*args), sm.fill(*args)):
            assert isinstance(data, bytes)
            assert deserialize_message(data, topic(key).msg_class) == msg, f"step {k}: {key}"
            # and by a strict reader: rosbags refuses more than 3 bytes after the message (what
            # rclpy's serialize_message can hand), and a bag keeps the published bytes
            st = _rosbags_read(data, topic(key).type_name).header.stamp
            assert (st.sec, st.nanosec) == (msg.header.stamp.sec, msg.header.stamp.nanosec), key
        assert deserialize_message(sb.clock_at(ns), topic("clock").msg_class) == sm.clock_at(ns)


@functools.cache
def _typestore():
    """rosbags' Jazzy types, built once (building them for each of the 480 messages was 9 s
    a test on a slow machine)."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _rosbags_read(data: bytes, type_name: str):
    """Decoded by rosbags, as `udv report` and the bag tools read a bag."""
    return _typestore().deserialize_cdr(data, type_name)


def test_a_reading_of_the_wrong_length_is_refused_not_sent():
    from udv_sim_bridge.step_messages import StepBytes

    r = _reading(random.Random(4), 1)
    with pytest.raises(ValueError, match="slider: 3 values where the topic has 2"):
        StepBytes().fill(1, r["imu"], r["wheels"], r["steering"], r["slider"], (1.0, 2.0, 3.0), r["drive"],
                         r["legs_p"], r["legs_v"], r["cells"], r["walking"], r["plan_ns"])
