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

from typing import Sequence

from udv_model.signals import DriveStatus, ImuReading, SliderReading, SteeringReading, WheelReading
from udv_msgs_py import convert
from udv_msgs_py.convert import (fill_drive_status, fill_gait_clock, fill_imu, fill_legs, fill_load_cells,
                                 fill_slider, fill_steering, fill_wheels)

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

    def clock_at(self, ns: int):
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
