"""Conversions between the domain dataclasses and standard ROS 2 messages.

``*_to_msg`` builds a message; ``*_from_msg`` validates one and returns the
dataclass, raising :class:`BadMessage` with a reason a diagnostic can show
(wrong names or lengths, non-finite values, out-of-limit commands). Nodes
catch it, count it and never pass the message on.
"""

from __future__ import annotations

import math
import re
from array import array
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import Imu, JointState, TimeReference
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String, UInt8

from udv_model.load_cells import CELL_NAMES

from udv_model.signals import (SLIDER_NAMES, STEER_NAMES, WHEEL_NAMES, DriveCommand,
                               DriveStatus, ImuReading, SensorFrame, SliderCommand,
                               SliderReading, SteeringReading, WheelReading)

if TYPE_CHECKING:
    from nav_msgs.msg import Odometry


class BadMessage(ValueError):
    """A message that must not reach the control law or an actuator."""


#: Physical ranges of the lower computer's sensors; a reading outside its
#: range is a sensor fault, not a state of the vehicle.
SENSOR_RANGES = {
    "imu.angular_velocity": 10.0,  # rad/s (a +-573 deg/s gyro)
    "imu.linear_acceleration": 160.0,  # m/s^2 (+-16 g)
    "wheels.velocity": 300.0,  # rad/s (75 m/s at r = 0.25 m)
    "steering.position": 1.2,  # rad, beyond any steering lock
    "slider.position": 0.36,  # m: the rail's hard stops are +-0.35 m
    "slider.velocity": 5.0,  # m/s
    "legs.position": math.pi,  # rad: no leg joint turns further
    "legs.velocity": 20.0,  # rad/s, beyond the leg servos' top speed
    "load_cells.effort": 5000.0,  # N per cell (a 500 kg cell; the robot weighs about 200 kg)
}


def _in_range(what: str, key: str, values: Sequence[float]) -> None:
    lim = SENSOR_RANGES[key]
    # Every value within +-lim: max and min in C, the values checked one by one only when they
    # say otherwise. A NaN never raises here (``_finite`` refuses it), in either branch: max()
    # and min() skip a NaN that is not first, and one that is fails both comparisons.
    if len(values) == 0 or (max(values) <= lim and min(values) >= -lim):
        return
    for v in values:
        if abs(v) > lim:
            raise BadMessage(f"{what}: {key.split('.')[1]} {v:.6g} is outside the sensor range +-{lim:g}")


# -- time --------------------------------------------------------------------

def ns_to_time(ns: int) -> Time:
    """``ns`` [ns] as a ``builtin_interfaces/Time``."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def time_to_ns(t: Time) -> int:
    """A ``builtin_interfaces/Time`` in ns."""
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def ns_to_s(ns: int) -> float:
    """``ns`` [ns] in seconds."""
    return ns * 1e-9


def set_stamp(stamp: Time, ns: int) -> None:
    """Set a ``builtin_interfaces/Time`` in place (the ``fill_*`` functions' stamps)."""
    stamp.sec, stamp.nanosec = divmod(ns, 1_000_000_000)


def clock_msg(ns: int) -> Clock:
    """``/clock`` at ``ns`` [ns]."""
    return Clock(clock=ns_to_time(ns))


def _doubles(values: Sequence[float]) -> array:
    """A float64 array: what a message's ``float64[]`` field stores, so assigning one skips
    the setter's per-element conversion (numpy arrays, tuples and lists alike)."""
    return array("d", values.tolist() if hasattr(values, "tolist") else values)


def _finite(what: str, values: Sequence[float]) -> None:
    if all(map(math.isfinite, values)):  # the loop in C; the first bad value named below
        return
    for v in values:
        if not math.isfinite(v):
            raise BadMessage(f"{what}: non-finite value {v!r}")


# -- joint states ----------------------------------------------------------------

def _joint_state(names: Sequence[str]) -> JointState:
    """A JointState template: the names (fixed per topic); ``fill_*`` sets the rest."""
    msg = JointState()
    msg.name = list(names)
    return msg


def fill_joint_state(msg: JointState, ns: int, pos: Sequence[float], vel: Sequence[float] = (),
                     eff: Sequence[float] = ()) -> JointState:
    """Stamp and readings of a JointState whose names are set, in place (the ``fill_*`` of
    every joint-state topic; :class:`udv_sim_bridge.step_messages.StepMessages` refills with
    them, so a built and a refilled message cannot differ)."""
    set_stamp(msg.header.stamp, ns)
    msg.position, msg.velocity, msg.effort = _doubles(pos), _doubles(vel), _doubles(eff)
    return msg


def _check_joint_state(what: str, msg: JointState, names: Sequence[str], need_vel: bool) -> None:
    if tuple(msg.name) != tuple(names):  # no copy of a tuple (the cdr readers' names)
        raise BadMessage(f"{what}: joint names {list(msg.name)} != expected {list(names)}")
    if len(msg.position) != len(names):
        raise BadMessage(f"{what}: {len(msg.position)} positions for {len(names)} joints")
    if need_vel and len(msg.velocity) != len(names):
        raise BadMessage(f"{what}: {len(msg.velocity)} velocities for {len(names)} joints")
    for values in (msg.position, msg.velocity, msg.effort):  # the first non-finite value named
        _finite(what, values)


def wheels_to_msg(ns: int, r: WheelReading) -> JointState:
    """``/udv/wheels/joint_states`` stamped ``ns``: WHEEL_NAMES, position [rad], velocity [rad/s]."""
    return fill_wheels(_joint_state(WHEEL_NAMES), ns, r)


def fill_wheels(msg: JointState, ns: int, r: WheelReading) -> JointState:
    """Stamp and readings of a :func:`wheels_to_msg` message, in place."""
    return fill_joint_state(msg, ns, r.position, r.velocity)


def wheels_from_msg(msg: JointState) -> WheelReading:
    """The wheel encoders; :class:`BadMessage` on wrong names or lengths, a non-finite value or a
    speed outside the sensor range."""
    _check_joint_state("wheels", msg, WHEEL_NAMES, True)
    _in_range("wheels", "wheels.velocity", msg.velocity)
    return WheelReading(ns_to_s(time_to_ns(msg.header.stamp)), tuple(msg.position), tuple(msg.velocity))


def steering_to_msg(ns: int, r: SteeringReading) -> JointState:
    """``/udv/steering/joint_states`` stamped ``ns``: STEER_NAMES, the front-wheel angle [rad]."""
    return fill_steering(_joint_state(STEER_NAMES), ns, r)


def fill_steering(msg: JointState, ns: int, r: SteeringReading) -> JointState:
    """Stamp and angle of a :func:`steering_to_msg` message, in place."""
    return fill_joint_state(msg, ns, (float(r.angle),))


def steering_from_msg(msg: JointState) -> SteeringReading:
    """The front-wheel angle; :class:`BadMessage` on a wrong name or length, a non-finite value or
    an angle outside the sensor range."""
    _check_joint_state("steering", msg, STEER_NAMES, False)
    _in_range("steering", "steering.position", msg.position)
    return SteeringReading(ns_to_s(time_to_ns(msg.header.stamp)), float(msg.position[0]))


def slider_to_msg(ns: int, r: SliderReading, applied: Sequence[float] = ()) -> JointState:
    """``/udv/slider/joint_states`` stamped ``ns``: SLIDER_NAMES, position [m], velocity [m/s] and
    the ``applied`` voltage [V] as effort (:func:`fill_slider`)."""
    return fill_slider(_joint_state(SLIDER_NAMES), ns, r, applied)


def fill_slider(msg: JointState, ns: int, r: SliderReading, applied: Sequence[float] = ()) -> JointState:
    """Position, velocity and the applied voltage (``effort``) of both sliders."""
    return fill_joint_state(msg, ns, r.position, r.velocity, applied)


def slider_from_msg(msg: JointState) -> SliderReading:
    """The slider encoders; :class:`BadMessage` on wrong names or lengths, a non-finite value or a
    position or speed outside the sensor range."""
    _check_joint_state("slider", msg, SLIDER_NAMES, True)
    _in_range("slider", "slider.position", msg.position)
    _in_range("slider", "slider.velocity", msg.velocity)
    return SliderReading(ns_to_s(time_to_ns(msg.header.stamp)), tuple(msg.position), tuple(msg.velocity))


# -- IMU -------------------------------------------------------------------------

def imu_to_msg(ns: int, r: ImuReading, frame: str = "base_link") -> Imu:
    """``/udv/imu`` stamped ``ns`` in ``frame``: rates [rad/s] and accelerations [m/s^2], no
    orientation (``orientation_covariance[0] = -1``)."""
    msg = Imu()
    msg.header.frame_id = frame
    msg.orientation_covariance[0] = -1.0  # no orientation estimate (REP-145)
    return fill_imu(msg, ns, r)


def fill_imu(msg: Imu, ns: int, r: ImuReading) -> Imu:
    """Stamp and rates/accelerations of an :func:`imu_to_msg` message, in place."""
    set_stamp(msg.header.stamp, ns)
    w, a = msg.angular_velocity, msg.linear_acceleration
    w.x, w.y, w.z = float(r.roll_rate), float(r.pitch_rate), float(r.yaw_rate)
    a.x, a.y, a.z = float(r.accel_x), float(r.accel_y), float(r.accel_z)
    return msg


def imu_from_msg(msg: Imu) -> ImuReading:
    """The IMU's rates [rad/s] and accelerations [m/s^2]; :class:`BadMessage` on a non-finite value
    or one outside the sensor range (the orientation is not read)."""
    w, a = msg.angular_velocity, msg.linear_acceleration
    _finite("imu", (w.x, w.y, w.z, a.x, a.y, a.z))
    _in_range("imu", "imu.angular_velocity", (w.x, w.y, w.z))
    _in_range("imu", "imu.linear_acceleration", (a.x, a.y, a.z))
    return ImuReading(ns_to_s(time_to_ns(msg.header.stamp)), w.z, a.x, a.y, w.x, w.y, a.z)


# -- drive status ----------------------------------------------------------------------

def drive_status_level(s: DriveStatus) -> bytes:
    """The drive's diagnostic level: ERROR on a fault, OK enabled, WARN disabled."""
    return DiagnosticStatus.ERROR if s.fault else (DiagnosticStatus.OK if s.enabled else DiagnosticStatus.WARN)


def drive_status_to_msg(ns: int, s: DriveStatus) -> DiagnosticArray:
    """``/udv/slider/drive_status`` stamped ``ns``: one status ``slider_drive`` with the keys
    enabled, fault and stopping (:func:`fill_drive_status`)."""
    arr = DiagnosticArray()
    st = DiagnosticStatus()
    st.name = "slider_drive"
    st.hardware_id = "com_slider"
    st.values = [KeyValue(key="enabled"), KeyValue(key="fault"), KeyValue(key="stopping")]
    arr.status = [st]
    return fill_drive_status(arr, ns, s)


def fill_drive_status(arr: DiagnosticArray, ns: int, s: DriveStatus) -> DiagnosticArray:
    """Stamp, level, message and values of a :func:`drive_status_to_msg` message, in place."""
    set_stamp(arr.header.stamp, ns)
    st = arr.status[0]
    st.level = drive_status_level(s)
    st.message = "fault" if s.fault else ("enabled" if s.enabled else "disabled")
    if s.stopping:
        st.message += "; stopping after this step"
    st.values[0].value = "true" if s.enabled else "false"
    st.values[1].value = "true" if s.fault else "false"
    st.values[2].value = "true" if s.stopping else "false"
    return arr


def drive_status_from_msg(msg: DiagnosticArray) -> DriveStatus:
    """The status named ``slider_drive``; :class:`BadMessage` when there is none, or when
    enabled or fault (or stopping, which may be left out: false) is not 'true' or 'false'."""
    for st in msg.status:
        if st.name == "slider_drive":
            kv = {k.key: k.value for k in st.values}
            # stopping is optional: a lower computer (or a bag) from before it never stops in order.
            if (kv.get("enabled") not in ("true", "false") or kv.get("fault") not in ("true", "false")
                    or kv.get("stopping", "false") not in ("true", "false")):
                raise BadMessage(f"drive_status: keys enabled/fault (and stopping, if given) must be "
                                 f"'true' or 'false', got {kv}")
            return DriveStatus(ns_to_s(time_to_ns(msg.header.stamp)), kv["enabled"] == "true",
                               kv["fault"] == "true", stopping=kv.get("stopping") == "true")
    raise BadMessage("drive_status: no status named 'slider_drive'")


# -- commands --------------------------------------------------------------------------

def _array(values: Sequence[float], label: str) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(values), stride=len(values))]
    msg.data = [float(v) for v in values]
    return msg


SLIDER_CMD_LABEL = ",".join(SLIDER_NAMES)
DRIVE_CMD_LABEL = "speed,front_wheel_angle,slider_enable"


def slider_cmd_to_msg(c: SliderCommand) -> Float64MultiArray:
    """A slider command: the voltages ``[u_x, u_y]`` [V], dim label SLIDER_CMD_LABEL."""
    return _array(c.voltage, SLIDER_CMD_LABEL)


def slider_cmd_from_msg(msg: Float64MultiArray, limit: float) -> SliderCommand:
    """Validate a forward command: 2 finite voltages within +-limit."""
    data = list(msg.data)
    if len(data) != 2:
        raise BadMessage(f"slider command: expected 2 voltages [u_x, u_y], got {len(data)}")
    _finite("slider command", data)
    for v in data:
        if abs(v) > limit:
            raise BadMessage(f"slider command: {v:.6g} V is beyond the {limit:g} V limit")
    return SliderCommand((data[0], data[1]))


def drive_cmd_values(c: DriveCommand) -> tuple[float, float, float]:
    """The drive command's ``data``: [speed m/s, front-wheel angle rad, switch 0/1]."""
    return (c.speed, c.front_wheel_angle, 1.0 if c.slider_enable else 0.0)


def drive_cmd_to_msg(c: DriveCommand) -> Float64MultiArray:
    """``/udv/cmd_drive``: :func:`drive_cmd_values`, dim label DRIVE_CMD_LABEL."""
    return _array(drive_cmd_values(c), DRIVE_CMD_LABEL)


def drive_cmd_from_msg(msg: Float64MultiArray, max_speed: float, max_angle: float) -> DriveCommand:
    """Validate a driver command: 3 finite values, speed within +-max_speed [m/s], angle within
    +-max_angle [rad], the switch 0 or 1."""
    data = list(msg.data)
    if len(data) != 3:
        raise BadMessage(f"drive command: expected 3 values [speed, angle, enable], got {len(data)}")
    _finite("drive command", data)
    speed, angle, enable = data
    if abs(speed) > max_speed:
        raise BadMessage(f"drive command: speed {speed:.6g} m/s beyond the {max_speed:g} m/s limit")
    if abs(angle) > max_angle:
        raise BadMessage(f"drive command: angle {angle:.6g} rad beyond the {max_angle:g} rad limit")
    if enable not in (0.0, 1.0):
        raise BadMessage(f"drive command: enable must be 0 or 1, got {enable!r}")
    return DriveCommand(speed, angle, enable == 1.0)


def float_array(values: Sequence[float], labels: Sequence[str]) -> Float64MultiArray:
    """Telemetry array with one labelled dimension per entry."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(labels), size=len(values), stride=len(values))]
    msg.data = [float(v) for v in values]
    return msg


def mode_msg(mode: int) -> UInt8:
    """``/udv/mode``: the automaton's mode as a ``UInt8``."""
    return UInt8(data=int(mode))


def transition_msg(name: str, src: int, dst: int, t: float) -> String:
    """``/udv/mode_transitions``: ``'S31 Q3->Q1 t=6.215'``, ``t`` the supervisor's step time [s]
    (to the millisecond); read back with :func:`transition_from_text`."""
    return String(data=f"{name} Q{int(src)}->Q{int(dst)} t={t:.3f}")


@dataclass(frozen=True)
class TransitionRecord:
    """One mode transition as ``/udv/mode_transitions`` carries it (:func:`transition_msg`)."""

    name: str
    source: int
    target: int
    t: float


_TRANSITION_TEXT = re.compile(r"(\S+) Q(\d)->Q(\d) t=([-+0-9.eE]+)")


def transition_from_text(text: str) -> TransitionRecord:
    """The inverse of :func:`transition_msg`'s text; :class:`BadMessage` for any other text."""
    m = _TRANSITION_TEXT.fullmatch(text.strip())
    if m is None:
        raise BadMessage(f"mode transition: expected 'NAME Qa->Qb t=SECONDS', got {text[:80]!r}")
    t = float(m.group(4))
    if not math.isfinite(t):
        raise BadMessage(f"mode transition: non-finite time in {text[:80]!r}")
    return TransitionRecord(m.group(1), int(m.group(2)), int(m.group(3)), t)


def frame_from_parts(imu: ImuReading, wheels: WheelReading, steering: SteeringReading,
                     slider: SliderReading, drive: DriveStatus) -> SensorFrame:
    """One step's readings as a :class:`SensorFrame`, stamped with the IMU's stamp."""
    return SensorFrame(imu.stamp, imu, wheels, steering, slider, drive)


# -- humanoid state: leg encoders, load cells, gait clock, ZMP ---------------------------

#: Leg joint names, right leg then left, each in udv_model.humanoid's order.
LEG_JOINT_NAMES = tuple(f"{side}_{j}" for side in ("right", "left")
                        for j in ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll"))
#: Smallest load-cell reading that is not a sensor fault [N] (noise around an unloaded cell).
LOAD_CELL_MIN = -100.0
GAIT_WALKING, GAIT_IDLE = "walking", "idle"


@dataclass(frozen=True)
class LegReading:
    """Leg joint encoders: 12 angles [rad] and speeds [rad/s], LEG_JOINT_NAMES order."""

    stamp: float
    position: tuple[float, ...]
    velocity: tuple[float, ...]


@dataclass(frozen=True)
class LoadCellReading:
    """The soles' eight load cells [N], udv_model.load_cells.CELL_NAMES order."""

    stamp: float
    forces: tuple[float, ...]


@dataclass(frozen=True)
class GaitClock:
    """The lower computer's gait clock: walking, and at which plan time [s]."""

    stamp: float
    walking: bool
    plan_time: float


def legs_to_msg(ns: int, position: Sequence[float], velocity: Sequence[float]) -> JointState:
    """``/udv/legs/joint_states`` stamped ``ns``: LEG_JOINT_NAMES, position [rad], velocity [rad/s]."""
    return fill_legs(_joint_state(LEG_JOINT_NAMES), ns, position, velocity)


def fill_legs(msg: JointState, ns: int, position: Sequence[float], velocity: Sequence[float]) -> JointState:
    """Stamp and readings of a :func:`legs_to_msg` message, in place."""
    return fill_joint_state(msg, ns, position, velocity)


def legs_from_msg(msg: JointState) -> LegReading:
    """The leg encoders; :class:`BadMessage` on wrong names or lengths, a non-finite value or an
    angle or speed outside the sensor range."""
    _check_joint_state("legs", msg, LEG_JOINT_NAMES, True)
    _in_range("legs", "legs.position", msg.position)
    _in_range("legs", "legs.velocity", msg.velocity)
    return LegReading(ns_to_s(time_to_ns(msg.header.stamp)), tuple(msg.position), tuple(msg.velocity))


def load_cells_to_msg(ns: int, forces: Sequence[float]) -> JointState:
    """Load cells as a JointState: name = CELL_NAMES, effort = force [N], no position/velocity."""
    return fill_load_cells(_joint_state(CELL_NAMES), ns, forces)


def fill_load_cells(msg: JointState, ns: int, forces: Sequence[float]) -> JointState:
    """Stamp and forces [N] of a :func:`load_cells_to_msg` message, in place."""
    return fill_joint_state(msg, ns, (), (), forces)


def load_cells_from_msg(msg: JointState) -> LoadCellReading:
    """The load cells [N]; :class:`BadMessage` on wrong names or count, a non-finite value, or a
    force outside the sensor range or below LOAD_CELL_MIN."""
    what = "load_cells"
    if list(msg.name) != list(CELL_NAMES):
        raise BadMessage(f"{what}: cell names {list(msg.name)} != expected {list(CELL_NAMES)}")
    if len(msg.effort) != len(CELL_NAMES):
        raise BadMessage(f"{what}: {len(msg.effort)} forces (effort) for {len(CELL_NAMES)} cells")
    _finite(what, list(msg.effort))
    _in_range(what, "load_cells.effort", msg.effort)
    for v in msg.effort:
        if v < LOAD_CELL_MIN:
            raise BadMessage(f"{what}: force {v:.6g} N below {LOAD_CELL_MIN:g} N (a cell pulls: sensor fault)")
    return LoadCellReading(ns_to_s(time_to_ns(msg.header.stamp)), tuple(float(v) for v in msg.effort))


def gait_clock_to_msg(ns: int, walking: bool, plan_time_ns: int = 0) -> TimeReference:
    """``/udv/gait/clock`` stamped ``ns`` (:func:`fill_gait_clock`)."""
    return fill_gait_clock(TimeReference(), ns, walking, plan_time_ns)


def fill_gait_clock(msg: TimeReference, ns: int, walking: bool, plan_time_ns: int = 0) -> TimeReference:
    """Stamp, plan time and source of a gait-clock message, in place."""
    set_stamp(msg.header.stamp, ns)
    set_stamp(msg.time_ref, int(plan_time_ns) if walking else 0)
    msg.source = GAIT_WALKING if walking else GAIT_IDLE
    return msg


def gait_clock_from_msg(msg: TimeReference) -> GaitClock:
    """The gait clock, plan time [s] (0 while idle); :class:`BadMessage` on another source or
    an invalid ``time_ref``."""
    if msg.source not in (GAIT_WALKING, GAIT_IDLE):
        raise BadMessage(f"gait_clock: source must be '{GAIT_WALKING}' or '{GAIT_IDLE}', got {msg.source!r}")
    if msg.time_ref.nanosec >= 1_000_000_000 or msg.time_ref.sec < 0:
        raise BadMessage(f"gait_clock: time_ref {msg.time_ref.sec} s {msg.time_ref.nanosec} ns is not a valid time")
    walking = msg.source == GAIT_WALKING
    return GaitClock(ns_to_s(time_to_ns(msg.header.stamp)), walking,
                     ns_to_s(time_to_ns(msg.time_ref)) if walking else 0.0)


def zmp_to_msg(ns: int, xy: Sequence[float], frame: str = "odom") -> PointStamped:
    """A ZMP ``xy`` [m] stamped ``ns`` in ``frame``, z = 0."""
    msg = PointStamped()
    msg.header.stamp = ns_to_time(ns)
    msg.header.frame_id = frame
    msg.point.x, msg.point.y, msg.point.z = float(xy[0]), float(xy[1]), 0.0
    return msg


def odometry_to_msg(ns: int, state: Sequence[float], frame: str = "odom",
                    child: str = "base_link") -> Odometry:
    """The sim bridge's ground truth (``nav_msgs/Odometry``, ``frame`` -> ``child``) from the
    single-track state ``[u_x, v_y, r, psi, X, Y]``: position X, Y; yaw psi as a quaternion
    about z; body velocities u_x, v_y and yaw rate r. The covariances stay zero."""
    from nav_msgs.msg import Odometry

    ux, vy, r, psi, x, y = (float(v) for v in state)
    od = Odometry()
    od.header.stamp = ns_to_time(ns)
    od.header.frame_id = frame
    od.child_frame_id = child
    od.pose.pose.position.x = x
    od.pose.pose.position.y = y
    od.pose.pose.orientation.z = math.sin(psi / 2)
    od.pose.pose.orientation.w = math.cos(psi / 2)
    od.twist.twist.linear.x = ux
    od.twist.twist.linear.y = vy
    od.twist.twist.angular.z = r
    return od


def zmp_from_msg(msg: PointStamped) -> tuple[float, float]:
    """A ZMP's ``(x, y)`` [m]; :class:`BadMessage` on a non-finite coordinate."""
    _finite("zmp", (msg.point.x, msg.point.y, msg.point.z))
    return float(msg.point.x), float(msg.point.y)
