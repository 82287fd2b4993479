"""Walking gait, sections 3.2 and 6.3: timing, swing foot, LIPM COM, ZMP, joints."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from udv_model.gait import DEFAULT_GAIT, GaitParams
from udv_model.humanoid import DEFAULT_HUMANOID

from udv_model import gait, paper
from udv_model import humanoid as hm

DT = 0.001
DURATION = paper.WALK_EVAL_WINDOW_S  # 6 s, section 5.2


@pytest.fixture(scope="module")
def walk():
    return gait.plan(DURATION, DT, DEFAULT_HUMANOID, DEFAULT_GAIT)


@pytest.fixture(scope="module")
def shaped():
    g = dataclasses.replace(DEFAULT_GAIT, zmp_foot_travel=0.12, zmp_lateral_inset=0.03)
    return gait.plan(DURATION, DT, DEFAULT_HUMANOID, g)


# --------------------------------------------------------------------------
# Timing
# --------------------------------------------------------------------------
def test_gait_cycle_is_the_paper_one():
    g = DEFAULT_GAIT
    assert g.durations == (0.5, 0.1, 0.5, 0.1)
    assert sum(g.durations) == pytest.approx(paper.WALK_CYCLE_S) == pytest.approx(1.2)
    assert g.cycle == pytest.approx(1.2)
    assert g.com_height == paper.WALK_COM_HEIGHT
    assert g.stride == paper.WALK_STRIDE and g.step_height == paper.WALK_STEP_HEIGHT


@pytest.mark.parametrize("t, support, progress", [
    (0.0, "right", 0.0),
    (0.25, "right", 0.5),
    (0.55, "double", 0.5),
    (0.85, "left", 0.5),
    (1.15, "double", 0.5),
    (1.2 + 0.1, "right", 0.2),
    (5 * 1.2 + 0.62, "left", 0.04),
])
def test_phase_function(t, support, progress):
    s, p = gait.phase(t)
    assert s == support
    assert p == pytest.approx(progress, abs=1e-9)
    assert 0.0 <= p < 1.0


def test_phase_durations_over_six_seconds(walk):
    t = walk.t
    assert t[0] == 0.0 and t[-1] == pytest.approx(DURATION) and len(t) == 6001
    frac = {s: np.mean(walk.support[:-1] == s) for s in ("right", "left", "double")}
    assert frac["right"] == pytest.approx(0.5 / 1.2, abs=2e-3)
    assert frac["left"] == pytest.approx(0.5 / 1.2, abs=2e-3)
    assert frac["double"] == pytest.approx(0.2 / 1.2, abs=2e-3)
    # the order right -> double -> left -> double -> right
    change = np.flatnonzero(walk.support[1:] != walk.support[:-1]) + 1
    seq = list(walk.support[np.r_[0, change]])
    assert seq[:5] == ["right", "double", "left", "double", "right"]
    assert walk.t[change[0]] == pytest.approx(0.5, abs=1.5 * DT)
    assert np.diff(walk.t[change]) == pytest.approx(np.tile([0.1, 0.5], 10)[: len(change) - 1],
                                                    abs=1.5 * DT)


# --------------------------------------------------------------------------
# Swing foot: fifth-degree polynomial
# --------------------------------------------------------------------------
def test_quintic_blend_boundary_conditions():
    s, ds, dds = gait.quintic_blend(np.array([0.0, 1.0]))
    assert s == pytest.approx([0.0, 1.0]) and ds == pytest.approx([0, 0]) and dds == pytest.approx([0, 0])
    u = np.linspace(0, 1, 2001)
    s, ds, dds = gait.quintic_blend(u)
    assert np.all(np.diff(s) > 0)
    assert np.gradient(s, u)[1:-1] == pytest.approx(ds[1:-1], abs=1e-5)
    assert np.gradient(ds, u)[1:-1] == pytest.approx(dds[1:-1], abs=1e-4)


def test_swing_height_profile():
    h = paper.WALK_STEP_HEIGHT
    z, dz, ddz = gait.swing_height(np.array([0.0, 0.5, 1.0]), h)
    assert z == pytest.approx([0.0, h, 0.0], abs=1e-15)
    assert dz == pytest.approx([0, 0, 0], abs=1e-15)
    assert ddz == pytest.approx([0, 0, 0], abs=1e-12)
    u = np.linspace(0, 1, 4001)
    z, dz, ddz = gait.swing_height(u, h)
    assert z.max() == pytest.approx(h, abs=1e-15)
    assert np.all(z >= 0)
    assert np.gradient(z, u)[1:-1] == pytest.approx(dz[1:-1], abs=1e-5)
    # C2 at the apex (z'' = 0 there) but z''' jumps: central differences see a kink
    assert np.gradient(dz, u)[1:-1] == pytest.approx(ddz[1:-1], abs=1e-2)


def test_swing_foot_in_the_plan(walk):
    pos, vel, _ = gait.foot_trajectories(walk.t)
    ah = DEFAULT_HUMANOID.ankle_height
    for k, foot, swing_seg in ((0, walk.ankle_right, 2), (1, walk.ankle_left, 0)):
        assert np.array_equal(pos[:, k], foot)
        sw = walk.segment == swing_seg
        start = np.flatnonzero(sw[1:] & ~sw[:-1]) + 1
        end = np.flatnonzero(sw[:-1] & ~sw[1:])
        if sw[0]:
            start = np.r_[0, start]
        full = [(a, b) for a, b in zip(start, end[end >= start[0]]) if b > a]
        assert len(full) >= 4
        for a, b in full:
            # lift-off and touch-down: zero velocity and acceleration, exactly
            t_lift = walk.t[a] - walk.progress[a] * DEFAULT_GAIT.single_support
            edges = np.array([t_lift, t_lift + DEFAULT_GAIT.single_support])
            for tt in (edges, edges + 1e-9, edges - 1e-9):
                pe, ve, ae = gait.foot_trajectories(tt)
                assert np.abs(ve[:, k]).max() < 1e-7
                assert np.abs(ae[:, k]).max() < 1e-6
                assert pe[:, k, 2] == pytest.approx([ah, ah], abs=1e-12)
            # but the foot is moving in between
            assert np.abs(vel[(a + b) // 2, k, 0]) > 1.0
            # stride: the swing foot moves 0.4 m forward, rises 0.1 m
            assert foot[b + 1, 0] - foot[a - 1 if a else a, 0] == pytest.approx(paper.WALK_STRIDE, abs=1e-12)
            assert foot[a:b + 1, 2].max() - ah == pytest.approx(paper.WALK_STEP_HEIGHT, abs=1e-5)
            assert foot[a:b + 1, 1] == pytest.approx(np.full(b + 1 - a, foot[a, 1]))
        # on the ground outside its swing, and still
        assert np.all(foot[~sw, 2] == ah)
        assert np.all(vel[~sw, k] == 0)
    # velocities are the derivative of the positions
    fd = np.gradient(pos, walk.t, axis=0)
    assert np.abs(fd - vel)[1:-1].max() < 2e-3
    # footprints alternate 0.2 m apart (stride per cycle 0.4 m)
    right = walk.ankle_right[walk.support == "right", 0]
    left = walk.ankle_left[walk.support == "left", 0]
    assert np.unique(np.round(right, 9)) == pytest.approx(np.arange(6) * 0.4)
    assert np.unique(np.round(left, 9)) == pytest.approx(np.arange(5) * 0.4 + 0.2)


# --------------------------------------------------------------------------
# LIPM COM and desired ZMP
# --------------------------------------------------------------------------
def test_com_obeys_the_lipm(walk):
    w2 = paper.GRAVITY / paper.WALK_COM_HEIGHT
    ref = walk.zmp_reference
    assert np.abs(walk.com_acc[:, :2] - w2 * (walk.com[:, :2] - ref)).max() < 1e-9
    assert np.all(walk.com[:, 2] == paper.WALK_COM_HEIGHT)
    # the analytic derivatives agree with finite differences
    assert np.abs(np.gradient(walk.com, walk.t, axis=0) - walk.com_vel)[1:-1].max() < 1e-5
    assert np.abs(hm.second_derivative(walk.com, walk.t) - walk.com_acc)[1:-1].max() < 1e-3
    # continuity across every phase boundary (no jumps in c, c')
    assert np.abs(np.diff(walk.com, axis=0)).max() < 1e-3
    assert np.abs(np.diff(walk.com_vel, axis=0)).max() < 5e-3
    # steady walking: the COM advances one stride per cycle, sways symmetrically
    n = round(DEFAULT_GAIT.cycle / DT)
    assert walk.com[n:, 0] - walk.com[:-n, 0] == pytest.approx(np.full(len(walk.t) - n, 0.4), abs=1e-9)
    assert walk.com[n:, 1] == pytest.approx(walk.com[:-n, 1], abs=1e-9)
    assert walk.com[:, 1].max() == pytest.approx(-walk.com[:, 1].min(), abs=1e-6)
    assert 0.02 < walk.com[:, 1].max() < DEFAULT_HUMANOID.hip_spacing / 2


def test_lipm_zmp_is_the_reference(walk):
    z = gait.lipm_zmp(walk.com, walk.com_acc)
    assert np.array_equal(z, walk.zmp_lipm)
    assert np.abs(walk.zmp_lipm - walk.zmp_reference).max() < 1e-9
    # from the COM samples alone (finite differences)
    fd = gait.lipm_zmp(walk.com, hm.second_derivative(walk.com, walk.t))
    assert np.abs(fd - walk.zmp_lipm)[1:-1].max() < 1e-4


def test_desired_zmp_is_eq15_over_the_planned_links(walk):
    """Section 4.2-1: the ideal ZMP is solved from the designed gait (Eq. 15
    over every link), which differs from the LIPM point-mass ZMP."""
    body = hm.zmp_series(walk.t, walk.hip, walk.joints_right, walk.joints_left)
    assert np.array_equal(walk.zmp_desired, body.zmp)
    # the swing leg and pelvis motion move it off the LIPM ZMP by centimetres
    d = np.abs(walk.zmp_desired - walk.zmp_lipm)[5:-5]
    assert 0.02 < d[:, 0].max() < 0.08
    # centred sliders: the slider term of Eq. 15 is included and at rest
    moved = hm.zmp_series(walk.t, walk.hip, walk.joints_right, walk.joints_left,
                          slider_xy=np.tile([0.1, 0.0], (len(walk.t), 1)))
    assert np.abs(moved.zmp[:, 0] - walk.zmp_desired[:, 0]).min() > 0.01


def test_desired_zmp_inside_the_support_polygon_every_sample(walk, shaped):
    for p in (walk, shaped):
        for z in (p.zmp_desired, p.zmp_lipm):
            margin = gait.zmp_support_margin(p, z)
            assert margin.shape == p.t.shape
            assert margin.min() > 0.02
        assert gait.zmp_in_support(p)
    # the check can fail: the COM ground projection leaves the soles
    assert not gait.zmp_in_support(walk, walk.com[:, :2])
    assert not gait.zmp_in_support(walk, walk.zmp_desired + [0.0, 0.2])


def test_support_polygons(walk):
    P = DEFAULT_HUMANOID
    polys = gait.support_polygons(walk)
    assert len(polys) == len(walk.t)
    for i in (10, 250, 520, 800, 1150):
        poly = polys[i]
        sup = walk.support[i]
        # counter-clockwise
        x, y = poly[:, 0], poly[:, 1]
        assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
        if sup == "right":
            assert poly == pytest.approx(P.sole_corners + walk.ankle_right[i, :2])
        elif sup == "left":
            assert poly == pytest.approx(P.sole_corners + walk.ankle_left[i, :2])
        else:
            area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
            assert len(poly) == 6 and area > 2 * P.foot_length * P.foot_width
            # contains every corner of both soles
            corners = np.vstack([P.sole_corners + walk.ankle_right[i, :2],
                                 P.sole_corners + walk.ankle_left[i, :2]])
            e = np.roll(poly, -1, 0) - poly
            nrm = np.stack([-e[:, 1], e[:, 0]], -1)
            assert np.all(np.einsum("nkj,kj->nk", corners[:, None] - poly[None], nrm) > -1e-12)
    with pytest.raises(ValueError):
        gait.support_polygon("none", [0, 0], [0, 0])


def test_zmp_reference_on_the_stance_sole():
    P = DEFAULT_HUMANOID
    w, ox = P.hip_spacing / 2, P.sole_offset_x
    # default: fixed at the stance sole centre in single support
    ref = gait.zmp_reference(np.array([0.0, 0.25, 0.4999, 0.6, 0.85]))
    expect = np.array([[ox, -w], [ox, -w], [ox, -w], [0.2 + ox, w], [0.2 + ox, w]])
    assert ref == pytest.approx(expect, abs=1e-9)
    # shaping options: heel-to-toe travel e, inset toward the other foot
    g = dataclasses.replace(DEFAULT_GAIT, zmp_foot_travel=0.12, zmp_lateral_inset=0.03)
    ref = gait.zmp_reference(np.array([0.0, 0.25, 0.5, 0.6, 0.85, 1.1]), g)
    expect = np.array([[ox - 0.06, -w + 0.03], [ox, -w + 0.03], [ox + 0.06, -w + 0.03],
                       [0.2 + ox - 0.06, w - 0.03], [0.2 + ox, w - 0.03],
                       [0.2 + ox + 0.06, w - 0.03]])
    assert ref == pytest.approx(expect, abs=1e-9)


def test_zmp_reference_is_continuous_and_straight_in_double_support():
    # The reference moves without jumps, and in double support along the
    # straight segment between the two soles (inside their convex hull).
    t = np.arange(0.0, 1.2, 1e-4)
    ref = gait.zmp_reference(t)
    assert np.abs(np.diff(ref, axis=0)).max() < 0.01
    seg_id = gait.phases(t)[2]
    for k in (1, 3):
        seg = ref[seg_id == k]
        a, b = seg[0], seg[-1]
        assert abs(b[1] - a[1]) == pytest.approx(DEFAULT_HUMANOID.hip_spacing, abs=1e-6)
        cross = (b[0] - a[0]) * (seg[:, 1] - a[1]) - (b[1] - a[1]) * (seg[:, 0] - a[0])
        assert np.abs(cross).max() < 1e-12


# --------------------------------------------------------------------------
# Pelvis, joints
# --------------------------------------------------------------------------
def test_multibody_com_follows_the_lipm_com(walk):
    m = hm.link_masses(DEFAULT_HUMANOID)
    pos = hm.link_com_positions(walk.hip, walk.joints_right, walk.joints_left, DEFAULT_HUMANOID)
    assert np.abs(hm.whole_body_com(pos, m) - walk.com).max() < 1e-9
    # hip stays near its nominal height (COM at 0.9 m, feet swinging)
    assert np.all(np.abs(walk.hip[:, 2] - DEFAULT_HUMANOID.nominal_hip_height) < 0.01)


def test_joints_reach_the_planned_feet(walk):
    P = DEFAULT_HUMANOID
    w = P.hip_spacing / 2
    for q, ankle, side in ((walk.joints_right, walk.ankle_right, -1), (walk.joints_left, walk.ankle_left, 1)):
        T = hm.leg_fk_3d(q, P, frame=True)
        assert np.abs(walk.hip + [0, side * w, 0] + T[:, :3, 3] - ankle).max() < 1e-9
        assert np.abs(T[:, :3, :3] - np.eye(3)).max() < 1e-12  # feet flat
        # sagittal motion by the pitch joints, the lateral offset by the rolls
        assert np.all(q[:, hm.HIP_YAW] == 0)
        assert np.abs(q[:, hm.HIP_ROLL]).max() < math.radians(10)


def test_joint_angles_finite_and_continuous(walk, shaped):
    for p in (walk, shaped):
        for q in (p.joints_right, p.joints_left):
            assert np.all(np.isfinite(q))
            dq = np.abs(np.diff(q, axis=0))
            assert dq.max() < 0.01  # < 10 rad/s at 1 kHz
            assert np.abs(np.diff(q, 2, axis=0)).max() < 2e-4  # < 200 rad/s^2
            assert np.all(q[:, hm.KNEE] > math.radians(20))  # never straight
    # the two legs do the same thing half a cycle apart
    n = round(0.6 / DT)
    assert walk.joints_right[n:, 2:5] == pytest.approx(walk.joints_left[:-n, 2:5], abs=1e-8)


def test_derived_arrays_are_computed_once_and_read_only(walk):
    """The controller reads one sample of the sole centres every step: the arrays are kept,
    and a caller cannot change the plan through them."""
    for name in ("sole_left", "sole_right", "hip_pitch", "knee", "ankle_pitch"):
        a = getattr(walk, name)
        assert getattr(walk, name) is a, name
        with pytest.raises(ValueError):
            a[0, 0] = 1.0
    off = DEFAULT_HUMANOID.sole_offset_x
    assert walk.sole_left == pytest.approx(walk.ankle_left[:, :2] + [off, 0.0])
    assert walk.sole_right == pytest.approx(walk.ankle_right[:, :2] + [off, 0.0])
    assert walk.knee[:, 0] == pytest.approx(walk.joints_right[:, 3])
    assert walk.knee[:, 1] == pytest.approx(walk.joints_left[:, 3])


def test_plot_joint_trajectories(walk, tmp_path):
    out = tmp_path / "fig5.png"
    gait.plot_joint_trajectories(walk, out, cycles=2)
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


@pytest.mark.parametrize("field, value", [
    ("com_height", 0.0), ("stride", -0.4), ("single_support", float("inf")),
    ("zmp_foot_travel", -0.1)])
def test_gait_params_validate(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(DEFAULT_GAIT, **{field: value})


def test_plan_rejects_unreachable_gait():
    with pytest.raises(ValueError, match="reach"):
        gait.plan(1.2, 0.01, DEFAULT_HUMANOID, GaitParams(stride=1.2))
    with pytest.raises(ValueError):
        gait.plan(0.0, 0.01)
