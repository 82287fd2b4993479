"""The whole deformable vehicle as the sim bridge plays it: car, then biped.

:class:`DeformablePlant` composes the vehicular plant
(:class:`udv_sim_bridge.plant.SimulatedPlant`) and the walking plant
(:class:`udv_sim_bridge.humanoid_plant.HumanoidPlant`) behind one step
interface, with the lower computer's gait sequencer following a
:class:`udv_sim_bridge.scenarios.WalkSchedule`. Per step ``k`` the phase is

* ``vehicle`` (before ``t_humanoid``, or no schedule): the vehicular plant
  as before; the legs are locked at the parked posture (speed 0), the load
  cells read 0 (the wheels carry the robot);
* ``standing`` (``t_humanoid`` .. ``t_init``): humanoid configuration at
  rest; the soles carry the weight (static split, centre of pressure midway
  between the soles of the gait's first sample, no noise). The lower
  computer's reconfiguration routine brings both sliders back to their rail
  centres (a PD position loop of its own, :data:`CENTRE_KP`, :data:`CENTRE_KD`,
  within the voltage limit; the supervisor holds 0 V in Q4 meanwhile), so that
  the walk starts with the battery where the gait plan assumes it, not where
  a steady turn left it (-0.29 m);
* ``initiation`` (``t_init`` .. ``t_gait``): the legs move from the parked
  posture to the gait's first posture on a smoothstep (analytic joint
  speeds): this joint motion is what the supervisor's STthetadot sees;
* ``walking`` (``walk_duration`` from ``t_gait``): the humanoid plant, from
  its first sample, exactly as :func:`udv_supervisor.walk_loop.run_walking`
  drives it (same duration, step, seed and disturbances, one ``observe``
  and one ``step`` per control step), so the graph reproduces the library
  loop; joint speeds are backward differences of the joint angles;
* ``stopped``: the humanoid plant stays in charge; its legs stand still at
  the plan's last sample.

The sliders belong to the vehicular plant until the gait starts; then their
state is handed to the humanoid plant (both are Eq. 4 with the same rail
guard). While the stability-control switch is off no voltage is applied.
The vehicular plant keeps running in every phase (IMU, wheels and steering
keep their sensors; the wheels stand still when the driver says speed 0).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from udv_model import humanoid, load_cells
from udv_model.signals import HOLD, DriveCommand, SensorFrame, SliderCommand, SliderReading
from udv_sim_bridge.humanoid_plant import HumanoidPlant, WalkDisturbances, WalkFrame
from udv_sim_bridge.plant import PlantParams, PlantTruth, SimulatedPlant
from udv_sim_bridge.scenarios import WalkSchedule, smoothstep

PHASES = ("vehicle", "standing", "initiation", "walking", "stopped")
#: Slider centring while standing: x'' = -a x' + b0 u with u = -kp x - kd x'
#: is critically damped at 4 rad/s for a = 1.92 1/s, b0 = 0.08 m/(s^2 V):
#: kp = 16 / b0 = 200 V/m, kd = (8 - a) / b0 = 76 V s/m (saturates at 24 V
#: for offsets above 0.12 m; 0.29 m is centred to 1 mm in about 1.4 s).
CENTRE_KP = 200.0
CENTRE_KD = 76.0


@dataclass(frozen=True)
class HumanoidObservation:
    """What the humanoid state's sensors give at one step."""

    phase: str
    leg_position: np.ndarray  # (12,) rad, right then left
    leg_velocity: np.ndarray  # (12,) rad/s
    load_cells: np.ndarray  # (8,) N, CELL_NAMES order
    walking: bool  # the gait clock runs
    plan_time_ns: int  # plan time the legs are at (0 unless walking)
    walk_frame: WalkFrame | None  # the humanoid plant's frame (walking, stopped)


class DeformablePlant:
    """Vehicle + humanoid plant + gait sequencer (module docstring)."""

    def __init__(self, params: PlantParams = PlantParams(), schedule: WalkSchedule | None = None,
                 disturbances: WalkDisturbances = WalkDisturbances(), initial_speed: float = 0.0) -> None:
        self.p = params
        self.vehicle = SimulatedPlant(params)
        self.vehicle.reset(params.seed, initial_speed)
        self.step_ns = self.vehicle.step_ns
        self.dt = self.vehicle.dt
        self.schedule = schedule
        self.k = 0
        self.humanoid: HumanoidPlant | None = None
        self.applied = (0.0, 0.0)
        hp = humanoid.DEFAULT_HUMANOID
        _, qr, ql = humanoid.standing_posture(hp)
        self.q_park = np.concatenate([qr, ql])
        self.q_prev = self.q_park.copy()
        if schedule is not None:
            schedule.validate()
            # The same construction as the library loop: duration, 1 / rate, seed.
            rate_dt = 1.0 / params.control_rate_hz
            self.humanoid = HumanoidPlant(schedule.walk_duration, rate_dt, params.seed, disturbances)
            h = self.humanoid
            self.q_gait0 = h.q.copy()
            left, right = tuple(h.plan.sole_left[h.k0]), tuple(h.plan.sole_right[h.k0])
            mid = (0.5 * (left[0] + right[0]), 0.5 * (left[1] + right[1]))
            self.standing_cells = load_cells.cell_forces(h.m_total * h.hp.g, mid, left, right, h.sole)
            r = lambda t: int(round(t / self.dt))  # noqa: E731
            self.k_humanoid, self.k_init = r(schedule.t_humanoid), r(schedule.t_init)
            self.k_gait = r(schedule.t_gait)
            self.n_walk = r(schedule.walk_duration)

    # -- time ----------------------------------------------------------------
    @property
    def time_ns(self) -> int:
        """Plant time [ns]: steps taken times ``step_ns``."""
        return self.k * self.step_ns

    @property
    def interventions(self) -> dict[str, int]:
        """The lower computer's interventions: the vehicular plant's, then the humanoid plant's
        with a ``walking.`` prefix (a new dict)."""
        out = dict(self.vehicle.interventions)
        if self.humanoid is not None:
            for k, v in self.humanoid.interventions.items():
                out[f"walking.{k}"] = v
        return out

    def phase(self, k: int | None = None) -> str:
        """The phase (:data:`PHASES`, module docstring) at step ``k`` (None: the current step)."""
        k = self.k if k is None else k
        if self.schedule is None or k < self.k_humanoid:
            return "vehicle"
        if k < self.k_init:
            return "standing"
        if k < self.k_gait:
            return "initiation"
        if k < self.k_gait + self.n_walk:
            return "walking"
        return "stopped"

    # -- interface --------------------------------------------------------------
    def observe(self) -> tuple[SensorFrame, HumanoidObservation]:
        """Both sensor sets at the current step (noise drawn once per call)."""
        frame = self.vehicle.observe()
        ph = self.phase()
        zeros12 = np.zeros(12)
        if ph == "vehicle":
            return frame, HumanoidObservation(ph, self.q_park.copy(), zeros12, np.zeros(8), False, 0, None)
        if ph == "standing":
            return frame, HumanoidObservation(ph, self.q_park.copy(), zeros12, self.standing_cells.copy(),
                                              False, 0, None)
        if ph == "initiation":
            T = (self.k_gait - self.k_init) * self.dt
            t = (self.k - self.k_init) * self.dt
            s = t / T
            dq = self.q_gait0 - self.q_park
            q = self.q_park + smoothstep(t, 0.0, T) * dq
            qd = 6.0 * s * (1.0 - s) / T * dq
            self.q_prev = q
            return frame, HumanoidObservation(ph, q, qd, self.standing_cells.copy(), False, 0, None)
        h = self.humanoid
        wf = h.observe()
        qd = (wf.joints - self.q_prev) / self.dt
        self.q_prev = wf.joints
        walking = ph == "walking"
        plan_ns = min(h.k, h.n - 1) * self.step_ns if walking else 0
        sl = SliderReading(frame.stamp, wf.slider_position, wf.slider_velocity)
        frame = replace(frame, slider=sl, drive=replace(frame.drive, applied_voltage=self.applied))
        return frame, HumanoidObservation(ph, wf.joints, qd, wf.load_cells, walking, plan_ns, wf)

    def step(self, command: SliderCommand, drive: DriveCommand) -> None:
        """Apply the command for one control period and advance time: to the humanoid plant
        while walking or stopped (0 V with the switch off), the slider centring loop instead of
        ``command`` while standing with the switch on, else to the vehicular plant; the
        vehicular plant steps in every phase. The gait's first step hands the sliders over."""
        ph = self.phase()
        if ph in ("walking", "stopped"):
            h = self.humanoid
            u = command.voltage if drive.slider_enable else (0.0, 0.0)
            h.step((float(u[0]), float(u[1])))
            self.applied = h.applied
            self.vehicle.step(HOLD, drive)
        elif ph == "standing" and drive.slider_enable:
            s = self.vehicle.s
            u = [float(np.clip(-CENTRE_KP * s[i, 0] - CENTRE_KD * s[i, 1], -ax.u_max, ax.u_max))
                 for i, ax in enumerate(self.vehicle.sliders.axes)]
            self.vehicle.step(SliderCommand((u[0], u[1])), drive)
            self.applied = self.vehicle.applied
        else:
            self.vehicle.step(command, drive)
            self.applied = self.vehicle.applied
        self.k += 1
        if self.schedule is not None and self.k == self.k_gait:
            # The gait starts: the humanoid plant takes over the sliders' state.
            self.humanoid.take_sliders(self.vehicle.s)

    def truth(self) -> PlantTruth:
        """The vehicular plant's truth, with the humanoid plant's sliders and applied voltages
        while walking or stopped."""
        tr = self.vehicle.truth()
        if self.phase() in ("walking", "stopped"):
            s = self.humanoid.s
            tr = replace(tr, slider_position=(float(s[0, 0]), float(s[1, 0])),
                         slider_velocity=(float(s[0, 1]), float(s[1, 1])), applied_voltage=self.applied)
        return tr
