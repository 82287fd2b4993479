"""The topic contract: the single definition of every topic of the graph.

Name, standard message type, units (SI, REP-103), frame, rate, QoS,
publisher and subscribers. Nodes take names, types and QoS from here and
nowhere else; the README's table is generated from it (``udv topics``), so
that a lower computer can implement its side from the README alone.
"""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile,
                       ReliabilityPolicy)

#: Control-loop data: every message counts (lockstep waits for it), so
#: reliable. Volatile, so that a restarted node never acts on a stale
#: message; the sim bridge starts stepping only once the graph is matched.
QOS_CONTROL = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: Latched state (mode, transitions): late joiners get the current value.
QOS_LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
QOS_LATCHED_LOG = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock: reliable so that lockstep never loses a tick.
QOS_CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
#: /diagnostics as in diagnostic_updater.
QOS_DIAG = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

#: History of every volatile topic's publisher (see Topic.pub_qos).
PUBLISHER_DEPTH = 2000
#: The recorder reports its progress (``/udv/recorder/progress``) every this many steps it has
#: written; a recorded lockstep run waits while it is too far behind (the sim bridge's
#: ``recorder_lag_steps``, at least this and at most half of PUBLISHER_DEPTH).
RECORDER_PROGRESS_EVERY = 100

QOS_NAMES = {"control": QOS_CONTROL, "latched": QOS_LATCHED,
             "latched-log": QOS_LATCHED_LOG, "clock": QOS_CLOCK, "diagnostics": QOS_DIAG}


@dataclass(frozen=True)
class Topic:
    """One row of the contract."""

    key: str
    name: str
    type_name: str  # e.g. "sensor_msgs/msg/Imu"
    qos: str  # key of QOS_NAMES
    publisher: str
    subscribers: str
    rate: str
    frame: str
    units: str
    description: str

    @property
    def qos_profile(self) -> QoSProfile:
        """The topic's contract QoS (``QOS_NAMES[qos]``), the readers'."""
        return QOS_NAMES[self.qos]

    @property
    def pub_qos(self) -> QoSProfile:
        """The publishers' QoS: the topic's, with a history of PUBLISHER_DEPTH.

        A reliable writer can only resend what its history still holds. A
        reader stalled for a moment (the recorder flushing a chunk) gets the
        gap resent from this history, so a deep writer history loses nothing,
        while the controllers' readers stay shallow (they want the latest).
        """
        from copy import copy

        q = copy(self.qos_profile)
        if q.durability == DurabilityPolicy.VOLATILE:
            q.depth = max(q.depth, PUBLISHER_DEPTH)
        return q

    @property
    def msg_class(self) -> type:
        """The message class that ``type_name`` names (its package's ``msg`` module imported)."""
        pkg, _, cls = self.type_name.split("/")
        module = __import__(f"{pkg}.msg", fromlist=[cls])
        return getattr(module, cls)


_T = Topic
TOPICS: tuple[Topic, ...] = (
    _T("clock", "/clock", "rosgraph_msgs/msg/Clock", "clock", "udv_sim_bridge (lockstep only)",
       "all nodes (use_sim_time)", "control rate", "-", "s",
       "Simulation time. The sim bridge owns the clock in lockstep and publishes it before each step's sensors."),
    _T("imu", "/udv/imu", "sensor_msgs/msg/Imu", "control", "lower computer / udv_sim_bridge",
       "udv_steering_ctrl, recorder", "control rate", "base_link",
       "angular_velocity rad/s, linear_acceleration m/s^2",
       "IMU on the rear body's bottom plate (section 6.1). angular_velocity.z is the yaw rate. orientation_covariance[0] = -1 (no orientation)."),
    _T("wheels", "/udv/wheels/joint_states", "sensor_msgs/msg/JointState", "control",
       "lower computer / udv_sim_bridge", "udv_supervisor, udv_steering_ctrl, recorder", "control rate",
       "-", "position rad, velocity rad/s",
       "Hub-motor encoders, names wheel_fl, wheel_fr, wheel_rl, wheel_rr (exactly 4)."),
    _T("steering", "/udv/steering/joint_states", "sensor_msgs/msg/JointState", "control",
       "lower computer / udv_sim_bridge", "udv_supervisor, udv_steering_ctrl, recorder", "control rate",
       "-", "position rad (positive = left turn)", "Front-wheel angle delta, name front_steer (exactly 1)."),
    _T("slider", "/udv/slider/joint_states", "sensor_msgs/msg/JointState", "control",
       "lower computer / udv_sim_bridge", "udv_supervisor, udv_steering_ctrl, recorder", "control rate",
       "base_link (X slider + = rearward)", "position m, velocity m/s, effort = applied voltage V",
       "COM slider encoders, names slider_x, slider_y (exactly 2). Position 0 = rail centre."),
    _T("legs", "/udv/legs/joint_states", "sensor_msgs/msg/JointState", "control",
       "lower computer / udv_sim_bridge", "udv_supervisor (STthetadot), recorder", "control rate", "-",
       "position rad, velocity rad/s",
       "Leg joint encoders, exactly 12, names convert.LEG_JOINT_NAMES: right then left leg, each hip_yaw, hip_roll, "
       "hip_pitch, knee, ankle_pitch, ankle_roll (udv_model.humanoid's order). Velocity is what STthetadot uses."),
    _T("load_cells", "/udv/feet/load_cells", "sensor_msgs/msg/JointState", "control",
       "lower computer / udv_sim_bridge", "udv_walking_ctrl, recorder", "control rate", "sole corners (see meaning)",
       "effort = normal force N (compression +)",
       "The soles' eight load cells (section 6.1) as a JointState: name = udv_model.load_cells.CELL_NAMES "
       "(left_toe_out .. right_heel_in), effort = force per cell, position and velocity empty. A lifted sole reads 0; "
       "in the vehicular state all eight read 0. Where the cells are follows from the gait plan at the gait clock's plan time."),
    _T("gait_clock", "/udv/gait/clock", "sensor_msgs/msg/TimeReference", "control",
       "lower computer / udv_sim_bridge", "udv_walking_ctrl, recorder", "control rate", "-", "s",
       "The lower computer's gait clock (it plays the gait plan on the leg servos): source 'walking' = the legs are at "
       "plan time time_ref of the shared gait plan this step; source 'idle' = no gait is playing (time_ref 0). "
       "Stamped like the sensors of the same step. See GAIT_CLOCK_CONVENTION."),
    _T("drive_status", "/udv/slider/drive_status", "diagnostic_msgs/msg/DiagnosticArray", "control",
       "lower computer / udv_sim_bridge", "udv_supervisor, recorder", "control rate", "-", "-",
       "Slider drive status, one status named 'slider_drive' with keys enabled (true/false), fault (true/false) and stopping (true/false, optional: true on the last step before the lower computer stops in order, so that the silence after it is the planned end). Stamped like the sensors of the same step."),
    _T("voltage_cmd", "/udv/slider/voltage_cmd", "std_msgs/msg/Float64MultiArray", "control",
       "udv_supervisor (arbiter)", "lower computer / udv_sim_bridge, recorder",
       "one per sensor step", "-", "V",
       "The one slider command the lower computer obeys: [u_x, u_y] (forward_command_controller convention, dim label 'slider_x,slider_y'). |u| <= voltage limit, finite."),
    _T("steering_cmd", "/udv/steering_ctrl/slider_cmd", "std_msgs/msg/Float64MultiArray", "control",
       "udv_steering_ctrl (while active)", "udv_supervisor, recorder", "one per sensor step while active", "-", "V",
       "Steering controller's request [u_x, u_y]; Y is always 0 (Q1 drives only the X slider)."),
    _T("steering_state", "/udv/steering_ctrl/state", "std_msgs/msg/Float64MultiArray", "control",
       "udv_steering_ctrl (while active)", "recorder", "one per sensor step while active", "-",
       "see labels", "Telemetry [t s, K s^2/m^2, K_d, Ke, Kec, kp, ki, kd, u_x V, K_measured (NaN = not steady)]; dim labels name each entry."),
    _T("walking_cmd", "/udv/walking_ctrl/slider_cmd", "std_msgs/msg/Float64MultiArray", "control",
       "udv_walking_ctrl (while active)", "udv_supervisor, recorder", "one per sensor step while active", "-", "V",
       "Walking controller's request [u_x, u_y] (Q2 drives both sliders). 0 V while the gait clock is idle or the "
       "step's input was bad. The supervisor forwards it to /udv/slider/voltage_cmd in Q2 only."),
    _T("walking_state", "/udv/walking_ctrl/state", "std_msgs/msg/Float64MultiArray", "control",
       "udv_walking_ctrl (while active)", "recorder", "one per sensor step while active", "-", "see labels",
       "Telemetry; dim label lists the entries: [plan_time s, walking 0/1, ok 0/1, then per axis x, y: "
       "e m, ec m/s, level 1..5 (0 = not computed), zeta, xi, gamma, yd m (VUFC output), "
       "target m (ADRC tracked slider target rd1), u V]. NaN where the step held."),
    _T("zmp_desired", "/udv/walking_ctrl/zmp_desired", "geometry_msgs/msg/PointStamped", "control",
       "udv_walking_ctrl (while active and walking)", "recorder", "one per walking step", "odom (the gait plan's world frame)",
       "m", "The gait's ideal ZMP (udv_model.gait plan, zmp_desired) at the step's plan time; z = 0 (ground)."),
    _T("zmp_measured", "/udv/walking_ctrl/zmp_measured", "geometry_msgs/msg/PointStamped", "control",
       "udv_walking_ctrl (while active and walking)", "recorder", "one per walking step with a valid COP",
       "odom (the gait plan's world frame)", "m",
       "Measured ZMP: the centre of pressure of the eight load cells placed where the plan puts the soles."),
    _T("cmd_drive", "/udv/cmd_drive", "std_msgs/msg/Float64MultiArray", "control",
       "udv_driver (scenario) or an operator", "lower computer / udv_sim_bridge, recorder", "control rate",
       "-", "m/s, rad, 0/1",
       "Driver input [speed m/s, front-wheel angle rad, stability-control switch 0/1]. The lower computer forwards the switch to the slider drive."),
    _T("mode", "/udv/mode", "std_msgs/msg/UInt8", "latched", "udv_supervisor", "any", "on change", "-", "-",
       "Current mode of the hybrid automaton: 1 = Q1 steady-state steering, 2 = Q2 walking, 3 = Q3 straight driving, 4 = Q4 parked."),
    _T("transitions", "/udv/mode_transitions", "std_msgs/msg/String", "latched-log", "udv_supervisor", "any",
       "on change", "-", "-", "Each transition as 'S31 Q3->Q1 t=12.345'."),
    _T("recorder_ready", "/udv/recorder/ready", "std_msgs/msg/Bool", "latched", "udv_recorder",
       "udv_sim_bridge (lockstep start), recorder", "once", "-", "-",
       "True once every recorded topic that the sim bridge cannot check itself has a matched publisher: a lockstep run starts only then, so the bag misses nothing."),
    _T("recorder_progress", "/udv/recorder/progress", "rosgraph_msgs/msg/Clock", "control", "udv_recorder (lockstep)",
       "udv_sim_bridge (lockstep back-pressure), recorder", "every 100 steps written", "-", "s",
       "The time of the newest step (its /clock) the recorder has written. A recorded lockstep run waits while the "
       "recorder is more than recorder_lag_steps (1000) steps behind, so that no publisher's history (2000) drops a "
       "message the recorder has not received."),
    _T("sim_zmp", "/udv/sim/zmp", "geometry_msgs/msg/PointStamped", "control", "udv_sim_bridge (simulation only)",
       "recorder, udv report (Fig. 13)", "every step while the humanoid plant runs", "odom (the gait plan's world frame)",
       "m", "Simulated (true) ZMP: Eq. 15 over the multi-body model with the sliders and the pushes. Ground truth "
       "for comparison with the load-cell ZMP; no controller reads it, and a lower computer does not have it."),
    _T("ground_truth", "/udv/sim/ground_truth", "nav_msgs/msg/Odometry", "control", "udv_sim_bridge",
       "recorder", "control rate / ground_truth_decimation", "odom -> base_link", "m, rad, m/s, rad/s",
       "Simulated truth (pose, body velocities). Not available on the robot; never used by a controller."),
    _T("diagnostics", "/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "diagnostics", "every node",
       "operator, recorder", "1 Hz and on events", "-", "-",
       "Node health: rejected inputs per kind, last rejection, loop statistics, lockstep state."),
)

#: How both sides agree on where the robot is in its gait (deterministic in lockstep).
GAIT_CLOCK_CONVENTION = """\
The gait plan is a shared parameter of the lower computer and of udv_walking_ctrl: udv_model.gait.plan(horizon, dt)
with the default GaitParams/HumanoidParams and dt = 1 / control rate, sampled at plan time k * dt. The lower
computer plays it on the leg servos and owns the gait clock: with every sensor step it publishes /udv/gait/clock
(sensor_msgs/TimeReference, header.stamp = the step's stamp, time_ref = the plan time the legs are at, source
'walking'; source 'idle' with time_ref 0 while no gait plays). The walking node reads the plan at sample
round(time_ref / dt): the desired ZMP (plan.zmp_desired) and the sole centres (plan.sole_left/right), hence where
the load cells are. Because the clock travels with the step's sensors (matched by stamp), no message order or mode
timing can make the two sides disagree. In simulation the lower computer starts the gait on the scenario's walk
schedule: the legs first move from the parked posture to the gait's first posture (gait initiation: the leg joints
move, so the supervisor's STthetadot flag, from /udv/legs/joint_states, takes it Q4 -> Q2), then the plan plays from
plan time k0 * dt (k0 = servo-delay samples + 2, the humanoid plant's first sample); the walking controller starts
from a reset state at the first 'walking' step and holds 0 V while the clock is idle."""

BY_KEY = {t.key: t for t in TOPICS}
BY_NAME = {t.name: t for t in TOPICS}


def topic(key: str) -> Topic:
    """The contract's row for ``key`` (KeyError for a key not in TOPICS)."""
    return BY_KEY[key]


def markdown_table() -> str:
    """The contract as the README's markdown table."""
    head = "| topic | type | QoS | publisher | subscribers | rate | frame | units | meaning |\n"
    head += "|---|---|---|---|---|---|---|---|---|\n"
    rows = []
    for t in TOPICS:
        cells = (f"`{t.name}`", f"`{t.type_name}`", t.qos, t.publisher, t.subscribers, t.rate, t.frame, t.units,
                 t.description)
        rows.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")  # a bar inside a cell
    qos = "\n\nQoS: " + "; ".join(
        f"**{k}** = {p.reliability.name.lower()}, {p.durability.name.lower()}, keep last {p.depth}"
        for k, p in QOS_NAMES.items())
    return head + "\n".join(rows) + qos + "\n"
