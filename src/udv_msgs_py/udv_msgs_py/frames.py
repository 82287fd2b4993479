"""Subscribe to the lower computer's sensor topics and assemble step frames.

Both the supervisor and the steering controller need one consistent
``SensorFrame`` per control step. :class:`FrameAssembler` subscribes to the
five sensor topics of the contract, validates and converts each message, and
calls back once all five parts of a stamp are in. A part that fails
validation is kept as an error so that the step still completes: the
callback then gets ``frame=None`` and the reasons, and the node holds the
sliders for that step instead of stalling the lockstep graph.
"""

from __future__ import annotations

from typing import Callable

from rclpy.node import Node

from udv_model.signals import SensorFrame
from udv_msgs_py import convert
from udv_msgs_py.convert import BadMessage
from udv_msgs_py.node_tools import Diagnostics, StepSync
from udv_msgs_py.topics import topic

SENSOR_KEYS = ("imu", "wheels", "steering", "slider", "drive_status")
_PARSERS = {
    "imu": convert.imu_from_msg,
    "wheels": convert.wheels_from_msg,
    "steering": convert.steering_from_msg,
    "slider": convert.slider_from_msg,
    "drive_status": convert.drive_status_from_msg,
}


class _Bad:
    __slots__ = ("why",)

    def __init__(self, why: str) -> None:
        self.why = why


FrameCallback = Callable[[int, "SensorFrame | None", list[str]], None]


class FrameAssembler:
    def __init__(self, node: Node, diag: Diagnostics, on_frame: FrameCallback) -> None:
        self.diag = diag
        self.on_frame = on_frame
        self.sync = StepSync(SENSOR_KEYS, self._complete)
        self.subs = []
        self.last_stamp_ns: int | None = None
        for key in SENSOR_KEYS:
            t = topic(key)
            self.subs.append(node.create_subscription(
                t.msg_class, t.name, lambda msg, k=key: self._on_msg(k, msg), t.qos_profile))

    def _on_msg(self, key: str, msg) -> None:
        try:
            stamp = convert.time_to_ns(msg.header.stamp)
        except Exception as exc:  # malformed header: cannot even place it in a step
            self.diag.reject(key, f"unreadable stamp: {exc}")
            return
        try:
            value = _PARSERS[key](msg)
        except (BadMessage, ValueError) as exc:
            self.diag.reject(key, str(exc))
            value = _Bad(str(exc))
        if self.last_stamp_ns is not None and stamp <= self.last_stamp_ns:
            if stamp < self.last_stamp_ns:
                self.diag.reject(key, f"stamp {stamp} ns went backwards (last step {self.last_stamp_ns} ns)")
            return
        self.sync.add(key, stamp, value)

    def _complete(self, stamp_ns: int, parts: dict) -> None:
        self.last_stamp_ns = stamp_ns
        errors = [f"{k}: {v.why}" for k, v in parts.items() if isinstance(v, _Bad)]
        if errors:
            self.on_frame(stamp_ns, None, errors)
            return
        frame = convert.frame_from_parts(parts["imu"], parts["wheels"], parts["steering"],
                                         parts["slider"], parts["drive_status"])
        self.on_frame(stamp_ns, frame, [])
