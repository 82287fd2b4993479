"""Sections 3-5: the node graph beside the middleware's bound, and the recorder.

3. **Lockstep**: the whole ``udv launch mission`` at 1 kHz (through
   :func:`udv_supervisor.launcher.launch`, ``--no-record``; every mode, 29.8 s
   simulated): simulated seconds per wall second from the sim bridge's log
   lines "graph matched" and "finished" (ROS log stamps, wall clock), so
   process start-up and discovery are not counted; and the same per mode,
   between the supervisor's logged transitions (:func:`mode_rates`). The
   bound: steps per second of the bare ping-pong (:mod:`.pingpong`) in the
   same run. (Until session 11 the runs were the first 3 s, park and
   straight driving only: no controller was ever active.)
4. **Real time**: the whole ``udv launch mission --realtime`` at 1 kHz (the
   issue's rate) and at 200 Hz (the launcher's real-time default); a probe node
   in this process subscribes to the slider's sensor message and to the
   arbitrated voltage command, and keeps the time the middleware received each
   (``MessageInfo``'s ``received_timestamp``). Latency = reception of the first
   command after a sensor message minus that message's stamp (the bridge stamps
   at publish, wall clock); a period with no command before the next sensor
   message is an overrun (the lower computer holds the old command); jitter =
   |period - nominal period| of consecutive sensor stamps; and the share of its
   nominal rate the sim bridge's loop held (an rclpy timer skips the periods it
   is late for). The same per mode, between the supervisor's logged
   transitions. The first ``settle_s`` are dropped (the nodes are still
   discovering each other: the bridge does not wait in real time). Beside it:
   the serialized ping-pong paced at the same rate (``ping --period``): its
   round trip and its share of round trips longer than a period, what the
   middleware alone gives at that rate. (Until session 12 the runs were 4 s and
   8 s long, park and straight driving only; the probe timed messages when its
   own executor took them, and beside them was the back-to-back ping-pong.)
5. **Recording**: the recorder (``udv_recorder``, as the launcher starts it)
   alone with the ping-pong blaster publishing the five sensor topics at
   rising rates (to 80k msgs/s; on two cores the blaster stops short of that);
   a rate is sustained when the bag holds every message sent
   (counted with :func:`udv_supervisor.bagtools.topic_counts`-style reading
   through ``udv bag info --json``, independent of the writer's internals).
   Also the recorded lockstep mission (the ``make demo`` configuration), one
   run in each round of section 3 (until session 27 one run after section 4):
   lost messages and the rate it ran at, beside the unrecorded run of the
   same round. Peak memory (``VmHWM``) of every
   process is sampled from ``/proc`` during all runs.

Every lockstep and real-time run also records the machine's CPU steal over the
run (:func:`udv_supervisor.bench.steal_share`): on a shared virtual machine
the host can take a large share of the time the guest wanted to run, and the
figures of such a run are not the software's alone.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from udv_msgs_py.cdr import cdr_stamp_ns
from udv_supervisor.bench import Peer, Row, cpu_times, median_spread, percentile, steal_share
from udv_supervisor.launcher import REALTIME_RATE_HZ, stop_group

#: Targets of issue 6.
LOCKSTEP_SHARE = 0.70
LATENCY_P99_S = 1e-3
OVERRUN_SHARE = 1e-3

_LOG_STAMP = re.compile(r"^\[\w+\] \[(\d+\.\d+)\] \[udv_sim_bridge\]: (.*)$")
_TRANSITION = re.compile(r"^\[\w+\] \[(\d+\.\d+)\] \[udv_supervisor\]: S\d+: Q(\d) -> Q(\d) at t=(\d+\.?\d*) s$")
_FINISHED = re.compile(r"^finished \d+ steps \((\d+\.?\d*) s sim\)")

#: How section 3 groups the modes: what runs on the onboard side in each.
MODE_GROUPS = {"Q1": "Q1 (steering controller)", "Q2": "Q2 (walking controller)",
               "Q3": "Q3/Q4 (no controller)", "Q4": "Q3/Q4 (no controller)"}


class MemorySampler:
    """Peak RSS (``VmHWM``) per child process of this one, by node name."""

    def __init__(self, period: float = 0.2) -> None:
        self.period = period
        self.peak_kib: dict[str, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> MemorySampler:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        me = os.getpid()
        while not self._stop.is_set():
            self.sample(me)
            self._stop.wait(self.period)

    def sample(self, parent: int) -> None:
        """Read the peak RSS of each child process of ``parent`` now, keeping each name's largest [KiB]."""
        for d in Path("/proc").iterdir():
            if not d.name.isdigit():
                continue
            try:
                stat = (d / "stat").read_text()
                ppid = int(stat.rsplit(")", 1)[1].split()[1])
                if ppid != parent:
                    continue
                cmd = (d / "cmdline").read_bytes().split(b"\0")
                status = (d / "status").read_text()
            except (OSError, IndexError, ValueError):
                continue
            name = _process_name(cmd)
            m = re.search(r"^VmHWM:\s+(\d+) kB", status, re.M)
            if m:
                self.peak_kib[name] = max(self.peak_kib.get(name, 0), int(m.group(1)))


def _process_name(cmd: list[bytes]) -> str:
    args = [c.decode(errors="replace") for c in cmd if c]
    for i, a in enumerate(args[:3]):
        base = os.path.basename(a)
        if base == "udv_compose":  # named for its nodes: udv_compose(udv_supervisor+...)
            nodes = args[i + 1:args.index("--ros-args")] if "--ros-args" in args else args[i + 1:]
            if nodes[:1] == ["--hub"]:
                nodes = nodes[2:]
            return f"udv_compose({'+'.join(nodes)})"
        if base.startswith("udv_"):
            return base
    if "-m" in args:
        i = args.index("-m")
        return args[i + 1] if i + 1 < len(args) else "python -m"
    return os.path.basename(args[0]) if args else "?"


def _bridge_times(log: Path) -> tuple[float | None, float | None, float | None]:
    """Wall stamps of the bridge's "graph matched" and "finished" lines, and the sim s it ran."""
    t_start = t_end = sim = None
    for line in log.read_text(errors="replace").splitlines():
        m = _LOG_STAMP.match(line)
        if not m:
            continue
        if m.group(2).startswith("graph matched"):
            t_start = float(m.group(1))
        elif (f := _FINISHED.match(m.group(2))) is not None:
            t_end, sim = float(m.group(1)), float(f.group(1))
    return t_start, t_end, sim


def transitions(supervisor_log: str) -> list[tuple[float, float, str]]:
    """The supervisor's logged transitions: (wall stamp of the line, the time it names, the new
    mode). The time is the step's stamp: sim time in lockstep, wall time in real time."""
    out = []
    for line in supervisor_log.splitlines():
        m = _TRANSITION.match(line)
        if m:
            out.append((float(m.group(1)), float(m.group(4)), f"Q{m.group(3)}"))
    return out


def mode_rates(supervisor_log: str, t_start: float, t_end: float, sim_s: float, first: str = "Q4") -> dict:
    """Sim s and wall s spent in each :data:`MODE_GROUPS` group: the run cut at the supervisor's
    logged transitions (wall stamp of the line, sim time it names), from the bridge's start
    (sim 0, mode ``first``) to its finish (``sim_s``)."""
    cuts = [(t_start, 0.0, first)] + transitions(supervisor_log) + [(t_end, sim_s, "")]
    out: dict[str, dict[str, float]] = {}
    for (w0, s0, mode), (w1, s1, _next) in zip(cuts, cuts[1:]):
        g = out.setdefault(MODE_GROUPS[mode], {"sim_s": 0.0, "wall_s": 0.0})
        g["sim_s"] += s1 - s0
        g["wall_s"] += w1 - w0
    return out


# ---------------------------------------------------------------- ping-pong
def pingpong(steps: int, env: dict[str, str], serialized: bool = False, period: float = 0.0) -> dict:
    """One ping-pong run (``serialized``: bytes both ways; ``period`` > 0: paced, one step per
    ``period`` s); ``{"steps_per_s", "rtt_s": [...], "late", ...}``."""
    py = sys.executable
    flag = ["--serialized"] if serialized else []
    pace = ["--period", repr(period)] if period > 0.0 else []
    echo = subprocess.Popen([py, "-m", "udv_supervisor.bench.pingpong", "echo", *flag], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        out = subprocess.run([py, "-m", "udv_supervisor.bench.pingpong", "ping", "--steps", str(steps), *flag, *pace],
                             env=env, capture_output=True, text=True, timeout=120)
    finally:
        stop_group(echo)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError(f"ping-pong gave no result: {out.stderr[-500:]}")
    d = json.loads(lines[-1])
    if "error" in d:
        raise RuntimeError(f"ping-pong: {d['error']}")
    return d


def lockstep_run(duration: float, record: Path | None = None, compose: bool = False,
                 scenario: str = "mission", single_process: bool = False) -> dict:
    """One ``udv launch SCENARIO`` in lockstep (``duration`` sim s, 0: the whole scenario;
    ``compose``: ``--compose``; ``single_process``: ``--single-process``); sim s per wall s, the
    same per mode group, the machine's CPU steal over the run, and the log dir."""
    from udv_supervisor.launcher import LaunchConfig, launch, process_of, processes

    cfg = LaunchConfig(scenario, record=record, duration_s=duration, timeout_s=600.0, compose=compose,
                       single_process=single_process)
    c0 = cpu_times()
    res = launch(cfg)
    c1 = cpu_times()
    if not res.ok:
        raise RuntimeError(f"lockstep mission failed: {res.returncodes} (logs {res.log_dir})")
    procs = processes(cfg)
    log = res.log_dir / f"{process_of(procs, 'udv_sim_bridge')}.log"
    t0, t1, sim = _bridge_times(log)
    if t0 is None or t1 is None or sim is None or t1 <= t0:
        raise RuntimeError(f"no start/finish lines in {log}")
    sup = (res.log_dir / f"{process_of(procs, 'udv_supervisor')}.log").read_text(errors="replace")
    return {"sim_per_wall": sim / (t1 - t0), "sim_s": sim, "stepping_wall_s": t1 - t0, "launch_wall_s": res.wall_s,
            "modes": mode_rates(sup, t0, t1, sim), "steal": steal_share(c0, c1), "log_dir": str(res.log_dir)}


# ---------------------------------------------------------------- real time
#: The probe's reader history: 10 s at 1 kHz. With the topics' own depth, a probe that fell
#: behind on a loaded machine lost a third of the messages of a run from its history (samples
#: overwritten before it took them), and every lost command counted as an overrun.
PROBE_DEPTH = 10_000


class _Probe:
    """Timestamps the slider sensor message and the arbitrated command, as the middleware
    received them (``MessageInfo``'s ``received_timestamp``, taken by Fast DDS's receive thread
    when the sample arrives, not when this process's executor gets to it: the probe's own
    executor once added a p50 of 9 ms), taken raw from a reader :data:`PROBE_DEPTH` deep."""

    def __init__(self) -> None:
        from copy import copy

        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from udv_msgs_py.topics import topic

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("udv_bench_probe", context=self.ctx)
        self.sensors: list[tuple[int, int]] = []  # (stamp ns, reception ns)
        self.commands: list[int] = []  # reception ns
        for t, cb in ((topic("slider"), self._on_sensor), (topic("voltage_cmd"), self._on_cmd)):
            q = copy(t.qos_profile)
            q.depth = PROBE_DEPTH
            self.node.create_subscription(t.msg_class, t.name, cb, q, raw=True)
        self.slider_class = topic("slider").msg_class
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)

    def _on_sensor(self, data: bytes, info) -> None:
        ns = cdr_stamp_ns(data)
        if ns is None:  # not plain CDR: decode it
            from rclpy.serialization import deserialize_message

            from udv_msgs_py import convert

            ns = convert.time_to_ns(deserialize_message(data, self.slider_class).header.stamp)
        self.sensors.append((ns, info["received_timestamp"]))

    def _on_cmd(self, _data: bytes, info) -> None:
        self.commands.append(info["received_timestamp"])

    def _spin(self) -> None:
        while not self._stop:
            self.ex.spin_once(timeout_sec=0.05)

    def __enter__(self) -> _Probe:
        self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        import rclpy

        self._stop = True
        self.thread.join()
        self.ex.shutdown(timeout_sec=1.0)
        # destroy_node has been seen to block for good inside Publisher.destroy
        # just after a real-time graph stopped, and the benchmark with it. The probe's
        # figures are taken by then: tear it down in a thread, and go on without it after
        # 10 s (the process's exit cleans up what is left).
        def teardown() -> None:
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.ctx)

        t = threading.Thread(target=teardown, daemon=True)
        t.start()
        t.join(10.0)
        if t.is_alive():
            print("udv bench: the real-time probe's node did not shut down within 10 s; going on without "
                  "waiting for it", file=sys.stderr)


def late_reader_run(duration: float = 40.0, rate_hz: float = 200.0) -> dict:
    """A lockstep run (``steady-turn``, no recording) with a reader started before the graph in a
    process of its own and the run's DDS environment, as the launcher starts the live view
    (:mod:`udv_supervisor.bench.late_probe`): :func:`first_sensor_after_start` of it. Such a reader
    is found by the sim bridge at its own next announcement (``launcher.ANNOUNCE_S``; README,
    *Live view*)."""
    from udv_supervisor.launcher import LaunchConfig, launch, process_of, processes, run_env

    cfg = LaunchConfig("steady-turn", record=None, control_rate_hz=rate_hz, duration_s=duration, timeout_s=300.0)
    with tempfile.TemporaryDirectory() as work:
        probe = subprocess.Popen([sys.executable, "-m", "udv_supervisor.bench.late_probe", "--timeout", "120"],
                                 env=run_env(cfg, Path(work)), stdout=subprocess.PIPE, text=True,
                                 start_new_session=True)
        try:
            if probe.stdout.readline().strip() != "ready":
                raise RuntimeError("the late reader did not start")
            res = launch(cfg)
            try:  # it has its first message by now, or will get none: stopped, it says so
                out = probe.communicate(timeout=5.0)[0]
            except subprocess.TimeoutExpired:
                probe.send_signal(signal.SIGINT)
                out = probe.communicate(timeout=10.0)[0]
        finally:
            stop_group(probe)
    line = next((ln for ln in out.splitlines() if ln.startswith("{")), "")
    if not res.ok:
        raise RuntimeError(f"lockstep run failed: {res.returncodes} (logs {res.log_dir})")
    got = json.loads(line) if line else {"stamp_ns": None}
    t0, t1, sim = _bridge_times(res.log_dir / f"{process_of(processes(cfg), 'udv_sim_bridge')}.log")
    if t0 is None or t1 is None or sim is None:
        raise RuntimeError(f"no start/finish lines in the sim bridge's log ({res.log_dir})")
    sensors = [] if got["stamp_ns"] is None else [(got["stamp_ns"], got["received_ns"])]
    return {**first_sensor_after_start(sensors, t0), "stepping_wall_s": t1 - t0, "sim_s": sim,
            "log_dir": str(res.log_dir)}


def first_sensor_after_start(sensors: list[tuple[int, int]], start_s: float) -> dict:
    """From a probe's ``(stamp ns, reception ns)`` and the lockstep start (wall s, the bridge's
    "graph matched" line): how long after the start the first message came, and its sim time."""
    if not sensors:
        return {"first_after_start_s": None, "first_stamp_s": None}
    stamp, rx = sensors[0]
    return {"first_after_start_s": rx * 1e-9 - start_s, "first_stamp_s": stamp * 1e-9}


def _latencies(s: list[tuple[int, int]], cmds: list[int]) -> list[float | None]:
    """Per sensor period ``k`` (message ``k`` to ``k + 1``, as received): the latency of the first
    command received in it, from message ``k``'s stamp, or None (an overrun). ``cmds`` sorted."""
    out: list[float | None] = []
    j = 0
    for k in range(len(s) - 1):
        stamp, arrive = s[k]
        nxt = s[k + 1][1]
        while j < len(cmds) and cmds[j] < arrive:
            j += 1
        out.append((cmds[j] - stamp) * 1e-9 if j < len(cmds) and cmds[j] < nxt else None)
    return out


def _summary(lat: list[float | None]) -> dict:
    ok = [x for x in lat if x is not None]
    n = len(lat)
    return {"periods": n, "latency_p50_s": percentile(ok, 50) if ok else None,
            "latency_p99_s": percentile(ok, 99) if ok else None, "overruns": n - len(ok),
            "overrun_share": (n - len(ok)) / n if n else None}


def realtime_stats(sensors: list[tuple[int, int]], commands: list[int], dt: float,
                   settle_s: float, modes: list[tuple[float, str]] | None = None, first: str = "Q4") -> dict:
    """Latency, overruns and jitter from the probe's timestamps (module docstring), and the
    share of the nominal rate the lower computer's loop held (``rate_share``: periods times
    ``dt`` over the stamps' span; an rclpy timer skips the periods it is late for). With
    ``modes`` (the transitions: step stamp in s, new mode; from mode ``first``), the same
    per :data:`MODE_GROUPS` group, each period in the mode of its first message's stamp."""
    if len(sensors) < 10:
        raise RuntimeError(f"real-time run: only {len(sensors)} sensor messages seen")
    t_first = sensors[0][0]
    s = [x for x in sensors if x[0] - t_first >= settle_s * 1e9]
    if len(s) < 10:
        raise RuntimeError(f"real-time run: only {len(s)} sensor messages after the first {settle_s:g} s "
                           f"({len(sensors)} in all); run it longer")
    lat = _latencies(s, sorted(commands))
    periods = [(s[k + 1][0] - s[k][0]) * 1e-9 for k in range(len(s) - 1)]
    out = _summary(lat)
    out.update({"jitter_p99_s": percentile([abs(p - dt) for p in periods], 99), "period_max_s": max(periods),
                "rate_share": len(periods) * dt / sum(periods) if sum(periods) > 0 else None})
    if modes is not None:
        cuts = [(-math.inf, first)] + sorted(modes)
        groups: dict[str, list[float | None]] = {}
        c = 0
        for k, x in enumerate(lat):
            t = s[k][0] * 1e-9
            while c + 1 < len(cuts) and cuts[c + 1][0] <= t:
                c += 1
            groups.setdefault(MODE_GROUPS[cuts[c][1]], []).append(x)
        out["modes"] = {g: _summary(v) for g, v in groups.items()}
    return out


def realtime_run(duration: float, settle_s: float, compose: bool = False, rate_hz: float = 1000.0,
                 single_process: bool = False) -> dict:
    """One ``udv launch mission --realtime --rate rate_hz`` (``--compose``, ``--single-process``;
    ``duration`` 0: the whole mission) with the probe listening; its figures, per mode group
    too, and the machine's CPU steal over the run."""
    from udv_supervisor.launcher import LaunchConfig, launch, process_of, processes

    cfg = LaunchConfig("mission", realtime=True, record=None, control_rate_hz=rate_hz,
                       duration_s=duration, timeout_s=300.0, compose=compose, single_process=single_process)
    with _Probe() as probe:
        c0 = cpu_times()
        res = launch(cfg)
        c1 = cpu_times()
        time.sleep(0.2)
    if not res.ok:
        raise RuntimeError(f"real-time mission failed: {res.returncodes} (logs {res.log_dir})")
    sup = (res.log_dir / f"{process_of(processes(cfg), 'udv_supervisor')}.log").read_text(errors="replace")
    out = realtime_stats(probe.sensors, probe.commands, 1.0 / rate_hz, settle_s,
                         modes=[(t, q) for _wall, t, q in transitions(sup)])
    out.update({"steal": steal_share(c0, c1), "log_dir": str(res.log_dir)})
    return out


# ---------------------------------------------------------------- recorder
def _bag_counts(bag: Path) -> dict[str, int]:
    out = subprocess.run([str(Path(sys.executable).parent / "udv"), "bag", "info", str(bag), "--json"],
                         capture_output=True, text=True, timeout=120)
    if out.returncode != 0:
        raise RuntimeError(f"udv bag info {bag}: {out.stderr.strip()[-300:]}")
    return {t["topic"]: t["count"] for t in json.loads(out.stdout)["topics"]}


def recorder_trial(rate: float, seconds: float, work: Path, env: dict[str, str]) -> dict:
    """The recorder alone against the blaster at ``rate`` msgs/s."""
    from udv_msgs_py.topics import topic
    from udv_supervisor.launcher import executable

    bag = work / f"rec_{int(rate)}"
    log = work / f"rec_{int(rate)}.log"
    with open(log, "w") as fh:
        rec = subprocess.Popen([executable("udv_recorder"), "--ros-args", "-p", f"output:={bag}",
                                "-p", "use_sim_time:=false"], stdout=fh, stderr=subprocess.STDOUT, env=env,
                               start_new_session=True)
    try:
        t0 = time.monotonic()
        while "recording" not in log.read_text(errors="replace"):
            if rec.poll() is not None or time.monotonic() - t0 > 30:
                raise RuntimeError(f"recorder did not start: {log.read_text()[-500:]}")
            time.sleep(0.05)
        out = subprocess.run([sys.executable, "-m", "udv_supervisor.bench.pingpong", "blast", "--rate", str(rate),
                              "--seconds", str(seconds)], env=env, capture_output=True, text=True, timeout=120)
    finally:
        stop_group(rec, grace=60.0)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if not lines:
        raise RuntimeError(f"blaster gave no result: {out.stderr[-500:]}")
    d = json.loads(lines[-1])
    if "error" in d:
        raise RuntimeError(f"blaster: {d['error']}")
    counts = _bag_counts(bag)
    sent = d["sent"]
    lost = sum(max(0, n - counts.get(topic(k).name, 0)) for k, n in sent.items())
    return {"target_rate": rate, "send_rate": d["rate"], "sent": sum(sent.values()), "lost": lost}


def _realtime_summary(runs: list[dict]) -> tuple[float, float, str]:
    """Median p99 latency, its spread, and a note with the p50, the overruns and the jitter."""
    p99, p99_sp = median_spread([r["latency_p99_s"] for r in runs])
    p50 = median_spread([r["latency_p50_s"] for r in runs])[0]
    ov = median_spread([r["overrun_share"] for r in runs])[0]
    jit = median_spread([r["jitter_p99_s"] for r in runs])[0]
    note = (f"p50 {p50 * 1e3:.2f} ms; overruns {ov:.1%} ({sum(r['overruns'] for r in runs)} of "
            f"{sum(r['periods'] for r in runs)} periods); jitter p99 {jit * 1e3:.2f} ms")
    return p99, p99_sp, note


def blaster_limit(trial: dict) -> str:
    """What bounded the recorder trials that lost nothing: the blaster (it sent below 90 % of
    the last rate asked for, on the cores it shares with the recorder) or the rates tried."""
    if trial["send_rate"] < 0.9 * trial.get("target_rate", trial["send_rate"]):
        return f"the blaster's own limit: {trial['send_rate']:.0f} of {trial['target_rate']:.0f} msgs/s asked for"
    return f"the highest rate tried: {trial['send_rate']:.0f} msgs/s"


def bench_graph(quick: bool = False, repeats: int = 3) -> tuple[list[Row], dict]:
    """Sections 3-5 (rows and raw data)."""
    from udv_supervisor.launcher import LaunchConfig, dds_env, use_run_profile_here

    # The real-time probe (this process's participant, made before each graph) announces as the
    # graph's nodes do; with Fast DDS's 3 s it missed the first 2 s of some runs and not of others.
    use_run_profile_here()
    env = dict(os.environ)
    work = Path(tempfile.mkdtemp(prefix="udv_bench_"))
    raw: dict = {"work_dir": str(work)}
    # Each ping-pong runs in the DDS environment `udv launch` gives the graph it bounds: the
    # same discovery range and Fast DDS profile (writer heartbeat; the short lease in real time).
    pp_env = {}
    for kind, rt in (("lockstep", False), ("realtime", True)):
        (work / kind).mkdir()
        pp_env[kind] = dds_env(LaunchConfig("mission", realtime=rt), env, work / kind, lease=rt)
    lock_s = 1.0 if quick else 0.0  # 0: the whole mission
    # Real time: the whole mission too (until session 12, 4 s and 8 s: park and straight driving
    # only, no controller active). --quick: the probe meets a real-time graph about 2 s into the
    # run (the bridge does not wait for discovery in real time): 2 s runs saw no sensor message.
    rt_s = 4.0 if quick else 0.0
    rt_def_s = 6.0 if quick else 0.0
    settle = 1.0
    pp_steps = 500 if quick else 2000
    # The paced ping-pongs: 3 s at 1 kHz, 5 s at 200 Hz.
    paced = {1000.0: 500 if quick else 3000, REALTIME_RATE_HZ: 200 if quick else 1000}
    reps = 1 if quick else repeats
    with MemorySampler() as mem:
        # Interleaved, so that each lockstep run has a bound measured under
        # the same load (a shared machine's load drifts within minutes).
        # Each under the executor of the graph it bounds: the EventsExecutor, which
        # `udv launch` gives every run without respawn, lockstep and real time.
        pps, pps_ser, locks, locks_c, locks_1, rec_locks, rec_counts = [], [], [], [], [], [], []
        for i in range(reps):
            pps.append(pingpong(pp_steps, {**pp_env["lockstep"], "UDV_EXECUTOR": "events"}))
            pps_ser.append(pingpong(pp_steps, {**pp_env["lockstep"], "UDV_EXECUTOR": "events"}, serialized=True))
            locks.append(lockstep_run(lock_s))
            locks_c.append(lockstep_run(lock_s, compose=True))
            locks_1.append(lockstep_run(lock_s, single_process=True))
            # 5. recorded (the `make demo` configuration), beside the unrecorded run of the same round
            rec_bag = work / f"mission_bag_{i}"
            rec_locks.append(lockstep_run(lock_s, record=rec_bag))
            rec_counts.append(_bag_counts(rec_bag))
        # Each real-time run beside the serialized ping-pong paced at its rate, as a real-time
        # lower computer's timer would pace it: what the middleware alone gives at that rate.
        pps_rt, pps_rt_def, rts, rts_c, rts_1, rts_def, rts_def_c = [], [], [], [], [], [], []
        rt_env = {**pp_env["realtime"], "UDV_EXECUTOR": "events"}
        for _ in range(reps):
            pps_rt.append(pingpong(paced[1000.0], rt_env, serialized=True, period=1e-3))
            rts.append(realtime_run(rt_s, settle))
            rts_c.append(realtime_run(rt_s, settle, compose=True))
            rts_1.append(realtime_run(rt_s, settle, single_process=True))
            pps_rt_def.append(pingpong(paced[REALTIME_RATE_HZ], rt_env, serialized=True,
                                       period=1.0 / REALTIME_RATE_HZ))
            rts_def.append(realtime_run(rt_def_s, settle, rate_hz=REALTIME_RATE_HZ))
            rts_def_c.append(realtime_run(rt_def_s, settle, compose=True, rate_hz=REALTIME_RATE_HZ))
        trials = []
        for rate in ((2000, 8000) if quick else (2000, 5000, 10000, 20000, 40000, 80000)):
            tr = recorder_trial(rate, 1.0 if quick else 2.0, work, env)
            trials.append(tr)
            if tr["lost"]:
                break
    m = dict(pingpong=pps, pingpong_serialized=pps_ser, pingpong_realtime=pps_rt,
             pingpong_realtime_default_rate=pps_rt_def, lockstep=locks, lockstep_composed=locks_c,
             lockstep_single=locks_1, realtime=rts, realtime_composed=rts_c, realtime_single=rts_1,
             realtime_default_rate=rts_def,
             realtime_default_rate_composed=rts_def_c, recorded_lockstep=rec_locks, recorded_counts=rec_counts,
             recorder_trials=trials, peak_rss_kib=mem.peak_kib)
    for k, v in m.items():  # the round trips of every ping-pong step stay out of results.json
        raw[k] = [{f: x for f, x in p.items() if f != "rtt_s"} for p in v] if k.startswith("pingpong") else v
    return graph_rows(m), raw


def _per_mode(runs: list[dict], bounds: list[dict]) -> str | None:
    """Each mode group's sim s per wall s (median over the runs) and its share of the bound."""
    parts = []
    for g in dict.fromkeys(MODE_GROUPS.values()):
        rates = [(r["modes"][g]["sim_s"] / r["modes"][g]["wall_s"], p["steps_per_s"] / 1000.0)
                 for r, p in zip(runs, bounds) if g in r.get("modes", {}) and r["modes"][g]["wall_s"] > 0]
        if rates:
            v = median_spread([x for x, _b in rates])[0]
            share = median_spread([x / b for x, b in rates])[0]
            parts.append(f"{g} {v:.3f} ({share:.2f} of the bound)")
    return "per mode: " + "; ".join(parts) if parts else None


def _hz(rate: float) -> str:
    return f"{rate / 1000.0:g} kHz" if rate >= 1000.0 else f"{rate:g} Hz"


def _paced_peers(paced: list[dict], rate: float) -> tuple[Peer, Peer, Peer]:
    """The paced ping-pong's round trip p50 and p99 (over all its runs' steps) and its share of
    round trips longer than a period (median over the runs)."""
    rtt = [x for p in paced for x in p["rtt_s"]]
    late = median_spread([p["late"] / len(p["rtt_s"]) for p in paced])
    what = f"bare ping-pong paced at {_hz(rate)} (serialized, nothing else running)"
    return (Peer(f"{what}: round trip p50", percentile(rtt, 50), "s"),
            Peer(f"{what}: round trip p99", percentile(rtt, 99), "s"),
            Peer(f"{what}: round trips longer than a period", late[0], "share", late[1]))


def _modes_note(runs: list[dict]) -> str | None:
    """Each mode group's latency p99 and overrun share (medians over the runs)."""
    parts = []
    for g in dict.fromkeys(MODE_GROUPS.values()):
        per = [r["modes"][g] for r in runs if g in r.get("modes", {}) and r["modes"][g]["periods"]]
        if per:
            p99 = [x["latency_p99_s"] for x in per if x["latency_p99_s"] is not None]
            ov = median_spread([x["overrun_share"] for x in per])[0]
            lat = f"p99 {median_spread(p99)[0] * 1e3:.2f} ms, " if p99 else ""
            parts.append(f"{g} {lat}overruns {ov:.1%}")
    return "per mode: " + "; ".join(parts) if parts else None


def _steal_note(runs: list[dict]) -> str:
    st = [r["steal"] for r in runs if r.get("steal") is not None]
    return f"CPU steal during the runs {median_spread(st)[0]:.0%} (median)" if st else "CPU steal not known"


def _overrun_row(title: str, runs: list[dict], late: Peer, judged: bool) -> Row:
    """The periods without a command (median share over ``runs``, the sum in the note), beside
    the paced ping-pong's late round trips; judged against :data:`OVERRUN_SHARE` if ``judged``."""
    ov, ov_sp = median_spread([x["overrun_share"] for x in runs])
    return Row(4, f"{title}: overruns (periods without a command)", ov, "share", ov_sp, [late],
               target=f"< {OVERRUN_SHARE:.1%}" if judged else "", met=ov < OVERRUN_SHARE if judged else None,
               note=f"{sum(x['overruns'] for x in runs)} of {sum(x['periods'] for x in runs)} periods")


def _realtime_rows(rate: float, runs: list[dict], runs_c: list[dict], paced: list[dict],
                   runs_1: list[dict] | None = None) -> list[Row]:
    """Section 4's rows at one control rate: the separate processes in full, the composed
    ones (and ``runs_1``, in one process) in a row each with notes; the paced ping-pong beside each."""
    pp50, pp99, pplate = _paced_peers(paced, rate)
    r = f"real time {_hz(rate)}" + (" (the --realtime default)" if rate == REALTIME_RATE_HZ else "")
    nominal = f"{1e3 / rate:g} ms"
    p50, p50_sp = median_spread([x["latency_p50_s"] for x in runs])
    p99, p99_sp = median_spread([x["latency_p99_s"] for x in runs])
    jit, jit_sp = median_spread([x["jitter_p99_s"] for x in runs])
    held, held_sp = median_spread([x["rate_share"] for x in runs])
    target = rate == 1000.0
    rows = [
        Row(4, f"{r}: sensor-to-command latency p50", p50, "s", p50_sp, [pp50], note=_steal_note(runs)),
        Row(4, f"{r}: sensor-to-command latency p99", p99, "s", p99_sp, [pp99],
            target=f"< {LATENCY_P99_S * 1e3:g} ms" if target else "", met=p99 < LATENCY_P99_S if target else None,
            note=_modes_note(runs)),
        _overrun_row(r, runs, pplate, target),
        Row(4, f"{r}: loop-period jitter p99 (|period - {nominal}|)", jit, "s", jit_sp),
        Row(4, f"{r}: the sim bridge's loop, share of its nominal rate held", held, "share", held_sp)]
    for flag, more in (("--compose", runs_c), ("--single-process", runs_1 or [])):
        if not more:
            continue
        c99, c99_sp, cnote = _realtime_summary(more)
        held_c = median_spread([x["rate_share"] for x in more])[0]
        rows.append(Row(4, f"{r}, {flag}: sensor-to-command latency p99", c99, "s", c99_sp, [pp99],
                        target=f"< {LATENCY_P99_S * 1e3:g} ms" if target else "",
                        met=c99 < LATENCY_P99_S if target else None,
                        note=f"{cnote}; rate held {held_c:.1%}; {_modes_note(more) or 'no mode figures'}"))
        if target:  # the overrun target is judged for every layout, as the p99 is
            rows.append(_overrun_row(f"{r}, {flag}", more, pplate, True))
    return rows


def graph_rows(m: dict) -> list[Row]:
    """Sections 3-5's rows from the measurements ``m`` (``bench_graph``'s keys)."""
    pps, pps_ser = m["pingpong"], m["pingpong_serialized"]
    locks, locks_c = m["lockstep"], m["lockstep_composed"]
    rts, rts_c, rts_def, rts_def_c = (m["realtime"], m["realtime_composed"], m["realtime_default_rate"],
                                      m["realtime_default_rate_composed"])
    rec_locks, rec_counts, trials = m["recorded_lockstep"], m["recorded_counts"], m["recorder_trials"]
    rows: list[Row] = []
    # 3. lockstep: two bounds, typed messages and serialized ones; the target is judged on the
    # tighter (serialized: what the middleware allows without rclpy's message conversion).
    def share_of(runs: list[dict], bounds: list[dict]) -> float:
        return median_spread([r["sim_per_wall"] / (p["steps_per_s"] / 1000.0) for r, p in zip(runs, bounds)])[0]

    bound, bound_sp = median_spread([p["steps_per_s"] / 1000.0 for p in pps])
    bound_ser, bound_ser_sp = median_spread([p["steps_per_s"] / 1000.0 for p in pps_ser])
    how = "ratio = share of the bound, median over the interleaved pairs"
    sim_s = median_spread([x.get("sim_s", 0.0) for x in locks])[0]
    layouts = [(f"lockstep mission at 1 kHz ({sim_s:g} s sim, no recording): sim s per wall s", locks),
               ("the same, --compose (onboard nodes in one process, driver and sim bridge in another)", locks_c)]
    if m.get("lockstep_single"):
        layouts.append(("the same, --single-process (every node but the recorder in one process: no step "
                        "crosses a process boundary; not the two-computer split)", m["lockstep_single"]))
    for title, runs in layouts:
        r, r_sp = median_spread([x["sim_per_wall"] for x in runs])
        tight = share_of(runs, pps_ser)
        rows.append(Row(3, title, r, "x", r_sp, [
            Peer("bare rclpy ping-pong, 2 processes, same messages, QoS and executor, serialized (bytes published "
                 "and taken raw, as the nodes do; steps/s / 1000)", bound_ser, "x", bound_ser_sp, tight, how),
            Peer("the same ping-pong with typed messages (rclpy converts each one)", bound, "x", bound_sp,
                 share_of(runs, pps), how)],
            target=f">= {LOCKSTEP_SHARE:.0%} of the serialized bound", met=tight >= LOCKSTEP_SHARE,
            note="; ".join(x for x in (_per_mode(runs, pps_ser), _steal_note(runs)) if x)))
    # 4. real time, each rate beside the serialized ping-pong paced at it
    for rate, runs, runs_c, paced, runs_1 in (
            (1000.0, rts, rts_c, m["pingpong_realtime"], m.get("realtime_single")),
            (REALTIME_RATE_HZ, rts_def, rts_def_c, m["pingpong_realtime_default_rate"], None)):
        rows += _realtime_rows(rate, runs, runs_c, paced, runs_1)
    # 5. recording
    ok = [t for t in trials if not t["lost"]]
    best = max((t["send_rate"] for t in ok), default=0.0)
    failed = next((t for t in trials if t["lost"]), None)
    note = (f"first loss at {failed['send_rate']:.0f} msgs/s ({failed['lost']} of {failed['sent']} lost)" if failed
            else f"no loss at any rate tried ({blaster_limit(trials[-1])})")
    rows.append(Row(5, "recorder alone: messages/s sustained without loss (5 sensor topics)", best, "msg/s", None,
                    note=note))
    from udv_sim_bridge.node import SENSOR_KEYS
    from udv_msgs_py.topics import topic

    rates, missing, totals = [], [], []
    for run, counts in zip(rec_locks, rec_counts):
        steps = int(round(run.get("sim_s", 0.0) * 1000))
        missing.append((sum(max(0, steps - counts.get(topic(k).name, 0)) for k in SENSOR_KEYS),
                        steps * len(SENSOR_KEYS)))
        totals.append(sum(counts.values()))
        rates.append(totals[-1] / run["stepping_wall_s"])
    rate, rate_sp = median_spread(rates)
    rec_spw = [r["sim_per_wall"] for r in rec_locks]
    share = median_spread([r["sim_per_wall"] / u["sim_per_wall"] for r, u in zip(rec_locks, locks)])[0]
    rows.append(Row(5, "recorded lockstep mission: messages/s recorded", rate, "msg/s", rate_sp,
                    [Peer("same mission without recording, the same rounds (sim s per wall s)",
                          median_spread([r["sim_per_wall"] for r in locks])[0], "x")],
                    note=f"{int(statistics.median(totals))} messages (median of {len(totals)} runs); sensor messages "
                         f"missing from the bags: {sum(a for a, _ in missing)} of {sum(n for _, n in missing)}; "
                         f"sim s per wall s with recording {median_spread(rec_spw)[0]:.3f} "
                         f"(runs {', '.join(f'{v:.3f}' for v in rec_spw)}), {share:.2f} of the unrecorded run "
                         f"of the same round (median)"))
    peak = m["peak_rss_kib"]
    for name in sorted(peak):
        if name.startswith("udv_") and " " not in name and "." not in name:
            rows.append(Row(5, f"peak memory (VmHWM) {name}", peak[name] / 1024.0, "MiB"))
    bare = peak.get("udv_supervisor.bench.pingpong")
    if bare is not None:
        rows.append(Row(5, "peak memory (VmHWM) of a bare rclpy process (the ping-pong, for scale)",
                        bare / 1024.0, "MiB"))
    return rows
