"""Humanoid-state model of section 3.2: mass model, Eq. 9-16.

The paper gives the structure (homogeneous transforms, Eq. 9-11; whole-body
COM, Eq. 14; multi-body ZMP, Eq. 15; sagittal leg inverse kinematics, Eq. 16)
but no lengths or masses. The mass model below is chosen
(``docs/parameters.md``, section 10) so that the whole-body COM is at the
paper's walking height of 0.9 m. Eq. 9 and Eq. 16 as printed contain typos;
the corrected forms implemented here are derived in ``docs/parameters.md``,
sections 11 and 12.

Conventions
-----------
* World frame: on the ground, ``+X`` forward (walking direction), ``+Z`` up,
  ``+Y`` to the left (right-handed), as the paper's base frame ``O0``.
  Eq. 15 needs an inertial frame with the ground at ``z = 0``, so every
  position here is in this ground frame.
* Pelvis frame: origin at the midpoint of the two hip joints, axes parallel to
  the world (torso upright, no yaw). The hip joints are at ``(0, +-w/2, 0)``
  (left ``+``). The torso (the lifted front body) is rigid on the pelvis (the
  lifting joint ``O7`` is locked while walking); the battery (COM slider)
  rides on the torso at ``slider_mount + (sx*s_x, sy*s_y, 0)``.
* Joint angles: every leg joint is a rotation of its child link about a body
  axis, right-hand rule. Pitch joints (hip, knee, ankle) turn about ``+Y``:
  hip flexion (thigh forward) is **negative**, knee flexion is **positive**,
  the foot stays flat when ``hip + knee + ankle == 0``. All angles are zero
  with the leg straight and vertical. The 6-DOF joint vector of a leg is
  ``(hip_yaw, hip_roll, hip_pitch, knee, ankle_pitch, ankle_roll)``
  (:data:`HIP_YAW` ... :data:`ANKLE_ROLL`).
* Eq. 9 rotation order: ``R = Rx(theta_x) @ Ry(theta_y) @ Rz(theta_z)``
  (rotations about the moving X, then Y, then Z axis): this is the structure of
  the printed matrix (section 11 of ``docs/parameters.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from udv_model import paper
from udv_model.params import DEFAULT_SLIDER, DEFAULT_VEHICLE

__all__ = [
    "ANKLE_PITCH",
    "ANKLE_ROLL",
    "DEFAULT_HUMANOID",
    "HIP_PITCH",
    "HIP_ROLL",
    "HIP_YAW",
    "KNEE",
    "LINK_NAMES",
    "BodySeries",
    "HumanoidParams",
    "compose",
    "eq16_angles",
    "leg_fk",
    "leg_fk_3d",
    "leg_ik",
    "leg_ik_3d",
    "link_com_in_base",
    "link_com_positions",
    "link_masses",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotation",
    "second_derivative",
    "standing_posture",
    "transform",
    "whole_body_com",
    "zmp",
    "zmp_series",
    "slider_zmp_transfer",
]

#: Indices into a leg's 6-DOF joint vector.
HIP_YAW, HIP_ROLL, HIP_PITCH, KNEE, ANKLE_PITCH, ANKLE_ROLL = range(6)

#: Point masses of the mass model, in the order of :func:`link_masses` and
#: :func:`link_com_positions`.
LINK_NAMES = (
    "pelvis",
    "torso",
    "battery",
    "right_thigh",
    "right_calf",
    "right_foot",
    "left_thigh",
    "left_calf",
    "left_foot",
)

# --------------------------------------------------------------------------
# Chosen values (docs/parameters.md, section 10)
# --------------------------------------------------------------------------
THIGH_LENGTH = 0.38  #: l2 [m]
CALF_LENGTH = 0.38  #: l1 [m]
ANKLE_HEIGHT = 0.07  #: ankle joint axis above the sole [m]
HIP_SPACING = 0.30  #: lateral distance between the two hip joints [m]
THIGH_MASS = 10.0  #: [kg] (hip roll/pitch motors and the thigh tube)
CALF_MASS = 7.0  #: [kg] (knee output, ankle motors at mid-calf, section 2.1)
FOOT_MASS = 3.0  #: [kg] (sole plate, ankle linkage, 4 load cells)
PELVIS_MASS = 60.0  #: rear body with the leg mixer mechanism [kg]
BATTERY_MASS = DEFAULT_SLIDER.x.payload_mass  #: 30 kg, the COM slider
#: Front body lifted to the upper body, COM mechanism frame included, battery
#: excluded: closes the mass budget to the vehicle's 200 kg.
TORSO_MASS = DEFAULT_VEHICLE.m - PELVIS_MASS - BATTERY_MASS \
    - 2.0 * (THIGH_MASS + CALF_MASS + FOOT_MASS)
NOMINAL_HIP_HEIGHT = 0.78  #: hip joints above the ground while walking [m]
#: Torso COM above the hip line [m]: derived (section 10) so that the whole-body
#: COM is at paper.WALK_COM_HEIGHT in the nominal standing posture.
TORSO_COM_Z = 0.289


def _require(name: str, ok: bool, value, what: str) -> None:
    if not ok:
        raise ValueError(f"HumanoidParams.{name} {what}, got {value!r}")


@dataclass(frozen=True)
class HumanoidParams:
    """Mass and geometry model of the humanoid (walking) state.

    Link COM offsets are given in the link's own frame (Eq. 11): the thigh frame
    has its origin at the hip joint, the calf frame at the knee, the foot frame
    at the ankle; in the straight-leg pose these frames are parallel to the
    pelvis frame, so ``-z`` points down the leg. Pelvis, torso and slider mount
    are in the pelvis frame.
    """

    thigh_length: float = THIGH_LENGTH  #: l2, hip to knee [m]
    calf_length: float = CALF_LENGTH  #: l1, knee to ankle [m]
    ankle_height: float = ANKLE_HEIGHT  #: ankle axis above the sole [m]
    hip_spacing: float = HIP_SPACING  #: lateral hip-joint distance w [m]
    thigh_mass: float = THIGH_MASS  #: [kg]
    thigh_com: tuple[float, float, float] = (0.0, 0.0, -0.15)  #: thigh frame [m]
    calf_mass: float = CALF_MASS  #: [kg]
    calf_com: tuple[float, float, float] = (0.0, 0.0, -0.17)  #: calf frame [m]
    foot_mass: float = FOOT_MASS  #: [kg]
    foot_com: tuple[float, float, float] = (0.03, 0.0, -0.04)  #: foot frame [m]
    pelvis_mass: float = PELVIS_MASS  #: rear body [kg]
    pelvis_com: tuple[float, float, float] = (0.0, 0.0, 0.08)  #: pelvis frame [m]
    torso_mass: float = TORSO_MASS  #: lifted front body, without battery [kg]
    torso_com: tuple[float, float, float] = (0.0, 0.0, TORSO_COM_Z)  #: pelvis frame [m]
    slider_mass: float = BATTERY_MASS  #: battery on the X/Y slides [kg]
    #: battery COM with both sliders at their rail centres, pelvis frame [m]
    slider_mount: tuple[float, float, float] = (0.0, 0.0, 0.45)
    slider_travel: float = DEFAULT_SLIDER.x.hard_stop  #: +-rail end stops [m]
    #: +1: slider +x moves the battery along pelvis +X (forward); -1: backward.
    slider_x_sign: float = 1.0
    #: +1: slider +y moves the battery along pelvis +Y (left); -1: right.
    slider_y_sign: float = 1.0
    foot_length: float = 0.28  #: sole length along X [m]
    foot_width: float = 0.16  #: sole width along Y [m]
    #: sole centre ahead of the ankle axis [m] (the heel is shorter than the toe)
    sole_offset_x: float = 0.02
    #: load cells (section 6.1) sit this far inside each sole edge [m]
    load_cell_inset: float = 0.015
    nominal_hip_height: float = NOMINAL_HIP_HEIGHT  #: [m]
    total_mass: float = DEFAULT_VEHICLE.m  #: must equal the sum of the links [kg]
    g: float = paper.GRAVITY  #: [m/s^2]

    def __post_init__(self) -> None:
        self.validate()

    # ---------------------------------------------------------------- derived
    @property
    def l1(self) -> float:
        """Calf length (Eq. 16's ``l_1``) [m]."""
        return self.calf_length

    @property
    def l2(self) -> float:
        """Thigh length (Eq. 16's ``l_2``) [m]."""
        return self.thigh_length

    @property
    def leg_mass(self) -> float:
        """Mass of one leg [kg]."""
        return self.thigh_mass + self.calf_mass + self.foot_mass

    @property
    def link_mass_sum(self) -> float:
        """Sum of all point masses [kg]."""
        return self.pelvis_mass + self.torso_mass + self.slider_mass + 2.0 * self.leg_mass

    @property
    def load_cell_positions(self) -> np.ndarray:
        """``(4, 2)`` load-cell positions ``(x, y)`` in the foot frame (origin at
        the ankle's ground projection): toe-left, toe-right, heel-right,
        heel-left."""
        hx = 0.5 * self.foot_length - self.load_cell_inset
        hy = 0.5 * self.foot_width - self.load_cell_inset
        cx = self.sole_offset_x
        return np.array([[cx + hx, hy], [cx + hx, -hy], [cx - hx, -hy], [cx - hx, hy]])

    @property
    def sole_corners(self) -> np.ndarray:
        """``(4, 2)`` sole rectangle corners in the foot frame, counter-clockwise."""
        hx, hy, cx = 0.5 * self.foot_length, 0.5 * self.foot_width, self.sole_offset_x
        return np.array([[cx - hx, -hy], [cx + hx, -hy], [cx + hx, hy], [cx - hx, hy]])

    # ------------------------------------------------------------- validation
    def validate(self) -> None:
        """Raise ``ValueError`` naming the first non-physical field."""
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(f.default, tuple):  # a 3-vector field
                if not isinstance(v, tuple) or len(v) != 3:
                    raise ValueError(f"HumanoidParams.{f.name} must be a tuple of 3 numbers, got {v!r}")
                vals = v
            else:
                vals = (v,)
            for c in vals:
                if isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c):
                    raise ValueError(f"HumanoidParams.{f.name} must be finite numbers, got {v!r}")
        for name in ("thigh_length", "calf_length", "ankle_height", "hip_spacing",
                     "thigh_mass", "calf_mass", "foot_mass", "pelvis_mass", "torso_mass",
                     "slider_mass", "slider_travel", "foot_length", "foot_width",
                     "nominal_hip_height", "total_mass", "g"):
            v = getattr(self, name)
            _require(name, v > 0, v, "must be > 0")
        for name in ("slider_x_sign", "slider_y_sign"):
            v = getattr(self, name)
            _require(name, v in (-1.0, 1.0), v, "must be +1 or -1")
        _require("load_cell_inset",
                 0 <= self.load_cell_inset < 0.5 * min(self.foot_length, self.foot_width),
                 self.load_cell_inset, "must put the load cells inside the sole")
        _require("sole_offset_x", abs(self.sole_offset_x) < 0.5 * self.foot_length,
                 self.sole_offset_x, "must keep the ankle above the sole")
        _require("hip_spacing", self.hip_spacing > self.foot_width, self.hip_spacing,
                 f"must exceed foot_width = {self.foot_width!r} (feet side by side must not overlap)")
        reach = self.thigh_length + self.calf_length + self.ankle_height
        _require("nominal_hip_height",
                 self.ankle_height < self.nominal_hip_height < reach, self.nominal_hip_height,
                 f"must lie between ankle_height and the straight-leg height {reach!r}")
        _require("total_mass", math.isclose(self.link_mass_sum, self.total_mass,
                                            rel_tol=1e-9, abs_tol=1e-9),
                 self.total_mass, f"must equal the sum of the link masses {self.link_mass_sum!r}")


#: The mass model of docs/parameters.md, section 10.
DEFAULT_HUMANOID = HumanoidParams()


# --------------------------------------------------------------------------
# Eq. 9-11: homogeneous transforms
# --------------------------------------------------------------------------
def _rot(axis: int, theta) -> np.ndarray:
    th = np.asarray(theta, float)
    c, s = np.cos(th), np.sin(th)
    R = np.zeros(th.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def rot_x(theta: ArrayLike) -> np.ndarray:
    """Elementary rotation about X, ``(..., 3, 3)``."""
    return _rot(0, theta)


def rot_y(theta: ArrayLike) -> np.ndarray:
    """Elementary rotation about Y, ``(..., 3, 3)``."""
    return _rot(1, theta)


def rot_z(theta: ArrayLike) -> np.ndarray:
    """Elementary rotation about Z, ``(..., 3, 3)``."""
    return _rot(2, theta)


def rotation(theta_x: ArrayLike, theta_y: ArrayLike, theta_z: ArrayLike) -> np.ndarray:
    """Corrected Eq. 9 rotation block, ``Rx(theta_x) Ry(theta_y) Rz(theta_z)``,
    written out entry by entry (``docs/parameters.md``, section 11)."""
    tx, ty, tz = np.broadcast_arrays(*(np.asarray(a, float) for a in (theta_x, theta_y, theta_z)))
    cx, sx = np.cos(tx), np.sin(tx)
    cy, sy = np.cos(ty), np.sin(ty)
    cz, sz = np.cos(tz), np.sin(tz)
    R = np.empty(tx.shape + (3, 3))
    R[..., 0, 0] = cy * cz
    R[..., 0, 1] = -cy * sz
    R[..., 0, 2] = sy
    R[..., 1, 0] = cx * sz + sx * sy * cz
    R[..., 1, 1] = cx * cz - sx * sy * sz
    R[..., 1, 2] = -sx * cy
    R[..., 2, 0] = sx * sz - cx * sy * cz
    R[..., 2, 1] = sx * cz + cx * sy * sz
    R[..., 2, 2] = cx * cy
    return R


def transform(theta_x: ArrayLike, theta_y: ArrayLike, theta_z: ArrayLike,
              translation: ArrayLike) -> np.ndarray:
    """Eq. 9: ``(..., 4, 4)`` transform of frame ``i`` in frame ``i-1``.

    Rotation ``Rx(theta_x) Ry(theta_y) Rz(theta_z)`` and translation
    ``(l_x, l_y, l_z)`` (the origin of frame ``i`` in frame ``i-1``). All
    arguments broadcast against each other (translation on its last axis).
    """
    R = rotation(theta_x, theta_y, theta_z)
    p = np.asarray(translation, float)
    shape = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros(shape + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def compose(*transforms: ArrayLike) -> np.ndarray:
    """Eq. 10: ``0_T_i = 0_T_1 @ 1_T_2 @ ... @ (i-1)_T_i`` (broadcasting)."""
    if not transforms:
        raise ValueError("compose needs at least one transform")
    out = np.asarray(transforms[0], float)
    for T in transforms[1:]:
        out = out @ np.asarray(T, float)
    return out


def link_com_in_base(T: ArrayLike, c: ArrayLike) -> np.ndarray:
    """Eq. 11: COM ``c`` (in the link frame) expressed in the base frame,
    ``(T @ [c, 1])[:3]``; ``T`` is ``(..., 4, 4)``, ``c`` is ``(..., 3)``."""
    T = np.asarray(T, float)
    c = np.asarray(c, float)
    return np.einsum("...ij,...j->...i", T[..., :3, :3], c) + T[..., :3, 3]


# --------------------------------------------------------------------------
# Eq. 16: sagittal leg kinematics
# --------------------------------------------------------------------------
_REACH_TOL = 1e-12


def eq16_angles(hip_xz: ArrayLike, ankle_xz: ArrayLike, params: HumanoidParams = DEFAULT_HUMANOID,
                ) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
    """Corrected Eq. 16 in the paper's own angle definitions, one leg.

    ``hip_xz``, ``ankle_xz``: ``(..., 2)`` positions ``(x, z)`` of the hip and
    the ankle joints in the leg's sagittal plane. Returns
    ``(theta_ankle, theta_knee, theta_hip)``:

    * ``theta_ankle = acos((d^2 + l1^2 - l2^2)/(2 l1 d)) + atan((x_h - x_a)/(z_h - z_a))``
      the calf's forward lean from the vertical (Eq. 16 theta_1, theta_6);
    * ``theta_knee = -acos((l1^2 + l2^2 - d^2)/(2 l1 l2))``, minus the interior
      knee angle (theta_2, theta_5; theta_5 as printed has ``2 l1 d`` in the
      denominator, which is a typo);
    * ``theta_hip = pi - theta_ankle - acos((l1^2 + l2^2 - d^2)/(2 l1 l2))``, the
      thigh's forward lean (theta_3, theta_4; theta_4 as printed uses the
      ankle's acos term instead of the knee's, which is a typo).

    The same formulas hold for both legs (both knees bend forward).
    Raises ``ValueError`` when the ankle is out of the leg's reach.
    """
    h = np.asarray(hip_xz, float)
    a = np.asarray(ankle_xz, float)
    if h.shape[-1:] != (2,) or a.shape[-1:] != (2,):
        raise ValueError("hip_xz and ankle_xz must have (x, z) on their last axis")
    dx = h[..., 0] - a[..., 0]
    dz = h[..., 1] - a[..., 1]
    d = np.hypot(dx, dz)
    l1, l2 = params.calf_length, params.thigh_length
    if not np.all(np.isfinite(d)):
        raise ValueError("leg target is not finite")
    if np.any(dz <= 0):
        raise ValueError("ankle out of reach: it must lie below the hip (z_hip > z_ankle)")
    if np.any(d > l1 + l2 + _REACH_TOL):
        raise ValueError(f"ankle out of reach: hip-ankle distance {float(np.max(d))!r} "
                         f"exceeds l1 + l2 = {l1 + l2!r}")
    if np.any(d < abs(l1 - l2) - _REACH_TOL) or np.any(d <= 0):
        raise ValueError(f"ankle out of reach: hip-ankle distance {float(np.min(d))!r} "
                         f"is below |l1 - l2| = {abs(l1 - l2)!r}")
    # Law of cosines, in a form that stays accurate near the straight leg:
    # the knee is the apex of the triangle (l1, l2, d) over the base d.
    # a = l1 cos(alpha_ankle) = (d^2 + l1^2 - l2^2) / (2 d)  (Eq. 16's ankle term)
    # h = l1 sin(alpha_ankle), the knee's distance from the hip-ankle line.
    a = np.clip((d * d + l1 * l1 - l2 * l2) / (2.0 * d), -l1, l1)
    h = np.sqrt(np.maximum((l1 - a) * (l1 + a), 0.0))
    alpha_ankle = np.arctan2(h, a)  # = acos((d^2 + l1^2 - l2^2) / (2 l1 d))
    alpha_hip = np.arctan2(h, d - a)  # = acos((d^2 + l2^2 - l1^2) / (2 l2 d))
    alpha_knee = math.pi - alpha_ankle - alpha_hip  # = acos((l1^2 + l2^2 - d^2) / (2 l1 l2))
    theta_ankle = alpha_ankle + np.arctan(dx / dz)
    theta_knee = -alpha_knee
    theta_hip = math.pi - theta_ankle - alpha_knee
    return theta_ankle, theta_knee, theta_hip


def leg_ik(hip_xz: ArrayLike, ankle_xz: ArrayLike, params: HumanoidParams = DEFAULT_HUMANOID,
           ) -> tuple[np.ndarray | float, np.ndarray | float, np.ndarray | float]:
    """Sagittal inverse kinematics by Eq. 16 (corrected), either leg.

    Returns the joint angles ``(hip, knee, ankle)`` [rad] in the joint
    convention of this module (about ``+Y``, zero for the straight leg, foot
    flat: ``hip + knee + ankle == 0``). Knee forward (``knee >= 0``).
    Raises ``ValueError`` when the target is out of reach.
    """
    th_a, th_k, th_h = eq16_angles(hip_xz, ankle_xz, params)
    return -th_h, math.pi + th_k, -th_a


def leg_fk(angles: ArrayLike, params: HumanoidParams = DEFAULT_HUMANOID) -> np.ndarray:
    """Sagittal forward kinematics, either leg: ankle ``(x, z)`` relative to the
    hip joint for ``angles = (hip, knee, ankle)`` (``(..., 3)`` or a 3-tuple of
    arrays). The ankle angle only sets the foot's pitch."""
    if isinstance(angles, tuple):
        if len(angles) != 3:
            raise ValueError("angles must be (hip, knee, ankle)")
        q = np.stack(np.broadcast_arrays(*(np.asarray(a, float) for a in angles)), axis=-1)
    else:
        q = np.asarray(angles, float)
    if q.shape[-1:] != (3,):
        raise ValueError("angles must have (hip, knee, ankle) on their last axis")
    qh, qk = q[..., 0], q[..., 1]
    l1, l2 = params.calf_length, params.thigh_length
    x = -l2 * np.sin(qh) - l1 * np.sin(qh + qk)
    z = -l2 * np.cos(qh) - l1 * np.cos(qh + qk)
    return np.stack([x, z], axis=-1)


def leg_ik_3d(hip_xyz: ArrayLike, ankle_xyz: ArrayLike,
              params: HumanoidParams = DEFAULT_HUMANOID) -> np.ndarray:
    """6-DOF joint vector placing the ankle at ``ankle_xyz`` with the foot flat.

    ``hip_xyz`` is this leg's hip joint (not the pelvis centre). Hip yaw is 0;
    the lateral offset is taken by hip roll ``phi = atan2(dy, -dz)`` and undone
    by ankle roll ``-phi``; the pitch joints solve Eq. 16 in the leg plane
    tilted by ``phi`` (leg length ``sqrt(dy^2 + dz^2)``). Returns ``(..., 6)``.
    """
    h = np.asarray(hip_xyz, float)
    a = np.asarray(ankle_xyz, float)
    d = a - h
    rho = np.hypot(d[..., 1], d[..., 2])
    if np.any(d[..., 2] >= 0):
        raise ValueError("ankle out of reach: it must lie below the hip (z_hip > z_ankle)")
    phi = np.arctan2(d[..., 1], -d[..., 2])
    zero = np.zeros_like(rho)
    qh, qk, qa = leg_ik(np.stack([zero, zero], -1), np.stack([d[..., 0], -rho], -1), params)
    return np.stack([zero, phi, qh, qk, qa, -phi], axis=-1)


def _leg_transforms(joints, params: HumanoidParams):
    """Thigh, calf and foot frames of one leg in its hip-joint frame (Eq. 9/10)."""
    q = np.asarray(joints, float)
    z0 = np.zeros(q.shape[:-1])
    o = np.zeros(q.shape[:-1] + (3,))
    # hip yaw (Z) first, then roll (X) and pitch (Y): Rz @ (Rx @ Ry)
    T_yaw = transform(z0, z0, q[..., HIP_YAW], o)
    T_thigh = compose(T_yaw, transform(q[..., HIP_ROLL], q[..., HIP_PITCH], z0, o))
    knee_at = np.broadcast_to([0.0, 0.0, -params.thigh_length], o.shape)
    T_calf = compose(T_thigh, transform(z0, q[..., KNEE], z0, knee_at))
    ankle_at = np.broadcast_to([0.0, 0.0, -params.calf_length], o.shape)
    # ankle pitch (Y) then roll (X): two Eq. 9 frames
    T_foot = compose(T_calf, transform(z0, q[..., ANKLE_PITCH], z0, ankle_at),
                     transform(q[..., ANKLE_ROLL], z0, z0, o))
    return T_thigh, T_calf, T_foot


def leg_fk_3d(joints: ArrayLike, params: HumanoidParams = DEFAULT_HUMANOID, *,
              frame: bool = False) -> np.ndarray:
    """Ankle position relative to the hip joint for a 6-DOF joint vector
    ``(..., 6)``, by the Eq. 9/10 chain. With ``frame=True`` returns the full
    ``(..., 4, 4)`` foot frame instead."""
    T_foot = _leg_transforms(joints, params)[2]
    return T_foot if frame else T_foot[..., :3, 3]


# --------------------------------------------------------------------------
# Eq. 11, 14, 15: link COMs, whole-body COM, ZMP
# --------------------------------------------------------------------------
def link_masses(params: HumanoidParams = DEFAULT_HUMANOID) -> np.ndarray:
    """``(9,)`` masses in :data:`LINK_NAMES` order [kg]."""
    p = params
    leg = [p.thigh_mass, p.calf_mass, p.foot_mass]
    return np.array([p.pelvis_mass, p.torso_mass, p.slider_mass] + leg + leg)


def link_com_positions(hip_xyz: ArrayLike, joints_right: ArrayLike, joints_left: ArrayLike,
                       params: HumanoidParams = DEFAULT_HUMANOID,
                       slider_xy: ArrayLike | None = None) -> np.ndarray:
    """Eq. 11 for every link: ``(..., 9, 3)`` COM positions in the world frame.

    ``hip_xyz`` ``(..., 3)``: pelvis centre (midpoint of the hip joints);
    ``joints_right``/``joints_left`` ``(..., 6)``; ``slider_xy`` ``(..., 2)``
    slider positions (X, Y) [m] from the rail centres (default 0). Raises
    ``ValueError`` when a slider is beyond its end stops.
    """
    p = params
    hip = np.asarray(hip_xyz, float)
    qr = np.asarray(joints_right, float)
    ql = np.asarray(joints_left, float)
    shape = np.broadcast_shapes(hip.shape[:-1], qr.shape[:-1], ql.shape[:-1])
    s = np.zeros(shape + (2,)) if slider_xy is None else np.asarray(slider_xy, float)
    if np.any(np.abs(s) > p.slider_travel + 1e-12):
        raise ValueError(f"slider position beyond the rail end stops +-{p.slider_travel!r}")
    shape = np.broadcast_shapes(shape, s.shape[:-1])
    z0 = np.zeros(shape)
    T_pelvis = transform(z0, z0, z0, np.broadcast_to(hip, shape + (3,)))
    out = np.empty(shape + (9, 3))
    out[..., 0, :] = link_com_in_base(T_pelvis, np.broadcast_to(p.pelvis_com, shape + (3,)))
    out[..., 1, :] = link_com_in_base(T_pelvis, np.broadcast_to(p.torso_com, shape + (3,)))
    battery = np.array(p.slider_mount) + np.stack(
        [p.slider_x_sign * s[..., 0], p.slider_y_sign * s[..., 1], np.zeros(s.shape[:-1])], -1)
    out[..., 2, :] = link_com_in_base(T_pelvis, np.broadcast_to(battery, shape + (3,)))
    for k, (q, side) in enumerate(((qr, -1.0), (ql, 1.0))):
        T_hip = compose(T_pelvis, transform(z0, z0, z0, np.broadcast_to(
            [0.0, side * 0.5 * p.hip_spacing, 0.0], shape + (3,))))
        T_thigh, T_calf, T_foot = _leg_transforms(np.broadcast_to(q, shape + (6,)), p)
        for j, (T, c) in enumerate(((T_thigh, p.thigh_com), (T_calf, p.calf_com),
                                    (T_foot, p.foot_com))):
            out[..., 3 + 3 * k + j, :] = link_com_in_base(
                compose(T_hip, T), np.broadcast_to(c, shape + (3,)))
    return out


def whole_body_com(positions: ArrayLike, masses: ArrayLike) -> np.ndarray:
    """Eq. 14: ``(..., 3)`` mass-weighted mean of ``positions`` ``(..., n, 3)``."""
    m = np.asarray(masses, float)
    x = np.asarray(positions, float)
    return np.einsum("...ij,i->...j", x, m) / m.sum()


def zmp(positions: ArrayLike, accelerations: ArrayLike, masses: ArrayLike,
        g: float = paper.GRAVITY) -> np.ndarray:
    """Eq. 15: ``(..., 2)`` ZMP ``(x, y)`` on the ground ``z = 0`` of point
    masses at ``positions`` ``(..., n, 3)`` with ``accelerations`` ``(..., n, 3)``."""
    m = np.asarray(masses, float)
    c = np.asarray(positions, float)
    a = np.asarray(accelerations, float)
    w = m * (a[..., 2] + g)  # (..., n)
    den = w.sum(-1)
    if np.any(den <= 0):
        raise ValueError("ZMP undefined: total vertical force sum m_i (z''_i + g) <= 0")
    mz = m * c[..., 2]
    zx = ((w * c[..., 0]).sum(-1) - (mz * a[..., 0]).sum(-1)) / den
    zy = ((w * c[..., 1]).sum(-1) - (mz * a[..., 1]).sum(-1)) / den
    return np.stack([zx, zy], axis=-1)


def second_derivative(x: ArrayLike, t: ArrayLike) -> np.ndarray:
    """Second time derivative of samples ``x`` (time on axis 0) at times ``t``.

    Three-point formula for non-uniform grids (exact for quadratics); the two
    end samples take the value of the stencil next to them.
    """
    x = np.asarray(x, float)
    t = np.asarray(t, float)
    if t.ndim != 1 or len(t) != len(x) or len(t) < 3:
        raise ValueError("need at least 3 samples with matching t")
    h0 = (t[1:-1] - t[:-2]).reshape((-1,) + (1,) * (x.ndim - 1))
    h1 = (t[2:] - t[1:-1]).reshape((-1,) + (1,) * (x.ndim - 1))
    if np.any(h0 <= 0) or np.any(h1 <= 0):
        raise ValueError("t must be strictly increasing")
    inner = 2.0 * (h0 * x[2:] - (h0 + h1) * x[1:-1] + h1 * x[:-2]) / (h0 * h1 * (h0 + h1))
    return np.concatenate([inner[:1], inner, inner[-1:]], axis=0)


class BodySeries(NamedTuple):
    """Result of :func:`zmp_series`."""

    positions: np.ndarray  #: (N, 9, 3) link COMs, world frame [m]
    accelerations: np.ndarray  #: (N, 9, 3) [m/s^2]
    com: np.ndarray  #: (N, 3) whole-body COM (Eq. 14) [m]
    zmp: np.ndarray  #: (N, 2) multi-body ZMP (Eq. 15) [m]


def zmp_series(t: ArrayLike, hip_xyz: ArrayLike, joints_right: ArrayLike, joints_left: ArrayLike,
               params: HumanoidParams = DEFAULT_HUMANOID, slider_xy: ArrayLike | None = None,
               accelerations: ArrayLike | None = None) -> BodySeries:
    """Link COMs (Eq. 11), whole-body COM (Eq. 14) and ZMP (Eq. 15) over time.

    ``t`` ``(N,)``; ``hip_xyz`` ``(N, 3)`` pelvis centre; joints ``(N, 6)``;
    ``slider_xy`` ``(N, 2)`` or None (centred). Accelerations are finite
    differences (:func:`second_derivative`) of the link COM positions unless
    ``accelerations`` ``(N, 9, 3)`` is given.
    """
    pos = link_com_positions(hip_xyz, joints_right, joints_left, params, slider_xy)
    acc = second_derivative(pos, t) if accelerations is None else np.asarray(accelerations, float)
    m = link_masses(params)
    return BodySeries(pos, acc, whole_body_com(pos, m), zmp(pos, acc, m, params.g))


def standing_posture(params: HumanoidParams = DEFAULT_HUMANOID, hip_height: float | None = None,
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nominal posture: feet flat under the hip joints, torso upright.

    Returns ``(hip_xyz, joints_right, joints_left)`` with the pelvis at
    ``(0, 0, hip_height)`` (default ``params.nominal_hip_height``).
    """
    H = params.nominal_hip_height if hip_height is None else float(hip_height)
    hip = np.array([0.0, 0.0, H])
    w = 0.5 * params.hip_spacing
    out = []
    for side in (-1.0, 1.0):
        hj = hip + [0.0, side * w, 0.0]
        out.append(leg_ik_3d(hj, hj - [0.0, 0.0, H - params.ankle_height], params))
    return hip, out[0], out[1]




def slider_zmp_transfer(s: ArrayLike, params: HumanoidParams = DEFAULT_HUMANOID,
                        hip_height: float | None = None) -> np.ndarray | float | complex:
    """ZMP shift per slider displacement, ``G(s) = dZMP / d(slider)``, the rest
    of the body still (Laplace variable ``s``, complex or real, [1/s]).

    Eq. 15 with the battery (mass ``m_s`` of ``M``) at height ``z_b`` moved by
    ``y(t)``: ``dZMP = (m_s / M) (y - (z_b / g) y'')`` (the battery's height is
    constant), so ``G(s) = (m_s / M) (1 - (z_b / g) s^2)``: the cart-table
    model with zeros at ``s = +-sqrt(g / z_b)``. The right half-plane zero
    (about 2.8 rad/s for this robot, docs/parameters.md section 14) is what
    limits how fast the slider can correct the ZMP: a slider step first moves
    the ZMP the wrong way (the battery's acceleration), and no feedback loop
    around it can be made much faster than that zero. On the frequency axis
    ``G(jw) = (m_s / M) (1 + (z_b / g) w^2)``: real and growing with ``w``.
    ``hip_height`` defaults to the nominal walking hip height.
    """
    H = params.nominal_hip_height if hip_height is None else float(hip_height)
    z_b = H + params.slider_mount[2]
    share = params.slider_mass / float(link_masses(params).sum())
    return share * (1.0 - (z_b / params.g) * np.asarray(s) ** 2)
