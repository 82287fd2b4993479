"""One plant interface, several backends (as upkie's spine does).

Controllers never know which backend they talk to: the sim bridge node and
the library loop both drive a :class:`PlantBackend` and both only see
``SensorFrame``s. :class:`SimulatedPlant` is the vehicular-state plant:
the nonlinear single-track vehicle (``udv_model.single_track``), the two COM
slider axes (Eq. 1-4, ``udv_model.slider``), a steering servo, hub-motor
wheel encoders and an IMU, with seeded sensor noise. A hardware backend
implements the same five methods over the lower computer's link.

The backend also plays the lower computer's safety role: it clamps every
voltage to the drive's limit, brakes an axis that runs toward a rail end
faster than it can still stop before the soft limit and zeroes one pushed
beyond it (``udv_model.slider.rail_guard``), and drives nothing while the
stability-control switch is off. Each such
intervention is counted in :attr:`PlantBackend.interventions`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from udv_model import single_track, slider
from udv_model.config import SEED_MAX, param
from udv_model.params import DEFAULT_SLIDER, DEFAULT_VEHICLE, SliderParams, VehicleParams
from udv_model.signals import (DriveCommand, DriveStatus, ImuReading, SensorFrame, SliderCommand,
                               SliderReading, SteeringReading, WheelReading)


@dataclass(frozen=True)
class NoiseParams:
    """Sensor noise of :class:`SimulatedPlant` (1 sigma each); the sim bridge's ``plant.noise.*`` parameters."""

    yaw_rate: float = param(0.002, "IMU yaw-rate noise (1 sigma)", lo=0.0, hi=1.0, unit="rad/s")
    accel: float = param(0.02, "IMU acceleration noise (1 sigma)", lo=0.0, hi=10.0, unit="m/s^2")
    wheel_speed: float = param(0.02, "wheel-encoder speed noise (1 sigma)", lo=0.0, hi=10.0, unit="rad/s")
    steering: float = param(1e-4, "steering-encoder noise (1 sigma)", lo=0.0, hi=0.1, unit="rad")
    slider_position: float = param(1e-5, "slider-encoder position noise (1 sigma)", lo=0.0, hi=0.01, unit="m")
    slider_velocity: float = param(1e-4, "slider-encoder velocity noise (1 sigma)", lo=0.0, hi=1.0, unit="m/s")


@dataclass(frozen=True)
class PlantParams:
    """Parameters of :class:`SimulatedPlant`; the sim bridge's ``plant.*`` parameters."""

    control_rate_hz: float = param(1000.0, "step rate: sensors out, commands in", lo=1.0, hi=10000.0, unit="Hz")
    substeps: int = param(1, "integration substeps per control step", lo=1, hi=100)
    seed: int = param(0, "seed of the sensor noise", lo=0, hi=SEED_MAX)
    steering_time_constant: float = param(0.05, "steer-by-wire servo time constant", lo=0.0, hi=2.0, unit="s")
    max_speed: float = param(40.0, "largest accepted speed command", lo=0.1, hi=100.0, unit="m/s")
    max_front_wheel_angle: float = param(0.6, "largest accepted front-wheel angle", lo=0.01, hi=1.2, unit="rad")
    noise: NoiseParams = field(default_factory=NoiseParams)


@dataclass(frozen=True)
class PlantTruth:
    """The true state at one step, noise-free: time [s], single-track state, sliders [m, m/s],
    front-wheel angle [rad] and the voltages [V] applied after the lower computer's limits."""

    t: float
    state: tuple[float, ...]  # single-track [u_x, v_y, r, psi, X, Y]
    slider_position: tuple[float, float]
    slider_velocity: tuple[float, float]
    front_wheel_angle: float
    applied_voltage: tuple[float, float]


class PlantBackend(ABC):
    """What the controllers' side of the graph needs from a plant."""

    dt: float
    step_ns: int
    interventions: dict[str, int]

    @abstractmethod
    def reset(self, seed: int | None = None, initial_speed: float = 0.0) -> None:
        """Back to time 0, noise seeded with ``seed`` (None: the configured one), the vehicle at
        ``initial_speed`` [m/s]."""

    @abstractmethod
    def observe(self) -> SensorFrame:
        """The sensors at the current time (noise drawn once per call)."""

    @abstractmethod
    def step(self, command: SliderCommand, drive: DriveCommand) -> None:
        """Apply the command for one control period and advance time."""

    @abstractmethod
    def truth(self) -> PlantTruth:
        """The true state at the current time (no noise), for evaluation."""

    def close(self) -> None:  # pragma: no cover - nothing to release in simulation
        """Release the backend's resources (nothing in simulation)."""
        pass

    @property
    @abstractmethod
    def time_ns(self) -> int:
        """Plant time [ns]: steps taken times ``step_ns``."""


class SimulatedPlant(PlantBackend):
    """The vehicular-state plant (module docstring), stepped at ``control_rate_hz``."""

    def __init__(self, params: PlantParams = PlantParams(), vehicle: VehicleParams = DEFAULT_VEHICLE,
                 sliders: SliderParams = DEFAULT_SLIDER) -> None:
        self.p = params
        self.vehicle = vehicle
        self.sliders = sliders
        self.step_ns = int(round(1e9 / params.control_rate_hz))
        self.dt = self.step_ns * 1e-9
        self._zoh = slider.ZohStepper(sliders, self.dt / params.substeps)
        self.interventions: dict[str, int] = {}
        self.reset(params.seed)

    @property
    def time_ns(self) -> int:
        return self._k * self.step_ns

    def reset(self, seed: int | None = None, initial_speed: float = 0.0) -> None:
        """Back to time 0: noise seeded with ``seed`` (None: ``params.seed``), the vehicle at
        ``initial_speed`` [m/s] straight ahead, sliders centred at rest, the slider drive
        disabled. :attr:`interventions` keeps its counts."""
        self.rng = np.random.default_rng(self.p.seed if seed is None else seed)
        self._k = 0
        self.x = single_track.initial_state(speed=initial_speed)
        self.s = np.zeros((2, 2))  # rows X, Y: [position, velocity]
        self.delta = 0.0
        self.wheel_angle = (0.0, 0.0, 0.0, 0.0)  # FL, FR, RL, RR [rad]
        self.enabled = False
        self.applied = (0.0, 0.0)
        self._last_inputs = single_track.Inputs(initial_speed, 0.0, 0.0)

    def _count(self, what: str) -> None:
        self.interventions[what] = self.interventions.get(what, 0) + 1

    @property
    def x(self) -> np.ndarray:
        """The single-track state ``[u_x, v_y, r, psi, X, Y]`` (a copy)."""
        return np.array(self._x)

    @x.setter
    def x(self, state) -> None:
        self._x = tuple(float(v) for v in np.asarray(state, float).reshape(single_track.N_STATES))

    def _wheel_speeds(self, x=None) -> tuple[float, float, float, float]:
        """FL, FR, RL, RR [rad/s] (plain floats: the step calls it at every substep)."""
        x = self._x if x is None else x
        u, r = x[single_track.UX], x[single_track.R]
        half = 0.5 * self.vehicle.track_width * r
        rw = self.vehicle.wheel_radius
        left, right = (u - half) / rw, (u + half) / rw
        return left, right, left, right

    def observe(self) -> SensorFrame:
        t = self.time_ns * 1e-9
        n = self.p.noise
        # One draw of the noise stream per step, as plain floats (the same values, in the same
        # order of operations, as the arrays it was worked out in until session 14).
        z = self.rng.standard_normal(15).tolist()
        ax, ay = single_track.imu_accelerations_one(self._x, self._last_inputs, self.vehicle)
        r = self._x[single_track.R]
        imu = ImuReading(t, r + n.yaw_rate * z[0], float(ax) + n.accel * z[1], float(ay) + n.accel * z[2],
                         n.yaw_rate * z[3], n.yaw_rate * z[4], self.vehicle.g + n.accel * z[5])
        sw = n.wheel_speed
        w = tuple(v + sw * e for v, e in zip(self._wheel_speeds(), z[6:10]))
        wheels = WheelReading(t, self.wheel_angle, w)
        steering = SteeringReading(t, self.delta + n.steering * z[10])
        # One noise sample per encoder (X, Y): two encoders, two independent errors.
        (px, vx), (py, vy) = self.s.tolist()
        sp, sv = n.slider_position, n.slider_velocity
        sl = SliderReading(t, (px + sp * z[11], py + sp * z[12]), (vx + sv * z[13], vy + sv * z[14]))
        drive = DriveStatus(t, self.enabled, False, self.applied)
        return SensorFrame(t, imu, wheels, steering, sl, drive)

    def limit(self, command: SliderCommand) -> tuple[float, float]:
        """The lower computer's last line of defence on a slider command."""
        out = []
        state = self.s.tolist()
        for i, (u, ax) in enumerate(zip(command.voltage, self.sliders.axes)):
            # switch off: no control voltage, but the rail guard still brakes
            u, why = slider.limit_voltage(state[i][0], state[i][1], u, ax, self.enabled)
            for w in why:
                self._count(w)
            out.append(u)
        return out[0], out[1]

    def step(self, command: SliderCommand, drive: DriveCommand) -> None:
        speed = min(max(drive.speed, -self.p.max_speed), self.p.max_speed)
        angle = min(max(drive.front_wheel_angle, -self.p.max_front_wheel_angle), self.p.max_front_wheel_angle)
        self.enabled = bool(drive.slider_enable)
        self.applied = self.limit(command)
        h = self.dt / self.p.substeps
        tau = self.p.steering_time_constant
        blend = 1.0 if tau == 0 else 1.0 - math.exp(-h / tau)
        (ux, vx), (uy, vy) = self.s.tolist()
        x = self._x
        for _ in range(self.p.substeps):
            self.wheel_angle = tuple(a + h * w for a, w in zip(self.wheel_angle, self._wheel_speeds(x)))
            # slider.step and single_track.step at h, in plain floats (the same arithmetic)
            ux, vx = self._zoh.step_one(ux, vx, self.applied[0], 0)
            uy, vy = self._zoh.step_one(uy, vy, self.applied[1], 1)
            self.delta += blend * (angle - self.delta)
            self._last_inputs = single_track.Inputs(speed, self.delta, ux)
            x = single_track.step_one(x, self._last_inputs, h, self.vehicle)
        self.s = np.array([[ux, vx], [uy, vy]])
        self._x = x  # already a tuple of floats: not through the setter's conversion
        self._k += 1

    def truth(self) -> PlantTruth:
        return PlantTruth(self.time_ns * 1e-9, self._x,
                          (float(self.s[0, 0]), float(self.s[1, 0])), (float(self.s[0, 1]), float(self.s[1, 1])),
                          self.delta, self.applied)
