"""Humanoid-state model, section 3.2: Eq. 9-11 transforms, Eq. 14-16, mass model."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from udv_model.humanoid import DEFAULT_HUMANOID, HumanoidParams
from udv_model.params import DEFAULT_SLIDER, DEFAULT_VEHICLE

from udv_model import humanoid as hm
from udv_model import paper

P = DEFAULT_HUMANOID
RNG = np.random.default_rng(20240613)


# --------------------------------------------------------------------------
# Eq. 9-11
# --------------------------------------------------------------------------
def test_elementary_rotations_turn_the_right_way():
    ex, ey, ez = np.eye(3)
    q = math.pi / 2
    assert hm.rot_z(q) @ ex == pytest.approx(ey, abs=1e-15)
    assert hm.rot_x(q) @ ey == pytest.approx(ez, abs=1e-15)
    assert hm.rot_y(q) @ ez == pytest.approx(ex, abs=1e-15)


def test_rotation_is_orthonormal_with_det_one():
    a = RNG.uniform(-math.pi, math.pi, size=(500, 3))
    R = hm.rotation(a[:, 0], a[:, 1], a[:, 2])
    assert R.shape == (500, 3, 3)
    eye = np.broadcast_to(np.eye(3), R.shape)
    assert np.abs(R @ np.swapaxes(R, -1, -2) - eye).max() < 1e-14
    assert np.abs(np.linalg.det(R) - 1.0).max() < 1e-13


def test_corrected_eq9_is_rx_ry_rz():
    a = RNG.uniform(-math.pi, math.pi, size=(200, 3))
    R = hm.rotation(a[:, 0], a[:, 1], a[:, 2])
    ref = hm.rot_x(a[:, 0]) @ hm.rot_y(a[:, 1]) @ hm.rot_z(a[:, 2])
    assert np.abs(R - ref).max() < 1e-14
    # the order matters: it is not Rz Ry Rx
    other = hm.rot_z(a[:, 2]) @ hm.rot_y(a[:, 1]) @ hm.rot_x(a[:, 0])
    assert np.abs(R - other).max() > 0.1


def test_printed_eq9_entries_that_are_right_and_wrong():
    # docs section 11: the printed matrix is Rx Ry Rz with its angle labels
    # cycled (printed theta_y is the X angle, theta_z the Y angle, theta_x the Z
    # angle). Its entries (1,1), (1,3), (2,3), (3,3) are then exact; (1,2) is not.
    tx, ty, tz = 0.3, -0.7, 1.1
    R = hm.rotation(tx, ty, tz)
    px, py, pz = tz, tx, ty  # printed labels
    c, s = math.cos, math.sin
    assert R[0, 0] == pytest.approx(c(pz) * c(px))
    assert R[0, 2] == pytest.approx(s(pz))
    assert R[1, 2] == pytest.approx(-c(pz) * s(py))
    assert R[2, 2] == pytest.approx(c(py) * c(pz))
    assert R[0, 1] != pytest.approx(-c(pz) * c(px))  # printed (1,2)
    assert R[0, 1] == pytest.approx(-c(pz) * s(px))  # corrected (1,2)


def test_transform_compose_and_link_com():
    a = RNG.uniform(-1, 1, size=(2, 3))
    p = RNG.uniform(-1, 1, size=(2, 3))
    T1 = hm.transform(*a[0], p[0])
    T2 = hm.transform(*a[1], p[1])
    assert T1[3] == pytest.approx([0, 0, 0, 1])
    assert T1[:3, 3] == pytest.approx(p[0])
    c = np.array([0.1, -0.2, 0.3])
    # Eq. 10/11: the point through T2 then T1 equals the composed transform
    step = hm.link_com_in_base(T1, hm.link_com_in_base(T2, c))
    assert hm.link_com_in_base(hm.compose(T1, T2), c) == pytest.approx(step, abs=1e-14)
    manual = hm.rotation(*a[0]) @ c + p[0]
    assert hm.link_com_in_base(T1, c) == pytest.approx(manual, abs=1e-14)
    # broadcasting over a time axis
    Ts = hm.transform(np.zeros(4), np.linspace(0, 1, 4), np.zeros(4), np.zeros((4, 3)))
    assert Ts.shape == (4, 4, 4)


# --------------------------------------------------------------------------
# Eq. 16
# --------------------------------------------------------------------------
def _reachable_grid(params=P, n_d=15, n_b=13):
    lmax = params.l1 + params.l2
    d = np.linspace(max(abs(params.l1 - params.l2), 0.05 * lmax) + 1e-3, lmax, n_d)
    beta = np.radians(np.linspace(-70, 70, n_b))
    D, B = np.meshgrid(d, beta)
    hip = np.array([0.13, 0.8])
    ankle = hip + np.stack([-D * np.sin(B), -D * np.cos(B)], -1)
    return np.broadcast_to(hip, ankle.shape), ankle


@pytest.mark.parametrize("params", [P, dataclasses.replace(P, thigh_length=0.45, calf_length=0.33,
                                                           torso_mass=P.torso_mass - 0.0)])
def test_fk_of_ik_is_identity_on_a_grid(params):
    hip, ankle = _reachable_grid(params)
    qh, qk, qa = hm.leg_ik(hip, ankle, params)
    assert np.all(qk >= 0)  # knee forward
    assert np.abs(qh + qk + qa).max() < 1e-12  # foot flat
    fk = hm.leg_fk((qh, qk, qa), params)
    assert np.abs(fk - (ankle - hip)).max() < 1e-9
    # array form of the angles
    fk2 = hm.leg_fk(np.stack([qh, qk, qa], -1), params)
    assert np.abs(fk2 - fk).max() == 0


def test_eq16_angles_match_the_geometry():
    hip, ankle = _reachable_grid()
    th_a, th_k, th_h = hm.eq16_angles(hip, ankle)
    qh, _, _ = hm.leg_ik(hip, ankle)
    knee = hip + P.l2 * np.stack([-np.sin(qh), -np.cos(qh)], -1)
    # theta_ankle: calf's lean from the vertical; theta_hip: thigh's lean
    calf = np.arctan2(knee[..., 0] - ankle[..., 0], knee[..., 1] - ankle[..., 1])
    thigh = np.arctan2(knee[..., 0] - hip[..., 0], hip[..., 1] - knee[..., 1])
    assert np.abs(th_a - calf).max() < 1e-9
    assert np.abs(th_h - thigh).max() < 1e-9
    u, v = hip - knee, ankle - knee
    interior = np.arctan2(np.abs(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]), np.sum(u * v, -1))
    assert np.abs(-th_k - interior).max() < 1e-9
    # the calf really has length l1
    assert np.abs(np.linalg.norm(knee - ankle, axis=-1) - P.l1).max() < 1e-9


def test_printed_left_leg_eq16_misses_the_target():
    # Eq. 16 as printed for the left leg: theta_4 uses the ankle's acos term,
    # theta_5 divides by 2 l1 d. With them the ankle lands elsewhere.
    l1, l2 = 0.33, 0.45
    params = dataclasses.replace(P, thigh_length=l2, calf_length=l1)
    hip, ankle = np.array([0.0, 0.8]), np.array([0.12, 0.12])
    dx, dz = hip - ankle
    d = math.hypot(dx, dz)
    th6 = math.acos((d * d + l1 * l1 - l2 * l2) / (2 * l1 * d)) + math.atan(dx / dz)
    th4_printed = math.pi - th6 - math.acos((d * d + l1 * l1 - l2 * l2) / (2 * l1 * d))
    th5_printed = -math.acos((l1 * l1 + l2 * l2 - d * d) / (2 * l1 * d))
    printed = hm.leg_fk((-th4_printed, math.pi + th5_printed, -th6), params)
    assert np.linalg.norm(printed - (ankle - hip)) > 0.05
    th_a, th_k, th_h = hm.eq16_angles(hip, ankle, params)
    assert th_a == pytest.approx(th6)
    fixed = hm.leg_fk((-th_h, math.pi + th_k, -th_a), params)
    assert fixed == pytest.approx(ankle - hip, abs=1e-12)


def test_ik_out_of_reach_raises():
    lmax = P.l1 + P.l2
    hip = np.array([0.0, 0.8])
    with pytest.raises(ValueError, match="out of reach"):
        hm.leg_ik(hip, hip - [0.0, lmax + 1e-6], P)
    with pytest.raises(ValueError, match="below the hip"):
        hm.leg_ik(hip, hip + [0.2, 0.1], P)
    with pytest.raises(ValueError, match="out of reach"):
        hm.leg_ik(hip, hip + [0.0, 0.0], P)
    short = dataclasses.replace(P, calf_length=0.30, thigh_length=0.46)
    with pytest.raises(ValueError, match="below"):
        hm.leg_ik(hip, hip - [0.0, 0.1], short)
    # one bad target among many
    targets = np.array([hip - [0.0, 0.7], hip - [0.0, lmax + 0.01]])
    with pytest.raises(ValueError):
        hm.leg_ik(np.broadcast_to(hip, targets.shape), targets, P)
    # the straight leg is reachable
    qh, qk, qa = hm.leg_ik(hip, hip - [0.0, lmax], P)
    assert (qh, qk, qa) == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)
    with pytest.raises(ValueError):
        hm.leg_ik_3d([0, 0, 0.8], [0.0, 0.0, 0.8 - lmax - 0.01], P)


def test_leg_3d_ik_fk_roundtrip_and_flat_foot():
    n = 400
    hipj = np.array([0.0, -0.15, 0.78])
    rho = RNG.uniform(0.3, P.l1 + P.l2 - 1e-3, n)
    phi = RNG.uniform(-0.3, 0.3, n)
    dx = RNG.uniform(-0.25, 0.25, n)
    rho = np.minimum(rho, np.sqrt((P.l1 + P.l2 - 1e-3) ** 2 - dx ** 2))
    ankle = hipj + np.stack([dx, rho * np.sin(phi), -rho * np.cos(phi)], -1)
    q = hm.leg_ik_3d(np.broadcast_to(hipj, ankle.shape), ankle, P)
    assert q.shape == (n, 6)
    assert np.abs(q[:, hm.HIP_ROLL] + q[:, hm.ANKLE_ROLL]).max() == 0
    T = hm.leg_fk_3d(q, P, frame=True)
    assert np.abs(T[:, :3, 3] - (ankle - hipj)).max() < 1e-9
    assert np.abs(T[:, :3, :3] - np.eye(3)).max() < 1e-12  # foot flat, no yaw


def test_leg_3d_fk_reduces_to_the_sagittal_fk():
    q = np.zeros((50, 6))
    q[:, 2:5] = RNG.uniform(-1.0, 1.0, size=(50, 3))
    p3 = hm.leg_fk_3d(q, P)
    assert np.abs(p3[:, 1]).max() < 1e-15
    assert np.abs(p3[:, [0, 2]] - hm.leg_fk(q[:, 2:5], P)).max() < 1e-14
    # a hip yaw of 90 deg turns a forward ankle offset to the left
    qy = np.array([math.pi / 2, 0.0, -0.4, 0.8, -0.4, 0.0])
    q0 = qy.copy()
    q0[0] = 0.0
    a0, ay = hm.leg_fk_3d(q0, P), hm.leg_fk_3d(qy, P)
    assert ay == pytest.approx([-a0[1], a0[0], a0[2]], abs=1e-12)


# --------------------------------------------------------------------------
# Mass model, Eq. 14 and 15
# --------------------------------------------------------------------------
def test_mass_budget_matches_the_vehicle_and_the_slider():
    m = hm.link_masses(P)
    assert m.sum() == pytest.approx(DEFAULT_VEHICLE.m, rel=1e-12)
    assert P.total_mass == DEFAULT_VEHICLE.m == 200.0
    assert m[hm.LINK_NAMES.index("battery")] == DEFAULT_SLIDER.x.payload_mass == 30.0
    assert P.slider_travel == DEFAULT_SLIDER.x.hard_stop
    assert len(m) == len(hm.LINK_NAMES) and np.all(m > 0)


def test_nominal_posture_com_is_at_the_paper_walking_height():
    hip, qr, ql = hm.standing_posture(P)
    pos = hm.link_com_positions(hip, qr, ql, P)
    c = hm.whole_body_com(pos, hm.link_masses(P))
    assert abs(c[2] - paper.WALK_COM_HEIGHT) < 0.01
    assert abs(c[2] - paper.WALK_COM_HEIGHT) < 1e-3  # derived, not just close
    # knees slightly bent, hip height as documented
    assert math.radians(25) < qr[hm.KNEE] < math.radians(50)
    assert 0.75 <= hip[2] <= 0.85
    # feet flat on the ground under the hips
    for q, side in ((qr, -1), (ql, 1)):
        a = hip + [0, side * P.hip_spacing / 2, 0] + hm.leg_fk_3d(q, P)
        assert a == pytest.approx([0.0, side * P.hip_spacing / 2, P.ankle_height], abs=1e-12)
    # the COM projects inside both soles' hull (x within the sole)
    assert P.sole_offset_x - P.foot_length / 2 < c[0] < P.sole_offset_x + P.foot_length / 2
    assert c[1] == pytest.approx(0.0, abs=1e-15)


def test_link_positions_follow_the_kinematics():
    hip, qr, ql = hm.standing_posture(P)
    pos = hm.link_com_positions(hip, qr, ql, P)
    name = hm.LINK_NAMES.index
    assert pos[name("pelvis")] == pytest.approx(hip + P.pelvis_com)
    assert pos[name("torso")] == pytest.approx(hip + P.torso_com)
    assert pos[name("battery")] == pytest.approx(hip + P.slider_mount)
    assert pos[name("left_foot")] == pytest.approx(
        [P.foot_com[0], P.hip_spacing / 2, P.ankle_height + P.foot_com[2]], abs=1e-12)
    # thigh COM lies on the hip-knee segment at |thigh_com| from the hip
    hj = hip + [0, -P.hip_spacing / 2, 0]
    assert np.linalg.norm(pos[name("right_thigh")] - hj) == pytest.approx(-P.thigh_com[2])


def test_sliders_move_the_whole_body_com():
    hip, qr, ql = hm.standing_posture(P)
    m = hm.link_masses(P)
    c0 = hm.whole_body_com(hm.link_com_positions(hip, qr, ql, P), m)
    c1 = hm.whole_body_com(hm.link_com_positions(hip, qr, ql, P, slider_xy=[0.3, -0.2]), m)
    r = P.slider_mass / P.total_mass
    assert c1 - c0 == pytest.approx([0.3 * r, -0.2 * r, 0.0], abs=1e-14)
    flipped = dataclasses.replace(P, slider_x_sign=-1.0)
    c2 = hm.whole_body_com(hm.link_com_positions(hip, qr, ql, flipped, slider_xy=[0.3, 0.0]), m)
    assert c2[0] - c0[0] == pytest.approx(-0.3 * r)
    with pytest.raises(ValueError, match="end stops"):
        hm.link_com_positions(hip, qr, ql, P, slider_xy=[0.36, 0.0])


def test_static_zmp_is_the_com_ground_projection():
    n = 20
    pos = RNG.uniform(-1, 1, size=(n, 9, 3)) + [0, 0, 1.5]
    m = hm.link_masses(P)
    z = hm.zmp(pos, np.zeros_like(pos), m)
    assert np.abs(z - hm.whole_body_com(pos, m)[:, :2]).max() < 1e-14
    # a held posture through the time-series function (finite differences = 0)
    t = np.linspace(0, 1, 11)
    hip, qr, ql = hm.standing_posture(P)
    s = np.tile([0.1, -0.25], (11, 1))
    bs = hm.zmp_series(t, np.tile(hip, (11, 1)), np.tile(qr, (11, 1)), np.tile(ql, (11, 1)),
                       P, slider_xy=s)
    assert np.abs(bs.accelerations).max() < 1e-9
    assert np.abs(bs.zmp - bs.com[:, :2]).max() < 1e-9
    assert bs.com[0, 0] == pytest.approx(
        hm.whole_body_com(hm.link_com_positions(hip, qr, ql, P), m)[0] + 0.1 * 30 / 200)


def test_zmp_of_one_point_mass_is_the_lipm_formula():
    t = np.linspace(0.0, 2.0, 2001)
    x = 0.05 * np.sin(3 * t) + 0.2 * t
    y = 0.03 * np.cos(2 * t)
    zc = 0.9
    pos = np.stack([x, y, np.full_like(t, zc)], -1)[:, None, :]
    acc = np.stack([-0.45 * np.sin(3 * t), -0.12 * np.cos(2 * t), 0 * t], -1)[:, None, :]
    g = paper.GRAVITY
    z = hm.zmp(pos, acc, [70.0], g)
    assert np.abs(z[:, 0] - (x - zc / g * acc[:, 0, 0])).max() < 1e-14
    assert np.abs(z[:, 1] - (y - zc / g * acc[:, 0, 1])).max() < 1e-14
    # finite-difference accelerations give the same within O(dt^2)
    fd = hm.zmp(pos, hm.second_derivative(pos, t), [70.0], g)
    assert np.abs(fd - z)[1:-1].max() < 1e-6
    # with vertical acceleration the denominator is z'' + g
    a2 = acc.copy()
    a2[..., 2] = 2.0
    z2 = hm.zmp(pos, a2, [5.0], g)
    assert np.abs(z2[:, 0] - (x - zc * acc[:, 0, 0] / (g + 2.0))).max() < 1e-14
    with pytest.raises(ValueError):
        a3 = acc.copy()
        a3[..., 2] = -g
        hm.zmp(pos, a3, [5.0], g)


def test_second_derivative_exact_for_quadratics_on_uneven_grid():
    t = np.cumsum(RNG.uniform(0.5, 1.5, 30)) * 0.01
    x = 3.0 * t ** 2 - t + 2.0
    assert hm.second_derivative(x, t) == pytest.approx(np.full_like(t, 6.0), rel=1e-8)
    with pytest.raises(ValueError):
        hm.second_derivative(x[:2], t[:2])


def test_load_cells_at_the_sole_corners():
    cells = P.load_cell_positions
    corners = P.sole_corners
    assert cells.shape == (4, 2)
    # each cell is `inset` inside the nearest corner
    for c in cells:
        d = np.abs(corners - c)
        k = np.argmin(d.sum(1))
        assert d[k] == pytest.approx([P.load_cell_inset] * 2)
    centre = [P.sole_offset_x, 0.0]
    assert cells.mean(0) == pytest.approx(centre)
    # The COP of the cells is udv_model.load_cells.centre_of_pressure (tests/udv_model/test_load_cells.py).


@pytest.mark.parametrize("field, value", [
    ("thigh_length", -0.1),
    ("calf_mass", 0.0),
    ("total_mass", 150.0),
    ("hip_spacing", 0.1),
    ("load_cell_inset", 0.09),
    ("slider_x_sign", 0.5),
    ("nominal_hip_height", 0.9),
    ("foot_com", (0.0, float("nan"), 0.0)),
    ("torso_com", (0.0, 0.3)),
    ("sole_offset_x", 0.2),
])
def test_validate_names_the_bad_field(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(P, **{field: value})


def test_default_params_are_valid_and_frozen():
    P.validate()
    assert isinstance(P, HumanoidParams)
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.thigh_length = 1.0  # type: ignore[misc]


@pytest.mark.parametrize("omega", [0.5, 2.8, 10.0])
def test_slider_zmp_transfer_closed_form_against_eq15(omega):
    """A sinusoidal slider motion in the standing posture moves the Eq. 15 ZMP
    by |G(jw)| = (m_s/M)(1 + z_b w^2 / g) times its amplitude, in phase."""
    P = hm.DEFAULT_HUMANOID
    hip, qr, ql = hm.standing_posture(P)
    t = np.arange(0.0, 4 * 2 * np.pi / omega, 1e-3)
    n = len(t)
    A = 0.05
    y = A * np.sin(omega * t)
    base = hm.zmp_series(t, np.tile(hip, (n, 1)), np.tile(qr, (n, 1)), np.tile(ql, (n, 1)), P)
    for axis in (0, 1):
        sl = np.zeros((n, 2))
        sl[:, axis] = y
        moved = hm.zmp_series(t, np.tile(hip, (n, 1)), np.tile(qr, (n, 1)), np.tile(ql, (n, 1)), P, slider_xy=sl)
        d = (moved.zmp - base.zmp)[5:-5, axis]
        gain = hm.slider_zmp_transfer(1j * omega, P, hip_height=hip[2])
        assert abs(gain.imag) < 1e-15
        assert d == pytest.approx(gain.real * y[5:-5], abs=2e-5 * max(1.0, omega ** 2 / 10))
    # at rest it is the mass share; the zeros are at +-sqrt(g / z_b)
    assert hm.slider_zmp_transfer(0.0, P) == pytest.approx(P.slider_mass / 200.0)
    z_b = P.nominal_hip_height + P.slider_mount[2]
    assert hm.slider_zmp_transfer(np.sqrt(P.g / z_b), P) == pytest.approx(0.0, abs=1e-12)
