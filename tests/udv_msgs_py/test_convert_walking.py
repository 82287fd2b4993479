"""The humanoid state's conversions: leg encoders, load cells, gait clock, ZMP."""

import math

import pytest
from sensor_msgs.msg import TimeReference

from udv_model.load_cells import CELL_NAMES
from udv_msgs_py import convert
from udv_msgs_py.convert import BadMessage
from udv_msgs_py.topics import BY_KEY, GAIT_CLOCK_CONVENTION, markdown_table

NS = 7_005_000_000


def test_legs_round_trip_and_names():
    assert len(convert.LEG_JOINT_NAMES) == 12 and len(set(convert.LEG_JOINT_NAMES)) == 12
    assert convert.LEG_JOINT_NAMES[0] == "right_hip_yaw" and convert.LEG_JOINT_NAMES[-1] == "left_ankle_roll"
    q = tuple(0.1 * i - 0.5 for i in range(12))
    qd = tuple(-0.2 * i for i in range(12))
    r = convert.legs_from_msg(convert.legs_to_msg(NS, q, qd))
    assert r.position == q and r.velocity == qd and r.stamp == NS * 1e-9


@pytest.mark.parametrize("mutate, why", [
    (lambda m: setattr(m, "velocity", m.velocity[:11]), "11 velocities"),
    (lambda m: setattr(m, "position", m.position[:3]), "3 positions"),
    (lambda m: setattr(m, "name", list(m.name)[::-1]), "joint names"),
    (lambda m: m.velocity.__setitem__(4, math.nan), "non-finite"),
    (lambda m: m.position.__setitem__(0, 4.0), "sensor range"),
    (lambda m: m.velocity.__setitem__(0, -25.0), "sensor range"),
])
def test_legs_rejections(mutate, why):
    m = convert.legs_to_msg(NS, [0.0] * 12, [0.0] * 12)
    mutate(m)
    with pytest.raises(BadMessage, match=why):
        convert.legs_from_msg(m)


def test_load_cells_are_joint_state_efforts():
    f = tuple(100.0 + i for i in range(8))
    m = convert.load_cells_to_msg(NS, f)
    assert list(m.name) == list(CELL_NAMES) and list(m.effort) == list(f)
    assert len(m.position) == 0 and len(m.velocity) == 0
    r = convert.load_cells_from_msg(m)
    assert r.forces == f and r.stamp == NS * 1e-9
    # all zero is a valid reading (in flight, in the vehicular state): the controller decides
    assert convert.load_cells_from_msg(convert.load_cells_to_msg(NS, [0.0] * 8)).forces == (0.0,) * 8


@pytest.mark.parametrize("forces, why", [
    ([1.0] * 7, "7 forces"), ([1.0] * 9, "9 forces"), ([math.nan] + [1.0] * 7, "non-finite"),
    ([math.inf] + [1.0] * 7, "non-finite"), ([6000.0] + [1.0] * 7, "sensor range"),
    ([-500.0] + [1.0] * 7, "below"),
])
def test_load_cells_rejections(forces, why):
    m = convert.load_cells_to_msg(NS, [0.0] * 8)
    m.effort = [float(x) for x in forces]
    with pytest.raises(BadMessage, match=why):
        convert.load_cells_from_msg(m)
    m = convert.load_cells_to_msg(NS, [0.0] * 8)
    m.name = list(CELL_NAMES[:7]) + ["elbow"]
    with pytest.raises(BadMessage, match="cell names"):
        convert.load_cells_from_msg(m)


def test_gait_clock_round_trip():
    c = convert.gait_clock_from_msg(convert.gait_clock_to_msg(NS, True, 1_234_567_000))
    assert c.walking and c.plan_time == pytest.approx(1.234567, abs=1e-15) and c.stamp == NS * 1e-9
    idle = convert.gait_clock_to_msg(NS, False, 99)
    assert idle.source == "idle" and idle.time_ref.sec == 0 and idle.time_ref.nanosec == 0
    c = convert.gait_clock_from_msg(idle)
    assert not c.walking and c.plan_time == 0.0


def test_gait_clock_rejections():
    m = TimeReference(source="running")
    with pytest.raises(BadMessage, match="source"):
        convert.gait_clock_from_msg(m)
    m = convert.gait_clock_to_msg(NS, True, 5)
    m.time_ref.sec = -1
    with pytest.raises(BadMessage, match="time_ref"):
        convert.gait_clock_from_msg(m)


def test_zmp_point_stamped():
    m = convert.zmp_to_msg(NS, (0.05, -0.15))
    assert m.header.frame_id == "odom" and m.point.z == 0.0
    assert convert.zmp_from_msg(m) == (0.05, -0.15)
    m.point.x = math.nan
    with pytest.raises(BadMessage):
        convert.zmp_from_msg(m)


def test_contract_lists_the_walking_topics():
    for key, name, typ in [("legs", "/udv/legs/joint_states", "sensor_msgs/msg/JointState"),
                           ("load_cells", "/udv/feet/load_cells", "sensor_msgs/msg/JointState"),
                           ("gait_clock", "/udv/gait/clock", "sensor_msgs/msg/TimeReference"),
                           ("walking_cmd", "/udv/walking_ctrl/slider_cmd", "std_msgs/msg/Float64MultiArray"),
                           ("walking_state", "/udv/walking_ctrl/state", "std_msgs/msg/Float64MultiArray"),
                           ("zmp_desired", "/udv/walking_ctrl/zmp_desired", "geometry_msgs/msg/PointStamped"),
                           ("zmp_measured", "/udv/walking_ctrl/zmp_measured", "geometry_msgs/msg/PointStamped")]:
        t = BY_KEY[key]
        assert (t.name, t.type_name) == (name, typ)
        assert t.msg_class is not None
        assert name in markdown_table()
    assert "time_ref" in GAIT_CLOCK_CONVENTION and "round(time_ref / dt)" in GAIT_CLOCK_CONVENTION
