"""The sim bridge's sensor messages of one step, built once and refilled each step.

Building a step's nine messages afresh cost about 64 µs in Python (each
rclpy message constructor builds its headers, stamps and sub-messages; the
refill takes 11 µs), on
the lockstep's critical path: between a command's arrival and the next
step's sensor messages. :class:`StepMessages` makes each message once with
the :mod:`udv_msgs_py.convert` functions (the topic contract's one
definition) and then sets only what changes: the stamps and the readings.

Reuse is safe: a publish serializes the message before it returns; a fault
that alters a message deep-copies it first (:func:`udv_sim_bridge.faults.apply`);
a resent step re-publishes the step's messages before the next fill. A test
holds every filled message equal to the one ``convert`` builds.
"""

from __future__ import annotations

from array import array
from typing import Sequence

from udv_model.signals import DriveStatus, ImuReading, SliderReading, SteeringReading, WheelReading
from udv_msgs_py import convert

#: The keys of :meth:`StepMessages.fill`, in publish order (``udv_sim_bridge.node.STEP_KEYS``).
KEYS = ("imu", "wheels", "steering", "slider", "drive_status", "legs", "load_cells", "gait_clock")


def _doubles(values) -> array:
    """A float64 array (what the message stores; assigning one skips the setter's conversion)."""
    return array("d", values.tolist() if hasattr(values, "tolist") else values)


def _stamp(stamp, ns: int) -> None:
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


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

    def clock_at(self, ns: int):
        """``/clock`` at ``ns`` (the same object each step)."""
        _stamp(self.clock.clock, ns)
        return self.clock

    def fill(self, ns: int, imu: ImuReading, wheels: WheelReading, steering: SteeringReading,
             slider: SliderReading, applied: Sequence[float], drive: DriveStatus,
             leg_position: Sequence[float], leg_velocity: Sequence[float], load_cells: Sequence[float],
             walking: bool, plan_time_ns: int) -> list:
        """The step's messages in :data:`KEYS` order, as ``convert.*_to_msg`` would build them."""
        m = self.imu
        _stamp(m.header.stamp, ns)
        w, a = m.angular_velocity, m.linear_acceleration
        w.x, w.y, w.z = float(imu.roll_rate), float(imu.pitch_rate), float(imu.yaw_rate)
        a.x, a.y, a.z = float(imu.accel_x), float(imu.accel_y), float(imu.accel_z)
        m = self.wheels
        _stamp(m.header.stamp, ns)
        m.position, m.velocity = _doubles(wheels.position), _doubles(wheels.velocity)
        m = self.steering
        _stamp(m.header.stamp, ns)
        m.position = _doubles((float(steering.angle),))
        m = self.slider
        _stamp(m.header.stamp, ns)
        m.position, m.velocity = _doubles(slider.position), _doubles(slider.velocity)
        m.effort = _doubles(applied)
        m = self.drive_status
        _stamp(m.header.stamp, ns)
        st = m.status[0]
        st.level = convert.drive_status_level(drive)
        st.message = "fault" if drive.fault else ("enabled" if drive.enabled else "disabled")
        st.values[0].value = "true" if drive.enabled else "false"
        st.values[1].value = "true" if drive.fault else "false"
        m = self.legs
        _stamp(m.header.stamp, ns)
        m.position, m.velocity = _doubles(leg_position), _doubles(leg_velocity)
        m = self.load_cells
        _stamp(m.header.stamp, ns)
        m.effort = _doubles(load_cells)
        m = self.gait_clock
        _stamp(m.header.stamp, ns)
        _stamp(m.time_ref, int(plan_time_ns) if walking else 0)
        m.source = convert.GAIT_WALKING if walking else convert.GAIT_IDLE
        return [self.imu, self.wheels, self.steering, self.slider, self.drive_status, self.legs,
                self.load_cells, self.gait_clock]
