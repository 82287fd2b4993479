"""The recorder killed mid-run, and a mission bag decoded message by message (real processes).

Each run is ``udv launch`` in lockstep at 200 Hz (the rate the other graph
tests use). A signal goes to the recorder once the run's ``/clock`` passes
``KILL_AT_S``; the launcher then ends the run by itself (a node exited).

* SIGINT / SIGTERM: ``metadata.yaml`` is written, the bag opens with rosbags
  and with the mcap reader + mcap-ros2-support, every message the recorder
  received is in it, no publisher sequence has a gap, and every control step
  from the first to the last ``/clock`` the test saw before the signal is
  there.
* SIGKILL: just before the kill the sim bridge (the clock owner) is frozen
  with SIGSTOP, so the newest ``/clock`` it published before the recorder
  died is known; ``udv bag repair`` must turn what is left into a valid bag
  whose steps run without a gap up to at most 0.2 s of the run's wall time
  before that: the sim time lost, divided by the sim s per wall s the graph
  ran at from ``RATE_FROM_S`` to the freeze. (A bound in sim time failed on a
  loaded machine: the lockstep graph runs 3-4 sim s per wall s there and does
  not wait for the recorder, whose queue is lost with it. That queue grows
  with the run on a loaded machine, so the signal comes early: killed at 1.5 s
  instead of 0.5 s, a CI run lost 1.225 s of sim time, 0.275 s of wall time.)
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml

from rosutil import Probe, assert_sliders_on_rail, launcher_children, node_process
from udv_msgs_py.topics import topic
from udv_supervisor import bagtools, cli, dds_shm
from udv_supervisor.launcher import executable
from udv_supervisor.mcap_bag import iter_decoded

pytestmark = pytest.mark.integration
RATE = 200.0
DT_NS = int(round(1e9 / RATE))
KILL_AT_S = 0.5
RUN_S = 3.0  # the run's length: the signal comes well before its end
#: The run is timed from here to the signal (the first steps wait on the recorder's first matches).
RATE_FROM_S = 0.1
#: Topics the sim bridge publishes once per step (clock first).
STEP_TOPICS = ("/clock", "/udv/imu", "/udv/wheels/joint_states", "/udv/steering/joint_states",
               "/udv/slider/joint_states", "/udv/slider/drive_status")


class Run:
    """``udv launch`` as a process; every process it started is gone after ``stop``."""

    def __init__(self, scenario: str, bag: Path, duration: float, rate: float = RATE,
                 extra: tuple[str, ...] = ()) -> None:
        self.log = open(bag.parent / f"{bag.name}.launch.log", "w")
        self.proc = subprocess.Popen(
            [executable("udv"), "launch", scenario, "--rate", str(rate), "--duration", str(duration),
             "--record", str(bag), *extra], stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True)
        self.nodes: dict[str, int] = {}
        self.recorder_segments: set[Path] = set()

    def find_nodes(self, timeout: float = 60.0) -> dict[str, int]:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout and self.proc.poll() is None:
            self.nodes.update(launcher_children(self.proc.pid))
            if "udv_sim_bridge" in self.nodes:
                return self.nodes
            time.sleep(0.1)
        raise AssertionError(f"graph did not start (see {self.log.name})")

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def stop(self) -> None:
        for pid in self.nodes.values():  # a frozen node could not stop
            _signal(pid, signal.SIGCONT)
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)  # the launcher stops its nodes
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        for pid in self.nodes.values():
            _signal(pid, signal.SIGKILL)
        self.log.close()


def _signal(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except ProcessLookupError:
        pass


def _clock_probe() -> tuple[Probe, list]:
    p = Probe("udv_test_clock_probe")
    t = topic("clock")
    box: list = []  # (stamp ns, arrival: monotonic s)
    p.node.create_subscription(
        t.msg_class, t.name, lambda m: box.append((m.clock.sec * 10**9 + m.clock.nanosec, time.monotonic())),
        t.qos_profile)
    return p, box


def _sim_rate(clock: list, from_s: float = RATE_FROM_S) -> float:
    """Sim s per wall s of the run by the probe's /clock arrivals, from sim time ``from_s`` on
    (the first steps wait on the recorder's first matches)."""
    recent = [(ns, t) for ns, t in clock if ns >= from_s * 1e9]
    (ns0, t0), (ns1, t1) = recent[0], recent[-1]
    assert t1 - t0 > 0.05 and ns1 > ns0, f"too few /clock messages to time the run: {len(recent)}"
    return (ns1 - ns0) * 1e-9 / (t1 - t0)


def _timeable(clock: list, from_s: float = RATE_FROM_S) -> bool:
    """Enough /clock arrivals from sim time ``from_s`` on for :func:`_sim_rate`."""
    recent = [t for ns, t in clock if ns >= from_s * 1e9]
    return len(recent) >= 2 and recent[-1] - recent[0] > 0.05


def _step_stamps(mcap: Path) -> dict[str, list[int]]:
    out: dict[str, list[int]] = {t: [] for t in STEP_TOPICS}
    for t, ns, _m in iter_decoded(mcap):
        if t in out:
            out[t].append(ns)
    return out


def _assert_steps_without_gap(stamps: dict[str, list[int]], dt_ns: int = DT_NS) -> int:
    """Every step topic holds every step 0, dt, 2dt, ... up to its last; returns the last clock."""
    for t, ns in stamps.items():
        s = sorted(set(ns))
        assert s, f"{t}: nothing recorded"
        assert s[0] == 0 and s == list(range(0, s[-1] + 1, dt_ns)), f"{t}: steps missing"
    return max(stamps["/clock"])


def _assert_sent(custom: dict, name: str, n: int) -> None:
    """The publishers' sequence numbers say they sent ``n`` messages on ``name``.

    Only a node's very first ``/diagnostics``, published while its start-up
    discovery is still under way, may precede the recorder's match with it
    (``before_join``); every other topic waits for the recorder (lockstep start).
    """
    before = int(custom.get(f"udv_recorder.before_join.{name}", "0"))
    assert before == 0 or name == "/diagnostics", f"{name}: {before} message(s) sent before the recorder matched"
    assert int(custom[f"udv_recorder.sent.{name}"]) - before == n, f"{name}: publishers sent more than the bag holds"


def _run_until(bag: Path, sig: int):
    """Start a run, send ``sig`` to the recorder at KILL_AT_S; returns (run, clock seen, clock published,
    sim s per wall s just before the signal)."""
    probe, clock = _clock_probe()
    run = Run("steady-turn", bag, RUN_S)
    try:
        nodes = run.find_nodes()
        # Past KILL_AT_S, and with enough of the probe's own /clock messages to time the run: the
        # graph does not wait for the probe, whose reader once matched the bridge's writer only
        # after KILL_AT_S (one message to time it by, in a whole-suite run).
        assert probe.spin_until(lambda: clock and clock[-1][0] >= KILL_AT_S * 1e9 and _timeable(clock),
                                timeout=90), "run did not start"
        seen = clock[-1][0]
        # Lockstep with a recorder: every other node runs at a lower priority, so that the
        # recorder keeps up when the CPU is short (udv_supervisor.launcher.LOCKSTEP_NODE_NICE).
        from udv_supervisor.launcher import LOCKSTEP_NODE_NICE

        base = os.getpriority(os.PRIO_PROCESS, 0)
        assert os.getpriority(os.PRIO_PROCESS, nodes["udv_recorder"]) == base
        assert os.getpriority(os.PRIO_PROCESS, nodes["udv_sim_bridge"]) == min(19, base + LOCKSTEP_NODE_NICE)
        published = rate = None
        if sig == signal.SIGKILL:
            # Freeze the clock owner first, then kill: what the bridge published after the recorder
            # died is not a loss of the recorder's (the test's reaction time, tens of ms on a busy
            # machine, counted as lost once the graph ran 3-4 sim s per wall s).
            rate = _sim_rate(clock)
            run.recorder_segments = dds_shm.segments_of(nodes["udv_recorder"])  # left behind by the kill
            os.kill(nodes["udv_sim_bridge"], signal.SIGSTOP)  # nothing new is published from here on
            os.kill(nodes["udv_recorder"], sig)
            n = -1
            while n != len(clock):  # take every /clock still in flight
                n = len(clock)
                probe.spin_for(0.5)
            published = max(ns for ns, _t in clock)
            os.kill(nodes["udv_sim_bridge"], signal.SIGCONT)
        else:
            os.kill(nodes["udv_recorder"], sig)
        run.wait(timeout=90)
        return run, seen, published, rate
    finally:
        run.stop()
        probe.close()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_stopped_recorder_loses_nothing(tmp_path, sig):
    bag = tmp_path / "bag"
    _run, seen, _, _ = _run_until(bag, sig)
    assert (bag / "metadata.yaml").exists()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = meta["custom_data"]
    assert custom["udv_recorder.lost_total"] == "0" and custom["udv_recorder.dds_lost_total"] == "0"
    counts = bagtools.topic_counts(bag)  # rosbags
    decoded = Counter(t for t, _ns, _m in iter_decoded(bag / "bag.mcap"))  # mcap + mcap-ros2-support
    for name, n in counts.items():
        assert decoded[name] == n
        assert custom[f"udv_recorder.received.{name}"] == str(n), f"{name}: received but not in the bag"
        assert custom[f"udv_recorder.lost.{name}"] == "0", f"{name}: a publisher sequence has a gap"
        _assert_sent(custom, name, n)
    last = _assert_steps_without_gap(_step_stamps(bag / "bag.mcap"))
    assert last >= seen, "steps published before the signal are missing"
    assert last < RUN_S * 1e9, "the run was stopped mid-way"


def test_killed_recorder_loses_at_most_0_2_s_and_the_bag_is_repaired(tmp_path, capsys):
    bag = tmp_path / "bag"
    run, seen, published, rate = _run_until(bag, signal.SIGKILL)
    assert not (bag / "metadata.yaml").exists()
    # The Fast DDS segment the killed recorder left in /dev/shm is gone: removed by the launcher
    # after the run or, when one of the nodes had mapped it, by that node's Fast DDS 5 s after the
    # kill, whichever came first (udv_supervisor.dds_shm; the launcher's line: test_dds_shm.py).
    assert run.recorder_segments, "the recorder held no shared-memory segment"
    assert not any(p.exists() or p.with_name(p.name[:-3]).exists() for p in run.recorder_segments)
    original = {p.name: p.read_bytes() for p in bag.iterdir()}
    assert cli.main(["bag", "repair", str(bag)]) == 0
    assert "repaired" in capsys.readouterr().out
    assert all((bag / n).read_bytes() == b for n, b in original.items()), "repair changed an original file"
    info = bagtools.info(bag)  # rosbags opens the repaired bag
    assert info["messages"] > 0
    last = _assert_steps_without_gap(_step_stamps(bag / "bag.repaired.mcap"))
    lost_s = (published - last) * 1e-9
    lost_wall = lost_s / rate
    print(f"SIGKILL at sim time >= {seen * 1e-9:.3f} s: newest /clock published {published * 1e-9:.3f} s, "
          f"newest in the repaired bag {last * 1e-9:.3f} s: {lost_s * 1e3:.1f} ms of sim time lost, "
          f"{lost_wall * 1e3:.1f} ms of the run's wall time ({rate:.2f} sim s per wall s)")
    assert 0.0 <= lost_s and lost_wall <= 0.2, f"SIGKILL lost {lost_wall:.3f} s of the run ({lost_s:.3f} s sim)"


def test_mission_bag_decoded_message_by_message_matches_the_publishers(tmp_path):
    """A (shortened) mission; every message decoded with the mcap reader and mcap-ros2-support."""
    bag = tmp_path / "bag"
    duration, rate = 7.0, RATE  # the turn starts at 6 s, Q1 (steering control) at about 6.5 s
    dt_ns = int(round(1e9 / rate))
    run = Run("mission", bag, duration, rate)
    try:
        assert run.wait(timeout=150) == 0, f"launch failed (see {run.log.name})"
    finally:
        run.stop()
    msgs: dict[str, list] = {}
    for t, ns, m in iter_decoded(bag / "bag.mcap"):
        msgs.setdefault(t, []).append((ns, m))
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    custom = meta["custom_data"]
    n_steps = int(round(duration * rate))
    # The publishers' own numbering (DDS sequence numbers): nothing sent is missing.
    for rec in meta["topics_with_message_count"]:
        name, n = rec["topic_metadata"]["name"], rec["message_count"]
        assert len(msgs.get(name, [])) == n
        _assert_sent(custom, name, n)
    assert custom["udv_recorder.lost_total"] == "0"
    # The sim bridge's own count, from its log: steps stepped and steps re-published.
    log = (tmp_path / "bag.logs" / "udv_sim_bridge.log").read_text()
    assert f"finished {n_steps} steps" in log
    resent = log.count("re-publishing it")
    for name in STEP_TOPICS:
        assert len(msgs[name]) == n_steps + resent, name
        assert sorted({ns for ns, _m in msgs[name]}) == [k * dt_ns for k in range(n_steps)], name
    assert [m.clock.sec * 10**9 + m.clock.nanosec for _ns, m in msgs["/clock"]][:3] == [0, dt_ns, 2 * dt_ns]
    assert len(msgs["/udv/cmd_drive"]) == len(msgs["/udv/slider/voltage_cmd"]) == n_steps
    assert len(msgs["/udv/sim/ground_truth"]) == math.ceil(n_steps / 10)
    assert_sliders_on_rail([list(m.position) for _ns, m in msgs["/udv/slider/joint_states"]], "mission")
    # The steering controller ran from Q1 on, one state per step without a gap.
    ts = [m.data[0] for _ns, m in msgs["/udv/steering_ctrl/state"]]
    assert len(ts) > 0.2 * rate and all(abs(b - a - 1 / rate) < 1e-9 for a, b in zip(ts, ts[1:]))
    assert len(msgs["/udv/steering_ctrl/slider_cmd"]) == len(ts)
    assert [m.data.split()[0] for _ns, m in msgs["/udv/mode_transitions"]] == ["S43", "S31"]


def test_recorder_frozen_as_the_run_ends_still_gets_the_last_steps(tmp_path):
    """The recorder is frozen (SIGSTOP) 0.5 s of sim time before the end and kept frozen for 2 s of
    wall time, while the sim bridge runs to its last step and exits: the bridge must wait for the
    recorder to acknowledge its last messages before it exits (a publisher that exits takes its
    unsent samples along), so the bag still holds every step up to the last one published."""
    bag = tmp_path / "bag"
    duration = 2.0
    n_steps = int(round(duration * RATE))
    probe, clock = _clock_probe()
    run = Run("steady-turn", bag, duration)
    try:
        nodes = run.find_nodes()
        assert probe.spin_until(lambda: clock and clock[-1][0] >= (duration - 0.5) * 1e9, timeout=90), \
            "run did not start"
        os.kill(nodes["udv_recorder"], signal.SIGSTOP)
        frozen = time.monotonic()
        # The graph goes on without the recorder (lockstep waits for the controllers, not for it).
        assert probe.spin_until(lambda: clock[-1][0] >= (n_steps - 1) * DT_NS, timeout=60), "the run stalled"
        probe.spin_for(max(0.0, 2.0 - (time.monotonic() - frozen)))
        os.kill(nodes["udv_recorder"], signal.SIGCONT)
        assert run.wait(timeout=90) == 0, f"launch failed (see {run.log.name})"
    finally:
        run.stop()
        probe.close()
    bridge_log = (tmp_path / "bag.logs" / "udv_sim_bridge.log").read_text()
    # The recorder's backlog took 4.6 s to acknowledge on an idle 2-core machine: a 5 s drain
    # timed out under load and the bridge took its last samples along (a CI flake).
    assert "every reader acknowledged the last messages after" in bridge_log, bridge_log[-2000:]
    custom = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert custom["udv_recorder.lost_total"] == "0" and custom["udv_recorder.dds_lost_total"] == "0"
    last = _assert_steps_without_gap(_step_stamps(bag / "bag.mcap"))
    assert last == max(ns for ns, _t in clock) == (n_steps - 1) * DT_NS, "the last steps are missing from the bag"
    for name, n in bagtools.topic_counts(bag).items():
        _assert_sent(custom, name, n)


def test_recorder_frozen_mid_run_holds_the_lockstep_and_nothing_is_lost(tmp_path):
    """The recorder frozen (SIGSTOP) mid-run at 1 kHz: a lockstep graph that did not wait for
    it ran on 2011 steps in a 3 s freeze (the wait taken out), more than a publisher's history
    (PUBLISHER_DEPTH, 2000) keeps for a reader that does not acknowledge. The
    sim bridge waits while the recorder's progress is more than ``recorder_lag_steps`` behind, so
    the graph stops short of that, and the bag has every step with nothing lost. The lag is 300
    steps here (1000 by default, at most half the history): the graph without the wait ran on
    1593-2011 steps, well apart from where the wait holds it. The recorder stays frozen until
    the bridge's /diagnostics report a wait, and 1 s more: the graph reaches the lag 0.5 s after
    the freeze on an idle hour, but in whole-suite runs it took 3 s and more (a fixed 4 s
    freeze then ended before the graph was held, twice in one session), and beside CPU hogs
    the niced graph can stand still for a second without being held."""
    rate, duration, lag = 1000.0, 3.0, 300
    dt_ns = int(round(1e9 / rate))
    n_steps = int(round(duration * rate))
    bag = tmp_path / "bag"
    params = tmp_path / "lag.yaml"
    params.write_text(f"udv_sim_bridge:\n  ros__parameters:\n    recorder_lag_steps: {lag}\n")
    probe, clock = _clock_probe()
    diags = probe.collect(topic("diagnostics"))
    run = Run("steady-turn", bag, duration, rate=rate, extra=("--params", str(params)))
    try:
        nodes = run.find_nodes()
        assert probe.spin_until(lambda: clock and clock[-1][0] >= 0.3e9, timeout=90), "run did not start"
        os.kill(nodes["udv_recorder"], signal.SIGSTOP)
        frozen_at = clock[-1][0]

        def bridge_waits() -> bool:
            return any(int(kv.value) >= 1 for arr in diags for st in arr.status if st.name.startswith("udv_sim_bridge")
                       for kv in st.values if kv.key == "recorder_waits")

        assert probe.spin_until(bridge_waits, 60), "the sim bridge never waited for the frozen recorder"
        probe.spin_for(1.0)
        held = clock[-1][0]
        t_cont = time.monotonic()
        os.kill(nodes["udv_recorder"], signal.SIGCONT)
        assert run.wait(timeout=120) == 0, f"launch failed (see {run.log.name})"
    finally:
        run.stop()
        probe.close()
    # Held within the lag of the recorder's last report, which is at or before the freeze (give or
    # take the steps the probe had not taken yet: 0.2 s), before the history would drop what the
    # recorder lacks.
    assert held < (n_steps - 1) * dt_ns, "the run went on to its end with the recorder frozen"
    assert held - frozen_at <= (lag + 200) * dt_ns, f"ran {(held - frozen_at) // dt_ns} steps past the freeze"
    custom = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert custom["udv_recorder.lost_total"] == "0" and custom["udv_recorder.dds_lost_total"] == "0"
    assert _assert_steps_without_gap(_step_stamps(bag / "bag.mcap"), dt_ns) == (n_steps - 1) * dt_ns
    # The bridge's own account of it, from its last /diagnostics in the bag: it waited at least as
    # long as the probe saw the clock stand still before the recorder went on (less 0.3 s for the
    # probe's own delivery). How long that is depends on the machine: the 300 steps to the lag took
    # 0.5 s on an idle hour and about 3 s in a whole-suite run (the bridge then waited 0.92 s,
    # which a fixed "more than 1 s" once failed).
    still_s = t_cont - min(t for ns, t in clock if ns >= held)
    assert still_s > 0.3, f"the graph stood still for {still_s:.2f} s only: the freeze never held it"
    waits = [{kv.key: kv.value for kv in st.values} for name, _ns, m in iter_decoded(bag / "bag.mcap")
             if name == "/diagnostics" for st in m.status if st.name.startswith("udv_sim_bridge")]
    assert waits and int(waits[-1]["recorder_waits"]) >= 1, waits[-1:]
    assert float(waits[-1]["recorder_waited_s"]) >= still_s - 0.3, (still_s, waits[-1:])
    progress = bagtools.topic_counts(bag).get(topic("recorder_progress").name, 0)
    assert progress >= n_steps // 100 - 1, f"{progress} progress reports for {n_steps} steps"


def test_real_time_drops_are_reported_on_diagnostics(tmp_path):
    """A recorder frozen while a shallow publisher bursts: the gap is counted and reported (WARN)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    from rosutil import diag_values, node_process

    bag = tmp_path / "bag"
    n = 20000
    probe = Probe("udv_test_burst")
    diags = probe.collect(topic("diagnostics"))
    pub = probe.node.create_publisher(Imu, "/udv/imu", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    try:
        with node_process("udv_recorder", {"output": str(bag), "use_sim_time": "false"},
                          log=tmp_path / "recorder.log") as rec:
            assert probe.spin_until(lambda: pub.get_subscription_count() > 0, timeout=30)
            msg = Imu()

            def received() -> int:
                return int(diag_values(diags, "udv_recorder").get("received./udv/imu", 0))

            # Until the recorder has taken one (it reports once a second): the loss
            # below is then inside the publisher's sequence, not before its start.
            k = 0
            while received() == 0:
                assert k < 600, "the recorder never received the probe's messages"
                msg.header.stamp.sec, msg.header.stamp.nanosec = 1, k
                pub.publish(msg)
                k += 1
                probe.spin_for(0.05)
            os.kill(rec.pid, signal.SIGSTOP)
            try:
                for k in range(k, n):
                    msg.header.stamp.sec, msg.header.stamp.nanosec = 1, k
                    pub.publish(msg)
            finally:
                os.kill(rec.pid, signal.SIGCONT)

            def settled() -> bool:
                v = diag_values(diags, "udv_recorder")
                return int(v.get("sent./udv/imu", 0)) == n  # the last message has arrived

            assert probe.spin_until(settled, timeout=30), diag_values(diags, "udv_recorder").get("sent./udv/imu")
            warn = [st for arr in diags for st in arr.status if st.name == "udv_recorder"][-1]
            rec.send_signal(signal.SIGINT)
            rec.wait(timeout=30)
    finally:
        probe.close()
    v = diag_values(diags, "udv_recorder")
    lost = int(v["lost./udv/imu"])
    print(f"burst of {n}: {v['received./udv/imu']} recorded, {lost} reported lost")
    assert lost > 0 and warn.level == DiagnosticStatus.WARN and "lost" in warn.message
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["udv_recorder.lost./udv/imu"] == str(lost)
    # Gaps in the sequence are "lost"; numbers before the first one received "before_join".
    missing = lost + int(v.get("before_join./udv/imu", 0))
    assert bagtools.topic_counts(bag)["/udv/imu"] == int(v["received./udv/imu"]) == n - missing


def test_a_far_future_stamp_moves_no_log_time(tmp_path):
    """One IMU message stamped 1000 s ahead among normal ones, then unstamped commands: every log
    time stays on the recorder's clock, and the far-future stamp is counted."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64MultiArray

    from rosutil import node_process

    bag = tmp_path / "bag"
    probe = Probe("udv_test_future")
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    imu = probe.node.create_publisher(Imu, "/udv/imu", qos)
    cmd = probe.node.create_publisher(Float64MultiArray, "/udv/slider/voltage_cmd", qos)
    try:
        with node_process("udv_recorder", {"output": str(bag), "use_sim_time": "false"},
                          log=tmp_path / "recorder.log") as rec:
            assert probe.spin_until(lambda: imu.get_subscription_count() > 0 and cmd.get_subscription_count() > 0,
                                    timeout=30)
            t0 = time.time_ns()
            for k in range(30):
                m = Imu()
                ns = time.time_ns() + (1000 * 10**9 if k == 10 else 0)
                m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 10**9)
                imu.publish(m)
                cmd.publish(Float64MultiArray(data=[0.0, 0.0]))
                probe.spin_for(0.01)
            probe.spin_for(0.5)
            t1 = time.time_ns()
            rec.send_signal(signal.SIGINT)
            rec.wait(timeout=30)
    finally:
        probe.close()
    times = [ns for t, ns, _m in iter_decoded(bag / "bag.mcap") if t in ("/udv/imu", "/udv/slider/voltage_cmd")]
    assert len(times) == 60
    assert all(t0 - 10**9 <= ns <= t1 + 10**9 for ns in times), "a log time left the recording's span"
    custom = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["custom_data"]
    assert custom["udv_recorder.future_stamps"] == "1"


def _file_size_limit(limit: int):
    """A child's ``preexec_fn``: no file of its may grow beyond ``limit`` bytes, and a write past it
    fails (EFBIG) instead of killing it (SIGXFSZ ignored): a full disk, as the writer sees it."""
    import resource

    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def test_a_full_disk_stops_the_recording_not_the_recorder(tmp_path, capsys):
    """The bag's file cannot grow beyond 200 kB (about 450 of the 1500 steps sent): the recorder
    stays up and keeps reporting, says ERROR ``recording stopped`` naming the error, withdraws
    its lockstep progress (a sim bridge then stops waiting for it), counts what it no longer
    records, and exits 1 at the end; what it wrote before is recovered by ``udv bag repair``, in
    order and without a gap."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu

    from rosutil import diag_values

    bag, log = tmp_path / "bag", tmp_path / "recorder.log"
    probe = Probe("udv_test_full_disk")
    diags = probe.collect(topic("diagnostics"))
    imu = probe.pub(topic("imu"))
    clock = probe.pub(topic("clock"))
    progress = topic("recorder_progress").name
    n = 1500

    def step(k: int) -> None:  # 1 ms steps of sim time: /clock, then the step's IMU message
        sec, nsec = divmod(k * 1_000_000, 10**9)
        c = Clock()
        c.clock.sec, c.clock.nanosec = sec, nsec
        clock.publish(c)
        m = Imu()
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        m.orientation.w = 1.0
        imu.publish(m)

    try:
        # The limit applies to its shared-memory segment too: its Fast DDS logs that it cannot
        # create one and talks over UDP.
        with node_process("udv_recorder", {"output": str(bag), "use_sim_time": "true"}, log,
                          preexec_fn=_file_size_limit(200_000)) as rec:
            assert probe.spin_until(lambda: imu.get_subscription_count() > 0 and clock.get_subscription_count() > 0
                                    and probe.node.count_publishers(progress) == 1, timeout=30), log.read_text()
            step(0)  # received (its reader's side of the match is complete) before the rest is sent
            assert probe.spin_until(lambda: int(diag_values(diags, "udv_recorder").get("received./udv/imu", "0")) == 1,
                                    10), log.read_text()
            for k in range(1, n):
                step(k)
                if k % 10 == 0:
                    probe.spin_for(0.002)

            def stopped():
                return [s for a in diags for s in a.status if s.name.startswith("udv_recorder")
                        and s.level == DiagnosticStatus.ERROR and s.message.startswith("recording stopped")]

            assert probe.spin_until(lambda: bool(stopped()), 10), log.read_text()
            assert "File too large" in stopped()[-1].message
            assert probe.spin_until(lambda: probe.node.count_publishers(progress) == 0, 10), "progress not withdrawn"

            def unrecorded() -> int:  # the recorder keeps reporting, with what it did not record
                return int({v.key: v.value for v in stopped()[-1].values}.get("unrecorded", "0"))

            assert probe.spin_until(lambda: unrecorded() > 0, 5) and rec.poll() is None, log.read_text()
            vals = {v.key: v.value for v in stopped()[-1].values}
            assert vals["write_error"].startswith("[Errno 27]")
            rec.send_signal(signal.SIGINT)
            assert rec.wait(timeout=30) == 1, log.read_text()
    finally:
        probe.close()
    text = log.read_text()
    assert "recording stopped after" in text and "the run goes on" in text and "udv bag repair" in text, text
    assert not (bag / "metadata.yaml").exists()
    assert (bag / "bag.mcap").stat().st_size <= 200_000
    assert cli.main(["bag", "repair", str(bag)]) == 0
    assert "repaired" in capsys.readouterr().out
    stamps = [ns for t, ns, _m in iter_decoded(bag / "bag.repaired.mcap") if t == "/udv/imu"]
    # What is on disk is a prefix of the run: its first steps, in order, none missing.
    assert 100 < len(stamps) < n and stamps == [k * 1_000_000 for k in range(len(stamps))], stamps[:3]
    assert int(vals["lost_total"]) == 0 and int(vals["dds_lost_total"]) == 0, vals
    print(f"bag cut at {len(stamps)} of {n} steps; {vals['unrecorded']} messages unrecorded after the error")


def test_a_bag_whose_summary_cannot_be_written_is_reported_and_the_recorder_exits_1(tmp_path):
    """The disk fills up as the bag is closed (here: a 4096-byte file limit and no message, so
    only the summary, the 24 topics' definitions, goes beyond it; the limit is the log's too):
    the recorder says so and exits 1, never a traceback."""
    bag, log = tmp_path / "bag", tmp_path / "recorder.log"
    with node_process("udv_recorder", {"output": str(bag), "use_sim_time": "false"}, log,
                      preexec_fn=_file_size_limit(4096)) as rec:
        t0 = time.monotonic()
        while "recording 24 topics" not in log.read_text() and time.monotonic() - t0 < 30:
            time.sleep(0.05)
        time.sleep(0.3)
        rec.send_signal(signal.SIGINT)
        assert rec.wait(timeout=30) == 1, log.read_text()
    text = log.read_text()
    assert "cannot finish" in text and "File too large" in text and "udv bag repair" in text, text
    assert "Traceback" not in text, text
    assert not (bag / "metadata.yaml").exists()
