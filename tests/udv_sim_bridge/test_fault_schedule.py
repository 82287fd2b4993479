"""Fault schedule of the simulated lower computer: parsing and what each kind does to a message."""

import math

import pytest

from udv_model.signals import ImuReading, SliderReading
from udv_msgs_py import convert
from udv_sim_bridge import faults
from udv_supervisor.core import SafeHold


def test_parse_and_errors():
    f = faults.parse("silence:imu:2:0.5; nan:slider:1:0.01")
    assert [x.spec() for x in f] == ["silence:imu:2:0.5", "nan:slider:1:0.01"]
    assert faults.parse("") == ()
    for bad in ("silence:imu:2", "melt:imu:1:1", "nan:lidar:1:1", "nan:imu:x:1", "nan:imu:1:0", "nan:imu:-1:1"):
        with pytest.raises(faults.FaultSpecError):
            faults.parse(bad)


def _step(ns):
    t = ns * 1e-9
    return [("imu", convert.imu_to_msg(ns, ImuReading(t, 0.1, 0.0, 1.0))),
            ("slider", convert.slider_to_msg(ns, SliderReading(t, (0.0, 0.0), (0.0, 0.0))))]


@pytest.mark.parametrize("kind", ["nan", "range", "length"])
def test_bad_values_are_rejected_by_the_contract(kind):
    ns = 10**9
    counts = {}
    out = faults.apply(faults.parse(f"{kind}:slider:0.5:1;{kind}:imu:0.5:1"), 1.0, ns, _step(ns), counts)
    assert counts == {f"{kind}:slider": 1, f"{kind}:imu": 1}
    for key, msg in out:
        parse = convert.imu_from_msg if key == "imu" else convert.slider_from_msg
        with pytest.raises(convert.BadMessage):
            parse(msg)


def test_silence_backwards_future_and_inactive():
    ns = 10**9
    f = faults.parse("silence:imu:0.5:1;backwards:slider:0.5:1;future:slider:0.5:1")
    out = faults.apply(f, 1.0, ns, _step(ns), {})
    assert [k for k, _m in out] == ["slider", "slider", "slider"]
    stamps = sorted(convert.time_to_ns(m.header.stamp) for _k, m in out)
    assert stamps == [ns - faults.BACKWARDS_NS, ns, ns + faults.FUTURE_NS]
    assert [k for k, _m in faults.apply(f, 2.0, ns, _step(ns), {})] == ["imu", "slider"]  # over
    assert math.isfinite(out[0][1].position[0])


def test_safe_hold_counts_entries_and_recoveries():
    s = SafeHold()
    assert s.update({}) is None
    assert s.update({"imu": 0.2}, {"imu": "/udv/imu"}) == "enter" and "/udv/imu" in s.reason
    assert s.update({"imu": 0.3}) is None
    assert s.update({}) == "exit"
    assert (s.entries, s.recoveries, s.active) == (1, 1, False)


def test_safe_hold_after_an_announced_stop_is_planned_and_not_a_fault():
    """Stale sensors after the lower computer's announced stop: the same hold, reported as the
    planned end; a fault's hold afterwards is one again."""
    s = SafeHold()
    assert s.update({"imu": 0.2}, stop_announced=True) == "stopped"
    assert s.active and s.planned
    assert s.update({"imu": 0.3}, stop_announced=True) is None
    assert (s.entries, s.planned_stops) == (0, 1)
    assert s.update({}) == "resumed"  # the lower computer is back (a new run)
    assert (s.entries, s.recoveries, s.active, s.planned) == (0, 0, False, False)
    assert s.update({"imu": 0.2}) == "enter" and not s.planned
    assert s.update({}, stop_announced=True) == "exit"  # a fault's hold stays one until it ends
    assert (s.entries, s.recoveries, s.planned_stops) == (1, 1, 1)
    # Steps again after the stop, but a topic still stale: the planned hold becomes a fault's.
    assert s.update({"imu": 0.2}, stop_announced=True) == "stopped"
    assert s.update({"imu": 0.2}, stop_announced=True) is None
    assert s.update({"imu": 0.2}) == "enter" and s.active and not s.planned
    assert s.update({"imu": 0.3}) is None
    assert (s.entries, s.planned_stops) == (2, 2)


def test_overlapping_faults_on_one_topic():
    ns = 10**9
    f = faults.parse("length:slider:0.5:1;nan:slider:0.5:1;range:slider:0.5:1")
    out = faults.apply(f, 1.0, ns, _step(ns), {})
    with pytest.raises(convert.BadMessage):
        convert.slider_from_msg(out[1][1])
