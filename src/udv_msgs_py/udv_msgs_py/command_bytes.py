"""A slider command serialized once and patched each step: what the three nodes that
command the sliders publish (the supervisor's arbitrated ``voltage_cmd``, the two
controllers' requests).

Building the message (``convert.slider_cmd_to_msg``, 4.5 µs) and rclpy's typed publish,
which converts and serializes it (8 µs), lie on the lockstep's critical path, from a
step's last sensor message to the next step. :class:`SliderCmdBytes` serializes
``slider_cmd_to_msg`` once (cut to the message with :func:`udv_msgs_py.cdr.trimmed`) and
writes each command's two voltages at the offset :mod:`udv_msgs_py.cdr` finds; a publish
of bytes skips the conversion. A test holds the bytes to decode, by rclpy and by rosbags,
to ``slider_cmd_to_msg``'s message.
"""

from __future__ import annotations

import struct

from rclpy.serialization import serialize_message

from udv_model.signals import HOLD, SliderCommand
from udv_msgs_py import cdr, convert
from udv_msgs_py.topics import topic


class SliderCmdBytes:
    """``SliderCmdBytes()(command)``: the serialized ``convert.slider_cmd_to_msg(command)``."""

    def __init__(self) -> None:
        data = cdr.trimmed(topic("voltage_cmd").type_name, serialize_message(convert.slider_cmd_to_msg(HOLD)))
        self._buf = bytearray(data)
        self._at, n = cdr.float64_multi_array_data(data)
        assert n == 2, n
        self._pack = struct.Struct(("<" if data[1] == 1 else ">") + "2d").pack_into

    def __call__(self, command: SliderCommand) -> bytes:
        u_x, u_y = command.voltage
        self._pack(self._buf, self._at, u_x, u_y)
        return bytes(self._buf)
