"""The onboard nodes and the sim bridge on two hosts of their own.

Two network namespaces joined by a veth pair (made here, removed in any
case) stand for the onboard computer and the lower computer. Each side is
started by the project's own commands, ``udv launch S --realtime --no-sim``
and ``udv sim-bridge --realtime``, with discovery configured, not left to
chance: localhost range plus the other host as a static peer
(``--peers``, i.e. ``ROS_STATIC_PEERS``). Shared memory cannot carry the
data between the namespaces (a Fast DDS participant only uses it with a
peer on the same host), so everything crosses the veth link: taking the
link down really cuts the two computers apart. The onboard side runs with
``--respawn``, as a robot that restarts crashed nodes would: its processes
then talk over UDP alone, to each other on this host and to the peer
(``launcher.udp_layout``: ``unicast``), so that layout is what finds the
other computer here.

The test needs root (``ip netns``); it skips, saying so, where namespaces
cannot be made.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from udv_supervisor.launcher import stop_group

HERE = Path(__file__).resolve().parent
pytestmark = pytest.mark.integration

RATE_HZ = 200.0  # a rate this 2-core test machine keeps with both sides on it (README: real time)


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=20)


def _namespaces_unavailable() -> str | None:
    if sys.platform != "linux":
        return "network namespaces are Linux only"
    if os.geteuid() != 0:
        return "needs root to create network namespaces (ip netns add)"
    if shutil.which("ip") is None:
        return "the 'ip' command (iproute2) is not installed"
    return None


class TwoHosts:
    """Namespaces ``a`` (onboard) and ``b`` (lower computer) on a private /24."""

    def __init__(self) -> None:
        tag = f"{os.getpid() % 100000}"
        self.ns = {"a": f"udv2h_a{tag}", "b": f"udv2h_b{tag}"}
        self.dev = {"a": f"udv{tag}a", "b": f"udv{tag}b"}  # at most 15 characters
        octet = 16 + os.getpid() % 200
        self.ip = {"a": f"10.213.{octet}.1", "b": f"10.213.{octet}.2"}

    def create(self) -> None:
        steps = [("ip", "netns", "add", self.ns["a"]), ("ip", "netns", "add", self.ns["b"]),
                 ("ip", "link", "add", self.dev["a"], "type", "veth", "peer", "name", self.dev["b"])]
        for side in "ab":
            steps += [("ip", "link", "set", self.dev[side], "netns", self.ns[side]),
                      ("ip", "-n", self.ns[side], "addr", "add", f"{self.ip[side]}/24", "dev", self.dev[side]),
                      ("ip", "-n", self.ns[side], "link", "set", "lo", "up"),
                      ("ip", "-n", self.ns[side], "link", "set", self.dev[side], "up")]
        for cmd in steps:
            r = _run(*cmd)
            if r.returncode != 0:
                raise RuntimeError(f"{' '.join(cmd)}: {r.stderr.strip()}")

    def link(self, up: bool) -> None:
        r = _run("ip", "-n", self.ns["a"], "link", "set", self.dev["a"], "up" if up else "down")
        assert r.returncode == 0, r.stderr

    def destroy(self) -> None:
        for side in "ab":  # deleting a namespace deletes its end of the veth pair, and so the pair
            _run("ip", "netns", "delete", self.ns[side])

    def popen(self, side: str, args: list[str], log: Path, env: dict[str, str]) -> subprocess.Popen:
        return subprocess.Popen(["ip", "netns", "exec", self.ns[side], *args], stdout=open(log, "w"),
                                stderr=subprocess.STDOUT, env=env, start_new_session=True)


@pytest.fixture
def hosts():
    why = _namespaces_unavailable()
    if why:
        pytest.skip(why)
    h = TwoHosts()
    try:
        h.create()
    except RuntimeError as exc:
        h.destroy()
        pytest.skip(f"cannot create network namespaces here: {exc}")
    try:
        yield h
    finally:
        h.destroy()


def _read(path: Path) -> list[dict]:
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            pass  # a log line of rclpy, not ours
    return rows


def _first(rows: list[dict], since: float, cond) -> dict | None:
    return next((r for r in rows if r["t"] >= since and cond(r)), None)


def test_onboard_and_lower_computer_on_two_hosts_and_the_link_cut(hosts: TwoHosts, tmp_path: Path):
    udv = str(Path(sys.executable).parent / "udv")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    dom = ["--domain-id", os.environ["ROS_DOMAIN_ID"]]
    rate = ["--rate", f"{RATE_HZ:g}"]
    procs: list[subprocess.Popen] = []
    obs_log = tmp_path / "observer.jsonl"
    cut_s = 3.0
    turn_timeout_s = 60.0  # generous: a loaded 2-core machine runs the real-time graph slowly
    try:
        procs.append(hosts.popen("a", [udv, "launch", "steady-turn", "--realtime", "--no-sim", "--no-record",
                                       "--respawn", "--duration", "0", *rate, *dom, "--peers", hosts.ip["b"]],
                                 tmp_path / "onboard.log", env))
        procs.append(hosts.popen("a", [sys.executable, str(HERE / "netns_observer.py"), "600"],
                                 obs_log, dict(env, ROS_STATIC_PEERS=hosts.ip["b"])))
        time.sleep(3.0)  # onboard graph up (its nodes and the observer discover each other)
        procs.append(hosts.popen("b", [udv, "sim-bridge", "--realtime", "--scenario", "steady-turn",
                                       "--duration", "600", *rate, *dom, "--peers", hosts.ip["a"]],
                                 tmp_path / "lower.log", env))
        # Wait for the steady turn under control: Q1 and a moving X slider, seen onboard.
        t0 = time.time()
        rows: list[dict] = []
        while time.time() - t0 < turn_timeout_s:
            time.sleep(0.5)
            rows = _read(obs_log)
            if rows and rows[-1]["mode"] == 1 and rows[-1]["x"] is not None and abs(rows[-1]["x"]) > 0.01:
                break
        before = rows[-1] if rows else None
        assert before is not None and before["mode"] == 1, \
            f"no controlled turn across the link: last observation {before}\n{_logs(tmp_path)}"
        # Both ways: sensors reach the onboard side (counts, Q1), commands reach the lower
        # computer (the slider it simulates has moved under the supervisor's voltage).
        assert before["sensor"] > 50 and before["cmd"] > 50 and abs(before["x"]) > 0.01, before
        t_cut = time.time()
        hosts.link(False)
        time.sleep(cut_s)
        t_up = time.time()
        hosts.link(True)
        t1 = time.time()
        while time.time() - t1 < 40.0 and _first(_read(obs_log), t_up, _recovered) is None:
            time.sleep(0.5)
        # ... and data keeps flowing both ways after it (up to 20 s on a loaded machine).
        t2 = time.time()
        while time.time() - t2 < 20.0:
            rows = _read(obs_log)
            b = _first(rows, t_up, _recovered)
            if b is not None and _first(rows, b["t"] + 0.5, lambda r, b=b: r["cmd"] > b["cmd"]) is not None:
                break
            time.sleep(0.5)
        # The lower computer's operator stops it (SIGINT): its last step says so, and the onboard
        # side reports the planned end, not a fault (README, *Real time and the two computers*).
        t_stop = time.time()
        stop_group(procs[2], grace=40.0)
        t3 = time.time()
        while time.time() - t3 < 10.0 and _first(_read(obs_log), t_stop, _stopped) is None:
            time.sleep(0.5)
        rows = _read(obs_log)
    finally:
        for p in reversed(procs):
            stop_group(p, grace=40.0)
    sup = lambda r: r["diag"].get("udv_supervisor", [0, ""])  # noqa: E731
    # Cut: the onboard side sees its sensors go stale and enters its safe state (ERROR naming the
    # stale topics) while the link is still down, and from then on commands 0 V. (How soon depends
    # on how far the onboard graph lags behind the wall clock: about 0.1-0.3 s on an idle machine,
    # up to 2 s at a load of 15 on 2 cores, so the bound here is the outage itself.)
    safe = _first(rows, t_cut, lambda r: sup(r)[0] == 2 and "stale" in sup(r)[1])
    assert safe is not None and safe["t"] < t_up, \
        f"no safe state while the link was down\n{_around(rows, t_cut)}\n{_logs(tmp_path)}"
    held = [r for r in rows if safe["t"] <= r["t"] < t_up]
    assert held and all(r["u"] == [0.0, 0.0] for r in held), _around(rows, safe["t"])
    print(f"safe state {safe['t'] - t_cut:.2f} s after the cut")
    # Restored: data flows again, the safe state is left by itself, control resumes.
    back = _first(rows, t_up, _recovered)
    assert back is not None, f"no recovery after the link came back\n{_around(rows, t_up)}\n{_logs(tmp_path)}"
    # The supervisor out of its safe state (``_recovered``) is the proof that host b's sensors
    # reach host a again; after it the commands keep coming. (The observer's own count of
    # sensor messages is not used here: its subscription across the link was seen to take
    # longer than 20 s to be matched again under load, while the graph had recovered.)
    later = _first(rows, back["t"] + 0.5, lambda r: r["cmd"] > back["cmd"])
    assert later is not None, f"no commands after the recovery\n{_around(rows, back['t'])}"
    # Stopped: the planned end, reported at OK, and no ERROR from the supervisor after it.
    end = _first(rows, t_stop, _stopped)
    assert end is not None, f"no announced stop seen onboard\n{_around(rows, t_stop)}\n{_logs(tmp_path)}"
    assert all(sup(r)[0] < 2 for r in rows if r["t"] >= t_stop), _around(rows, t_stop)


def _stopped(r: dict) -> bool:
    level, msg = r["diag"].get("udv_supervisor", [2, ""])
    return level == 0 and "lower computer stopped as announced" in msg


def _recovered(r: dict) -> bool:
    """Out of the safe state (OK, or WARN for a late command), in Q1, the slider driven again."""
    level, msg = r["diag"].get("udv_supervisor", [2, ""])
    return level < 2 and "safe state" not in msg and r["mode"] == 1 and r["u"] != [0.0, 0.0]


def _around(rows: list[dict], t: float) -> str:
    return "\n".join(json.dumps(r) for r in rows if t - 0.5 <= r["t"] <= t + 3.0)[:4000]


def _logs(d: Path) -> str:
    out = []
    for f in sorted(d.glob("*.log")):
        out.append(f"--- {f.name}\n" + "\n".join(f.read_text().splitlines()[-15:]))
    return "\n".join(out)[-6000:]
