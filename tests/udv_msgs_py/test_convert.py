"""Round trips and rejections of the topic contract's conversions."""

import math

import pytest
from std_msgs.msg import Float64MultiArray

from udv_model.signals import (DriveCommand, DriveStatus, ImuReading, SliderCommand, SliderReading,
                               SteeringReading, WheelReading)
from udv_msgs_py import convert
from udv_msgs_py.convert import BadMessage
from udv_msgs_py.topics import BY_NAME, TOPICS, markdown_table

NS = 12_345_678_901


def test_time_round_trip():
    assert convert.time_to_ns(convert.ns_to_time(NS)) == NS
    assert convert.ns_to_time(NS).sec == 12 and convert.ns_to_time(NS).nanosec == 345_678_901


def test_sensor_round_trips():
    imu = ImuReading(NS * 1e-9, 0.1, -0.2, 2.9, 0.01, -0.02, 9.8)
    assert convert.imu_from_msg(convert.imu_to_msg(NS, imu)) == imu
    w = WheelReading(NS * 1e-9, (1.0, 2.0, 3.0, 4.0), (5.0, 6.0, 7.0, 8.0))
    assert convert.wheels_from_msg(convert.wheels_to_msg(NS, w)) == w
    s = SteeringReading(NS * 1e-9, 0.02)
    assert convert.steering_from_msg(convert.steering_to_msg(NS, s)) == s
    sl = SliderReading(NS * 1e-9, (-0.289, 0.01), (0.1, -0.2))
    assert convert.slider_from_msg(convert.slider_to_msg(NS, sl)) == sl
    for stopping in (False, True):
        d = DriveStatus(NS * 1e-9, True, False, stopping=stopping)
        back = convert.drive_status_from_msg(convert.drive_status_to_msg(NS, d))
        assert (back.enabled, back.fault, back.stopping, back.stamp) == (True, False, stopping, d.stamp)


def test_commands_round_trip():
    c = SliderCommand((-3.5, 1.25))
    assert convert.slider_cmd_from_msg(convert.slider_cmd_to_msg(c), 24.0) == c
    d = DriveCommand(15.0, 0.02, True)
    assert convert.drive_cmd_from_msg(convert.drive_cmd_to_msg(d), 40.0, 0.6) == d


@pytest.mark.parametrize("data, why", [
    ([1.0], "expected 2"), ([1.0, 2.0, 3.0], "expected 2"), ([math.nan, 0.0], "non-finite"),
    ([math.inf, 0.0], "non-finite"), ([0.0, 24.5], "beyond the 24 V limit"), ([-30.0, 0.0], "beyond")])
def test_bad_slider_commands_are_rejected(data, why):
    msg = Float64MultiArray(data=data)
    with pytest.raises(BadMessage, match=why):
        convert.slider_cmd_from_msg(msg, 24.0)


@pytest.mark.parametrize("data, why", [([1.0, 0.0], "expected 3"), ([50.0, 0.0, 0.0], "speed"),
                                      ([1.0, 1.0, 0.0], "angle"), ([1.0, 0.0, 0.5], "enable"),
                                      ([math.nan, 0.0, 0.0], "non-finite")])
def test_bad_drive_commands_are_rejected(data, why):
    with pytest.raises(BadMessage, match=why):
        convert.drive_cmd_from_msg(Float64MultiArray(data=data), 40.0, 0.6)


def test_bad_joint_states_are_rejected():
    msg = convert.wheels_to_msg(NS, WheelReading(0.0, (0.0,) * 4, (0.0,) * 4))
    msg.velocity = [0.0, 0.0, 0.0]
    with pytest.raises(BadMessage, match="3 velocities for 4 joints"):
        convert.wheels_from_msg(msg)
    msg = convert.slider_to_msg(NS, SliderReading(0.0, (0.0, 0.0), (0.0, 0.0)))
    msg.name = ["slider_y", "slider_x"]
    with pytest.raises(BadMessage, match="joint names"):
        convert.slider_from_msg(msg)
    msg = convert.steering_to_msg(NS, SteeringReading(0.0, 0.0))
    msg.position = [math.nan]
    with pytest.raises(BadMessage, match="non-finite"):
        convert.steering_from_msg(msg)
    imu = convert.imu_to_msg(NS, ImuReading(0.0, 0.0, 0.0, 0.0))
    imu.angular_velocity.z = math.inf
    with pytest.raises(BadMessage, match="non-finite"):
        convert.imu_from_msg(imu)


def test_drive_status_needs_its_keys():
    arr = convert.drive_status_to_msg(NS, DriveStatus(0.0, True))
    arr.status[0].values[0].value = "yes"
    with pytest.raises(BadMessage, match="enabled/fault"):
        convert.drive_status_from_msg(arr)
    arr.status[0].name = "other"
    with pytest.raises(BadMessage, match="slider_drive"):
        convert.drive_status_from_msg(arr)


def test_drive_status_stopping_is_optional_but_checked():
    """A drive status without ``stopping`` (a bag or a lower computer from before the key) is
    a lower computer that does not stop in order; a value other than true/false is bad."""
    arr = convert.drive_status_to_msg(NS, DriveStatus(0.0, True, stopping=True))
    assert [kv.key for kv in arr.status[0].values] == ["enabled", "fault", "stopping"]
    assert arr.status[0].message == "enabled; stopping after this step"
    arr.status[0].values[2].value = "soon"
    with pytest.raises(BadMessage, match="stopping"):
        convert.drive_status_from_msg(arr)
    del arr.status[0].values[2]
    back = convert.drive_status_from_msg(arr)
    assert (back.enabled, back.fault, back.stopping) == (True, False, False)


def test_contract_is_complete_and_standard():
    allowed = {"std_msgs", "sensor_msgs", "geometry_msgs", "nav_msgs", "diagnostic_msgs", "rosgraph_msgs"}
    assert len(BY_NAME) == len(TOPICS)
    for t in TOPICS:
        assert t.type_name.split("/")[0] in allowed, t.name
        assert t.msg_class.__name__ == t.type_name.split("/")[-1]
        assert t.name in markdown_table()
    assert BY_NAME["/udv/slider/voltage_cmd"].type_name == "std_msgs/msg/Float64MultiArray"
    assert BY_NAME["/udv/imu"].type_name == "sensor_msgs/msg/Imu"
    assert BY_NAME["/udv/mode"].qos == "latched"


@pytest.mark.parametrize("make, what", [
    (lambda: convert.slider_to_msg(NS, SliderReading(0.0, (0.5, 0.0), (0.0, 0.0))), "outside the sensor range"),
    (lambda: convert.wheels_to_msg(NS, WheelReading(0.0, (0.0,) * 4, (1e4,) * 4)), "outside the sensor range"),
    (lambda: convert.steering_to_msg(NS, SteeringReading(0.0, 3.0)), "outside the sensor range"),
])
def test_out_of_range_sensor_values_are_rejected(make, what):
    msg = make()
    names = list(msg.name)
    fn = (convert.slider_from_msg if names[0].startswith("slider") else
          convert.wheels_from_msg if names[0].startswith("wheel") else convert.steering_from_msg)
    with pytest.raises(BadMessage, match=what):
        fn(msg)


def test_out_of_range_imu_is_rejected():
    imu = convert.imu_to_msg(NS, ImuReading(0.0, 50.0, 0.0, 0.0))
    with pytest.raises(BadMessage, match="angular_velocity 50 is outside"):
        convert.imu_from_msg(imu)


def test_the_readme_carries_the_contract_table_as_udv_topics_prints_it():
    """The README's *Topic contract* says its table is ``udv topics``' output: every row, in order
    (it once lacked the eight humanoid and walking topics added after it was pasted)."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text().splitlines()
    start = readme.index(next(ln for ln in readme if ln.startswith("| topic | type | QoS |")))
    rows = []
    for ln in readme[start:]:
        if not ln.startswith("|"):
            break
        rows.append(ln)
    assert rows == [ln for ln in markdown_table().splitlines() if ln.startswith("|")]


def _plain_checks(values, lim):
    """The checks as plain loops: the first non-finite value, then the first beyond +-lim."""
    for v in values:
        if not math.isfinite(v):
            return f"non-finite value {v!r}"
    for v in values:
        if abs(v) > lim:
            return f"{v:.6g} is outside"
    return None


def test_the_value_checks_refuse_what_plain_loops_refuse():
    """``_finite`` and ``_in_range`` run their loops in C (all/map, max/min) and name the bad
    value only when those say there is one: on lists with NaN and infinities first, last and
    between, and values at, inside and beyond the limit, they refuse the same value."""
    import itertools
    import random

    import numpy as np

    lim = convert.SENSOR_RANGES["wheels.velocity"]
    pool = [0.0, -0.0, 1.0, -lim, lim, lim * (1 + 1e-15), -lim * 1.5, math.nan, math.inf, -math.inf]
    rng = random.Random(5)
    cases = [list(c) for n in range(4) for c in itertools.product(pool, repeat=n)]
    cases += [[rng.choice(pool) for _ in range(rng.randrange(5, 13))] for _ in range(2000)]
    refused = 0
    for values in cases:
        for seq in (values, tuple(values), np.array(values, dtype=float)):  # rclpy, cdr, the bag tools
            try:
                convert._finite("wheels", seq)
                convert._in_range("wheels", "wheels.velocity", seq)
                got = None
            except BadMessage as exc:
                got = str(exc)
            want = _plain_checks(seq, lim)
            assert (got is None) == (want is None), values
            if want is not None:
                refused += 1
                assert want in got, (values, got)
    assert refused > 1000


@pytest.mark.parametrize("name, src, dst, t", [("S31", 3, 1, 6.215), ("S42", 4, 2, 22.715), ("S13", 1, 3, 0.0)])
def test_a_mode_transition_reads_back(name, src, dst, t):
    rec = convert.transition_from_text(convert.transition_msg(name, src, dst, t).data)
    assert rec == convert.TransitionRecord(name, src, dst, t)
    assert convert.transition_from_text(convert.transition_msg(name, src, dst, t + 0.0004).data).t == t  # to the ms


@pytest.mark.parametrize("text", ["", "S31 Q3->Q1", "S31 Q3->Q1 t=", "S31 Q3-Q1 t=1.0", "Q3->Q1 t=1.0",
                                  "S31 Q3->Q1 t=1e999", "S31 Q3->Q1 t=1.0 extra", "S31 Qx->Q1 t=1.0"])
def test_other_text_is_no_mode_transition(text):
    with pytest.raises(convert.BadMessage, match="mode transition"):
        convert.transition_from_text(text)
