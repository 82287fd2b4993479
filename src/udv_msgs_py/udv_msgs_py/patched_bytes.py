"""Messages serialized once and patched each step: the slider commands that the supervisor
and both controllers publish, the scenario driver's command, the controllers' telemetry
(state arrays, ZMP points) and the sim bridge's ground truth (odometry).

Building a message (``convert.slider_cmd_to_msg`` 4.5 µs, a labelled ``convert.float_array``
more) and rclpy's typed publish, which converts and serializes it (8 µs and up), lie on the
lockstep's critical path: a controller's callback publishes its request and then its
telemetry, and the supervisor in the same process (``--compose``) gets the request only when
that callback returns. Each writer here serializes its message once (cut to the message with
:func:`udv_msgs_py.cdr.trimmed`) and writes each step's values at the offsets
:mod:`udv_msgs_py.cdr` finds; a publish of bytes skips the conversion. Tests hold the bytes
to decode, by rclpy and by rosbags, to the message ``convert`` builds.
"""

from __future__ import annotations

import math
import struct
from typing import Sequence

from rclpy.serialization import serialize_message

from udv_model.signals import HOLD, DriveCommand, SliderCommand
from udv_msgs_py import cdr, convert

_NS = 1_000_000_000


def _serialized(msg, type_name: str) -> bytearray:
    return bytearray(cdr.trimmed(type_name, serialize_message(msg)))


def _order(data: bytes) -> str:
    return "<" if data[1] == 1 else ">"


class FloatArrayBytes:
    """``FloatArrayBytes(template)(values)``: ``template`` (a ``std_msgs/Float64MultiArray``)
    with its ``data`` replaced by ``values``, serialized. The layout (labels, sizes) stays the
    template's, so ``values`` must have as many entries as its ``data``."""

    def __init__(self, template) -> None:
        data = _serialized(template, "std_msgs/msg/Float64MultiArray")
        self._buf = data
        self._at, self.n = cdr.float64_multi_array_data(data)
        self._pack = struct.Struct(f"{_order(data)}{self.n}d").pack_into

    def __call__(self, values: Sequence[float]) -> bytes:
        if len(values) != self.n:
            raise ValueError(f"{len(values)} values for an array of {self.n}")
        self._pack(self._buf, self._at, *values)
        return bytes(self._buf)


class SliderCmdBytes(FloatArrayBytes):
    """``SliderCmdBytes()(command)``: the serialized ``convert.slider_cmd_to_msg(command)``."""

    def __init__(self) -> None:
        super().__init__(convert.slider_cmd_to_msg(HOLD))
        assert self.n == 2, self.n

    def __call__(self, command: SliderCommand) -> bytes:  # type: ignore[override]
        return super().__call__(command.voltage)


class DriveCmdBytes(FloatArrayBytes):
    """``DriveCmdBytes()(command)``: the serialized ``convert.drive_cmd_to_msg(command)``."""

    def __init__(self) -> None:
        super().__init__(convert.drive_cmd_to_msg(DriveCommand(0.0, 0.0, False)))

    def __call__(self, c: DriveCommand) -> bytes:  # type: ignore[override]
        return super().__call__(convert.drive_cmd_values(c))


class TelemetryBytes(FloatArrayBytes):
    """``TelemetryBytes(labels)(values)``: the serialized ``convert.float_array(values, labels)``."""

    def __init__(self, labels: Sequence[str]) -> None:
        super().__init__(convert.float_array([0.0] * len(labels), labels))


class PointBytes:
    """``PointBytes(frame)(ns, xy)``: the serialized ``convert.zmp_to_msg(ns, xy, frame)``
    (``geometry_msgs/PointStamped``, z = 0)."""

    def __init__(self, frame: str = "odom") -> None:
        data = _serialized(convert.zmp_to_msg(0, (0.0, 0.0), frame), "geometry_msgs/msg/PointStamped")
        self._buf = data
        self._at = cdr.point_stamped_offset(data)
        e = _order(data)
        self._stamp = struct.Struct(e + "iI").pack_into
        self._xy = struct.Struct(e + "2d").pack_into

    def __call__(self, ns: int, xy: Sequence[float]) -> bytes:
        self._stamp(self._buf, 4, *divmod(int(ns), _NS))
        self._xy(self._buf, self._at, float(xy[0]), float(xy[1]))
        return bytes(self._buf)


class OdometryBytes:
    """``OdometryBytes()(ns, state)``: the serialized ``convert.odometry_to_msg(ns, state)``.

    The sim bridge publishes its ground truth every ``ground_truth_decimation`` steps. Built as
    an rclpy message (two 36-element covariances) and published typed, it made every tenth
    real-time tick at 1 kHz take over 400 µs, against 280 µs for the others: one step in ten
    answered later, where the 99th percentile of the sensor-to-command latency is one in a
    hundred."""

    def __init__(self, frame: str = "odom", child: str = "base_link") -> None:
        data = _serialized(convert.odometry_to_msg(0, (0.0,) * 6, frame, child), "nav_msgs/msg/Odometry")
        self._buf = data
        self._pose_at, self._twist_at = cdr.odometry_offsets(data)
        e = _order(data)
        self._stamp = struct.Struct(e + "iI").pack_into
        self._two = struct.Struct(e + "2d").pack_into
        self._one = struct.Struct(e + "d").pack_into

    def __call__(self, ns: int, state: Sequence[float]) -> bytes:
        ux, vy, r, psi, x, y = (float(v) for v in state)
        buf, p, t = self._buf, self._pose_at, self._twist_at
        self._stamp(buf, 4, *divmod(int(ns), _NS))
        self._two(buf, p, x, y)  # pose.position x, y (z stays 0)
        self._two(buf, p + 40, math.sin(psi / 2), math.cos(psi / 2))  # orientation z, w (after x, y, z; x, y)
        self._two(buf, t, ux, vy)  # twist.linear x, y
        self._one(buf, t + 40, r)  # twist.angular.z (after linear x, y, z; angular x, y)
        return bytes(buf)
