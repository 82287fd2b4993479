"""Walking gait of section 3.2 / 6.3: timing, LIPM COM, swing foot, Eq. 16 joints.

Timing (section 6.3): one gait cycle of 1.2 s is right single support (0.5 s),
double support (0.1 s), left single support (0.5 s), double support (0.1 s).
During right single support the left foot swings, and vice versa.

Geometry: the paper's "stride cycle" holds both steps, so its stride length
(0.4 m) is what each foot (and the body) advances per cycle; successive
footprints are ``stride/2 = 0.2 m`` apart. The swing foot moves 0.4 m along X
with a fifth-degree displacement polynomial (zero velocity and acceleration at
lift-off and touch-down) and rises to the step height (0.1 m) with two
fifth-degree pieces (zero velocity and acceleration at lift-off, apex and
touch-down). Feet are placed under the hip joints (lateral ``+-w/2``).

COM (``docs/parameters.md``, section 13): a ZMP reference that sits on the
stance sole in single support and moves along the straight segment between
the two soles in double support (quintic blend) is turned into the COM by the
linear inverted pendulum ``c'' = (g/z_c) (c - p)``: the unique bounded
(periodic, steady-walking) solution, in closed form per segment. So the LIPM
ZMP ``p = c - (z_c/g) c''`` of the plan equals the reference and never leaves
the support polygon. The hip (pelvis) is then placed, by fixed-point
iteration through the whole-body COM of Eq. 14 with the sliders centred, so
that the multi-body COM follows the LIPM COM exactly at height ``z_c``; the
joint angles follow from the inverse kinematics (Eq. 16, corrected, plus hip
and ankle roll for the lateral offset).

The plan is a window of steady walking (an infinitely long walk with the same
footprints before and after it), starting at t = 0 with the right foot in
stance at x = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property
from os import PathLike

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import ArrayLike

from udv_model import humanoid, paper
from udv_model.humanoid import DEFAULT_HUMANOID, HumanoidParams

__all__ = [
    "DEFAULT_GAIT",
    "SEGMENTS",
    "GaitParams",
    "GaitPlan",
    "foot_trajectories",
    "lipm_com",
    "lipm_zmp",
    "phase",
    "phases",
    "plan",
    "plot_joint_trajectories",
    "quintic_blend",
    "support_polygon",
    "support_polygons",
    "swing_height",
    "zmp_in_support",
    "zmp_reference",
    "zmp_support_margin",
]

#: Support of the four segments of a gait cycle, in order.
SEGMENTS = ("right", "double", "left", "double")


@dataclass(frozen=True)
class GaitParams:
    """Walking gait; every default is a paper number (section 3.2, 6.3) except
    the two ZMP shaping offsets (chosen, ``docs/parameters.md`` section 13)."""

    com_height: float = paper.WALK_COM_HEIGHT  #: LIPM height z_c [m]
    stride: float = paper.WALK_STRIDE  #: advance of each foot per cycle [m]
    step_height: float = paper.WALK_STEP_HEIGHT  #: swing-foot apex above the ground [m]
    single_support: float = paper.WALK_SINGLE_SUPPORT_S  #: T_s [s]
    double_support: float = paper.WALK_DOUBLE_SUPPORT_S  #: T_d [s]
    #: heel-to-toe travel of the reference ZMP along the stance sole during
    #: single support [m] (0: fixed at the sole centre)
    zmp_foot_travel: float = 0.0
    #: shift of the single-support reference ZMP from the sole centre toward
    #: the other foot [m] (0: at the sole centre)
    zmp_lateral_inset: float = 0.0
    g: float = paper.GRAVITY  #: [m/s^2]

    def __post_init__(self) -> None:
        self.validate()

    @property
    def cycle(self) -> float:
        """Gait cycle ``2 T_s + 2 T_d`` [s] (1.2 s)."""
        return 2.0 * (self.single_support + self.double_support)

    @property
    def step_length(self) -> float:
        """Distance between successive footprints, ``stride / 2`` [m]."""
        return 0.5 * self.stride

    @property
    def speed(self) -> float:
        """Mean walking speed ``stride / cycle`` [m/s]."""
        return self.stride / self.cycle

    @property
    def omega(self) -> float:
        """LIPM natural frequency ``sqrt(g / z_c)`` [1/s]."""
        return math.sqrt(self.g / self.com_height)

    @property
    def durations(self) -> tuple[float, float, float, float]:
        """Durations of the four :data:`SEGMENTS` [s]."""
        return (self.single_support, self.double_support, self.single_support, self.double_support)

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad field."""
        for f in fields(self):
            v = getattr(self, f.name)
            if not math.isfinite(v):
                raise ValueError(f"GaitParams.{f.name} must be finite, got {v!r}")
        for name in ("com_height", "stride", "step_height", "single_support",
                     "double_support", "g"):
            v = getattr(self, name)
            if not v > 0:
                raise ValueError(f"GaitParams.{name} must be > 0, got {v!r}")
        for name in ("zmp_foot_travel", "zmp_lateral_inset"):
            v = getattr(self, name)
            if v < 0:
                raise ValueError(f"GaitParams.{name} must be >= 0, got {v!r}")


DEFAULT_GAIT = GaitParams()


# --------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------
def phases(t: ArrayLike, gait: GaitParams = DEFAULT_GAIT,
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised phase: ``(support, progress, segment, cycle)`` for times ``t``.

    ``support``: array of ``'left' | 'right' | 'double'``; ``progress`` in
    ``[0, 1)``: fraction of the current phase elapsed; ``segment``: 0..3 into
    :data:`SEGMENTS`; ``cycle``: integer cycle number (``floor(t / cycle)``).
    """
    t = np.asarray(t, float)
    T = gait.cycle
    cyc = np.floor(t / T)
    tin = t - cyc * T
    d = np.array(gait.durations)
    starts = np.concatenate([[0.0], np.cumsum(d)[:-1]])
    seg = np.clip(np.searchsorted(starts, tin, side="right") - 1, 0, 3)
    prog = np.clip((tin - starts[seg]) / d[seg], 0.0, 1.0)
    prog = np.where(prog >= 1.0, np.nextafter(1.0, 0.0), prog)
    support = np.asarray(SEGMENTS)[seg]
    return support, prog, seg, cyc.astype(int)


def phase(t: float, gait: GaitParams = DEFAULT_GAIT) -> tuple[str, float]:
    """``(support, progress)`` at time ``t``: support ``'left'|'right'|'double'``
    (the foot on the ground in single support), progress in ``[0, 1)``."""
    support, prog, _, _ = phases(np.asarray([t], float), gait)
    return str(support[0]), float(prog[0])


# --------------------------------------------------------------------------
# Polynomials
# --------------------------------------------------------------------------
_S = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])  # 10u^3 - 15u^4 + 6u^5


def quintic_blend(u: ArrayLike) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
    """Fifth-degree displacement polynomial ``S(u) = 10u^3 - 15u^4 + 6u^5`` and
    its first two derivatives in ``u``: ``S(0)=0, S(1)=1``, ``S'`` and ``S''``
    vanish at both ends. ``u`` is clipped to ``[0, 1]``."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    s = u ** 3 * (10.0 + u * (-15.0 + 6.0 * u))
    ds = 30.0 * u ** 2 * (1.0 - u) ** 2
    dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    return s, ds, dds


def swing_height(u: ArrayLike, step_height: float = paper.WALK_STEP_HEIGHT,
                 ) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
    """Swing-foot lift ``z(u)`` and its ``u``-derivatives over a swing ``u in [0, 1]``:
    two fifth-degree pieces, up to ``step_height`` at ``u = 0.5`` and back down,
    with zero velocity and acceleration at lift-off, apex and touch-down."""
    u = np.clip(np.asarray(u, float), 0.0, 1.0)
    up = u < 0.5
    v = np.where(up, 2.0 * u, 2.0 - 2.0 * u)
    s, ds, dds = quintic_blend(v)
    sign = np.where(up, 2.0, -2.0)
    return step_height * s, step_height * ds * sign, step_height * dds * 4.0


# --------------------------------------------------------------------------
# Footholds and feet
# --------------------------------------------------------------------------
def _foot_y(params: HumanoidParams) -> tuple[float, float]:
    w = 0.5 * params.hip_spacing
    return -w, w  # right, left


def foot_trajectories(t: ArrayLike, gait: GaitParams = DEFAULT_GAIT,
                      params: HumanoidParams = DEFAULT_HUMANOID,
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ankle positions, velocities and accelerations of both feet.

    Returns ``(pos, vel, acc)``, each ``(N, 2, 3)`` with foot index 0 = right,
    1 = left. The right ankle is at ``x = k * stride`` in the right stance of
    cycle ``k``, the left at ``k * stride + stride/2`` in the left stance.
    """
    t = np.asarray(t, float)
    _, prog, seg, cyc = phases(t, gait)
    S, ST = gait.stride, gait.single_support
    base = cyc * S
    yr, yl = _foot_y(params)
    n = t.shape[0]
    pos = np.zeros((n, 2, 3))
    vel = np.zeros((n, 2, 3))
    acc = np.zeros((n, 2, 3))
    s, ds, dds = quintic_blend(prog)
    hz, dhz, ddhz = swing_height(prog, gait.step_height)
    # right foot: swings during segment 2 (left stance) from base to base + S
    sw_r = seg == 2
    pos[:, 0, 0] = np.where(seg < 2, base, np.where(sw_r, base + S * s, base + S))
    vel[:, 0, 0] = np.where(sw_r, S * ds / ST, 0.0)
    acc[:, 0, 0] = np.where(sw_r, S * dds / ST ** 2, 0.0)
    # left foot: swings during segment 0 (right stance) from base - S/2 to base + S/2
    sw_l = seg == 0
    h = 0.5 * S
    pos[:, 1, 0] = np.where(sw_l, base - h + S * s, base + h)
    vel[:, 1, 0] = np.where(sw_l, S * ds / ST, 0.0)
    acc[:, 1, 0] = np.where(sw_l, S * dds / ST ** 2, 0.0)
    pos[:, 0, 1], pos[:, 1, 1] = yr, yl
    for k, sw in ((0, sw_r), (1, sw_l)):
        pos[:, k, 2] = params.ankle_height + np.where(sw, hz, 0.0)
        vel[:, k, 2] = np.where(sw, dhz / ST, 0.0)
        acc[:, k, 2] = np.where(sw, ddhz / ST ** 2, 0.0)
    return pos, vel, acc


# --------------------------------------------------------------------------
# ZMP reference and LIPM
# --------------------------------------------------------------------------
def _zmp_segments(gait: GaitParams, params: HumanoidParams):
    """Per segment of cycle 0: start point, end point of the reference ZMP
    ``(x, y)``; the reference is ``start + (end - start) S(tau / T_k)``."""
    S, h = gait.stride, 0.5 * gait.stride
    e, ins = gait.zmp_foot_travel, gait.zmp_lateral_inset
    ox = params.sole_offset_x
    yr, yl = _foot_y(params)
    yr, yl = yr + ins, yl - ins
    r0, r1 = np.array([ox - e / 2, yr]), np.array([ox + e / 2, yr])
    l0, l1 = np.array([h + ox - e / 2, yl]), np.array([h + ox + e / 2, yl])
    nxt = r0 + [S, 0.0]
    return [(r0, r1), (r1, l0), (l0, l1), (l1, nxt)]


def _periodic_lipm_axis(polys, durations, omega):
    """Homogeneous coefficients ``(a_k, b_k)`` of the periodic solution of
    ``c'' = omega^2 (c - q)`` with ``q`` given per segment as polynomials in
    local time, and the particular solutions ``P_k = sum_j q^(2j) / omega^(2j)``."""
    n = len(polys)
    parts = []
    for q in polys:
        P = np.zeros(len(q))
        d, f = np.array(q, float), 1.0
        while d.size and np.any(d != 0):
            P[: d.size] += d * f
            d = npoly.polyder(d, 2) if d.size > 2 else np.zeros(0)
            f /= omega ** 2
        parts.append(P)
    A = np.zeros((2 * n, 2 * n))
    rhs = np.zeros(2 * n)
    for k in range(n):
        m = (k + 1) % n
        E = math.exp(omega * durations[k])
        Pk, Pm = parts[k], parts[m]
        # value continuity
        A[2 * k, 2 * k], A[2 * k, 2 * k + 1] = E, 1.0 / E
        A[2 * k, 2 * m] -= 1.0
        A[2 * k, 2 * m + 1] -= 1.0
        rhs[2 * k] = npoly.polyval(0.0, Pm) - npoly.polyval(durations[k], Pk)
        # slope continuity
        A[2 * k + 1, 2 * k], A[2 * k + 1, 2 * k + 1] = omega * E, -omega / E
        A[2 * k + 1, 2 * m] -= omega
        A[2 * k + 1, 2 * m + 1] += omega
        rhs[2 * k + 1] = (npoly.polyval(0.0, npoly.polyder(Pm))
                          - npoly.polyval(durations[k], npoly.polyder(Pk)))
    ab = np.linalg.solve(A, rhs).reshape(n, 2)
    return parts, ab


def _poly_table(polys, deg=5):
    out = np.zeros((len(polys), deg + 1))
    for k, q in enumerate(polys):
        out[k, : len(q)] = q
    return out


def _eval_table(table, seg, tau, der):
    coef = table[seg]  # (N, deg+1)
    for _ in range(der):
        coef = coef[:, 1:] * np.arange(1, coef.shape[1])
    out = np.zeros_like(tau)
    for j in range(coef.shape[1] - 1, -1, -1):
        out = out * tau + coef[:, j]
    return out


def _reference_polys(gait: GaitParams, params: HumanoidParams):
    """Per axis, per segment, the polynomial (in local time) of the periodic
    part ``q`` of the reference ZMP; x has the trend ``v t`` removed."""
    d = gait.durations
    starts = np.concatenate([[0.0], np.cumsum(d)[:-1]])
    v = gait.stride / gait.cycle
    out = ([], [])
    for k, (p0, p1) in enumerate(_zmp_segments(gait, params)):
        T = d[k]
        scale = np.array([1.0, 1.0 / T, T ** -2, T ** -3, T ** -4, T ** -5])
        for ax in range(2):
            q = (p1[ax] - p0[ax]) * _S * scale
            q[0] += p0[ax]
            if ax == 0:  # remove the trend v * (t_k + tau)
                q[0] -= v * starts[k]
                q[1] -= v
            out[ax].append(q)
    return out, starts, v


def _local(t, gait):
    _, _, seg, cyc = phases(t, gait)
    d = np.array(gait.durations)
    starts = np.concatenate([[0.0], np.cumsum(d)[:-1]])
    tau = np.asarray(t, float) - cyc * gait.cycle - starts[seg]
    return seg, tau, np.asarray(t, float) - cyc * gait.cycle


def zmp_reference(t: ArrayLike, gait: GaitParams = DEFAULT_GAIT,
                  params: HumanoidParams = DEFAULT_HUMANOID) -> np.ndarray:
    """``(N, 2)`` reference ZMP: on the stance sole centre in single support
    (plus the optional heel-to-toe travel and inset), along the straight
    segment to the next sole in double support (quintic blend)."""
    t = np.asarray(t, float)
    (qx, qy), _, v = _reference_polys(gait, params)
    seg, tau, _ = _local(t, gait)
    x = v * t + _eval_table(_poly_table(qx), seg, tau, 0)
    y = _eval_table(_poly_table(qy), seg, tau, 0)
    return np.stack([x, y], axis=-1)


def lipm_com(t: ArrayLike, gait: GaitParams = DEFAULT_GAIT, params: HumanoidParams = DEFAULT_HUMANOID,
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """COM of the linear inverted pendulum driven by :func:`zmp_reference`.

    The bounded (steady-walking) solution of ``c'' = omega^2 (c - p)`` per
    horizontal axis, in closed form: ``c = v t + P_k(tau) + a_k e^(omega tau)
    + b_k e^(-omega tau)`` on each segment, with ``a_k, b_k`` from value and
    slope continuity around the (periodic) cycle. Returns ``(pos, vel, acc)``,
    each ``(N, 3)``; ``z = com_height``, constant.
    """
    t = np.asarray(t, float)
    w = gait.omega
    (qx, qy), _, v = _reference_polys(gait, params)
    seg, tau, _ = _local(t, gait)
    n = t.shape[0]
    pos, vel, acc = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    ep, em = np.exp(w * tau), np.exp(-w * tau)
    for ax, polys in enumerate((qx, qy)):
        parts, ab = _periodic_lipm_axis(polys, gait.durations, w)
        tab = _poly_table(parts)
        a, b = ab[seg, 0], ab[seg, 1]
        pos[:, ax] = _eval_table(tab, seg, tau, 0) + a * ep + b * em
        vel[:, ax] = _eval_table(tab, seg, tau, 1) + w * (a * ep - b * em)
        acc[:, ax] = _eval_table(tab, seg, tau, 2) + w * w * (a * ep + b * em)
    pos[:, 0] += v * t
    vel[:, 0] += v
    pos[:, 2] = gait.com_height
    return pos, vel, acc


def lipm_zmp(com: ArrayLike, com_acc: ArrayLike, com_height: float = paper.WALK_COM_HEIGHT,
             g: float = paper.GRAVITY) -> np.ndarray:
    """LIPM ZMP ``p = c - (z_c / g) c''`` on the horizontal axes, ``(..., 2)``."""
    c = np.asarray(com, float)[..., :2]
    a = np.asarray(com_acc, float)[..., :2]
    return c - (com_height / g) * a


# --------------------------------------------------------------------------
# Plan
# --------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class GaitPlan:
    """Result of :func:`plan`. Arrays have ``N`` samples on axis 0; leg arrays
    have the 6-DOF joint vector of :mod:`udv_model.humanoid` (hip yaw, hip roll,
    hip pitch, knee, ankle pitch, ankle roll) on the last axis."""

    t: np.ndarray  #: (N,) [s]
    support: np.ndarray  #: (N,) 'right' | 'double' | 'left'
    progress: np.ndarray  #: (N,) fraction of the current phase
    segment: np.ndarray  #: (N,) 0..3 into SEGMENTS
    cycle: np.ndarray  #: (N,) cycle number
    ankle_right: np.ndarray  #: (N, 3) right ankle joint, world [m]
    ankle_left: np.ndarray  #: (N, 3) left ankle joint, world [m]
    com: np.ndarray  #: (N, 3) LIPM COM = multi-body COM (sliders centred) [m]
    com_vel: np.ndarray  #: (N, 3) [m/s]
    com_acc: np.ndarray  #: (N, 3) [m/s^2]
    hip: np.ndarray  #: (N, 3) pelvis centre (midpoint of the hip joints) [m]
    joints_right: np.ndarray  #: (N, 6) [rad]
    joints_left: np.ndarray  #: (N, 6) [rad]
    zmp_reference: np.ndarray  #: (N, 2) reference the COM was solved from [m]
    zmp_lipm: np.ndarray  #: (N, 2) LIPM ZMP c - (z_c/g) c'' of the plan (= the reference) [m]
    zmp_desired: np.ndarray  #: (N, 2) the gait's ideal ZMP: Eq. 15 over the planned links, sliders centred [m]
    gait: GaitParams
    params: HumanoidParams

    # Derived arrays: computed on first use and kept (read-only), since a controller reads one
    # sample of them every step and the whole array is the plan's length (30 s: 30,000 rows).
    @cached_property
    def hip_pitch(self) -> np.ndarray:
        """(N, 2) hip pitch [rad], columns right, left."""
        return _frozen(np.stack([self.joints_right[:, 2], self.joints_left[:, 2]], -1))

    @cached_property
    def knee(self) -> np.ndarray:
        """(N, 2) knee [rad], columns right, left."""
        return _frozen(np.stack([self.joints_right[:, 3], self.joints_left[:, 3]], -1))

    @cached_property
    def ankle_pitch(self) -> np.ndarray:
        """(N, 2) ankle pitch [rad], columns right, left."""
        return _frozen(np.stack([self.joints_right[:, 4], self.joints_left[:, 4]], -1))

    @cached_property
    def sole_right(self) -> np.ndarray:
        """(N, 2) right sole centre on the ground [m]."""
        return _frozen(self.ankle_right[:, :2] + [self.params.sole_offset_x, 0.0])

    @cached_property
    def sole_left(self) -> np.ndarray:
        """(N, 2) left sole centre on the ground [m]."""
        return _frozen(self.ankle_left[:, :2] + [self.params.sole_offset_x, 0.0])


def _frozen(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _joints_for_hip(hip, ankles, params):
    w = 0.5 * params.hip_spacing
    qr = humanoid.leg_ik_3d(hip + [0.0, -w, 0.0], ankles[:, 0], params)
    ql = humanoid.leg_ik_3d(hip + [0.0, w, 0.0], ankles[:, 1], params)
    return qr, ql


def plan(duration: float, dt: float, params: HumanoidParams = DEFAULT_HUMANOID,
         gait: GaitParams = DEFAULT_GAIT, *, tol: float = 1e-10,
         max_iter: int = 50) -> GaitPlan:
    """Plan ``duration`` seconds of steady walking sampled every ``dt``.

    Samples ``t = 0, dt, ..., duration`` (``round(duration/dt) + 1`` samples).
    The pelvis position is iterated until the multi-body COM (Eq. 14, sliders
    centred) equals the LIPM COM within ``tol``. Raises ``ValueError`` when a
    leg target is out of reach or the iteration does not converge.
    """
    if not (duration > 0 and dt > 0 and math.isfinite(duration) and math.isfinite(dt)):
        raise ValueError("duration and dt must be finite and > 0")
    n = round(duration / dt) + 1
    t = np.arange(n) * dt
    support, prog, seg, cyc = phases(t, gait)
    feet, _, _ = foot_trajectories(t, gait, params)
    com, com_v, com_a = lipm_com(t, gait, params)
    masses = humanoid.link_masses(params)
    # initial guess: the standing offset between COM and pelvis
    hip0, qr0, ql0 = humanoid.standing_posture(params)
    off = humanoid.whole_body_com(humanoid.link_com_positions(hip0, qr0, ql0, params), masses) - hip0
    hip = com - off
    # Newton-like step: d(COM)/d(pelvis) per axis, by finite differences in
    # the standing posture (about 0.85-0.9: the legs follow the pelvis only
    # partly); the iteration contracts by |1 - J/J_est| per step.
    ank0 = np.stack([hip0 + [0.0, -0.5 * params.hip_spacing, params.ankle_height - hip0[2]],
                     hip0 + [0.0, 0.5 * params.hip_spacing, params.ankle_height - hip0[2]]])[None]
    h = 1e-4
    probe = hip0 + np.vstack([np.zeros(3), h * np.eye(3)])
    qrp, qlp = _joints_for_hip(probe, np.repeat(ank0, 4, axis=0), params)
    cp = humanoid.whole_body_com(humanoid.link_com_positions(probe, qrp, qlp, params), masses)
    gain = h / np.diag(cp[1:] - cp[0])
    for _ in range(max_iter):
        qr, ql = _joints_for_hip(hip, feet, params)
        c = humanoid.whole_body_com(humanoid.link_com_positions(hip, qr, ql, params), masses)
        err = com - c
        if np.max(np.abs(err)) < tol:
            break
        hip = hip + gain * err
    else:
        raise ValueError("pelvis placement did not converge")
    return GaitPlan(
        t=t, support=support, progress=prog, segment=seg, cycle=cyc,
        ankle_right=feet[:, 0], ankle_left=feet[:, 1],
        com=com, com_vel=com_v, com_acc=com_a, hip=hip,
        joints_right=qr, joints_left=ql,
        zmp_reference=zmp_reference(t, gait, params),
        zmp_lipm=lipm_zmp(com, com_a, gait.com_height, gait.g),
        # Section 4.2-1: "the ideal ZMP ... was solved based on the designed
        # walking gait": Eq. 15 over every link of the planned motion, not
        # the LIPM's single point mass (the swing leg and the pelvis height
        # move it by up to 6 cm in X; docs/parameters.md, section 13).
        zmp_desired=humanoid.zmp_series(t, hip, qr, ql, params).zmp,
        gait=gait, params=params,
    )


# --------------------------------------------------------------------------
# Support polygon
# --------------------------------------------------------------------------
def _convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain)."""
    pts = sorted(map(tuple, np.round(points, 15)))
    if len(pts) < 3:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def support_polygon(support: str, ankle_right_xy: ArrayLike, ankle_left_xy: ArrayLike,
                    params: HumanoidParams = DEFAULT_HUMANOID) -> np.ndarray:
    """Counter-clockwise vertices ``(k, 2)`` of the support polygon: the stance
    sole's rectangle in single support, the convex hull of both soles in double
    support (flat feet, no yaw)."""
    corners = params.sole_corners
    r = corners + np.asarray(ankle_right_xy, float)[:2]
    lft = corners + np.asarray(ankle_left_xy, float)[:2]
    if support == "right":
        return r
    if support == "left":
        return lft
    if support == "double":
        return _convex_hull(np.vstack([r, lft]))
    raise ValueError(f"support must be 'left', 'right' or 'double', got {support!r}")


def _phase_groups(p: GaitPlan):
    key = p.cycle * 4 + p.segment
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    polys = [support_polygon(str(p.support[i]), p.ankle_right[i], p.ankle_left[i], p.params)
             for i in first]
    return polys, inverse.reshape(-1)


def support_polygons(p: GaitPlan) -> list[np.ndarray]:
    """Support polygon of every sample of a plan (one shared array per phase)."""
    polys, inv = _phase_groups(p)
    return [polys[i] for i in inv]


def _margin(points, poly):
    e = np.roll(poly, -1, axis=0) - poly
    nrm = np.stack([-e[:, 1], e[:, 0]], -1) / np.linalg.norm(e, axis=1)[:, None]
    d = np.einsum("nkj,kj->nk", points[:, None, :] - poly[None, :, :], nrm)
    return d.min(axis=1)


def zmp_support_margin(p: GaitPlan, zmp: ArrayLike | None = None) -> np.ndarray:
    """``(N,)`` smallest inward distance of the ZMP from the support polygon's
    edges [m]: positive inside, negative outside. ``zmp`` defaults to
    ``p.zmp_desired``."""
    z = p.zmp_desired if zmp is None else np.asarray(zmp, float)
    polys, inv = _phase_groups(p)
    out = np.empty(len(z))
    for k, poly in enumerate(polys):
        idx = inv == k
        out[idx] = _margin(z[idx], poly)
    return out


def zmp_in_support(p: GaitPlan, zmp: ArrayLike | None = None, margin: float = 0.0) -> bool:
    """True when the ZMP (default the plan's desired ZMP) stays at least
    ``margin`` inside the support polygon at every sample."""
    return bool(np.all(zmp_support_margin(p, zmp) >= margin))


# --------------------------------------------------------------------------
# Fig. 5
# --------------------------------------------------------------------------
def plot_joint_trajectories(p: GaitPlan, path: str | PathLike[str], cycles: float = 2.0,
                            ) -> str | PathLike[str]:
    """Fig. 5: hip, knee and ankle pitch of both legs over ``cycles`` gait
    cycles [deg], single-support phases shaded; written as PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sel = p.t <= p.t[0] + cycles * p.gait.cycle + 1e-12
    t = p.t[sel]
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7.5, 7.0))
    rows = (("hip pitch", 2), ("knee", 3), ("ankle pitch", 4))
    for ax, (name, j) in zip(axes, rows):
        ax.plot(t, np.degrees(p.joints_right[sel, j]), label="right leg")
        ax.plot(t, np.degrees(p.joints_left[sel, j]), "--", label="left leg")
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(True, alpha=0.3)
        for sup, color in (("right", "tab:blue"), ("left", "tab:orange")):
            m = p.support[sel] == sup
            ax.fill_between(t, 0, 1, where=m, color=color, alpha=0.08,
                            transform=ax.get_xaxis_transform(), linewidth=0)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("Leg joint trajectories (Fig. 5); shaded: single support "
                      "(blue right, orange left)", fontsize=9)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, format="png", dpi=120)
    plt.close(fig)
    return path
