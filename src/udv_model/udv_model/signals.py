"""Domain dataclasses exchanged between plant, controllers and supervisor.

These are what the pure cores consume and produce. ``udv_msgs_py.convert``
turns them into standard ROS 2 messages and back; the library loop passes
them around directly. Units are SI (REP-103): m, s, rad, V.

Slider axes: index 0 is X, index 1 is Y. The X slider's positive direction
points to the vehicle's rear in the vehicular state (see docs/parameters.md:
that is what makes the paper's -0.289 m raise K).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

WHEEL_NAMES = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")
STEER_NAMES = ("front_steer",)
SLIDER_NAMES = ("slider_x", "slider_y")


def _finite(name: str, *values: float) -> None:
    for v in values:
        if not math.isfinite(v):
            raise ValueError(f"{name}: non-finite value {v!r}")


@dataclass(frozen=True)
class ImuReading:
    """IMU on the rear body's bottom plate (section 6.1), frame base_link."""

    stamp: float
    yaw_rate: float  # rad/s, angular_velocity.z
    accel_x: float  # m/s^2, linear_acceleration.x
    accel_y: float  # m/s^2, linear_acceleration.y
    roll_rate: float = 0.0
    pitch_rate: float = 0.0
    accel_z: float = 9.81

    def check(self) -> None:
        """Raise ``ValueError`` when a field is not finite."""
        _finite("imu", self.stamp, self.yaw_rate, self.accel_x, self.accel_y,
                self.roll_rate, self.pitch_rate, self.accel_z)


@dataclass(frozen=True)
class WheelReading:
    """Hub-motor encoders: wheel angles [rad] and speeds [rad/s], FL FR RL RR."""

    stamp: float
    position: tuple[float, float, float, float]
    velocity: tuple[float, float, float, float]

    def check(self) -> None:
        """Raise ``ValueError`` unless there are 4 positions and 4 velocities and all values are finite."""
        if len(self.position) != 4 or len(self.velocity) != 4:
            raise ValueError("wheels: expected 4 positions and 4 velocities")
        _finite("wheels", self.stamp, *self.position, *self.velocity)

    def speed(self, wheel_radius: float) -> float:
        """Vehicle speed [m/s]: mean wheel surface speed."""
        return wheel_radius * sum(self.velocity) / 4.0


@dataclass(frozen=True)
class SteeringReading:
    """Front-wheel angle delta [rad] from the steer-by-wire encoder."""

    stamp: float
    angle: float

    def check(self) -> None:
        """Raise ``ValueError`` when the stamp or the angle is not finite."""
        _finite("steering", self.stamp, self.angle)


@dataclass(frozen=True)
class SliderReading:
    """COM slider encoders: position [m] and velocity [m/s] of X and Y."""

    stamp: float
    position: tuple[float, float]
    velocity: tuple[float, float]

    def check(self) -> None:
        """Raise ``ValueError`` unless there are 2 positions and 2 velocities and all values are finite."""
        if len(self.position) != 2 or len(self.velocity) != 2:
            raise ValueError("slider: expected 2 positions and 2 velocities")
        _finite("slider", self.stamp, *self.position, *self.velocity)


@dataclass(frozen=True)
class DriveStatus:
    """Slider drive status reported by the lower computer.

    ``enabled``: the operator's stability-control switch is on and the drive
    accepts commands. ``fault``: a drive fault (end stop hit, encoder lost).
    ``stopping``: the lower computer stops in order after this step (the end of
    a simulated scenario): no sensor step follows, so the silence after it is
    the planned end, not a fault (``udv_supervisor.core.SafeHold``).
    """

    stamp: float
    enabled: bool
    fault: bool = False
    applied_voltage: tuple[float, float] = (0.0, 0.0)
    stopping: bool = False

    def check(self) -> None:
        """Raise ``ValueError`` when the stamp or an applied voltage is not finite."""
        _finite("drive_status", self.stamp, *self.applied_voltage)


@dataclass(frozen=True)
class SensorFrame:
    """Everything the lower computer reports for one control step."""

    stamp: float
    imu: ImuReading
    wheels: WheelReading
    steering: SteeringReading
    slider: SliderReading
    drive: DriveStatus

    def check(self) -> None:
        """Check every reading in turn; ``ValueError`` from the first bad one."""
        for part in (self.imu, self.wheels, self.steering, self.slider, self.drive):
            part.check()


@dataclass(frozen=True)
class SliderCommand:
    """Slider motor voltages [V], X and Y (forward-command convention)."""

    voltage: tuple[float, float] = (0.0, 0.0)

    def check(self, limit: float) -> None:
        """Raise ``ValueError`` unless there are 2 finite voltages within ``+-limit`` [V]."""
        if len(self.voltage) != 2:
            raise ValueError(f"slider command: expected 2 voltages, got {len(self.voltage)}")
        _finite("slider command", *self.voltage)
        for v in self.voltage:
            if abs(v) > limit:
                raise ValueError(f"slider command: |{v}| V exceeds the {limit} V limit")


HOLD = SliderCommand((0.0, 0.0))


@dataclass(frozen=True)
class DriveCommand:
    """Driver input: speed [m/s], front-wheel angle [rad], stability switch."""

    speed: float = 0.0
    front_wheel_angle: float = 0.0
    slider_enable: bool = False

    def check(self) -> None:
        """Raise ``ValueError`` when the speed or the front-wheel angle is not finite."""
        _finite("drive command", self.speed, self.front_wheel_angle)
