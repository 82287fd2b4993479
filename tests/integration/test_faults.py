"""Faults (issue 5): each one against real node processes over DDS.

The probe plays the lower computer (sensor steps) or a rogue writer; every
process is stopped whatever the outcome (``node_process``).
"""

import math
import signal
import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from std_msgs.msg import Float64MultiArray

from rosutil import activate, diag_values, node_process
from udv_model.params import DEFAULT_SLIDER
from udv_model.signals import DriveCommand, DriveStatus, ImuReading, SliderReading, SteeringReading, WheelReading
from udv_msgs_py import convert
from udv_msgs_py.topics import topic

pytestmark = pytest.mark.integration
U_MAX = DEFAULT_SLIDER.x.u_max
MS = 1_000_000
KEYS = ("imu", "wheels", "steering", "slider", "drive_status")

#: The probe fixture's node: the command writer the sim bridge obeys in these tests.
PROBE = "/udv_test_probe"
#: The sim bridge's parameters that make it obey the probe on both command topics.
AS_PROBE = {"command_writer": PROBE, "drive_writer": PROBE}


def _lower_computer_client(probe):
    """The probe as a lockstep sim bridge's one reader of the five vehicular topics and writer of
    both commands: the diagnostics and slider states it collects, its voltage and drive publishers."""
    diags = probe.collect(topic("diagnostics"))
    states = probe.collect(topic("slider"))
    for k in ("imu", "wheels", "steering", "drive_status"):
        probe.collect(topic(k))
    return diags, states, probe.pub(topic("voltage_cmd")), probe.pub(topic("cmd_drive"))


def _step(probe, states, dpub, vpub, u, timeout: float = 10.0):
    """Answer the step in flight (the drive command, and the voltage ``u`` unless None) and return
    the effort of the next step's slider state: a state stamped later than the last one (the
    bridge re-publishes a step nobody answered for ``resend_after_s``, with its stamp)."""
    last = convert.time_to_ns(states[-1].header.stamp)
    dpub.publish(convert.drive_cmd_to_msg(DriveCommand(15.0, 0.0, True)))
    if u is not None:
        vpub.publish(Float64MultiArray(data=u))
    assert probe.spin_until(lambda: convert.time_to_ns(states[-1].header.stamp) > last, timeout), \
        "the lockstep stalled"
    return list(states[-1].effort)


def _sensors(probe):
    return {k: probe.pub(topic(k)) for k in KEYS}


def _frame(pubs, ns, *, skip=(), enabled=True, speed=15.0, delta=0.02, stopping=False):
    t = ns * 1e-9
    msgs = {"imu": convert.imu_to_msg(ns, ImuReading(t, 0.2, 0.0, 2.9)),
            "wheels": convert.wheels_to_msg(ns, WheelReading(t, (0.0,) * 4, (speed / 0.25,) * 4)),
            "steering": convert.steering_to_msg(ns, SteeringReading(t, delta)),
            "slider": convert.slider_to_msg(ns, SliderReading(t, (0.0, 0.0), (0.0, 0.0))),
            "drive_status": convert.drive_status_to_msg(ns, DriveStatus(t, enabled, stopping=stopping))}
    for k in KEYS:
        if k not in skip:
            pubs[k].publish(msgs[k])


def _steps(probe, pubs, out, stamps, **kw):
    for ns in stamps:
        n = len(out)
        _frame(pubs, ns, **kw)
        assert probe.spin_until(lambda: len(out) > n, 10), f"no command for the step at {ns * 1e-9:.3f} s"


def _status(arrays, name):
    return [st for arr in arrays for st in arr.status if st.name == name]


def test_stale_sensor_safe_state_and_recovery(probe, tmp_path):
    """Supervisor: a silent IMU -> steps still answered with 0 V, ERROR naming it, recovery by itself."""
    out = probe.collect(topic("voltage_cmd"))
    diags = probe.collect(topic("diagnostics"))
    pubs = _sensors(probe)
    # Sim time (as in lockstep; no /clock here): ages on the step stamps only, no wall-clock silence check.
    params = {"use_sim_time": "true", "sensor.timeout.imu": "0.02", "sensor.grace_s": "0.3"}
    with node_process("udv_supervisor", params, tmp_path / "sup.log"):
        assert probe.spin_until(lambda: probe.node.count_subscribers(topic("imu").name) >= 1, 30)
        probe.spin_for(0.5)
        # Drive disabled: the automaton goes Q4 -> Q3 (S43) only, no controller needed.
        _steps(probe, pubs, out, [k * MS for k in range(1, 11)], enabled=False)
        _steps(probe, pubs, out, [k * MS for k in range(11, 51)], enabled=False, skip=("imu",))
        assert probe.spin_until(lambda: any(s.message.startswith("safe state: stale /udv/imu")
                                            for s in _status(diags, "udv_supervisor")), 5)
        err = next(s for s in _status(diags, "udv_supervisor") if s.message.startswith("safe state"))
        assert err.level == DiagnosticStatus.ERROR
        _steps(probe, pubs, out, [k * MS for k in range(51, 61)], enabled=False)
        assert probe.spin_until(lambda: any(s.message.startswith("recovered") for s in _status(diags, "udv_supervisor")), 5)
        assert len(out) == 60 and all(list(m.data) == [0.0, 0.0] for m in out)
        assert probe.spin_until(lambda: diag_values(diags, "udv_supervisor").get("recoveries") == "1", 5)
        vals = diag_values(diags, "udv_supervisor")
        assert vals["safe_entries"] == "1" and vals["safe_state"] == "false"
        assert vals["rejected.imu.missing"] == "40"


def test_the_safe_state_holds_the_sliders_before_it_is_announced(probe, tmp_path):
    """Real time, every sensor stops (a cut link, as in test_two_hosts.py): the supervisor's first
    0 V command of the silence goes out before the ERROR that announces the safe state, by the
    writers' own source timestamps (an observer that saw the ERROR with the last command before
    it once failed the two-host test)."""
    cmds: list[tuple[int, list]] = []  # (source timestamp [ns], data)
    errors: list[int] = []
    t_cmd, t_diag = topic("voltage_cmd"), topic("diagnostics")
    probe.node.create_subscription(t_cmd.msg_class, t_cmd.name,
                                   lambda m, info: cmds.append((info["source_timestamp"], list(m.data))),
                                   t_cmd.qos_profile)

    def on_diag(arr, info) -> None:
        if any(st.name == "udv_supervisor" and st.message.startswith("safe state") for st in arr.status):
            errors.append(info["source_timestamp"])

    probe.node.create_subscription(t_diag.msg_class, t_diag.name, on_diag, t_diag.qos_profile)
    pubs = _sensors(probe)
    # Timeouts of 1 s: a loaded machine can hold this process for over 0.1 s (the default) between
    # two frames, which the supervisor rightly takes for a stale step before the silence.
    params = {"sensor.grace_s": "0.05", **{f"sensor.timeout.{k}": "1.0" for k in KEYS}}
    with node_process("udv_supervisor", params, tmp_path / "sup.log"):
        assert probe.spin_until(lambda: probe.node.count_subscribers(topic("imu").name) >= 1, 30)
        probe.spin_for(0.5)
        for _ in range(30):  # 10 ms apart on the wall clock the node runs on
            n = len(cmds)
            _frame(pubs, time.time_ns(), enabled=False)
            assert probe.spin_until(lambda: len(cmds) > n, 10), "a step went unanswered"
            probe.spin_for(0.01)
        answered = len(cmds)
        assert not errors, "a safe state while the sensors still came"
        assert probe.spin_until(lambda: errors and len(cmds) > answered, 10), "no safe state in the silence"
    first_held = cmds[answered]
    assert first_held[1] == [0.0, 0.0]
    assert first_held[0] <= errors[0], "the safe state was announced before its 0 V command went out"


def test_steering_ctrl_holds_on_stale_data_and_rejects_bad_stamps(probe, tmp_path):
    """Controller: stale IMU -> 0 V and ERROR; stamps backwards or in the future never reach the law."""
    out = probe.collect(topic("steering_cmd"))
    diags = probe.collect(topic("diagnostics"))
    pubs = _sensors(probe)
    params = {"sensor.timeout.imu": "0.005", "sensor.grace_s": "0.3"}
    with node_process("udv_steering_ctrl", params, tmp_path / "ctrl.log"):
        activate(probe, "udv_steering_ctrl")
        probe.spin_for(0.3)
        base = time.time_ns()  # the node runs on the wall clock here
        _steps(probe, pubs, out, [base + k * MS for k in range(1, 6)])
        assert all(m.data[0] < 0.0 for m in out)  # control acts
        _steps(probe, pubs, out, [base + k * MS for k in range(6, 16)], skip=("imu",))
        assert all(list(m.data) == [0.0, 0.0] for m in out[5:])
        assert probe.spin_until(lambda: any(s.level == DiagnosticStatus.ERROR and "stale /udv/imu" in s.message
                                            for s in _status(diags, "udv_steering_ctrl")), 5)
        # A whole step in the far future, then one going backwards: no command, counted.
        n = len(out)
        _frame(pubs, base + 3600 * 10**9)
        _frame(pubs, base + 2 * MS)
        probe.spin_for(0.6)
        assert len(out) == n
        _steps(probe, pubs, out, [base + k * MS for k in range(16, 21)])  # not poisoned: steps go on
        assert all(m.data[0] < 0.0 for m in out[-4:])  # recovered (controller restarted)
        assert probe.spin_until(lambda: diag_values(diags, "udv_steering_ctrl").get("rejected.imu.future_stamp") == "1", 5)
        vals = diag_values(diags, "udv_steering_ctrl")
        assert vals["rejected.imu.stamp_backwards"] == "1" and vals["rejected.wheels.future_stamp"] == "1"
        for m in out:
            assert len(m.data) == 2 and all(math.isfinite(v) and abs(v) <= U_MAX for v in m.data)


def test_killed_controller_never_leaves_the_slider_driven_and_is_reactivated(probe, tmp_path):
    """Q1 with the steering controller; it dies -> 0 V at once; it comes back -> activated again."""
    out = probe.collect(topic("voltage_cmd"))
    diags = probe.collect(topic("diagnostics"))
    pubs = _sensors(probe)
    sup_params = {"use_sim_time": "true", "command_wait_s": "0.5", "reactivate_after_s": "0.2", "core.flags.debounce_s": "0.005"}
    with node_process("udv_supervisor", sup_params, tmp_path / "sup.log"):
        stamps = iter(k * MS for k in range(1, 100000))
        with node_process("udv_steering_ctrl", {"use_sim_time": "true"}, tmp_path / "ctrl1.log") as ctrl:
            assert probe.spin_until(lambda: probe.node.count_publishers(topic("steering_cmd").name) >= 1
                                    and probe.node.count_subscribers(topic("imu").name) >= 2, 30)
            probe.spin_for(0.5)
            for _ in range(40):
                _steps(probe, pubs, out, [next(stamps)])
                if out[-1].data[0] != 0.0:
                    break
            assert out[-1].data[0] < 0.0, "the steering controller never drove the slider (no Q1?)"
            ctrl.send_signal(signal.SIGINT)
            ctrl.wait(timeout=20)
        n = len(out)
        _steps(probe, pubs, out, [next(stamps) for _ in range(10)])
        assert all(list(m.data) == [0.0, 0.0] for m in out[n:])
        assert probe.spin_until(lambda: any("udv_steering_ctrl silent" in s.message
                                            for s in _status(diags, "udv_supervisor")), 5)
        err = next(s for s in _status(diags, "udv_supervisor") if "udv_steering_ctrl silent" in s.message)
        assert err.level == DiagnosticStatus.ERROR
        with node_process("udv_steering_ctrl", {"use_sim_time": "true"}, tmp_path / "ctrl2.log"):  # a respawn
            assert probe.spin_until(lambda: probe.node.count_publishers(topic("steering_cmd").name) >= 1, 30)
            probe.spin_for(0.5)
            t0 = time.monotonic()  # by wall time, not a step count: reactivation is on the steady clock
            while out[-1].data[0] == 0.0 and time.monotonic() - t0 < 30.0:
                _steps(probe, pubs, out, [next(stamps)])
            assert out[-1].data[0] < 0.0, "the respawned controller was not activated again"
        for m in out:
            assert len(m.data) == 2 and all(math.isfinite(v) and abs(v) <= U_MAX for v in m.data)


def test_rogue_writers(probe, tmp_path):
    """A second writer on the supervisor's request topic is reported; on the lower computer's, everything holds."""
    diags, states, vpub, dpub = _lower_computer_client(probe)
    rogue_req = probe.pub(topic("steering_cmd"))
    sim = {"scenario": "steady-turn", "expect_subscribers": 1, "plant.control_rate_hz": "200.0",
           **AS_PROBE}
    with node_process("udv_sim_bridge", sim, tmp_path / "sim.log"):
        assert probe.spin_until(lambda: len(states) >= 1, 30), "sim bridge did not start"

        def step(u):
            return _step(probe, states, dpub, vpub, u)

        assert step([3.0, 0.0]) == [3.0, 0.0]
        rogue = probe.node.create_publisher(topic("voltage_cmd").msg_class, topic("voltage_cmd").name,
                                            topic("voltage_cmd").qos_profile)

        def writers():
            return diag_values(diags, "udv_sim_bridge").get("voltage_cmd_writers", "").count("udv_test_probe")

        assert probe.spin_until(lambda: writers() == 2, 10)
        for _ in range(5):
            rogue.publish(Float64MultiArray(data=[2.0, 0.0]))  # a flood of plausible commands
        assert step([-3.0, 0.0]) == [0.0, 0.0]  # two writers: the lower computer holds
        bridge = _status(diags, "udv_sim_bridge")[-1]
        assert bridge.level == DiagnosticStatus.ERROR and "writers" in bridge.message
        probe.node.destroy_publisher(rogue)
        assert probe.spin_until(lambda: writers() == 1, 10)
        probe.spin_for(0.6)
        # Each command pairs with its own step again (no command left over from the flood).
        assert step([-3.0, 0.0]) == [-3.0, 0.0]
        assert step([-2.0, 0.0]) == [-2.0, 0.0]
        vals = diag_values(diags, "udv_sim_bridge")
        assert int(vals["untrusted_commands"]) >= 1 and int(vals["extra_commands"]) >= 1
        # Full voltage toward the rail end for 3 s: the rail guard keeps the slider inside the soft limit.
        top = 0.0
        for _ in range(600):
            step([U_MAX, 0.0])
            top = max(top, abs(states[-1].position[0]))
        # Inside the soft limit up to the guard's discrete-time braking overshoot (< 0.3 mm at 200 Hz).
        assert 0.3 < top < DEFAULT_SLIDER.x.soft_limit + 1e-3, top
    with node_process("udv_supervisor", {}, tmp_path / "sup.log"):
        # The supervisor names the unexpected writer of the steering controller's request topic.
        rogue_req.publish(Float64MultiArray(data=[1.0, 0.0]))
        key = "unexpected_writers./udv/steering_ctrl/slider_cmd"
        assert probe.spin_until(lambda: "udv_test_probe" in diag_values(diags, "udv_supervisor").get(key, ""), 10)
        sup = _status(diags, "udv_supervisor")[-1]
        assert sup.level == DiagnosticStatus.ERROR and "unexpected publisher" in sup.message


def test_the_lower_computer_obeys_only_its_command_writer(probe, tmp_path):
    """A node that replaces the obeyed writer of /udv/slider/voltage_cmd (one writer before and
    after, so the number of writers never tells) is held from its first command and named on
    /diagnostics; the same node's second writer on /udv/cmd_drive holds the drive (the last
    trusted speed and angle, the stability switch off: the drive status says disabled). The
    periodic look is set to a minute here: only the command readers' matched events can catch
    them, and under the EventsExecutor (the default) that event comes before the new writer's
    first command."""
    from rosutil import Probe

    diags, states, vpub, dpub = _lower_computer_client(probe)
    sim = {"scenario": "steady-turn", "expect_subscribers": 1, "plant.control_rate_hz": "200.0",
           **AS_PROBE, "writer_check_s": "60.0"}
    impostor = None
    try:
        with node_process("udv_sim_bridge", sim, tmp_path / "sim.log"):
            assert probe.spin_until(lambda: len(states) >= 1, 30), "sim bridge did not start"

            def step(pub, u):
                return _step(probe, states, dpub, pub, u)

            status = probe.received[topic("drive_status").name]

            def enabled() -> bool:
                """The drive status of the step the last slider state is from: the switch on?"""
                stamp = convert.time_to_ns(states[-1].header.stamp)
                assert probe.spin_until(lambda: convert.time_to_ns(status[-1].header.stamp) >= stamp, 5)
                return convert.drive_status_from_msg(status[-1]).enabled

            assert step(vpub, [3.0, 0.0]) == [3.0, 0.0] and enabled()
            probe.node.destroy_publisher(vpub)
            impostor = Probe("udv_test_impostor")
            ipub, idrive = impostor.pub(topic("voltage_cmd")), impostor.pub(topic("cmd_drive"))
            assert probe.spin_until(lambda: ipub.get_subscription_count() >= 1 and idrive.get_subscription_count() >= 1,
                                    10)
            probe.spin_for(0.3)  # the bridge's side of the match too (no command is lost)
            held = []
            for _ in range(5):
                held.append(step(ipub, [3.0, 0.0]))
                assert not enabled(), "the drive command of two writers was obeyed"
            assert held == [[0.0, 0.0]] * 5
            # Named as far as the graph knew it at the match (its node may not be known yet then;
            # the periodic look, a minute here, would name it).
            assert probe.spin_until(lambda: int(diag_values(diags, "udv_sim_bridge").get(
                "untrusted_commands", "0")) >= 5, 5)
            bridge = _status(diags, "udv_sim_bridge")[-1]
            assert bridge.level == DiagnosticStatus.ERROR and "not obeyed" in bridge.message, bridge.message
            assert ("/udv_test_impostor" in bridge.message and f"is not {PROBE}" in bridge.message
                    or "not known yet" in bridge.message or "does not list" in bridge.message), bridge.message
            assert "/udv/cmd_drive not obeyed: 2 writers" in bridge.message, bridge.message
            assert int(diag_values(diags, "udv_sim_bridge")["untrusted_drive_commands"]) >= 5
    finally:
        if impostor is not None:
            impostor.close()


def test_a_lockstep_run_does_not_start_on_a_writer_it_would_not_obey(probe, tmp_path):
    """The default obeyed writer is /udv_supervisor: with the probe as the only command writer the
    run never starts (its first step's command would be a hold), and says why."""
    for k in ("imu", "wheels", "steering", "slider", "drive_status"):
        probe.collect(topic(k))
    keep = probe.pub(topic("voltage_cmd")), probe.pub(topic("cmd_drive"))
    log = tmp_path / "sim.log"
    with node_process("udv_sim_bridge", {"scenario": "steady-turn", "expect_subscribers": 1,
                                         "start_timeout_s": 3.0}, log) as proc:
        assert probe.spin_until(lambda: proc.poll() is not None, 60)
    text = log.read_text()
    assert proc.returncode == 1, text
    assert "/udv/slider/voltage_cmd (not obeyed: the writer /udv_test_probe gid=" in text, text
    assert "is not /udv_supervisor" in text and "(no writer)" not in text, text
    del keep


def test_a_lockstep_run_that_meets_another_graphs_supervisor_says_so(probe, tmp_path):
    """Two graphs on one domain (two demos on one machine): the sim bridge sees two
    /udv_supervisor writers and does not start; its reason says what that likely is and names
    the domain, which ``udv launch`` prints when the run fails (``failure_reasons``)."""
    import os

    import rclpy

    from rosutil import Probe

    for k in ("imu", "wheels", "steering", "slider", "drive_status"):
        probe.collect(topic(k))
    drive = probe.pub(topic("cmd_drive"))
    # Both impostors in one participant, so that the bridge discovers them together, and a
    # settle time that a moment with one of them alone (obeyed) cannot fill: a run that started
    # would wait for their commands for good.
    sup = Probe("udv_supervisor")
    second = rclpy.create_node("udv_supervisor", context=sup.ctx)
    vc = topic("voltage_cmd")
    try:
        cmds = [n.create_publisher(vc.msg_class, vc.name, vc.qos_profile) for n in (sup.node, second)]
        assert probe.spin_until(lambda: probe.node.count_publishers(vc.name) == 2, 10)
        log = tmp_path / "sim.log"
        with node_process("udv_sim_bridge", {"scenario": "steady-turn", "expect_subscribers": 1,
                                             "start_timeout_s": 5.0, "start_settle_s": 2.0,
                                             "drive_writer": PROBE}, log) as proc:
            assert probe.spin_until(lambda: proc.poll() is not None, 60), log.read_text()
    finally:
        second.destroy_node()
        sup.close()
    text = log.read_text()
    assert proc.returncode == 1, text
    reason = [ln for ln in text.splitlines() if ln.startswith("[udv_sim_bridge] failed: ")]
    assert reason, text
    assert f"on ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}: waiting for /udv/slider/voltage_cmd (not obeyed: 2 writers" \
        in reason[-1], text
    assert "/udv_supervisor twice: another graph on this DDS domain" in reason[-1], text
    assert "/udv/cmd_drive" not in reason[-1], text  # the probe is its one obeyed writer
    del cmds, drive


def test_real_time_silence_and_stale_commands(probe, tmp_path):
    """Real time: the supervisor holds on the steady clock when every sensor stops; the lower computer
    zeroes a command older than its timeout, and stopped by SIGINT mid-scenario it publishes one
    last step whose drive status says ``stopping``."""
    out = probe.collect(topic("voltage_cmd"))
    diags = probe.collect(topic("diagnostics"))
    pubs = _sensors(probe)
    with node_process("udv_supervisor", {"sensor.grace_s": "0.005"}, tmp_path / "sup.log"):
        assert probe.spin_until(lambda: probe.node.count_subscribers(topic("imu").name) >= 1, 30)
        probe.spin_for(0.5)
        base = time.time_ns()
        _steps(probe, pubs, out, [base + k * MS for k in range(1, 6)], enabled=False)
        n = len(out)
        probe.spin_for(0.5)  # the lower computer goes silent (link down)
        assert len(out) > n and all(list(m.data) == [0.0, 0.0] for m in out)  # holds, on its own clock
        assert any(s.level == DiagnosticStatus.ERROR and s.message.startswith("safe state: stale")
                   for s in _status(diags, "udv_supervisor"))
    states = probe.collect(topic("slider"))
    vpub, dpub = probe.pub(topic("voltage_cmd")), probe.pub(topic("cmd_drive"))
    sim = {"realtime": "true", "scenario": "steady-turn", "plant.control_rate_hz": "200.0",
           "command_timeout_s": "0.1", **AS_PROBE}
    drives = probe.collect(topic("drive_status"))
    with node_process("udv_sim_bridge", sim, tmp_path / "sim.log"):
        assert probe.spin_until(lambda: len(states) >= 5, 30), "sim bridge did not start"
        assert probe.spin_until(lambda: probe.node.count_subscribers(topic("voltage_cmd").name) >= 1, 10)
        # Stability control on. Sent again: the first may come while the bridge's graph does not
        # name its new writer yet (held, as every command of a writer it cannot identify).
        for _ in range(2):
            dpub.publish(convert.drive_cmd_to_msg(DriveCommand(0.0, 0.0, True)))
            probe.spin_for(0.25)
        vpub.publish(Float64MultiArray(data=[3.0, 0.0]))  # one command, then the writer dies
        assert probe.spin_until(lambda: list(states[-1].effort) == [3.0, 0.0], 5), "command never applied"
        t0 = time.monotonic()
        assert probe.spin_until(lambda: list(states[-1].effort) == [0.0, 0.0], 5)
        assert time.monotonic() - t0 < 2.0  # zeroed after command_timeout_s, not left driven
        n = len(drives)
    probe.spin_for(0.3)
    stopping = [convert.drive_status_from_msg(m).stopping for m in drives]
    assert len(stopping) > n and stopping[-1] and not any(stopping[:-1]), (n, len(stopping), stopping[-3:])
    assert "stopped after" in (tmp_path / "sim.log").read_text()


def test_real_time_silence_after_an_announced_stop_is_the_planned_end(probe, tmp_path):
    """Real time: the silence after a step whose drive status says ``stopping`` (here late, after
    the rest of its step) holds the sliders as any silence does, but is reported as the planned
    end (OK, no ERROR); once steps come
    again the announcement is void (the topics count from the new run, so a part late in its
    first step is no fault), and the next silence is a fault again."""
    out = probe.collect(topic("voltage_cmd"))
    diags = probe.collect(topic("diagnostics"))
    pubs = _sensors(probe)
    log = tmp_path / "sup.log"
    sup = lambda: _status(diags, "udv_supervisor")  # noqa: E731
    # Timeouts of 1 s, as in the test above: a CI run on a loaded machine held this process 0.155 s
    # between two of the first steps, which the default 0.1 s rightly took for a silence (an ERROR
    # before the stop). The planned silence below lasts well over 1 s of the lower computer's clock.
    params = {"sensor.grace_s": "0.005", **{f"sensor.timeout.{k}": "1.0" for k in KEYS}}
    with node_process("udv_supervisor", params, log):
        assert probe.spin_until(lambda: probe.node.count_subscribers(topic("imu").name) >= 1, 30)
        probe.spin_for(0.5)
        base = time.time_ns()
        _steps(probe, pubs, out, [base + k * MS for k in range(1, 5)], enabled=False)
        # The announcing step's drive status comes 20 ms after the rest, past the grace (a CI run
        # on a loaded machine split this step so): the step completes without it, and the late
        # part still announces the stop.
        n = len(out)
        _frame(pubs, base + 5 * MS, enabled=False, stopping=True, skip=("drive_status",))
        probe.spin_for(0.02)
        _frame(pubs, base + 5 * MS, enabled=False, stopping=True,
               skip=tuple(k for k in KEYS if k != "drive_status"))
        assert probe.spin_until(lambda: len(out) > n, 10), "no command for the announcing step"
        n = len(out)
        assert probe.spin_until(lambda: any(s.message.startswith("lower computer stopped as announced")
                                            for s in sup()), 5), [s.message for s in sup()]
        # ... and the once-a-second status says so too (OK), as long as the silence lasts.
        assert probe.spin_until(lambda: any(s.message.startswith("mode Q") and ": lower computer stopped as announced" in s.message
                                            for s in sup()), 3), [s.message for s in sup()]
        assert len(out) > n and all(list(m.data) == [0.0, 0.0] for m in out)  # held, on its own clock
        assert not any(s.level == DiagnosticStatus.ERROR for s in sup()), [s.message for s in sup()]
        assert all(s.level == DiagnosticStatus.OK for s in sup() if "stopped as announced" in s.message)
        stopped = next(s for s in sup() if s.message.startswith("lower computer stopped"))
        assert stopped.level == DiagnosticStatus.OK and f"t={(base + 5 * MS) * 1e-9:.3f} s" in stopped.message
        # A new run of the lower computer: back, and its silence without an announcement is a fault.
        # Its first step's parts after the IMU come 20 ms late, past the 5 ms grace (one CI run on
        # a loaded machine did so): a part late in the new run is not stale by the planned silence.
        base = time.time_ns()
        _frame(pubs, base + MS, enabled=False, skip=tuple(k for k in KEYS if k != "imu"))
        probe.spin_for(0.02)
        _frame(pubs, base + MS, enabled=False, skip=("imu",))
        _steps(probe, pubs, out, [base + k * MS for k in range(2, 6)], enabled=False)
        assert probe.spin_until(lambda: any(s.message.startswith("lower computer back") for s in sup()), 5)
        assert probe.spin_until(lambda: any(s.level == DiagnosticStatus.ERROR
                                            and s.message.startswith("safe state: stale") for s in sup()), 5)
    text = log.read_text()
    assert "the lower computer stops after step" in text and text.count("[ERROR]") == 1, text[-3000:]


#: A steering controller that dies while the supervisor's activation request is in flight
#: (the request's future then never completes).
_DIES_ON_ACTIVATE = """
import os, rclpy
from rclpy.lifecycle import Node, TransitionCallbackReturn
from rclpy.node import Node as Plain
from udv_msgs_py.topics import topic
class Fake(Node):
    def __init__(self):
        super().__init__("udv_steering_ctrl")
        t = topic("steering_cmd")
        self.pub = Plain.create_publisher(self, t.msg_class, t.name, t.pub_qos)
    def on_activate(self, state):
        os._exit(1)
rclpy.init()
n = Fake()
n.trigger_configure()
print("up", flush=True)
rclpy.spin(n)
"""


def test_controller_dying_mid_activation_does_not_hang_the_supervisor(probe, tmp_path):
    """The activation request never gets an answer: after lifecycle_timeout_s the supervisor counts it
    as failed, keeps answering every step with 0 V, and activates the next instance that comes."""
    import os
    import subprocess
    import sys

    from udv_supervisor.launcher import fastdds_profile, stop_group

    out = probe.collect(topic("voltage_cmd"))
    pubs = _sensors(probe)
    sup_params = {"use_sim_time": "true", "command_wait_s": "0.5", "reactivate_after_s": "0.2",
                  "lifecycle_timeout_s": "1.0", "core.flags.debounce_s": "0.005"}
    with node_process("udv_supervisor", sup_params, tmp_path / "sup.log"):
        # The 2 s DDS lease of `udv launch --respawn`, so that the dead process leaves the graph soon.
        (tmp_path / "lease.xml").write_text(fastdds_profile(2.0))
        env = {**os.environ, "FASTRTPS_DEFAULT_PROFILES_FILE": str(tmp_path / "lease.xml")}
        fake = subprocess.Popen([sys.executable, "-c", _DIES_ON_ACTIVATE], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, start_new_session=True, env=env)
        try:
            assert fake.stdout.readline().strip() == b"up"
            assert probe.spin_until(lambda: probe.node.count_publishers(topic("steering_cmd").name) >= 1
                                    and probe.node.count_subscribers(topic("imu").name) >= 1, 30)
            probe.spin_for(0.5)
            stamps = iter(k * MS for k in range(1, 100000))
            for _ in range(40):  # into Q1: the supervisor activates the fake, which dies
                _steps(probe, pubs, out, [next(stamps)])
                if fake.poll() is not None:
                    break
            assert fake.wait(timeout=10) == 1, "the fake controller was never activated"
            # Every later step is still answered (0 V): the supervisor is not stuck in the call.
            n = len(out)
            _steps(probe, pubs, out, [next(stamps) for _ in range(5)])
            assert all(list(m.data) == [0.0, 0.0] for m in out[n:])
            assert probe.spin_until(lambda: "did not answer transition" in (tmp_path / "sup.log").read_text(), 10)
        finally:
            stop_group(fake, grace=5.0)
        with node_process("udv_steering_ctrl", {"use_sim_time": "true"}, tmp_path / "ctrl.log"):  # a respawn
            assert probe.spin_until(lambda: probe.node.count_publishers(topic("steering_cmd").name) >= 1, 30)
            probe.spin_for(0.5)
            t0 = time.monotonic()
            while out[-1].data[0] == 0.0 and time.monotonic() - t0 < 30.0:
                _steps(probe, pubs, out, [next(stamps)])
            assert out[-1].data[0] < 0.0, "the next instance was not activated"


def test_a_step_whose_slider_command_never_comes_is_held_and_the_run_goes_on(probe, tmp_path):
    """Lockstep liveness: the driver answers a step but the slider command is lost. After
    voltage_hold_after_s the sim bridge holds that step (0 V applied), reports it and goes on,
    and the next steps pair with their own commands again."""
    diags, states, vpub, dpub = _lower_computer_client(probe)
    sim = {"scenario": "steady-turn", "expect_subscribers": 1, "plant.control_rate_hz": "200.0",
           "voltage_hold_after_s": "0.5", **AS_PROBE}
    with node_process("udv_sim_bridge", sim, tmp_path / "sim.log"):
        assert probe.spin_until(lambda: len(states) >= 1, 30), "sim bridge did not start"

        def step(u, timeout=10.0):
            return _step(probe, states, dpub, vpub, u, timeout)

        assert step([3.0, 0.0]) == [3.0, 0.0]
        t0 = time.monotonic()
        assert step(None) == [0.0, 0.0]  # the lost command: held, not waited for for ever
        assert time.monotonic() - t0 >= 0.4
        assert step([-2.0, 0.0]) == [-2.0, 0.0] and step([1.0, 0.0]) == [1.0, 0.0]
        assert probe.spin_until(lambda: diag_values(diags, "udv_sim_bridge").get("stall_holds") == "1", 5)
