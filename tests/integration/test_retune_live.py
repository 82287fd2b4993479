"""Tuning a gain on the running graph, as on the robot: ``udv param set udv_steering_ctrl
gains.kp0 60`` (what ``ros2 param set`` does, through the node's parameter services) during a
real-time steady turn. The controller uses it from then on, a read-only parameter is refused,
the bag says that and when the gain changed, and ``udv resim`` warns that its run will differ."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from rosutil import Probe

from udv_model import paper
from udv_msgs_py.topics import topic
from udv_steering_ctrl.controller import STATE_LABELS
from udv_supervisor import bagtools
from udv_supervisor.launcher import stop_group

UDV = str(Path(sys.executable).parent / "udv")


def udv_param(*args: str) -> subprocess.CompletedProcess:
    p = subprocess.Popen([UDV, "param", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        out, err = p.communicate(timeout=60)
    finally:
        stop_group(p, grace=5.0)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def test_a_gain_set_while_the_graph_runs_reaches_the_controller_and_the_bag(tmp_path):
    bag = tmp_path / "bag"
    proc = subprocess.Popen([UDV, "launch", "steady-turn", "--realtime", "--duration", "120", "--record", str(bag)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    probe = Probe("udv_test_tuner")
    try:
        modes = probe.collect(topic("mode"))
        states = probe.collect(topic("steering_state"))
        assert probe.spin_until(lambda: len(states) >= 100, 90.0), "Q1 never ran"
        r = udv_param("set", "udv_steering_ctrl", "gains.kp0", "60")  # a whole number for a double
        assert r.returncode == 0 and r.stdout.strip() == "/udv_steering_ctrl gains.kp0 = 60.0", r.stdout + r.stderr
        r = udv_param("set", "udv_steering_ctrl", "controller", "pid")
        assert r.returncode == 1 and "read-only" in r.stderr and "Traceback" not in r.stderr, r.stdout + r.stderr
        r = udv_param("get", "/udv_steering_ctrl", "gains.kp0")
        assert r.returncode == 0 and r.stdout.strip() == "/udv_steering_ctrl gains.kp0 = 60.0", r.stdout + r.stderr
        n = len(states)
        assert probe.spin_until(lambda: len(states) >= n + 200, 30.0)  # 1 s of Q1 with the new gain
        assert [m.data for m in modes][-1] == 1
        proc.send_signal(signal.SIGINT)  # Ctrl-C: the run ends, the bag is closed
        out, _ = proc.communicate(timeout=120)
    finally:
        probe.close()
        stop_group(proc, grace=20.0)
    assert (bag / "metadata.yaml").exists(), out[-3000:]

    data = bagtools.read_topics(bag, ["/udv/steering_ctrl/state", "/diagnostics"])
    ik = STATE_LABELS.index("kp")
    kp = [m.data[ik] for _ns, m in data["/udv/steering_ctrl/state"]]
    lo, hi = paper.FPID_DKP_UNIVERSE
    # Table 2 moves kp by at most its universe around kp0: 15 before, 60 after.
    cut = next(i for i, v in enumerate(kp) if v > paper.FPID_KP0 + hi)
    assert 100 <= cut < len(kp) - 100, (cut, len(kp))
    assert all(v <= paper.FPID_KP0 + hi for v in kp[:cut])
    assert all(60.0 + lo <= v <= 60.0 + hi for v in kp[cut:])
    # The recorded /diagnostics carry the change and its time; the node's log says it.
    seen = [{kv.key: kv.value for kv in st.values} for _ns, arr in data["/diagnostics"] for st in arr.status
            if st.name == "udv_steering_ctrl"]
    last = seen[-1]
    assert last["retunes"] == "1" and last["retuned.gains.kp0"].startswith("60.0 at t="), last
    assert any(v.get("retunes") == "0" for v in seen)
    log = (bag.parent / "bag.logs" / "udv_steering_ctrl.log").read_text()
    assert "retuned gains.kp0: 15.0 -> 60.0" in log, log[-2000:]
    # Re-simulated with the parameters it started with, the run differs from the change on: said.
    rs = subprocess.Popen([UDV, "resim", str(bag), "--node", "steering", "--out", str(tmp_path / "resim")],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = rs.communicate(timeout=180)
    finally:
        stop_group(rs, grace=20.0)  # and the controller process it started
    assert rs.returncode == 0, out
    assert "WARNING: the recorded udv_steering_ctrl was retuned while it ran (1 time(s); latest: gains.kp0 = " \
           "60.0 at t=" in out, out
    assert "identical" not in out.split("/udv/steering_ctrl/state")[1].splitlines()[0], out
    # And the run's report says so (its metrics of the bag; test_report.py has the files).
    from udv_supervisor import report

    live = report.live_retunes(report.read_bag(bag))
    assert live["udv_steering_ctrl"]["count"] == 1, live
    assert live["udv_steering_ctrl"]["latest"]["gains.kp0"].startswith("60.0 at t="), live
