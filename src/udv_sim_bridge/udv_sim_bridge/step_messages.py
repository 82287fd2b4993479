"""The sim bridge's sensor messages of one step, built once and refilled each step.

Building a step's nine messages afresh cost about 64 µs in Python (each
rclpy message constructor builds its headers, stamps and sub-messages; the
refill takes 11 µs), on
the lockstep's critical path: between a command's arrival and the next
step's sensor messages. :class:`StepMessages` makes each message once with
the :mod:`udv_msgs_py.convert` functions (the topic contract's one
definition) and then sets only what changes, the stamps and the readings, with
the same ``convert.fill_*`` functions that those build with.

Reuse is safe: a publish serializes the message before it returns; a fault
that alters a message deep-copies it first (:func:`udv_sim_bridge.faults.apply`);
a resent step re-publishes the step's messages before the next fill. A test
holds every filled message equal to the one ``convert`` builds.
"""

from __future__ import annotations

import struct
from typing import Sequence

import numpy as np
from rosgraph_msgs.msg import Clock

from udv_model.signals import DriveStatus, ImuReading, SliderReading, SteeringReading, WheelReading
from udv_msgs_py import cdr, convert
from udv_msgs_py.convert import (fill_drive_status, fill_gait_clock, fill_imu, fill_legs, fill_load_cells,
                                 fill_slider, fill_steering, fill_wheels)
from udv_msgs_py.topics import topic

_STAMP = cdr.stamp_into
_VEC3 = struct.Struct("<3d").pack_into
#: The keys of :meth:`StepMessages.fill`, in publish order (``udv_sim_bridge.node.STEP_KEYS``).
KEYS = ("imu", "wheels", "steering", "slider", "drive_status", "legs", "load_cells", "gait_clock")


class StepMessages:
    """One message per sensor topic (and ``/clock``), refilled in place."""

    def __init__(self) -> None:
        zero, n_legs, n_cells = 0, len(convert.LEG_JOINT_NAMES), len(convert.CELL_NAMES)
        self.clock = convert.clock_msg(zero)
        self.imu = convert.imu_to_msg(zero, ImuReading(0.0, 0.0, 0.0, 0.0))
        self.wheels = convert.wheels_to_msg(zero, WheelReading(0.0, (0.0,) * 4, (0.0,) * 4))
        self.steering = convert.steering_to_msg(zero, SteeringReading(0.0, 0.0))
        self.slider = convert.slider_to_msg(zero, SliderReading(0.0, (0.0, 0.0), (0.0, 0.0)), (0.0, 0.0))
        self.drive_status = convert.drive_status_to_msg(zero, DriveStatus(0.0, False))
        self.legs = convert.legs_to_msg(zero, (0.0,) * n_legs, (0.0,) * n_legs)
        self.load_cells = convert.load_cells_to_msg(zero, (0.0,) * n_cells)
        self.gait_clock = convert.gait_clock_to_msg(zero, False)

    def clock_at(self, ns: int) -> Clock:
        """``/clock`` at ``ns`` (the same object each step)."""
        convert.set_stamp(self.clock.clock, ns)
        return self.clock

    def fill(self, ns: int, imu: ImuReading, wheels: WheelReading, steering: SteeringReading,
             slider: SliderReading, applied: Sequence[float], drive: DriveStatus,
             leg_position: Sequence[float], leg_velocity: Sequence[float], load_cells: Sequence[float],
             walking: bool, plan_time_ns: int) -> list:
        """The step's messages in :data:`KEYS` order, as ``convert.*_to_msg`` would build them."""
        return [fill_imu(self.imu, ns, imu),
                fill_wheels(self.wheels, ns, wheels),
                fill_steering(self.steering, ns, steering),
                fill_slider(self.slider, ns, slider, applied),
                fill_drive_status(self.drive_status, ns, drive),
                fill_legs(self.legs, ns, leg_position, leg_velocity),
                fill_load_cells(self.load_cells, ns, load_cells),
                fill_gait_clock(self.gait_clock, ns, walking, plan_time_ns)]


class StepBytes:
    """The same step serialized: each topic's CDR bytes, built once from :class:`StepMessages`'s
    messages and patched in place each step (stamps and readings at the offsets
    :mod:`udv_msgs_py.cdr` finds), for ``Publisher.publish(bytes)``.

    A typed publish converts the Python message to C and serializes it, about 34 µs a message in
    a lockstep run against about 20 µs for bytes; the bridge publishes ten a step on the
    lockstep's critical path. The strings that change with the readings (the drive's status,
    the gait clock's source) have one template per value. A test holds every step's bytes to
    decode to the message :class:`StepMessages` fills.
    """

    def __init__(self) -> None:
        from rclpy.serialization import serialize_message

        def ser(key: str, msg) -> bytearray:
            return bytearray(cdr.trimmed(topic(key).type_name, serialize_message(msg)))

        m = StepMessages()
        self._clock = bytearray(serialize_message(m.clock)[:12])  # header, int32 sec, uint32 nanosec
        self._imu = ser("imu", m.imu)
        self._imu_w = cdr.imu_block_offset(self._imu) + 13 * 8
        self._imu_a = self._imu_w + 12 * 8
        self._joints = {}
        for key in ("wheels", "steering", "slider", "legs", "load_cells"):
            data = ser(key, getattr(m, key))
            # (offset, count, packer) of position, velocity and effort
            self._joints[key] = (data, tuple((off, n, struct.Struct(f"<{n}d").pack_into)
                                             for off, n in cdr.joint_state_offsets(data)))
        self._drive = {}
        for enabled in (False, True):
            for fault in (False, True):
                for stopping in (False, True):
                    msg = fill_drive_status(m.drive_status, 0, DriveStatus(0.0, enabled, fault, stopping=stopping))
                    self._drive[(enabled, fault, stopping)] = ser("drive_status", msg)
        self._gait = {}
        for walking in (False, True):
            data = ser("gait_clock", fill_gait_clock(m.gait_clock, 0, walking, 0))
            self._gait[walking] = (data, cdr.time_reference_offset(data))
        every = [self._clock, self._imu, *(d for d, _ in self._joints.values()), *self._drive.values(),
                 *(d for d, _ in self._gait.values())]
        if any(bytes(d[:2]) != b"\x00\x01" for d in every):  # the patches write little-endian
            raise RuntimeError("rclpy serialized a step message other than little-endian CDR")

    def clock_at(self, ns: int) -> bytes:
        """``/clock`` at ``ns``, serialized (a new bytes object each call)."""
        _STAMP(self._clock, 4, *divmod(ns, 1_000_000_000))
        return bytes(self._clock)

    def _joint(self, key: str, ns: int, *arrays: Sequence[float]) -> bytes:
        data, offsets = self._joints[key]
        _STAMP(data, 4, *divmod(ns, 1_000_000_000))
        for (off, n, pack), values in zip(offsets, arrays):
            if len(values) != n:
                raise ValueError(f"{key}: {len(values)} values where the topic has {n}")
            if n:  # struct packs Python floats about 2.5 times faster than numpy's
                pack(data, off, *(values.tolist() if type(values) is np.ndarray else values))
        return bytes(data)

    def fill(self, ns: int, imu: ImuReading, wheels: WheelReading, steering: SteeringReading,
             slider: SliderReading, applied: Sequence[float], drive: DriveStatus,
             leg_position: Sequence[float], leg_velocity: Sequence[float], load_cells: Sequence[float],
             walking: bool, plan_time_ns: int) -> list[bytes]:
        """The step's serialized messages in :data:`KEYS` order (:meth:`StepMessages.fill`'s)."""
        sec_ns = divmod(ns, 1_000_000_000)
        d = self._imu
        _STAMP(d, 4, *sec_ns)
        _VEC3(d, self._imu_w, float(imu.roll_rate), float(imu.pitch_rate), float(imu.yaw_rate))
        _VEC3(d, self._imu_a, float(imu.accel_x), float(imu.accel_y), float(imu.accel_z))
        out = [bytes(d),
               self._joint("wheels", ns, wheels.position, wheels.velocity, ()),
               self._joint("steering", ns, (float(steering.angle),), (), ()),
               self._joint("slider", ns, slider.position, slider.velocity, applied)]
        d = self._drive[(bool(drive.enabled), bool(drive.fault), bool(drive.stopping))]
        _STAMP(d, 4, *sec_ns)
        out.append(bytes(d))
        out.append(self._joint("legs", ns, leg_position, leg_velocity, ()))
        out.append(self._joint("load_cells", ns, (), (), load_cells))
        d, off = self._gait[bool(walking)]
        _STAMP(d, 4, *sec_ns)
        _STAMP(d, off, *divmod(int(plan_time_ns) if walking else 0, 1_000_000_000))
        out.append(bytes(d))
        return out
