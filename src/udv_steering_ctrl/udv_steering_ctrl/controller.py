"""Steady-state steering stability controller (Q1): frame in, X voltage out.

K feedback (section 4, Fig. 6):
* ``model`` (the paper's loop): K = K(y_x) from Eq. 8 with the slider
  encoder's X position moving the COM (``udv_model.vehicle``);
* ``measured``: K estimated from IMU yaw rate, wheel speed and front-wheel
  angle once the turn is steady (Eq. 7 inverted, ``k_estimator``); until the
  first steady estimate, and whenever the turn is not steady, the model's K
  is used, so the loop never runs open.

Safety on the way out: the command is finite, within +-voltage_limit, and
zero on an axis whose slider is at or beyond its soft limit and would be
pushed further out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from udv_model import paper
from udv_model.config import param
from udv_model.params import DEFAULT_SLIDER, DEFAULT_VEHICLE, VehicleParams
from udv_model.signals import SensorFrame, SliderCommand
from udv_model.vehicle import stability_factor
from udv_steering_ctrl.fuzzy_pid import FuzzyPid, FuzzyPidGains, PidOutput
from udv_steering_ctrl.k_estimator import KEstimator, KEstimatorParams

STATE_LABELS = ("t", "K", "K_d", "Ke", "Kec", "kp", "ki", "kd", "u_x", "K_measured", "K_measured_valid")


@dataclass(frozen=True)
class GainParams:
    """Fuzzy-PID gains and quantisation factors (section 4.2-2, Table 2); the ``gains.*`` parameters,
    tunable while the node runs (:meth:`SteeringController.retune`)."""

    kp0: float = param(paper.FPID_KP0, "initial proportional gain kp0 (section 4.2-2)", lo=0.0, hi=1e3, tunable=True)
    ki0: float = param(paper.FPID_KI0, "initial integral gain ki0 (section 4.2-2)", lo=0.0, hi=1e3, unit="1/s", tunable=True)
    kd0: float = param(paper.FPID_KD0, "initial derivative gain kd0 (section 4.2-2)", lo=0.0, hi=1e3, unit="s", tunable=True)
    k_e: float = param(40.0, "quantisation factor Ke = k_e (K - K_d) (docs/parameters.md)", lo=1e-3, hi=1e7, unit="m^2/s^2", tunable=True)
    k_ec: float = param(3.4, "quantisation factor Kec = k_ec d(K - K_d)/dt", lo=1e-3, hi=1e7, unit="m^2/s", tunable=True)
    k_u: float = param(50.0, "output scale: volts per unit of PID output", lo=1e-3, hi=1e4, unit="V", tunable=True)
    i_max: float = param(0.02, "integrator clamp on integral(Ke)", lo=0.0, hi=1e3, unit="s", tunable=True)
    integral_band: float = param(0.02, "integral separation: integrate only while |Ke| <= this", lo=0.0, hi=0.1, tunable=True)
    derivative_tau: float = param(0.07, "time constant of the derivative filter", lo=0.0, hi=1.0, unit="s", tunable=True)


@dataclass(frozen=True)
class SteeringParams:
    """Parameters of :class:`SteeringController`; the steering node's parameters."""

    control_rate_hz: float = param(1000.0, "control rate (lockstep: the sim step)", lo=1.0, hi=10000.0, unit="Hz")
    controller: str = param("fuzzy-pid", "control law", choices=("fuzzy-pid", "pid"))
    k_desired: float = param(paper.K_DESIRED, "desired stability factor K_d (section 5.1)", lo=0.0, hi=0.05, unit="s^2/m^2")
    k_source: str = param("model", "K feedback: model (slider encoder + Eq. 8) or measured (IMU, Eq. 7)",
                          choices=("model", "measured"))
    voltage_limit: float = param(DEFAULT_SLIDER.x.u_max, "X slider voltage limit", lo=0.1, hi=100.0, unit="V")
    soft_limit: float = param(DEFAULT_SLIDER.x.soft_limit, "X slider soft limit (no command further out)", lo=0.0, hi=1.0, unit="m")
    estimator_rate_hz: float = param(100.0, "rate of the measured-K estimator (decimated from the control rate)",
                                     lo=1.0, hi=10000.0, unit="Hz")
    gains: GainParams = field(default_factory=GainParams)
    #: The measured-K estimator (``k_source: measured``; its K is in the telemetry either way).
    estimator: KEstimatorParams = field(default_factory=KEstimatorParams)

    @property
    def estimator_decimation(self) -> int:
        """Control steps per estimator sample."""
        return max(1, int(round(self.control_rate_hz / self.estimator_rate_hz)))

    def validate(self) -> None:
        """A window that can never hold ``estimator.min_samples`` would never give a measured K."""
        rate = self.control_rate_hz / self.estimator_decimation
        holds = math.ceil(self.estimator.window_s * rate - 1e-9) + 1
        if self.estimator.min_samples > holds:
            raise ValueError(f"estimator.min_samples ({self.estimator.min_samples}) is more than a window of "
                             f"estimator.window_s ({self.estimator.window_s:g} s) holds at {rate:g} Hz ({holds}): "
                             f"the measured K would never come")


def _pid_gains(params: SteeringParams) -> FuzzyPidGains:
    g = params.gains
    return FuzzyPidGains(g.kp0, g.ki0, g.kd0, g.k_e, g.k_ec, g.k_u, params.voltage_limit,
                         g.i_max, g.integral_band, g.derivative_tau, params.controller == "fuzzy-pid")


class SteeringController:
    """The pure Q1 controller. ``step(frame)`` once per control period."""

    def __init__(self, params: SteeringParams = SteeringParams(),
                 vehicle: VehicleParams = DEFAULT_VEHICLE) -> None:
        params.validate()
        self.p = params
        self.vehicle = vehicle
        self.pid = FuzzyPid(_pid_gains(params), 1.0 / params.control_rate_hz)
        self.estimator = KEstimator(vehicle.L, params.estimator)
        self.last: PidOutput | None = None
        self.last_K = math.nan
        self.last_K_measured: float | None = None
        self._decim = params.estimator_decimation
        self._n = 0

    def retune(self, params: SteeringParams) -> None:
        """Take ``params``, which may differ from the current ones in the ``gains.*`` alone (the
        tunable ones: ``ValueError`` otherwise), from the next step on; the PID keeps its state
        (:meth:`FuzzyPid.retune`), so a new gain bumps the output by what it multiplies, not by a
        restart."""
        self.check_retune(params)
        self.pid.retune(_pid_gains(params))
        self.p = params

    def check_retune(self, params: SteeringParams) -> None:
        """``ValueError`` where :meth:`retune` would refuse ``params``; changes nothing."""
        params.validate()
        if replace(params, gains=self.p.gains) != self.p:
            raise ValueError("only the gains.* parameters change while the controller runs")

    def reset(self) -> None:
        """Forget the PID's and the estimator's past (on activation: no bump from old state)."""
        self.pid.reset()
        self.estimator.reset()
        self.last = None
        self.last_K = math.nan
        self.last_K_measured = None
        self._n = 0

    def feedback_K(self, frame: SensorFrame) -> float:
        """K fed back [s^2/m^2]: the model's K(y_x) (Eq. 8), or with ``k_source: measured`` the
        last steady estimate (Eq. 7) while there is one. Feeds the estimator every
        ``estimator_decimation``-th call."""
        K_model = stability_factor(frame.slider.position[0], self.vehicle)
        if self._n % self._decim == 0:
            est = self.estimator.update(frame.stamp, frame.imu.yaw_rate,
                                        frame.wheels.speed(self.vehicle.wheel_radius), frame.steering.angle)
            self.last_K_measured = est.k
        self._n += 1
        if self.p.k_source == "measured" and self.last_K_measured is not None:
            return float(self.last_K_measured)
        return K_model

    def step(self, frame: SensorFrame) -> SliderCommand:
        """One control period: the X voltage [V] of the Fuzzy-PID on e = K - K_d, zero if it is
        not finite or would push the slider further out past its soft limit, clamped to
        +-voltage_limit; Y gets 0."""
        K = self.feedback_K(frame)
        self.last_K = K
        out = self.pid.step(K - self.p.k_desired)
        self.last = out
        u = out.u
        x = frame.slider.position[0]
        if (x >= self.p.soft_limit and u > 0) or (x <= -self.p.soft_limit and u < 0):
            u = 0.0
        if not math.isfinite(u):
            u = 0.0
        u = min(max(u, -self.p.voltage_limit), self.p.voltage_limit)
        return SliderCommand((u, 0.0))

    def state_vector(self, t: float, u: float) -> list[float]:
        """Telemetry in STATE_LABELS order; always finite (0 where undefined)."""
        o = self.last
        km = self.last_K_measured
        head = [t, self.last_K if math.isfinite(self.last_K) else 0.0, self.p.k_desired]
        gains = [0.0] * 5 if o is None else [o.ke, o.kec, o.kp, o.ki, o.kd]
        return head + gains + [u, 0.0 if km is None else km, 0.0 if km is None else 1.0]
