"""Subscribe to the lower computer's sensor topics and assemble step frames.

Both the supervisor and the steering controller need one consistent
``SensorFrame`` per control step. :class:`FrameAssembler` subscribes to the
five vehicular sensor topics of the contract (and optionally humanoid ones,
e.g. the leg encoders); :class:`PartsAssembler` does the same for any set of
them (the walking node's load cells, slider and gait clock). Each validates
and converts each message, and calls back once all parts of a stamp are in. A part that fails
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
#: The humanoid state's sensor topics (legs for the supervisor, the rest for the walking node).
HUMANOID_KEYS = ("legs", "load_cells", "gait_clock")
_PARSERS = {
    "imu": convert.imu_from_msg,
    "wheels": convert.wheels_from_msg,
    "steering": convert.steering_from_msg,
    "slider": convert.slider_from_msg,
    "drive_status": convert.drive_status_from_msg,
    "legs": convert.legs_from_msg,
    "load_cells": convert.load_cells_from_msg,
    "gait_clock": convert.gait_clock_from_msg,
}


class _Bad:
    __slots__ = ("why",)

    def __init__(self, why: str) -> None:
        self.why = why


FrameCallback = Callable[[int, "SensorFrame | None", list[str]], None]


PartsCallback = Callable[[int, "dict | None", list[str]], None]


class PartsAssembler:
    """Any set of the contract's sensor topics, grouped by stamp.

    ``on_parts(stamp_ns, parts, errors)``: ``parts`` maps each key to its
    parsed reading, or is ``None`` when a part failed validation (``errors``
    then names each failure, already counted on the diagnostics).
    """

    def __init__(self, node: Node, diag: Diagnostics, keys: tuple[str, ...], on_parts: PartsCallback) -> None:
        self.diag = diag
        self.on_parts = on_parts
        self.keys = tuple(keys)
        self.sync = StepSync(self.keys, self._complete)
        self.subs = []
        self.last_stamp_ns: int | None = None
        for key in self.keys:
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
        self.on_parts(stamp_ns, None if errors else parts, errors)


class FrameAssembler(PartsAssembler):
    """The five vehicular sensor topics (plus ``extra_keys``) as one ``SensorFrame`` per step.

    The readings of ``extra_keys`` (e.g. ``"legs"``) of the step being
    handed on are in :attr:`extra` when ``on_frame`` runs.
    """

    def __init__(self, node: Node, diag: Diagnostics, on_frame: FrameCallback,
                 extra_keys: tuple[str, ...] = ()) -> None:
        self.on_frame = on_frame
        self.extra: dict = {}
        super().__init__(node, diag, SENSOR_KEYS + tuple(extra_keys), self._frame)

    def _frame(self, stamp_ns: int, parts: dict | None, errors: list[str]) -> None:
        if parts is None:
            self.on_frame(stamp_ns, None, errors)
            return
        frame = convert.frame_from_parts(parts["imu"], parts["wheels"], parts["steering"],
                                         parts["slider"], parts["drive_status"])
        self.extra = {k: parts[k] for k in self.keys[len(SENSOR_KEYS):]}
        self.on_frame(stamp_ns, frame, [])
