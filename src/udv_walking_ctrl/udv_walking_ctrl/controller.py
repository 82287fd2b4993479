"""Walking stability controller (Q2): ZMP in, X and Y slider voltages out.

Per axis, every control period (section 4, steps (1)-(4), Fig. 6):

1. ``e = ZMP - ZMP_d`` (measured minus desired, m) and its rate ``ec`` (m/s):
   backward difference through a first-order low-pass of time constant
   ``ec_filter_tau`` (0 at the first step after :meth:`WalkingController.reset`);
2. the stability level L1..L5 of ``(|e|, |ec|)`` from the levels
   (section 4.2-1; :mod:`udv_walking_ctrl.levels`), computed in every mode
   for telemetry (Fig. 10(c, d) shows it for both VUFC variants);
3. the VUFC (:mod:`udv_walking_ctrl.vufc`) gives the desired displacement
   ``y_d`` along the ZMP axis; times the axis's ``slider_sign`` (the sign of
   dZMP/d(slider), +1: slider +x moves the ZMP +x; it must agree with
   ``udv_model.humanoid.HumanoidParams.slider_x_sign`` / ``slider_y_sign``,
   whose defaults are +1 as well) and clipped to
   ``+-(soft_limit - target_margin)`` it is the slider target (the clip is
   a second guard: :meth:`WalkingParams.validate` already keeps
   ``k_y * 1.5``, the largest VUFC output, inside that bound);
4. the ADRC (:mod:`udv_walking_ctrl.adrc`) tracks the target from the slider
   encoder position and returns the voltage.

Controllers (``controller`` parameter):

* ``vufc-adrc-kmeans``: the paper's method, universes scaled by Table 4 from
  the level;
* ``vufc-adrc``: fixed universes (zeta = xi = gamma = 1), "VUFC-ADRC without
  K-means" of section 5.2;
* ``pid``: the section 5.2 baseline, a PID on the ZMP error producing the
  voltage directly, ``u = -slider_sign (kp e + ki int(e) dt + kd ec)``
  (the ball screw integrates the voltage into displacement, which moves the
  ZMP). Conditional integration (frozen while the output is saturated, or
  zeroed at the soft limit, in the error's direction) and a clamp
  ``+-i_max``. Gains are shared by both axes; the paper gives none (see
  :class:`PidParams`).

The VUFC's ``y_d`` is a static function of ``(e, ec)``, as the paper has it
(no integral action): a constant ZMP offset is reduced by about
``1 / (1 + g * dy_d/de)``, not removed (``g`` = 0.15 m/m, the battery's mass
share in ``udv_model.humanoid``; ``dy_d/de`` is 3 to 6 m/m for X over the small
errors, so a 0.03 m X offset settles near 0.02 m). The PID's integral removes it.

Safety on the way out: the voltage is finite, within ``+-voltage_limit`` and
zero on an axis whose slider is at or beyond its soft limit and would be
pushed further out; the ADRC's observer is told the voltage actually applied.
Non-finite inputs raise ``ValueError`` (the node catches it and holds).

Levels (``levels_file``): ``""`` = the shipped default (:data:`DEFAULT_LEVELS`,
trained by ``udv levels train --samples 100000 --seed 1`` on this model);
``"table1"`` = the paper's Table 1 explicitly; anything else is a path to a
levels JSON file written by :func:`udv_walking_ctrl.levels.save_levels`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from udv_model import paper
from udv_model.config import param
from udv_model.params import DEFAULT_SLIDER
from udv_walking_ctrl.adrc import Adrc, AdrcParams, AdrcParamsY
from udv_walking_ctrl.levels import TABLE1_PRESET, Levels, load_levels
from udv_walking_ctrl.vufc import Vufc, VufcParams, VufcParamsY

__all__ = [
    "CONTROLLERS",
    "DEFAULT_LEVELS",
    "TELEMETRY_KEYS",
    "PidParams",
    "WalkingController",
    "WalkingParams",
    "resolve_levels",
]

CONTROLLERS = ("pid", "vufc-adrc", "vufc-adrc-kmeans")
#: ZMP errors are clipped to +-this [m] before use (keeps ec finite).
_E_BIG = 1e3
#: Section 4.2-1: each step (0.5 s single + 0.1 s double support) sampled 10
#: times: Table 1's ZMP_ec is the change of ZMP_e between consecutive samples.
GRADING_INTERVAL = (paper.WALK_SINGLE_SUPPORT_S + paper.WALK_DOUBLE_SUPPORT_S) / paper.KMEANS_SAMPLES_PER_STEP
#: The shipped default levels file, made by
#: ``udv levels train --samples 100000 --seed 1 --out <this file>``.
DEFAULT_LEVELS_FILE = Path(__file__).resolve().parent / "data" / "levels_default.json"
#: What ``levels_file = ""`` means: the shipped default levels.
DEFAULT_LEVELS = load_levels(DEFAULT_LEVELS_FILE)

#: Per-axis telemetry fields of :meth:`WalkingController.step`, in order (keys
#: ``<field>_x`` / ``<field>_y``); ``de`` is the grading's ZMP_ec.
_AXIS_KEYS = ("e", "ec", "de", "level", "zeta", "xi", "gamma", "yd", "rd1", "rd2",
              "z1", "z2", "z3", "pid_i", "u", "saturated", "soft_limited")
#: Keys of the telemetry dict returned by :meth:`WalkingController.step`.
TELEMETRY_KEYS = ("t",) + tuple(f"{k}_{a}" for a in ("x", "y") for k in _AXIS_KEYS)


@dataclass(frozen=True)
class PidParams:
    """PID baseline on the ZMP error (both axes). Gains: the best RMS ZMP error
    of a grid over seeds 0-2 of ``udv sim walking`` (docs/parameters.md,
    section 14): kp in (10, 20, 40, 80, 600) V/m with ki = kp/2, kd = kp/30."""

    kp: float = param(20.0, "proportional gain on ZMP_e", lo=0.0, hi=1e6, unit="V/m", tunable=True)
    ki: float = param(10.0, "integral gain (keep ki < (Bz/J) kp = 1.92 kp for the screw's lag)",
                      lo=0.0, hi=1e6, unit="V/(m s)", tunable=True)
    kd: float = param(0.7, "derivative gain on the filtered ZMP_ec", lo=0.0, hi=1e6, unit="V s/m", tunable=True)
    i_max: float = param(2.4, "clamp on the integral of ZMP_e (ki * i_max = 24 V)", lo=0.0, hi=100.0, unit="m s", tunable=True)


@dataclass(frozen=True)
class WalkingParams:
    """Parameters of :class:`WalkingController`; the walking node's parameters."""

    control_rate_hz: float = param(1000.0, "control rate (lockstep: the sim step)", lo=1.0, hi=10000.0, unit="Hz")
    controller: str = param("vufc-adrc-kmeans", "control law: pid, vufc-adrc (fixed universes) or "
                            "vufc-adrc-kmeans (universes scaled by the K-means level)", choices=CONTROLLERS)
    levels_file: str = param("", "levels JSON file; '' = the shipped default (trained, seed 1), "
                             "'table1' = the paper's Table 1")
    voltage_limit: float = param(DEFAULT_SLIDER.x.u_max, "slider voltage limit (both axes)",
                                 lo=0.1, hi=100.0, unit="V")
    soft_limit: float = param(DEFAULT_SLIDER.x.soft_limit, "slider soft limit (no command further out)",
                              lo=0.0, hi=1.0, unit="m")
    target_margin: float = param(0.01, "slider targets are clipped to +-(soft_limit - target_margin)",
                                 lo=0.0, hi=1.0, unit="m")
    ec_filter_tau: float = param(0.02, "time constant of the ZMP_ec low-pass", lo=0.0, hi=1.0, unit="s")
    grading_interval: float = param(GRADING_INTERVAL, "interval over which the grading's ZMP_ec is the change "
                                    "of ZMP_e (section 4.2-1 samples each 0.6 s step 10 times)",
                                    lo=1e-4, hi=1.0, unit="s")
    feedback_filter_tau: float = param(0.0, "time constant of the low-pass on ZMP_e before the control law "
                                       "(the levels grade the unfiltered ZMP_e, ZMP_ec); 0 = none",
                                       lo=0.0, hi=10.0, unit="s")
    slider_sign_x: float = param(1.0, "sign of dZMP_x / d(slider x): +1 = slider +x moves the ZMP +x",
                                 choices=(-1.0, 1.0))
    slider_sign_y: float = param(1.0, "sign of dZMP_y / d(slider y)", choices=(-1.0, 1.0))
    vufc_x: VufcParams = field(default_factory=VufcParams)
    vufc_y: VufcParamsY = field(default_factory=VufcParamsY)
    adrc_x: AdrcParams = field(default_factory=AdrcParams)
    adrc_y: AdrcParamsY = field(default_factory=AdrcParamsY)
    pid: PidParams = field(default_factory=PidParams)

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return 1.0 / self.control_rate_hz

    def validate(self) -> None:
        """Raise ``ValueError`` on an unknown controller, a non-positive rate, a target margin that
        leaves no travel, a VUFC ``k_y`` whose largest output (``k_y`` times the top of the scaling
        universe, 1.5) passes ``soft_limit - target_margin``, invalid VUFC or ADRC parameters, or a
        TD ``h0`` below the control period."""
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if not (math.isfinite(self.control_rate_hz) and self.control_rate_hz > 0):
            raise ValueError(f"control_rate_hz must be positive, got {self.control_rate_hz!r}")
        y_lim = self.soft_limit - self.target_margin
        if not y_lim > 0.0:
            raise ValueError(f"target_margin {self.target_margin!r} leaves no travel inside the soft "
                             f"limit {self.soft_limit!r}")
        g_max = paper.VUFC_SCALE_UNIVERSE[1]
        for name in ("vufc_x", "vufc_y"):
            v = getattr(self, name)
            v.validate()
            if v.k_y * g_max > y_lim + 1e-12:
                raise ValueError(f"{name}.k_y = {v.k_y!r}: k_y * {g_max} must stay within "
                                 f"soft_limit - target_margin = {y_lim!r}")
        for name in ("adrc_x", "adrc_y"):
            a = getattr(self, name)
            a.validate()
            if a.td_h0 < self.dt:
                raise ValueError(f"{name}.td_h0 = {a.td_h0!r} s is below the control period "
                                 f"{self.dt!r} s (the TD needs h0 >= dt)")


def resolve_levels(spec: str) -> Levels:
    """``""`` -> :data:`DEFAULT_LEVELS`, ``"table1"`` -> Table 1, else a file
    (``FileNotFoundError`` / ``ValueError`` naming it)."""
    if spec == "":
        return DEFAULT_LEVELS
    if spec.strip().lower() == "table1":
        return TABLE1_PRESET
    return load_levels(spec)


_TEL_FIELDS = _AXIS_KEYS


class _Axis:
    """State of one axis."""

    __slots__ = ("adrc", "e_prev", "ec", "ef", "ef_prev", "ecf", "hist", "hist_i", "integral", "name",
                 "sign", "started", "vufc")

    def __init__(self, name: str, sign: float, vufc: Vufc, adrc: Adrc) -> None:
        self.name = name
        self.sign = sign
        self.vufc = vufc
        self.adrc = adrc
        self.reset()

    def reset(self) -> None:
        self.e_prev = 0.0
        self.ec = 0.0
        self.ef = 0.0
        self.ef_prev = 0.0
        self.ecf = 0.0
        self.hist: list[float] = []
        self.hist_i = 0
        self.integral = 0.0
        self.started = False


class WalkingController:
    """The pure Q2 controller. ``step(...)`` once per control period."""

    def __init__(self, params: WalkingParams = WalkingParams(), levels: Levels | None = None) -> None:
        params.validate()
        self.p = params
        self.levels = resolve_levels(params.levels_file) if levels is None else levels
        if self.levels.n_levels != paper.KMEANS_LEVELS:
            raise ValueError(f"levels have {self.levels.n_levels} centres per axis; Table 4 needs "
                             f"{paper.KMEANS_LEVELS}")
        self.dt = params.dt
        mode = "kmeans" if params.controller == "vufc-adrc-kmeans" else "fixed"
        self._use_adrc = params.controller != "pid"
        self._axes = (
            _Axis("x", params.slider_sign_x, Vufc(params.vufc_x, mode),
                  Adrc(params.adrc_x, self.dt, params.voltage_limit)),
            _Axis("y", params.slider_sign_y, Vufc(params.vufc_y, mode),
                  Adrc(params.adrc_y, self.dt, params.voltage_limit)),
        )
        tau = params.ec_filter_tau
        self._alpha = self.dt / (tau + self.dt)
        self._beta = self.dt / (params.feedback_filter_tau + self.dt)
        self._n_grade = max(1, round(params.grading_interval / self.dt))
        self._y_lim = params.soft_limit - params.target_margin
        self._tel_keys = tuple(tuple(f"{k}_{ax.name}" for k in _TEL_FIELDS) for ax in self._axes)
        self.last: dict[str, Any] = {}

    @property
    def controller(self) -> str:
        """The control law, one of :data:`CONTROLLERS`."""
        return self.p.controller

    def retune(self, params: WalkingParams) -> None:
        """Take ``params``, which may differ from the current ones in the tunable groups alone
        (``pid.*``, ``vufc_x.*``, ``vufc_y.*``, ``adrc_x.*``, ``adrc_y.*``; ``ValueError``
        otherwise, or when they do not validate), from the next step on. The state is kept: the
        filters, the grading history and the PID's integral; the VUFC has none; each ADRC keeps
        its own (:meth:`udv_walking_ctrl.adrc.Adrc.retune`)."""
        self.check_retune(params)
        mode = self._axes[0].vufc.mode
        for ax, vufc, adrc in zip(self._axes, (params.vufc_x, params.vufc_y), (params.adrc_x, params.adrc_y)):
            if vufc != ax.vufc.params:
                ax.vufc = Vufc(vufc, mode)
            if adrc != ax.adrc.params:
                ax.adrc.retune(adrc)
        self.p = params

    def check_retune(self, params: WalkingParams) -> None:
        """``ValueError`` where :meth:`retune` would refuse ``params``; changes nothing."""
        params.validate()
        same = replace(params, pid=self.p.pid, vufc_x=self.p.vufc_x, vufc_y=self.p.vufc_y,
                       adrc_x=self.p.adrc_x, adrc_y=self.p.adrc_y)
        if same != self.p:
            raise ValueError("only the pid.*, vufc_*.* and adrc_*.* parameters change while the controller runs")

    def reset(self) -> None:
        """Forget all state; the next step restarts the ADRC at the slider's position."""
        for ax in self._axes:
            ax.reset()
        self.last = {}

    def step(self, t: float, zmp_desired: Any, zmp_measured: Any,
             slider_pos: Any, slider_vel: Any = None) -> tuple[float, float, dict[str, Any]]:
        """Voltages ``(u_x, u_y)`` and telemetry for one period.

        ``zmp_desired``, ``zmp_measured``: ``(x, y)`` [m]; ``slider_pos``:
        ``(x, y)`` encoder positions [m]; ``slider_vel``: ``(x, y)`` encoder
        velocities [m/s] (``None``: at rest), used only where the ADRC
        (re)starts, so that it starts from the slider's state
        (:meth:`udv_walking_ctrl.adrc.Adrc.reset`). ``ValueError`` if anything
        is not finite or not a pair.
        """
        t = float(t)
        zd = _pair(zmp_desired, "zmp_desired")
        zm = _pair(zmp_measured, "zmp_measured")
        pos = _pair(slider_pos, "slider_pos")
        vel = (0.0, 0.0) if slider_vel is None else _pair(slider_vel, "slider_vel")
        if not math.isfinite(t):
            raise ValueError(f"t must be finite, got {t!r}")
        tel: dict[str, Any] = {"t": t}
        us = [0.0, 0.0]
        p = self.p
        dt = self.dt
        alpha = self._alpha
        beta = self._beta
        levels = self.levels
        soft = p.soft_limit
        vmax = p.voltage_limit
        for i in (0, 1):
            ax = self._axes[i]
            n = ax.name
            e = zm[i] - zd[i]
            if not -_E_BIG < e < _E_BIG:  # absurd but finite inputs: no overflow downstream
                e = math.copysign(_E_BIG, e)
            y = pos[i]
            if not ax.started:
                ax.started = True
                ax.e_prev = ax.ef = ax.ef_prev = e
                ax.ec = ax.ecf = 0.0
                ax.hist = [e] * self._n_grade
                ax.hist_i = 0
                ax.adrc.reset(y, vel[i])
            else:
                ax.ec += alpha * ((e - ax.e_prev) / dt - ax.ec)
                ax.e_prev = e
                ax.ef += beta * (e - ax.ef)
                ax.ecf += alpha * ((ax.ef - ax.ef_prev) / dt - ax.ecf)
                ax.ef_prev = ax.ef
            ec = ax.ec
            # Grading feature ZMP_ec: the change of ZMP_e over the sampling
            # interval of section 4.2-1's data set (m per interval, Table 1).
            de = e - ax.hist[ax.hist_i]
            ax.hist[ax.hist_i] = e
            ax.hist_i = (ax.hist_i + 1) % self._n_grade
            level = levels.level(n, e, de)
            # The control law sees the low-passed error (feedback_filter_tau):
            ef = ax.ef
            ecf = ax.ecf
            if self._use_adrc:
                vo = ax.vufc.step(ef, ecf, level)
                yd = ax.sign * vo.yd
                if yd > self._y_lim:
                    yd = self._y_lim
                elif yd < -self._y_lim:
                    yd = -self._y_lim
                ao = ax.adrc.step(yd, y)
                u = ao.u
                if not math.isfinite(ao.z1 + ao.z2 + ao.z3):
                    u = math.nan  # overflowed observer (absurd y): restart below
                saturated = ao.saturated
                zeta, xi, gamma = vo.zeta, vo.xi, vo.gamma
                rd1, rd2, z1, z2, z3 = ao.rd1, ao.rd2, ao.z1, ao.z2, ao.z3
            else:
                g = p.pid
                u_raw = -ax.sign * (g.kp * ef + g.ki * ax.integral + g.kd * ecf)
                saturated = not -vmax <= u_raw <= vmax
                # Conditional integration: hold while the output is cut (voltage
                # saturated, or zeroed at the soft limit) in the direction
                # integrating would push further: no windup against either.
                cut = saturated or (y >= soft and u_raw > 0.0) or (y <= -soft and u_raw < 0.0)
                if not (cut and (-ax.sign * g.ki * ef) * u_raw > 0.0):
                    ax.integral += ef * dt
                    if ax.integral > g.i_max:
                        ax.integral = g.i_max
                    elif ax.integral < -g.i_max:
                        ax.integral = -g.i_max
                u = u_raw
                yd = 0.0
                zeta = xi = gamma = 1.0
                rd1 = rd2 = z1 = z2 = z3 = 0.0
            if u > vmax:
                u = vmax
            elif u < -vmax:
                u = -vmax
            elif math.isnan(u):  # NaN (overflowed internal state): command nothing, restart
                u = 0.0
                ax.started = False
            limited = (y >= soft and u > 0.0) or (y <= -soft and u < 0.0)
            if limited:
                u = 0.0
            if self._use_adrc and ax.started:
                ax.adrc.notify_applied(u)
            us[i] = u
            # Telemetry keys are built once (__init__): formatting 16 f-string
            # keys per axis every period cost about a third of the step.
            tel.update(zip(self._tel_keys[i], (e, ec, de, level, zeta, xi, gamma, yd, rd1, rd2, z1, z2,
                                               z3, ax.integral, u, saturated, limited)))
        self.last = tel
        return us[0], us[1], tel


def _pair(v: Any, name: str) -> tuple[float, float]:
    try:
        a, b = v
        a = float(a)
        b = float(b)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (x, y) pair of numbers, got {v!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError(f"{name} must be finite, got ({a!r}, {b!r})")
    return a, b
