"""SliderCmdBytes: the patched serialization is slider_cmd_to_msg's message, for rclpy and rosbags."""

from __future__ import annotations

import math
import random

from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_typestore

from udv_model.signals import SliderCommand
from udv_msgs_py import cdr, convert
from udv_msgs_py.command_bytes import SliderCmdBytes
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
