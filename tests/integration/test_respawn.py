"""``udv launch --realtime --respawn``: a killed steering controller comes back, the graph resumes.

The steady turn runs in real time with every node its own process. Once the
steering controller drives the X slider (Q1), the test kills it with SIGKILL
(no clean-up of any kind). From then until the launcher has started a new
process every slider command the lower computer gets is 0 V; the supervisor
activates the new controller, and the slider is driven again. Measured: the commands, seen by an
in-test node, and the launcher's own report; and that the processes of a respawning run use UDP
on the loopback alone, no shared memory (``udv launch --transport``).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from udv_msgs_py.topics import topic
from udv_supervisor.launcher import children, stop_group

pytestmark = pytest.mark.integration

#: Commands computed before the kill may still be in the pipeline (on a loaded 2-core machine
#: the real-time graph lags by 0.1-0.2 s): ignore this long after it.
IN_FLIGHT_S = 0.3


def _children(pid: int, name: str) -> list[int]:
    """``pid``'s child processes running the entry script ``name``."""
    return [p for p, names in children(pid) if name in names]


def _dds_transport(pid: int) -> tuple[list[str], set[str]]:
    """The Fast DDS shared-memory files process ``pid`` maps, and the local addresses of its UDP sockets."""
    shm = sorted({line.split()[-1] for line in Path(f"/proc/{pid}/maps").read_text().splitlines()
                  if "/dev/shm/fastrtps" in line})
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    addrs = set()
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        f = line.split()
        if f[9] in inodes:  # local_address is hex, little-endian: 0100007F = 127.0.0.1
            addrs.add(socket.inet_ntoa(bytes.fromhex(f[1].split(":")[0])[::-1]))
    return shm, addrs


def test_killed_steering_controller_is_respawned_and_the_slider_holds_meanwhile(probe, tmp_path):
    cmds: list[tuple[float, list[float]]] = []
    tv = topic("voltage_cmd")
    probe.node.create_subscription(tv.msg_class, tv.name, lambda m: cmds.append((time.monotonic(), list(m.data))),
                                   tv.qos_profile)
    modes = probe.collect(topic("mode"))
    udv = str(Path(sys.executable).parent / "udv")
    log = tmp_path / "launch.log"
    proc = subprocess.Popen([udv, "launch", "steady-turn", "--realtime", "--respawn", "--no-record",
                             "--rate", "200", "--duration", "120"],
                            stdout=open(log, "w"), stderr=subprocess.STDOUT, start_new_session=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        driven = lambda since: any(t > since and abs(u[0]) > 0.1 for t, u in cmds)  # noqa: E731
        assert probe.spin_until(lambda: bool(modes) and modes[-1].data == 1 and driven(0.0), timeout=60.0), \
            f"the turn never reached Q1 with a driven slider\n{log.read_text()[-3000:]}"
        victims = _children(proc.pid, "udv_steering_ctrl")
        assert len(victims) == 1, victims
        os.kill(victims[0], signal.SIGKILL)
        t_kill = time.monotonic()
        # Back: a new process of the same node, started by the launcher. (The dead process's
        # DDS endpoints linger until their lease runs out, so the publisher count cannot say.)
        # The launcher's word first (cheap: the probe must keep up with the commands), then /proc.
        assert probe.spin_until(lambda: "respawning it (restart 1)" in log.read_text(), timeout=30.0), \
            f"the steering controller was not respawned\n{log.read_text()[-3000:]}"
        respawned = lambda: [p for p in _children(proc.pid, "udv_steering_ctrl") if p != victims[0]]  # noqa: E731
        assert probe.spin_until(lambda: bool(respawned()), timeout=10.0), \
            f"the steering controller was not respawned\n{log.read_text()[-3000:]}"
        t_back = time.monotonic()
        assert probe.spin_until(lambda: driven(t_back), timeout=40.0), \
            f"the respawned controller never drove the slider again\n{log.read_text()[-3000:]}"
        # With --respawn every process talks over UDP on the loopback, none through Fast DDS's
        # shared memory (README, Faults); this test's own node (rmw's localhost range) does map it.
        for pid in (respawned()[0], *_children(proc.pid, "udv_supervisor")):
            shm, addrs = _dds_transport(pid)
            assert shm == [] and addrs == {"127.0.0.1"}, (pid, shm, addrs)
        assert _dds_transport(os.getpid())[0], "this process maps no Fast DDS shared memory: the check sees nothing"
    finally:
        stop_group(proc, grace=60.0)
    # Zero from the kill (less what was already in the pipeline) until the new process is
    # activated: the first driven command after the kill comes only once the new process exists.
    after = [(t, u) for t, u in cmds if t > t_kill + IN_FLIGHT_S]
    t_resume = next(t for t, u in after if abs(u[0]) > 0.1)
    held = [u for t, u in after if t < t_resume]
    assert t_resume > t_back, (f"driven {t_resume - t_kill:.2f} s after the kill, before the new process "
                               f"existed ({t_back - t_kill:.2f} s)")
    assert len(held) >= 5 and all(u == [0.0, 0.0] for u in held), held[:10]
    out = log.read_text()
    assert "respawning it (restart 1)" in out and "respawned udv_steering_ctrl 1 time(s)" in out, out[-2000:]


def test_a_node_stopped_by_a_parameter_error_is_not_respawned(tmp_path):
    """A bad parameter stops the node with exit 2 and a message naming it; with ``--respawn`` the
    launcher must stop the run instead of restarting the node (each restart reads the same value:
    it once restarted the supervisor 55 times in a minute). ``udv launch`` now refuses a bad
    parameter file before it starts anything (``param_files``), so the bad value goes in as the
    launcher's own override of the node, which nothing checks before the node does."""
    code = ("import sys\nfrom udv_supervisor.launcher import LaunchConfig, launch\n"
            "res = launch(LaunchConfig('steady-turn', respawn=True, record=None, control_rate_hz=200.0, "
            "duration_s=60.0, extra={'udv_supervisor': ['writer_check_s:=0.0']}))\n"
            "sys.exit(0 if res.ok else 1)\n")
    proc = subprocess.Popen([sys.executable, "-c", code],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=120)
    finally:
        stop_group(proc, grace=30.0)
    assert proc.returncode != 0, out[-2000:]
    assert "udv_supervisor stopped on a parameter error (exit 2) and is not respawned" in out, out[-2000:]
    assert "respawning it" not in out, out[-2000:]
    log_dir = Path(out.split("see its log in ")[1].split(")")[0])
    try:
        assert "parameter 'writer_check_s'" in (log_dir / "udv_supervisor.log").read_text()
    finally:
        shutil.rmtree(log_dir, ignore_errors=True)
