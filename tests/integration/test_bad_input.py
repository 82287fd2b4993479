"""Bad input to each node: diagnosed, counted, never reaches an actuator.

Each test starts one real node process and talks to it over DDS from a
probe node. The process is stopped whatever the outcome.
"""

import math

import pytest
from std_msgs.msg import Float64MultiArray

from rosutil import activate, diag_values, node_process
from udv_model.params import DEFAULT_SLIDER
from udv_model.signals import (DriveCommand, DriveStatus, ImuReading, SliderReading, SteeringReading,
                               WheelReading)
from udv_msgs_py import convert
from udv_msgs_py.topics import topic

pytestmark = pytest.mark.integration
U_MAX = DEFAULT_SLIDER.x.u_max
BAD_VOLTAGES = ([math.nan, 0.0], [0.0, math.inf], [1.0], [1.0, 2.0, 3.0], [U_MAX + 1.0, 0.0], [-1e9, 0.0],
                # bytes that are no Float64MultiArray: plain CDR claiming five dimensions, cut short
                b"\x00\x01\x00\x00\x05\x00\x00\x00" + bytes(8))


def _sensors(probe):
    return {k: probe.pub(topic(k)) for k in ("imu", "wheels", "steering", "slider", "drive_status")}


def _publish_frame(pubs, ns, *, speed=15.0, delta=0.02, x=0.0, enabled=True, imu_nan=False, wheels_short=False,
                   stopping=False):
    t = ns * 1e-9
    imu = convert.imu_to_msg(ns, ImuReading(t, 0.2, 0.0, 2.9))
    if imu_nan:
        imu.angular_velocity.z = math.nan
    pubs["imu"].publish(imu)
    wheels = convert.wheels_to_msg(ns, WheelReading(t, (0.0,) * 4, (speed / 0.25,) * 4))
    if wheels_short:
        wheels.velocity = wheels.velocity[:3]
    pubs["wheels"].publish(wheels)
    pubs["steering"].publish(convert.steering_to_msg(ns, SteeringReading(t, delta)))
    pubs["slider"].publish(convert.slider_to_msg(ns, SliderReading(t, (x, 0.0), (0.0, 0.0))))
    pubs["drive_status"].publish(convert.drive_status_to_msg(ns, DriveStatus(t, enabled, stopping=stopping)))


def _assert_safe(cmds):
    for m in cmds:
        assert len(m.data) == 2
        assert all(math.isfinite(v) and abs(v) <= U_MAX for v in m.data), m.data


def test_sim_bridge_rejects_bad_slider_commands(probe, tmp_path):
    """The lower computer: a bad command is a hold for that step, counted."""
    states = probe.collect(topic("slider"))
    for k in ("imu", "wheels", "steering", "drive_status"):  # the bridge starts once all are read
        probe.collect(topic(k))
    diags = probe.collect(topic("diagnostics"))
    vpub, dpub = probe.pub(topic("voltage_cmd")), probe.pub(topic("cmd_drive"))
    with node_process("udv_sim_bridge", {"scenario": "steady-turn", "expect_subscribers": 1,
                                         "command_writer": "/udv_test_probe",
                                         "drive_writer": "/udv_test_probe"}, tmp_path / "sim.log"):
        assert probe.spin_until(lambda: len(states) >= 1, 30), "sim bridge did not start"
        for i, bad in enumerate(BAD_VOLTAGES + ([3.0, 0.0],)):
            n = len(states)
            dpub.publish(convert.drive_cmd_to_msg(DriveCommand(15.0, 0.0, True)))
            vpub.publish(bad if isinstance(bad, bytes) else Float64MultiArray(data=bad))
            assert probe.spin_until(lambda: len(states) > n, 10), f"no step after command {i}"
        # The bad ones were held at 0 V; the last, good one was applied.
        applied = [list(m.effort) for m in states[1:]]
        assert applied[:-1] == [[0.0, 0.0]] * len(BAD_VOLTAGES)
        assert applied[-1] == [3.0, 0.0]
        # A malformed drive command is rejected too.
        n = len(states)
        dpub.publish(Float64MultiArray(data=[math.nan, 0.0, 1.0]))
        vpub.publish(Float64MultiArray(data=[0.0, 0.0]))
        assert probe.spin_until(lambda: len(states) > n, 10)
        assert probe.spin_until(lambda: diag_values(diags, "udv_sim_bridge").get("rejected.cmd_drive") == "1", 5)
        vals = diag_values(diags, "udv_sim_bridge")
        assert vals["rejected.voltage_cmd"] == str(len(BAD_VOLTAGES))
        assert "non-finite" in vals["last_rejection"]


def test_supervisor_holds_on_bad_sensor_frames(probe, tmp_path):
    out = probe.collect(topic("voltage_cmd"))
    diags = probe.collect(topic("diagnostics"))
    pubs = _sensors(probe)
    with node_process("udv_supervisor", {}, tmp_path / "sup.log"):
        assert probe.spin_until(lambda: probe.node.count_subscribers(topic("imu").name) >= 1, 30)
        probe.spin_for(0.5)
        ns = 1_000_000
        for k in range(20):
            _publish_frame(pubs, ns * (k + 1), imu_nan=(k % 2 == 0))
            probe.spin_until(lambda: len(out) > k, 5)
        assert len(out) == 20  # one command per step, bad or not: lockstep never stalls
        _assert_safe(out)
        assert all(list(m.data) == [0.0, 0.0] for m in out)
        assert probe.spin_until(lambda: diag_values(diags, "udv_supervisor").get("rejected.imu") == "10", 5)


def test_steering_ctrl_rejects_bad_frames_and_holds(probe, tmp_path):
    out = probe.collect(topic("steering_cmd"))
    diags = probe.collect(topic("diagnostics"))
    pubs = _sensors(probe)
    with node_process("udv_steering_ctrl", {}, tmp_path / "ctrl.log"):
        activate(probe, "udv_steering_ctrl")
        probe.spin_for(0.3)
        bad = {1: dict(imu_nan=True), 3: dict(wheels_short=True), 5: dict(x=math.inf), 6: dict(x=0.5)}
        for k in range(8):
            _publish_frame(pubs, 1_000_000 * (k + 1), **bad.get(k, {}))
            assert probe.spin_until(lambda: len(out) > k, 5), f"no command for step {k}"
        _assert_safe(out)
        assert [list(out[k].data) for k in bad] == [[0.0, 0.0]] * len(bad)  # bad steps hold
        assert all(out[k].data[0] < 0.0 for k in range(8) if k not in bad)  # good steps get control
        assert probe.spin_until(lambda: diag_values(diags, "udv_steering_ctrl").get("rejected.slider") == "2", 5)
        vals = diag_values(diags, "udv_steering_ctrl")
        assert vals["rejected.imu"] == "1" and vals["rejected.wheels"] == "1"


@pytest.mark.parametrize("announced", [False, True], ids=["silent", "announced stop"])
def test_supervisor_exits_when_the_lockstep_is_lost(probe, tmp_path, announced):
    """Lockstep (sim time): steps come, then none for ``lockstep_lost_s``. The supervisor exits
    with code 1 and says why, so that ``--respawn`` restarts it (a new DDS participant) or the
    run ends failed, instead of the graph waiting for its launch timeout (README, "A defect found by a soak").
    After a last step that announced the lower computer's stop (the end of its scenario), the
    lockstep is over, not lost: the supervisor stays up."""
    import time

    out = probe.collect(topic("voltage_cmd"))
    pubs = _sensors(probe)
    clock = probe.pub(topic("clock"))
    log = tmp_path / "sup.log"
    with node_process("udv_supervisor", {"use_sim_time": "true", "lockstep_lost_s": "1.5"}, log) as proc:
        # Its command writer too: a step answered before the probe's reader has met the writer
        # is lost to the probe (volatile), which then waited in vain for it (a whole-suite run).
        assert probe.spin_until(lambda: probe.node.count_subscribers(topic("imu").name) >= 1
                                and probe.node.count_subscribers(topic("clock").name) >= 1
                                and probe.node.count_publishers(topic("voltage_cmd").name) >= 1, 30)
        probe.spin_for(0.5)
        ns = 1_000_000
        for k in range(5):
            clock.publish(convert.clock_msg(ns * (k + 1)))
            _publish_frame(pubs, ns * (k + 1), stopping=announced and k == 4)
            assert probe.spin_until(lambda: len(out) > k, 5)
        probe.spin_for(0.5)
        assert proc.poll() is None, "a lockstep pause shorter than lockstep_lost_s is not a loss"
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < (3.0 if announced else 20.0):
            probe.spin_for(0.1)
        if announced:
            assert proc.poll() is None, "the lockstep ended as announced: nothing is lost"
        else:
            assert proc.returncode == 1
    text = log.read_text()
    if announced:
        assert "lockstep lost" not in text and "the lower computer stops after step t=0.005 s" in text, text
    else:
        assert "lockstep lost: no sensor step for" in text and "lockstep_lost_s 1.5 s" in text and "since step 5" in text
