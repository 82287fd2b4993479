"""The humanoid-state plant: legs on the planned gait, sliders, disturbances.

What the sim bridge plays in walking mode (section 3.2, 5.2, 6.1):

* the legs follow the gait plan (``udv_model.gait``) through a joint servo
  model: the plan ``servo_delay_s`` late plus a seeded, slowly varying
  tracking error (``joint_error``);
* the X and Y sliders follow Eq. 4 (``udv_model.slider``) with the rail
  guard and voltage limit of the lower computer;
* the true ZMP is Eq. 15 over the multi-body model (``udv_model.humanoid``,
  sliders included), from the links' positions and their finite-difference
  accelerations, plus the moment of external pushes on the torso
  (``slider_zmp = "displacement"``: the sliders' own acceleration left out,
  the paper's step (4));
* disturbances, all seeded: pushes (a Poisson train of horizontal force
  pulses at torso height), ground unevenness (each touch-down lands on a
  ground patch a few mm high or low: a short vertical acceleration pulse of
  the body at the impact, which moves the ZMP through Eq. 15), and the joint
  tracking error above;
* the sensors of the prototype (section 6.1): four load cells at the corners
  of each sole (``udv_model.load_cells``) with noise, and the slider encoders.

The walking controller sees only the load cells (their centre of pressure is
the measured ZMP, as in the paper's test) and the slider encoders.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from udv_model import gait, humanoid, load_cells, slider
from udv_model.config import param
from udv_model.params import DEFAULT_SLIDER, SliderParams


PELVIS = humanoid.LINK_NAMES.index("pelvis")
TORSO = humanoid.LINK_NAMES.index("torso")
BATTERY = humanoid.LINK_NAMES.index("battery")
#: ``WalkDisturbances.slider_zmp``: the multi-body ZMP, or the paper's step (4).
SLIDER_ZMP_MODELS = ("dynamic", "displacement")


@dataclass(frozen=True)
class WalkDisturbances:
    """Disturbances and sensor noise of :class:`HumanoidPlant` (module docstring); the sim bridge's
    ``walk.*`` parameters."""

    push_rate_hz: float = param(0.6, "mean rate of pushes on the torso (Poisson)", lo=0.0, hi=20.0, unit="1/s")
    push_force_n: float = param(40.0, "largest push force (uniform in [0.3, 1] of it)", lo=0.0, hi=2000.0, unit="N")
    push_duration_s: float = param(0.15, "duration of a push pulse", lo=0.001, hi=2.0, unit="s")
    push_height_m: float = param(1.1, "height at which pushes act", lo=0.0, hi=3.0, unit="m")
    ground_step_m: float = param(0.002, "touch-down height error (uniform +-)", lo=0.0, hi=0.1, unit="m")
    impact_duration_s: float = param(0.1, "duration of a touch-down impact (ground and sole compliance)", lo=0.001, hi=0.5, unit="s")
    joint_error_rad: float = param(0.002, "joint tracking error amplitude (per joint, smooth)", lo=0.0, hi=0.2, unit="rad")
    joint_error_max_hz: float = param(2.0, "highest frequency in the joint tracking error", lo=0.01, hi=50.0, unit="Hz")
    servo_delay_s: float = param(0.01, "joint servo latency: the joints follow the plan this much late",
                                 lo=0.0, hi=0.5, unit="s")
    load_cell_noise_n: float = param(3.0, "load-cell noise (1 sigma)", lo=0.0, hi=500.0, unit="N")
    com_offset_m: float = param(0.08, "torso COM offset from the mass model (payload, cables; uniform +- per "
                                "axis, fixed over a run)", lo=0.0, hi=0.5, unit="m")
    drift_force_n: float = param(40.0, "slowly varying horizontal force on the torso (cable drag, wind, "
                                 "slope; amplitude per axis)", lo=0.0, hi=2000.0, unit="N")
    drift_max_hz: float = param(0.3, "highest frequency in the drift force", lo=0.01, hi=5.0, unit="Hz")
    slider_zmp: str = param("dynamic", "how the sliders enter the true ZMP: 'dynamic' = Eq. 15 with the battery's "
                            "acceleration on the rails (the cart-table term); 'displacement' = through their "
                            "position only, as the paper's step (4) computes it (docs/parameters.md, section 14)",
                            choices=SLIDER_ZMP_MODELS)

    def scaled(self, k: float) -> "WalkDisturbances":
        """All disturbance amplitudes times ``k`` (used to randomise training data)."""
        from dataclasses import replace

        return replace(self, push_force_n=self.push_force_n * k, ground_step_m=self.ground_step_m * k,
                       joint_error_rad=self.joint_error_rad * k, com_offset_m=self.com_offset_m * k,
                       drift_force_n=self.drift_force_n * k)


def slow_disturbances(d: WalkDisturbances, rng: np.random.Generator, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The quasi-static disturbances, drawn after the fast ones: a torso COM
    offset ``(2,)`` [m] and a drift force ``(len(t), 2)`` [N] (three random
    sinusoids per axis below ``drift_max_hz``, amplitude ``drift_force_n``)."""
    off = rng.uniform(-d.com_offset_m, d.com_offset_m, 2)
    f = rng.uniform(0.02, d.drift_max_hz, (2, 3))
    ph = rng.uniform(0, 2 * math.pi, (2, 3))
    drift = d.drift_force_n / 3.0 * np.sin(2 * math.pi * f[None] * t[:, None, None] + ph[None]).sum(-1)
    return off, drift


@dataclass(frozen=True)
class WalkFrame:
    """One :meth:`HumanoidPlant.observe`: time [s] since the walk's first sample, the sensors (load
    cells [N], slider encoders [m, m/s], joints [rad]), the true and desired ZMP [m] and the support."""

    t: float
    load_cells: np.ndarray  # (8,) N, load_cells.CELL_NAMES order
    cell_positions: np.ndarray  # (8, 2) m, where the plan puts the cells
    slider_position: tuple[float, float]
    slider_velocity: tuple[float, float]
    joints: np.ndarray  # (12,) measured joint angles, right then left [rad]
    zmp_true: tuple[float, float]
    zmp_desired: tuple[float, float]
    support: str


class HumanoidPlant:
    """Walking plant stepped at ``dt`` with slider voltages (X, Y)."""

    def __init__(self, duration: float, dt: float, seed: int = 0,
                 disturbances: WalkDisturbances = WalkDisturbances(),
                 sliders: SliderParams = DEFAULT_SLIDER, plan: gait.GaitPlan | None = None) -> None:
        if disturbances.slider_zmp not in SLIDER_ZMP_MODELS:
            raise ValueError(f"slider_zmp must be one of {SLIDER_ZMP_MODELS}, got {disturbances.slider_zmp!r}")
        self.dt = dt
        self.d = disturbances
        self._displacement_zmp = disturbances.slider_zmp == "displacement"
        self.sliders = sliders
        self.delay = int(round(disturbances.servo_delay_s / dt))
        self.k0 = self.delay + 2  # first sample run: its two predecessors prime Eq. 15's differences
        self.plan = plan if plan is not None else gait.plan(duration + (self.k0 + 2) * dt, dt)
        self.hp = self.plan.params
        self.masses = humanoid.link_masses(self.hp)
        self.m_total = float(self.masses.sum())
        self.rng = np.random.default_rng(seed)
        self.n = len(self.plan.t)
        self._make_disturbances(duration)
        # The servos' joint angles are known in advance (the plan, late, plus
        # the tracking error), and the pelvis frame is not rotated, so every
        # link COM except the battery's offset is computed once, vectorised;
        # per step only the slider offset is added (it moves the battery
        # along the pelvis axes: link_com_positions).
        j = np.maximum(np.arange(self.n) - self.delay, 0)
        self._q_all = np.concatenate([self.plan.joints_right[j], self.plan.joints_left[j]], axis=1) + self.joint_err
        self._base = humanoid.link_com_positions(self.plan.hip, self._q_all[:, :6], self._q_all[:, 6:], self.hp)
        self._sx, self._sy = float(self.hp.slider_x_sign), float(self.hp.slider_y_sign)
        self._zoh = slider.ZohStepper(sliders, dt)
        self._sole_l = self.plan.sole_left.tolist()  # read every step, as floats
        self._sole_r = self.plan.sole_right.tolist()
        self._support = self.plan.support.tolist()
        self._t = self.plan.t.tolist()
        self._zmp_d = self.plan.zmp_desired.tolist()
        self._eq15_tables()
        self.s = np.zeros((2, 2))
        # Start at plan sample k0 with the two samples before it in the
        # finite-difference history, so the first ZMP has its accelerations.
        self._hist: list[tuple[int, float, float]] = []
        for k in (self.k0 - 2, self.k0 - 1):
            self.q = self._joint_targets(k)
            self._hist.append(self._record(k))
        self.k = self.k0
        self.q = self._joint_targets(self.k0)
        self.applied = (0.0, 0.0)
        self.interventions: dict[str, int] = {}
        self.sole = load_cells.Sole.of(self.hp)

    # -- disturbances ------------------------------------------------------
    def _make_disturbances(self, duration: float) -> None:
        d, rng, t = self.d, self.rng, self.plan.t
        self.push = np.zeros((self.n, 2))
        n_push = rng.poisson(d.push_rate_hz * duration) if d.push_rate_hz > 0 else 0
        for _ in range(n_push):
            t0 = rng.uniform(0.0, duration)
            ang = rng.uniform(0, 2 * math.pi)
            f = d.push_force_n * rng.uniform(0.3, 1.0)
            sel = (t >= t0) & (t < t0 + d.push_duration_s)
            shape = np.sin(math.pi * (t[sel] - t0) / d.push_duration_s)
            self.push[sel] += np.outer(shape, [f * math.cos(ang), f * math.sin(ang)])
        # Smooth joint tracking error: three random sinusoids per joint.
        f = rng.uniform(0.2, d.joint_error_max_hz, (12, 3))
        ph = rng.uniform(0, 2 * math.pi, (12, 3))
        amp = d.joint_error_rad / math.sqrt(1.5)  # RMS of the sum = joint_error_rad
        self.joint_err = amp * np.sin(2 * math.pi * f[None] * t[:, None, None] + ph[None]).sum(-1)
        # Touch-downs: the first sample of each double-support phase.
        sup = self.plan.support
        td = np.nonzero((sup[1:] == "double") & (sup[:-1] != "double"))[0] + 1
        self.impact = np.zeros(self.n)  # vertical body acceleration [m/s^2]
        for i in td:
            h = rng.uniform(-d.ground_step_m, d.ground_step_m)
            T = d.impact_duration_s
            sel = (t >= t[i]) & (t < t[i] + T)
            # a raised cosine of displacement h over T: peak acceleration 2 pi^2 h / T^2
            self.impact[sel] += 2 * math.pi**2 * h / T**2 * np.cos(2 * math.pi * (t[sel] - t[i]) / T)
        # The feet stay on the ground: the body never falls faster than half of g.
        np.maximum(self.impact, -0.5 * self.hp.g, out=self.impact)
        self.com_offset, self.drift = slow_disturbances(d, rng, t)

    def _joint_targets(self, k: int) -> np.ndarray:
        """Where the servos put the joints at plan sample k: the plan, late, plus the error."""
        return self._q_all[k]

    def _count(self, what: str) -> None:
        self.interventions[what] = self.interventions.get(what, 0) + 1

    # -- body ----------------------------------------------------------------
    def _eq15_tables(self) -> None:
        """Eq. 15 per plan sample for the links' planned motion, the sliders at their centres.

        Every link but the battery moves as planned (``_base``); the battery adds the sliders'
        displacement ``d`` (the slider signs times ``s``) along the pelvis axes, in x and y only. With the
        finite-difference history at samples ``k-2, k-1, k`` (every step but at the plan's end),
        Eq. 15 splits into per-sample sums known in advance and the battery's share:

            zx = (Nx[k] + w_b[k] d_x[k] - mz_b[k] d_x''[k]) / den[k]

        with ``w = m (z'' + impact + g)``, ``den = sum w``, ``mz = m z``,
        ``Nx = sum w x - sum mz x'' + F_x h + w_torso offset_x`` over the planned motion and
        ``d''`` the sliders' second difference (zero for ``slider_zmp = "displacement"``, where
        the battery accelerates as the pelvis). :meth:`_true_zmp_general` is the same equation
        over the whole history; a test holds the two together.
        """
        base, m, dt = self._base, self.masses, self.dt
        acc = np.zeros_like(base)
        acc[2:] = (base[2:] - 2 * base[1:-1] + base[:-2]) / (dt * dt)
        if self._displacement_zmp:
            acc[:, BATTERY, :2] = acc[:, PELVIS, :2]
        w = m * (acc[:, :, 2] + self.impact[:, None] + self.hp.g)
        mz = m * base[:, :, 2]
        F = self.push + self.drift
        h = self.d.push_height_m
        off = w[:, TORSO, None] * self.com_offset
        num = ((w[:, :, None] * base[:, :, :2]).sum(1) - (mz[:, :, None] * acc[:, :, :2]).sum(1)
               + F * h + off)
        self._eq15 = list(zip(num[:, 0].tolist(), num[:, 1].tolist(), w.sum(1).tolist(),
                              w[:, BATTERY].tolist(), mz[:, BATTERY].tolist()))

    def _record(self, k: int) -> tuple[int, float, float]:
        """The history entry of plan sample k: ``(k, d_x, d_y)``, the battery's displacement."""
        travel = self.hp.slider_travel + 1e-12
        x, y = float(self.s[0, 0]), float(self.s[1, 0])
        if abs(x) > travel or abs(y) > travel:
            raise ValueError(f"slider position beyond the rail end stops +-{self.hp.slider_travel!r}")
        return (k, self._sx * x, self._sy * y)

    def _positions(self, k: int, dx: float = 0.0, dy: float = 0.0) -> np.ndarray:
        """Link COMs (Eq. 11) at plan sample k with the battery displaced by (dx, dy)."""
        pos = self._base[k].copy()
        pos[BATTERY, 0] += dx
        pos[BATTERY, 1] += dy
        return pos

    def _true_zmp(self, k: int) -> tuple[tuple[float, float], float]:
        """Eq. 15 with finite-difference accelerations, pushes and impacts: ``((zx, zy), den)``."""
        self._hist.append(self._record(k))
        if len(self._hist) > 3:
            self._hist.pop(0)
        h = self._hist
        if len(h) == 3 and h[0][0] == k - 2 and h[1][0] == k - 1 and k >= 2:
            nx, ny, den, wb, mzb = self._eq15[k]
            if self._displacement_zmp:
                ax = ay = 0.0
            else:
                inv = 1.0 / (self.dt * self.dt)
                ax = (h[2][1] - 2 * h[1][1] + h[0][1]) * inv
                ay = (h[2][2] - 2 * h[1][2] + h[0][2]) * inv
            return ((nx + wb * h[2][1] - mzb * ax) / den, (ny + wb * h[2][2] - mzb * ay) / den), den
        return self._true_zmp_general(k)

    def _true_zmp_general(self, k: int) -> tuple[tuple[float, float], float]:
        """Eq. 15 over the history's link positions, whatever samples it holds."""
        pos = [self._positions(*e) for e in self._hist]
        if len(pos) == 3:
            acc = (pos[2] - 2 * pos[1] + pos[0]) / (self.dt * self.dt)
        else:
            acc = np.zeros_like(pos[-1])
        if self._displacement_zmp:
            # Paper, section 4.2, step (4): the ZMP "according to the actual
            # displacement of the slider". The battery accelerates with the pelvis
            # (the frame it rides in, never rotated here); its travel on the rails
            # enters through its position only.
            acc[BATTERY, :2] = acc[PELVIS, :2]
        acc[:, 2] += self.impact[k]
        w = self.masses * (acc[:, 2] + self.hp.g)
        den = float(w.sum())
        p = pos[-1]
        mz = self.masses * p[:, 2]
        F = self.push[k] + self.drift[k]
        h = self.d.push_height_m
        off = w[TORSO] * self.com_offset
        zx = (float(w @ p[:, 0]) - float(mz @ acc[:, 0]) + F[0] * h + off[0]) / den
        zy = (float(w @ p[:, 1]) - float(mz @ acc[:, 1]) + F[1] * h + off[1]) / den
        return (zx, zy), den

    def _feet(self, k: int):
        sup = self._support[k]
        left = self._sole_l[k] if sup in ("left", "double") else None
        right = self._sole_r[k] if sup in ("right", "double") else None
        return left, right

    # -- interface -----------------------------------------------------------
    def take_sliders(self, state: np.ndarray) -> None:
        """Start from the sliders' state ``(2, 2)`` (rows X, Y: position, velocity) instead of rest.

        The deformable plant hands the sliders over at the gait's first sample, wherever the
        vehicle left them. Eq. 15's finite differences must see that motion, not a jump: the
        history is primed with the battery on its constant-velocity path to ``state``
        (``x - 2 v dt``, ``x - v dt``), so the first ZMP carries no phantom acceleration. (Setting
        ``s`` alone left the history at rest: a 0.6 mm offset at 200 Hz put a 23 m/s^2 battery
        acceleration, 0.44 m of ZMP, into the first walking sample.)
        """
        state = np.array(state, dtype=float).reshape(2, 2)
        if not np.all(np.isfinite(state)):
            raise ValueError(f"slider state must be finite, got {state.tolist()}")
        self._hist = []
        for back in (2, 1):
            x = np.clip(state[:, 0] - back * self.dt * state[:, 1], -self.hp.slider_travel, self.hp.slider_travel)
            self.s = np.column_stack([x, state[:, 1]])
            self._hist.append(self._record(max(self.k - back, 0)))
        self.s = state

    def observe(self) -> WalkFrame:
        """The frame at the current plan sample: the true ZMP by Eq. 15, load cells with noise
        on the loaded ones. Once per step: each call appends to Eq. 15's finite-difference
        history and draws noise."""
        k = min(self.k, self.n - 1)
        zmp, F = self._true_zmp(k)
        left, right = self._feet(k)
        forces = load_cells.cell_force_list(F, zmp, left, right, self.sole)
        noise = (self.d.load_cell_noise_n * self.rng.standard_normal(8)).tolist()
        loads = np.array([max(f + e, 0.0) if f > 0 else 0.0 for f, e in zip(forces, noise)])  # noise on loaded cells
        s = self.s
        zd = self._zmp_d[k]
        return WalkFrame(self._t[k] - self._t[self.k0], loads,
                         load_cells.cell_positions(self._sole_l[k], self._sole_r[k], self.sole),
                         (float(s[0, 0]), float(s[1, 0])), (float(s[0, 1]), float(s[1, 1])),
                         self.q.copy(), zmp, (zd[0], zd[1]), self._support[k])

    def step(self, u: tuple[float, float]) -> None:
        """Apply slider voltages ``(X, Y)`` [V] for one period ``dt``: non-finite ones as 0, clamped
        to ``u_max`` and through the rail guard (each counted in ``interventions``), Eq. 4 under a
        zero-order hold; the joints move on to the next plan sample."""
        out = []
        for i, (v, ax) in enumerate(zip(u, self.sliders.axes)):
            v, why = slider.limit_voltage(float(self.s[i, 0]), float(self.s[i, 1]), v, ax)
            for w in why:
                self._count(w)
            out.append(v)
        self.applied = (out[0], out[1])
        # ZohStepper.step's arithmetic in plain floats, one axis at a time (the same numbers).
        self.s = np.array([self._zoh.step_one(float(self.s[i, 0]), float(self.s[i, 1]), out[i], i) for i in (0, 1)])
        # Joint servo: the plan servo_delay_s late plus a slowly varying tracking error.
        self.k += 1
        k = min(self.k, self.n - 1)
        self.q = self._joint_targets(k)
