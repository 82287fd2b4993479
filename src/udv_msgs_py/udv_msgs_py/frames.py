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

import math
import time
from typing import Callable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from udv_model.signals import SensorFrame
from udv_msgs_py import cdr, convert, shared_readers
from udv_msgs_py.cdr import cdr_stamp_ns
from udv_msgs_py.convert import BadMessage
from udv_msgs_py.health import (SensorHealthParams, StepGrouper, TopicAges, future_reason,
                                silent_topics)
from udv_msgs_py.node_tools import Diagnostics
from udv_msgs_py.topics import Topic, topic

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


#: The future check's reading of the node's clock is taken again after this long at most
#: [s, steady clock] (:meth:`PartsAssembler._future_ok`): a clock set back is seen within it.
FUTURE_RECHECK_S = 0.1

#: The shortest period of an assembler's flush timer [s]. Messages complete overdue steps as
#: they come; the timer only stands in when none comes. At the real-time graph's grace (three
#: periods) it was 1 ms: in one process at 1 kHz three such timers and the supervisor's watchdog
#: woke the executor four more times a period (an idle EventsExecutor with one 1 kHz timer
#: uses 8-10 % of a core, with four 15-16 %: ``pingpong timer-cost``, udv_supervisor.bench).
FLUSH_PERIOD_MIN_S = 0.01

#: The last message each topic's readings were parsed from, and the reading
#: (:meth:`PartsAssembler._parse`): kept alive here, the message's identity is never reused.
_LAST_READING: dict[str, tuple[object, object]] = {}

#: One decoder per topic and process (:func:`decoder`).
_DECODERS: dict[tuple[str, str], Callable[[bytes], object]] = {}


def decoder(t: Topic) -> Callable[[bytes], object]:
    """How a raw subscription of topic ``t`` reads its messages: with :mod:`udv_msgs_py.cdr`
    where it has a reader for the topic's type and the bytes are plain CDR (timed on this
    machine: IMU 3.4 µs against rclpy's 17 µs, JointState 3.5-3.9 against 10-11,
    DiagnosticArray 7 against 13, TimeReference 2.5 against 9.5; a message laid out as the
    topic's last one 1-2 µs, the cdr readers' kept layouts), else with rclpy's
    ``deserialize_message``. The result raises on bytes that are no valid serialization of
    the type.

    One decoder per topic and process, which keeps the last message it read: the nodes of a
    composed process get the same bytes object from their shared reader
    (:mod:`udv_msgs_py.shared_readers`), and the second node gets the first one's message
    instead of decoding again (in Q1 the supervisor and the steering controller read the same
    five). The messages are read-only named tuples (rclpy's, on the fallback, are not
    modified by any reader either)."""
    key = (t.name, t.type_name)
    d = _DECODERS.get(key)
    if d is None:
        d = _DECODERS[key] = _decoder(t)
    return d


def _decoder(t: Topic) -> Callable[[bytes], object]:
    reader = cdr.DECODERS.get(t.type_name)
    msg_class = t.msg_class
    last: list = [None, None]  # the last bytes object read and its message

    def decode(data: bytes):
        if data is last[0]:
            return last[1]
        try:
            if reader is None:
                raise cdr.NotPlainCdr(t.type_name)
            msg = reader(data)
        except cdr.NotPlainCdr:
            msg = deserialize_message(data, msg_class)
        last[0], last[1] = data, msg
        return msg

    return decode


def command_decoder(t: Topic) -> Callable[[bytes], object]:
    """:func:`decoder` for a command topic read raw: bytes that are no valid serialization
    raise :class:`BadMessage`, so the caller handles them as it handles a bad command."""
    decode = decoder(t)

    def read(data: bytes):
        try:
            return decode(data)
        except Exception as exc:  # cdr's CdrError, or whatever rclpy raises
            raise BadMessage(f"undecodable message ({len(data)} bytes): {exc}") from None

    return read


class _Bad:
    __slots__ = ("why",)

    def __init__(self, why: str) -> None:
        self.why = why


FrameCallback = Callable[[int, "SensorFrame | None", list[str]], None]


PartsCallback = Callable[[int, "dict | None", list[str]], None]


class PartsAssembler:
    """Any set of the contract's sensor topics, grouped by stamp.

    ``on_parts(stamp_ns, parts, errors)``: ``parts`` maps each key to its
    parsed reading, or is ``None`` when a part failed validation or did not
    come (``errors`` then names each failure, already counted on the
    diagnostics).

    Faults (``udv_msgs_py.health``): a topic that misses a step is waited for
    ``sensor.grace_s`` (steady clock), then the step completes without it, and
    the following steps at once while it stays silent; :attr:`stale` names
    the topics whose last good message is older than their
    ``sensor.timeout.<topic>`` on the step stamps. A stamp going backwards
    or too far ahead of the node's clock is rejected and counted.

    A part that comes after its step has completed without it (*late*: the
    step waited its grace) is counted as ``<topic>.late``; when it is good it
    still counts for the topic's age, and :attr:`on_late` gets it: a node
    that must not lose what a part says (the supervisor: the lower
    computer's announced stop in the drive status) reads it there.
    :meth:`good_part` gives a part of the last completed step, also of a
    step that completed without some other part.

    Passive (:meth:`set_passive`; an inactive controller, which answers no
    step): a message updates :attr:`newest_part_ns` (after the future check)
    and the topic's arrival time, but is not grouped into steps. Made
    active again, the assembler ignores the stamps it had seen while passive
    (their steps are the activation step or older, which a controller does not
    answer), so a step half received before does not wait for the other half.

    ``raw`` (every node's inputs): the subscriptions take the serialized
    message and decode it only when it is used, with :func:`decoder` (the
    :mod:`udv_msgs_py.cdr` readers; a typed take builds the whole rclpy
    message, 10-20 µs, on the lockstep's critical path). Active, every message
    is decoded. Passive, the stamp is read from the CDR bytes
    (:func:`cdr_stamp_ns`) and one message in ``sensor.passive_check_every``
    of each topic is decoded and validated, so a broken sensor is still
    reported before its mode comes: an inactive controller takes every
    message of its topics at the control rate, and in Q3 and Q4 both
    controllers are inactive.
    """

    def __init__(self, node: Node, diag: Diagnostics, keys: tuple[str, ...], on_parts: PartsCallback,
                 health: SensorHealthParams | None = None, raw: bool = False) -> None:
        self.node = node
        self.diag = diag
        self.on_parts = on_parts
        self.keys = tuple(keys)
        self.health = health if health is not None else SensorHealthParams()
        self.sync = StepGrouper(self.keys, self._complete, self.health.grace_s)
        self.ages = TopicAges(self.keys, self.health.timeout)
        #: Stale topics of the last completed step -> age [s]; missing parts of it.
        self.stale: dict[str, float] = {}
        self.missing: tuple[str, ...] = ()
        #: The parts of the last completed step (readings, or the reasons they failed).
        self.parts: dict = {}
        #: Called as ``on_late(key, stamp_ns, reading)`` with a good part of the last completed
        #: step that came after the step had completed without it; None: only counted.
        self.on_late: Callable[[str, int, object], None] | None = None
        self.last_rx: dict[str, float] = {}
        self.listen_since = time.monotonic()
        self.subs = []
        self.last_stamp_ns: int | None = None
        #: The newest stamp of any accepted message, complete step or not.
        self.newest_part_ns: int | None = None
        self.passive = False
        #: Active again: messages stamped at or before this are ignored (seen while passive).
        self.ignore_upto_ns: int | None = None
        #: Passive messages per topic since the last decoded one (``raw``).
        self._skipped: dict[str, int] = {}
        #: The last reading of the node's clock [ns] that the future check took, and until when
        #: (steady clock) it stands in for a new one (:meth:`_future_ok`).
        self._clock_read_ns = 0
        self._clock_read_until = -math.inf
        for key in self.keys:
            t = topic(key)
            if raw:  # the process's shared reader where udv_compose installed one
                cb = (lambda data, k=key, d=decoder(t): self._on_raw(k, d, data))
                self.subs.append(shared_readers.subscribe(node, t, cb))
            else:
                cb = (lambda msg, k=key: self._on_msg(k, msg))
                self.subs.append(node.create_subscription(t.msg_class, t.name, cb, t.qos_profile))
        # An overdue step is completed when the next message comes (_on_msg); the timer is for
        # when none comes (every topic silent, or a lockstep graph waiting for this step).
        period = min(0.05, max(FLUSH_PERIOD_MIN_S, self.health.grace_s / 4))
        self.timer = node.create_timer(period, self._flush, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def set_passive(self, passive: bool) -> None:
        """Passive: stamps and checks, no steps (class docstring). Active again: ignore what came meanwhile."""
        if self.passive and not passive:
            self.ignore_upto_ns = self.newest_part_ns
        self.passive = passive

    def _on_raw(self, key: str, decode: Callable[[bytes], object], data: bytes) -> None:
        """A serialized message (``raw``): decoded when active, its stamp only when passive."""
        if self.passive:
            stamp = cdr_stamp_ns(data)
            n = self._skipped.get(key, self.health.passive_check_every - 1) + 1  # the first one is checked
            if stamp is not None and n < self.health.passive_check_every:
                self._skipped[key] = n
                self._passive(key, stamp, time.monotonic())
                return
            self._skipped[key] = 0  # this one is decoded and checked
        try:
            msg = decode(data)
        except Exception as exc:  # not a valid serialization of the topic's type
            self.diag.reject(key, f"undecodable message ({len(data)} bytes): {exc}")
            return
        self._on_msg(key, msg)

    def _passive(self, key: str, stamp: int, now: float) -> bool:
        """A passive message's stamp and arrival; False when its stamp is rejected."""
        self.last_rx[key] = now
        if self.newest_part_ns is None or stamp > self.newest_part_ns:
            if not self._future_ok(key, stamp):
                return False
            self.newest_part_ns = stamp
        return True

    def _on_msg(self, key: str, msg) -> None:
        now = time.monotonic()
        try:
            stamp = convert.time_to_ns(msg.header.stamp)
        except Exception as exc:  # malformed header: cannot even place it in a step
            self.diag.reject(key, f"unreadable stamp: {exc}")
            return
        if self.passive:
            if self._passive(key, stamp, now):
                self._parse(key, msg)  # still checked and counted: a broken sensor shows before its mode
            return
        if self.ignore_upto_ns is not None and stamp <= self.ignore_upto_ns:
            return
        # Only a stamp newer than every accepted one can be too far ahead (the clock does not go
        # back): the first message of each step is checked, the rest of the step need not be.
        if (self.newest_part_ns is None or stamp > self.newest_part_ns) and not self._future_ok(key, stamp):
            return
        value = self._parse(key, msg)
        if self.last_stamp_ns is not None and stamp < self.last_stamp_ns:
            self.diag.reject(f"{key}.stamp_backwards",
                             f"stamp {stamp} ns went backwards (last step {self.last_stamp_ns} ns)")
            return
        self.last_rx[key] = now
        if self.newest_part_ns is None or stamp > self.newest_part_ns:
            self.newest_part_ns = stamp
        if self.sync.pending:  # a step that has waited its grace completes first, as the timer would
            self._flush(now)
        if not self.sync.add(key, stamp, value, now):
            # The step it belongs to has completed without it: a topic known
            # to be silent that speaks again comes after the others. The
            # grouper now waits for it from the next step on; counted, not
            # logged (it is the normal end of a silence).
            self.diag.rejected[f"{key}.late"] = self.diag.rejected.get(f"{key}.late", 0) + 1
            if not isinstance(value, _Bad):  # good, though late: the topic is not stale by it
                self.ages.good_late(key, stamp)
                if self.on_late is not None:
                    self.on_late(key, stamp, value)

    def _parse(self, key: str, msg):
        """The reading, or a ``_Bad`` holding why the message failed validation (counted).

        A message another assembler of the process has just parsed (the same object, from the
        shared decoder: :func:`decoder`) gives that reading again: the readings are frozen
        dataclasses. A failure is not kept: each node counts and reports its own."""
        last = _LAST_READING.get(key)
        if last is not None and last[0] is msg:
            return last[1]
        try:
            value = _PARSERS[key](msg)
        except (BadMessage, ValueError) as exc:
            self.diag.reject(key, str(exc))
            return _Bad(str(exc))
        _LAST_READING[key] = (msg, value)
        return value

    def _future_ok(self, key: str, stamp: int) -> bool:
        # A stamp no further ahead of an earlier reading of the clock than the tolerance is no
        # further ahead of the clock now, which does not go back: the clock (rclpy's Clock.now,
        # a few µs) is read again only for a stamp beyond that, and at least every
        # FUTURE_RECHECK_S of steady time (a clock that was set back).
        mono = time.monotonic()
        if (mono < self._clock_read_until
                and (stamp - self._clock_read_ns) * 1e-9 <= self.health.future_tolerance_s):
            return True
        now_ns = self.node.get_clock().now().nanoseconds
        # Sim time before the first /clock reads 0: judge against the last step instead.
        ref = now_ns if now_ns > 0 else (self.last_stamp_ns or 0)
        why = future_reason(stamp, ref, self.health.future_tolerance_s)
        if why is not None:
            self.diag.reject(f"{key}.future_stamp", why)
            return False
        if now_ns > 0:
            self._clock_read_ns, self._clock_read_until = now_ns, mono + FUTURE_RECHECK_S
        return True

    def _flush(self, now: float | None = None) -> None:
        now = time.monotonic() if now is None else now
        while self.sync.flush_overdue(now):
            pass

    def good_part(self, key: str) -> object | None:
        """The last completed step's reading of ``key``; None when it did not come or was bad."""
        value = self.parts.get(key)
        return None if isinstance(value, _Bad) else value

    def silent(self) -> dict[str, float]:
        """Topics with no message at all for longer than their timeout (steady clock)."""
        return silent_topics(self.last_rx, self.keys, self.health.timeout, time.monotonic(),
                             self.listen_since)

    def _complete(self, stamp_ns: int, parts: dict, missing: tuple[str, ...]) -> None:
        self.last_stamp_ns = stamp_ns
        self.parts = parts
        good = {k for k, v in parts.items() if not isinstance(v, _Bad)}
        self.stale = self.ages.update(stamp_ns, good)
        self.missing = missing
        for k in missing:
            self.diag.rejected[f"{k}.missing"] = self.diag.rejected.get(f"{k}.missing", 0) + 1
        errors = [f"{k}: {v.why}" for k, v in parts.items() if isinstance(v, _Bad)]
        errors += [f"{k}: no message for this step" for k in missing]
        self.on_parts(stamp_ns, None if errors else parts, errors)


class FrameAssembler(PartsAssembler):
    """The five vehicular sensor topics (plus ``extra_keys``) as one ``SensorFrame`` per step.

    The readings of ``extra_keys`` (e.g. ``"legs"``) of the step being
    handed on are in :attr:`extra` when ``on_frame`` runs.
    """

    def __init__(self, node: Node, diag: Diagnostics, on_frame: FrameCallback,
                 extra_keys: tuple[str, ...] = (), health: SensorHealthParams | None = None,
                 raw: bool = False) -> None:
        self.on_frame = on_frame
        self.extra: dict = {}
        super().__init__(node, diag, SENSOR_KEYS + tuple(extra_keys), self._frame, health, raw)

    def _frame(self, stamp_ns: int, parts: dict | None, errors: list[str]) -> None:
        if parts is None:
            self.on_frame(stamp_ns, None, errors)
            return
        frame = convert.frame_from_parts(parts["imu"], parts["wheels"], parts["steering"],
                                         parts["slider"], parts["drive_status"])
        self.extra = {k: parts[k] for k in self.keys[len(SENSOR_KEYS):]}
        self.on_frame(stamp_ns, frame, [])
