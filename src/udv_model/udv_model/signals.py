"""Domain dataclasses exchanged between plant, controllers and supervisor.

These are what the pure cores consume and produce. ``udv_msgs_py.convert``
turns them into standard ROS 2 messages and back; the library loop passes
them around directly. Units are SI (REP-103): m, s, rad, V.

Slider axes: index 0 is X, index 1 is Y. The X slider's positive direction
points to the vehicle's rear in the vehicular state (see docs/parameters.md:
that is what makes the paper's -0.289 m raise K).
"""

from __future__ import annotations

from dataclasses import dataclass

WHEEL_NAMES = ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")
STEER_NAMES = ("front_steer",)
SLIDER_NAMES = ("slider_x", "slider_y")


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


@dataclass(frozen=True)
class WheelReading:
    """Hub-motor encoders: wheel angles [rad] and speeds [rad/s], FL FR RL RR."""

    stamp: float
    position: tuple[float, float, float, float]
    velocity: tuple[float, float, float, float]

    def speed(self, wheel_radius: float) -> float:
        """Vehicle speed [m/s]: mean wheel surface speed."""
        return wheel_radius * sum(self.velocity) / 4.0


@dataclass(frozen=True)
class SteeringReading:
    """Front-wheel angle delta [rad] from the steer-by-wire encoder."""

    stamp: float
    angle: float


@dataclass(frozen=True)
class SliderReading:
    """COM slider encoders: position [m] and velocity [m/s] of X and Y."""

    stamp: float
    position: tuple[float, float]
    velocity: tuple[float, float]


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


@dataclass(frozen=True)
class SensorFrame:
    """Everything the lower computer reports for one control step."""

    stamp: float
    imu: ImuReading
    wheels: WheelReading
    steering: SteeringReading
    slider: SliderReading
    drive: DriveStatus


@dataclass(frozen=True)
class SliderCommand:
    """Slider motor voltages [V], X and Y (forward-command convention)."""

    voltage: tuple[float, float] = (0.0, 0.0)


HOLD = SliderCommand((0.0, 0.0))


@dataclass(frozen=True)
class DriveCommand:
    """Driver input: speed [m/s], front-wheel angle [rad], stability switch."""

    speed: float = 0.0
    front_wheel_angle: float = 0.0
    slider_enable: bool = False
