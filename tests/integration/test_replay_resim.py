"""``udv replay`` and ``udv resim`` on a real lockstep recording.

One short run of the node graph is recorded (``udv launch steady-turn``,
4 s at 200 Hz: Q3, then Q1 from about 3.2 s). Then, with real processes:

* replay at rate 1 into a separate subscriber process: every message
  arrives, and its arrival time follows the bag's timestamps within 5 ms
  (the schedule error after removing the constant latency, and the
  inter-arrival error: median per topic, and 75th percentile over all
  messages; a run that misses is repeated, at most three in all, since the
  machine is shared); ``/clock`` comes
  once per bag time, never twice (the bag's own clock is not republished);
* resim of the steering controller with unchanged parameters reproduces
  the recorded outputs exactly (max difference 0), into a complete output
  bag; with a changed gain it differs; the same for the walking
  controller on 1.6 s of the walk scenario (Q2 from 0.71 s);
* bad bag directories: exit code 2, a message naming the problem, no
  traceback, the files untouched, nothing created beside them.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from udv_supervisor import cli
from udv_supervisor.launcher import stop_group
from udv_supervisor.replay import BagSource

pytestmark = pytest.mark.integration
UDV = str(Path(sys.executable).parent / "udv")
LISTENER = str(Path(__file__).parent / "replay_listener.py")
LISTEN = {"/udv/imu": "sensor_msgs/msg/Imu", "/udv/slider/voltage_cmd": "std_msgs/msg/Float64MultiArray",
          "/udv/steering_ctrl/state": "std_msgs/msg/Float64MultiArray", "/udv/mode": "std_msgs/msg/UInt8",
          "/clock": "rosgraph_msgs/msg/Clock"}
TIMING_BOUND_S = 5e-3


def run_udv(args: list[str], timeout: float = 120.0) -> subprocess.CompletedProcess:
    proc = subprocess.Popen([UDV, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    finally:
        stop_group(proc, grace=20.0)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.fixture(scope="module")
def bag(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "run"
    r = run_udv(["launch", "steady-turn", "--duration", "4", "--rate", "200", "--record", str(path)], 240)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Q3 -> Q1" in r.stdout, r.stdout
    return path


def _bag_times(path: Path, topics: set[str]) -> dict[str, np.ndarray]:
    with BagSource(path) as src:
        out: dict[str, list[int]] = {t: [] for t in topics}
        for conn, ns, _raw in src.messages(topics):
            out[conn.topic].append(ns)
    return {t: np.array(v, dtype=np.int64) for t, v in out.items()}


def _replay_once(bag: Path, out: Path) -> dict:
    """Replay the whole bag at rate 1 into a listener process; its JSON."""
    listener = subprocess.Popen([sys.executable, LISTENER, str(out)] + [f"{t}={ty}" for t, ty in LISTEN.items()],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        assert listener.stdout.readline().strip() == "listening"
        r = run_udv(["replay", str(bag), "--wait-subscribers", str(len(LISTEN)), "--delay", "0.5"], 120)
        assert r.returncode == 0, r.stdout + r.stderr
        assert "the bag's /clock is not republished" in r.stdout
        print(r.stdout.strip().splitlines()[-1])
        time.sleep(0.5)
    finally:
        stop_group(listener, grace=20.0)
    return json.loads(out.read_text())


def _timing(data: dict, want: dict[str, np.ndarray]) -> tuple[bool, str]:
    """Every message arrived (asserted); (within the bound, the statistics)."""
    got = {t: np.array(v, dtype=np.int64) for t, v in data["arrivals"].items()}
    lines, errs, gaps, ok = [], [], [], True
    for t, b in want.items():
        a = got[t]
        assert len(a) == len(b), f"{t}: {len(a)} of {len(b)} messages arrived"
        if len(b) < 20:
            continue
        src = np.array(data["sent"][t], dtype=np.int64)  # the player's own send times, for the record
        se = np.abs(((src - src[0]) - (b - b[0])) * 1e-9)
        se = np.abs(se - np.median(se))
        # Schedule error: arrival minus bag time, both from the first message,
        # less the constant latency (median); and the inter-arrival error.
        err = ((a - a[0]) - (b - b[0])) * 1e-9
        err = np.abs(err - np.median(err))
        gap = np.abs(np.diff(a) - np.diff(b)) * 1e-9
        errs.append(err)
        gaps.append(gap)
        lines.append(f"{t}: schedule error p50 {np.median(err) * 1e3:.3f} p90 {np.percentile(err, 90) * 1e3:.3f} "
                     f"p99 {np.percentile(err, 99) * 1e3:.3f} ms; inter-arrival error p50 {np.median(gap) * 1e3:.3f} "
                     f"p90 {np.percentile(gap, 90) * 1e3:.3f} ms; send-time error p50 {np.median(se) * 1e3:.3f} ms")
        ok &= bool(np.median(err) < TIMING_BOUND_S and np.median(gap) < TIMING_BOUND_S)
    e, g = np.concatenate(errs), np.concatenate(gaps)
    lines.append(f"all: schedule error p75 {np.percentile(e, 75) * 1e3:.3f} p90 {np.percentile(e, 90) * 1e3:.3f} ms, "
                 f"inter-arrival p75 {np.percentile(g, 75) * 1e3:.3f} p90 {np.percentile(g, 90) * 1e3:.3f} ms "
                 f"over {len(e)} messages; load average {os.getloadavg()[0]:.1f}")
    ok &= bool(np.percentile(e, 75) < TIMING_BOUND_S and np.percentile(g, 75) < TIMING_BOUND_S)
    return ok, "\n".join(lines)


def test_replay_reproduces_timing_and_clock(bag, tmp_path):
    """Timing within 5 ms: the median per topic and three quarters of all messages.

    Robust on a shared machine (load averages above 10 on 2 cores happen):
    a descheduled player or listener makes some messages late, not the
    schedule, so the p90 and p99 are printed, not asserted; and a run that
    misses the bound is repeated, up to three runs in all. A player that does
    not keep the bag's timing misses it every time.
    """
    want = _bag_times(bag, set(LISTEN) - {"/clock"})
    reports = []
    for attempt in range(3):
        data = _replay_once(bag, tmp_path / f"arrivals{attempt}.json")
        ok, text = _timing(data, want)
        reports.append(text)
        print(text)
        # /clock: the player's alone, once per bag time, from the bag's first to its last message.
        clock = np.array(data["clock_values"], dtype=np.int64)
        assert len(clock) > 100 and np.all(np.diff(clock) > 0), "the clock went back or came twice"
        with BagSource(bag) as src:
            assert clock[0] == src.start_ns and clock[-1] == src.end_ns
            recorded_clock = [ns for _c, ns, _r in src.messages({"/clock"})]
        assert set(recorded_clock) <= set(clock.tolist()), "a recorded clock tick was not reproduced"
        if ok:
            return
    pytest.fail("replay timing outside 5 ms in three runs:\n" + "\n---\n".join(reports))


def test_replay_ctrl_c_is_clean(bag):
    proc = subprocess.Popen([UDV, "replay", str(bag), "--loop", "--delay", "0"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert "udv replay" in proc.stdout.readline()
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=20)
    finally:
        stop_group(proc, grace=20.0, sig=signal.SIGKILL)
    assert proc.returncode == 0, err
    assert "interrupted after" in out and "Traceback" not in err, (out, err)


def _resim_node(capsys, bag: Path, out: Path, node: str, *extra: str) -> dict:
    """``udv resim ... --json`` in this process (the controller is still its own process)."""
    capsys.readouterr()
    rc = cli.main(["resim", str(bag), "--node", node, "--out", str(out), "--json", *extra])
    cap = capsys.readouterr()
    assert rc == 0, cap.out + cap.err
    return json.loads(cap.out)


def _resim(capsys, bag: Path, out: Path, *extra: str) -> dict:
    return _resim_node(capsys, bag, out, "steering", *extra)


def test_resim_unchanged_parameters_reproduce_outputs(bag, tmp_path, capsys):
    res = _resim(capsys, bag, tmp_path / "resim")
    log = bag.parent / (bag.name + ".logs") / "udv_recorder.log"
    why = (res["warnings"], log.read_text().splitlines()[-1:] if log.exists() else "")
    assert res["active_steps"] > 100 and res["activity_mismatch_steps"] == 0, why
    for name in ("/udv/steering_ctrl/slider_cmd", "/udv/steering_ctrl/state"):
        d = res["topics"][name]
        assert d["compared"] == res["active_steps"], d
        assert d["max_abs"] == 0.0 and d["rms"] == 0.0 and d["identical"], d
    # The output bag is a complete bag: every recorded topic, the new outputs one per step.
    with BagSource(bag) as a, BagSource(tmp_path / "resim") as b:
        assert a.topics() == b.topics()
        counts = {c.topic: c.msgcount for c in b.connections}
        rec = {c.topic: c.msgcount for c in a.connections}
    assert counts["/udv/steering_ctrl/state"] == res["active_steps"]
    assert all(counts[t] == n for t, n in rec.items() if not t.startswith("/udv/steering_ctrl/"))


def test_resim_changed_gain_shows_the_change(bag, tmp_path, capsys):
    params = tmp_path / "params.yaml"
    params.write_text("udv_steering_ctrl:\n  ros__parameters:\n    gains:\n      kp0: 3.0\n")
    res = _resim(capsys, bag, tmp_path / "resim_kp", "--params", str(params))
    cmd = res["topics"]["/udv/steering_ctrl/slider_cmd"]
    assert cmd["compared"] == res["active_steps"] > 100
    assert cmd["max_abs"] > 0.1 and cmd["rms"] > 0.0 and not cmd["identical"], cmd
    assert cmd["fields"]["slider_y"]["max_abs"] == 0.0  # Q1 never drives Y
    assert res["topics"]["/udv/steering_ctrl/state"]["fields"]["kp"]["max_abs"] > 0.0


@pytest.fixture(scope="module")
def walk_bag(tmp_path_factory) -> Path:
    """1.6 s of the walk scenario at 200 Hz: Q4, then Q2 from 0.71 s."""
    path = tmp_path_factory.mktemp("replay_walk") / "walk"
    r = run_udv(["launch", "walk", "--duration", "1.6", "--rate", "200", "--record", str(path)], 240)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Q4 -> Q2" in r.stdout, r.stdout
    return path


def test_resim_walking_unchanged_and_changed(walk_bag, tmp_path, capsys):
    res = _resim_node(capsys, walk_bag, tmp_path / "same", "walking")
    assert res["active_steps"] > 100 and not res["warnings"], res
    for name, d in res["topics"].items():
        assert d["compared"] > 50 and d["identical"], (name, d)
    params = tmp_path / "params.yaml"
    params.write_text("udv_walking_ctrl:\n  ros__parameters:\n    adrc_x:\n      omega_c: 300.0\n")
    res = _resim_node(capsys, walk_bag, tmp_path / "changed", "walking", "--params", str(params))
    cmd = res["topics"]["/udv/walking_ctrl/slider_cmd"]
    assert cmd["compared"] == res["active_steps"] and cmd["max_abs"] > 0.1, cmd
    # Open loop: what the controller measures from the recorded load cells does not change.
    assert res["topics"]["/udv/walking_ctrl/zmp_measured"]["identical"]


# -- bad input -------------------------------------------------------------------

def _bad_dirs(bag: Path, root: Path) -> dict[str, Path]:
    dirs = {"missing": root / "missing"}
    (root / "empty").mkdir()
    dirs["empty"] = root / "empty"
    foreign = root / "foreign"
    foreign.mkdir()
    (foreign / "metadata.yaml").write_text("name: not a bag\nitems: [1, 2]\n")
    (foreign / "data.db3").write_bytes(b"SQLite format 3\x00" + bytes(200))
    dirs["foreign"] = foreign
    notes = root / "notes"
    notes.mkdir()
    (notes / "readme.txt").write_text("field notes, no bag here\n")
    dirs["no_metadata"] = notes
    trunc = root / "truncated"
    shutil.copytree(bag, trunc)
    mcap = next(trunc.glob("*.mcap"))
    os.truncate(mcap, mcap.stat().st_size // 2)
    dirs["truncated"] = trunc
    return dirs


def _snapshot(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
            for p in sorted(root.rglob("*"))}


@pytest.mark.parametrize("command", [["replay"], ["resim", "--node", "steering"]])
def test_bad_bag_directories(bag, tmp_path, capsys, command):
    dirs = _bad_dirs(bag, tmp_path)
    before = _snapshot(tmp_path)
    for kind, d in dirs.items():
        rc = cli.main([command[0], str(d), *command[1:]])
        err = capsys.readouterr().err
        assert rc == 2, (kind, err)
        assert str(d) in err and err.startswith(f"udv {command[0]}: "), (kind, err)
    assert _snapshot(tmp_path) == before, "a bad-input run changed or created files"
    # Through the console script too: exit code 2, a message, no traceback.
    r = run_udv([command[0], str(dirs["truncated"]), *command[1:]], 60)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "truncated" in r.stderr, r.stderr
    assert _snapshot(tmp_path) == before


def test_resim_bad_parameters_and_options(bag, tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("udv_steering_ctrl:\n  ros__parameters:\n    gains:\n      kpp0: 3.0\n")
    cases = [(["--params", str(tmp_path / "none.yaml")], "does not exist"),
             (["--params", str(bad)], "kpp0"),
             (["--out", str(bag)], "already exists"),
             (["--domain-id", "999"], "domain")]
    before = _snapshot(bag)
    for extra, needle in cases:
        rc = cli.main(["resim", str(bag), "--node", "steering", *extra])
        err = capsys.readouterr().err
        assert rc == 2 and needle in err, (extra, err)
    assert _snapshot(bag) == before
    assert not list(bag.parent.glob("run_resim*"))


def test_resim_refuses_a_shared_domain(bag, capsys):
    """Another node on resim's domain: it would get recorded sensor data, so resim stops."""
    import rclpy
    from rclpy.context import Context

    from rclpy.executors import SingleThreadedExecutor

    from udv_msgs_py.topics import topic

    domain = 230
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    intruder = rclpy.create_node("udv_live_graph_node", context=ctx)
    imu = topic("imu")
    intruder.create_subscription(imu.msg_class, imu.name, lambda _m: None, imu.qos_profile)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(intruder)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.5:  # a graph that was there before
        ex.spin_once(timeout_sec=0.05)
    try:
        rc = cli.main(["resim", str(bag), "--node", "steering", "--domain-id", str(domain)])
    finally:
        ex.shutdown()
        intruder.destroy_node()
        rclpy.try_shutdown(context=ctx)
    err = capsys.readouterr().err
    assert rc == 2 and f"DDS domain {domain} is in use" in err and "udv_live_graph_node" in err, err
    assert not list(bag.parent.glob("run_resim*"))


def test_replay_refuses_a_live_graph_unless_forced(bag):
    """Another node publishing a played topic (a live graph on the domain: its readers would get
    two sources): the player refuses before its first message, names the topic and the node,
    and stops when such a writer shows up while it plays; --force plays anyway."""
    from rosutil import Probe

    from udv_msgs_py.topics import topic

    live = Probe("udv_test_live_graph")
    try:
        imu = live.pub(topic("imu"))
        r = run_udv(["replay", str(bag), "--delay", "1.5", "--duration", "0.5"])
        assert r.returncode == 2, r.stdout + r.stderr
        assert f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']} has a live graph: other nodes publish " \
               "/udv/imu (/udv_test_live_graph)" in r.stderr, r.stderr
        assert "udv replay: published" not in r.stdout and "Traceback" not in r.stderr, r.stdout + r.stderr
        r = run_udv(["replay", str(bag), "--delay", "1.5", "--duration", "0.5", "--force"])
        assert r.returncode == 0 and "udv replay: published" in r.stdout, r.stdout + r.stderr
        live.node.destroy_publisher(imu)
        # The writer appears while the player plays (looping): it stops within seconds.
        proc = subprocess.Popen([UDV, "replay", str(bag), "--loop", "--delay", "0"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            assert "udv replay" in proc.stdout.readline()
            time.sleep(1.0)
            assert proc.poll() is None, proc.stderr.read()
            imu = live.pub(topic("imu"))
            out, err = proc.communicate(timeout=30)
        finally:
            stop_group(proc, grace=20.0, sig=signal.SIGKILL)
        assert proc.returncode == 2 and "other nodes publish /udv/imu (/udv_test_live_graph)" in err, out + err
    finally:
        live.close()
