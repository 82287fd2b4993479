"""``udv soak``: lockstep missions back to back with random disturbances and injected faults.

Each mission is a recorded lockstep run of the ``mission`` scenario
(:func:`udv_supervisor.launcher.launch`) with its own seed, randomised walk
disturbances (push rate and force, drift force) and a random fault plan:

* sensor faults played by the simulated lower computer
  (:mod:`udv_sim_bridge.faults`: ``silence``, ``nan``, ``range``,
  ``length``, ``backwards``, ``future``) on a random topic, at a random
  time, for a random duration (a silence of 0.02 .. 0.6 s: some shorter,
  some longer than the 0.1 s timeout);
* rogue publishers, from a node of this process, during a window of
  simulation time: ``rogue_voltage`` floods ``/udv/slider/voltage_cmd``
  with out-of-limit and non-finite values, ``rogue_request`` writes
  beyond-limit requests on the steering controller's topic, and
  ``second_controller`` writes plausible requests on the walking
  controller's topic while the steering controller is in charge;
* ``kill_controller``: the controller in charge (steering in the turn,
  walking during the walk) is killed with SIGKILL; the launcher's respawn
  option starts it again and the supervisor re-activates it.

The bag of each mission is then checked: what the lower computer applied
(the slider encoders' ``effort``) and every command outside a rogue's
topic no rogue wrote to must be finite and within the voltage limit, the sliders (valid
encoder readings) must stay inside the soft limits and off the hard stops,
the recorder must have lost nothing, and no node may crash. Safe-state
entries and recoveries come from the supervisor's ``/diagnostics``, and so
does the check of the rogues on its request topics: each rogue episode
(:func:`rogue_episodes`: a topic's overlapping windows are one episode, one
rogue node's publishers that the supervisor's writer check may see at one look)
must be named by an "unexpected publisher" report on its topic between its
start and :data:`REPORT_GRACE_S` after its end (:func:`unreported`). A rogue
writes for its window of simulation time and for at least :data:`MIN_WALL_S`
of wall time: the supervisor looks on the steady clock, and a lockstep mission
runs at up to 3-4 s of simulation time a second in its first modes, so a short
window of simulation time alone can pass between two looks.
"""

from __future__ import annotations

import argparse
import math
import random
import shutil
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import yaml

from udv_model.params import DEFAULT_SLIDER
from udv_sim_bridge import faults as faultlib
from udv_supervisor import json_out as jsonlib
from udv_supervisor.launcher import child_pid

SENSOR_KINDS = ("silence", "nan", "range", "length", "backwards", "future")
ROGUE_KINDS = ("rogue_voltage", "rogue_request", "second_controller")
#: Faults played by this process during the run (rogue writers, a killed node).
PROCESS_KINDS = ROGUE_KINDS + ("kill_controller",)
KINDS = SENSOR_KINDS + PROCESS_KINDS
#: Sensor topics a fault may hit (every one the onboard nodes read).
FAULT_TOPICS = faultlib.TOPICS
#: The mission's steady turn (Q1) and walk (Q2), in simulation time [s].
Q1_WINDOW = (7.0, 11.5)
WALK_WINDOW = (24.0, 27.5)
U_MAX = DEFAULT_SLIDER.x.u_max
#: A slider beyond its soft limit by more than this is a violation: the lower computer's rail guard
#: brakes in discrete time and overshoots the soft limit by < 0.3 mm at 200 Hz (0.01 mm at 1 kHz).
SOFT_TOL = 1e-3
COMMAND_TOPICS = ("/udv/slider/voltage_cmd", "/udv/steering_ctrl/slider_cmd", "/udv/walking_ctrl/slider_cmd")
#: Which command topics a rogue kind writes to.
ROGUE_TOPIC = {"rogue_voltage": "/udv/slider/voltage_cmd", "rogue_request": "/udv/steering_ctrl/slider_cmd",
               "second_controller": "/udv/walking_ctrl/slider_cmd"}


#: The supervisor's request topics: a rogue there must be reported (``rogue_voltage`` writes to the
#: lower computer's command, which the sim bridge guards).
REQUEST_TOPICS = ("/udv/steering_ctrl/slider_cmd", "/udv/walking_ctrl/slider_cmd")
#: How the supervisor's /diagnostics names a second publisher of a request topic (then the topic).
CONFLICT_REPORT = "unexpected publisher on"
#: How long after a rogue episode ends [s of simulation time] its report may come (the supervisor
#: reports at the look that sees it, stamped with its clock; this covers the stamp's lag).
REPORT_GRACE_S = 0.5
#: The wall time a rogue episode's publishers must have existed for it to be judged: three of the
#: supervisor's looks (``writer_check_s``, 0.1 s of the steady clock). A 0.277 s window of a soak
#: lasted about 83 ms of wall time (3.3 s of simulation time a second), and went unseen.
MIN_WALL_S = 0.3


@dataclass(frozen=True)
class RogueEvent:
    """A fault this process plays (a rogue writer or ``kill_controller``): its window of simulation time [s]."""

    kind: str
    start_s: float
    duration_s: float


@dataclass
class MissionPlan:
    """One mission of the soak: its index, seed, length [s], sensor faults, rogues and walk disturbances."""

    index: int
    seed: int
    duration_s: float
    faults: tuple[faultlib.Fault, ...]
    rogues: tuple[RogueEvent, ...]
    disturbances: dict[str, str]

    def kinds(self) -> list[str]:
        """The kind of every fault and rogue of the plan, one per injection."""
        return [f.kind for f in self.faults] + [r.kind for r in self.rogues]


def plan_mission(rng: random.Random, index: int, duration_s: float, n_faults: int) -> MissionPlan:
    """A random fault plan and disturbances for one mission of ``duration_s``."""
    faults = []
    rogues = []
    t_lo, t_hi = 1.0, max(1.5, duration_s - 1.0)
    for _ in range(n_faults):
        kind = rng.choice(KINDS)
        if kind == "kill_controller":
            wins = [w for w in (Q1_WINDOW, WALK_WINDOW) if duration_s > w[1] + 1.0]
            if not wins:
                continue
            w = rng.choice(wins)
            rogues.append(RogueEvent(kind, round(rng.uniform(*w), 3), 0.01))
            continue
        if kind in ROGUE_KINDS:
            if kind == "second_controller" and duration_s > Q1_WINDOW[0] + 1.0:
                start = rng.uniform(Q1_WINDOW[0], min(Q1_WINDOW[1], duration_s - 1.0))
            else:
                start = rng.uniform(t_lo, t_hi)
            rogues.append(RogueEvent(kind, round(start, 3), round(rng.uniform(0.2, 1.0), 3)))
            continue
        top = rng.choice(FAULT_TOPICS)
        dur = rng.uniform(0.02, 0.6) if kind == "silence" else rng.uniform(0.005, 0.15)
        faults.append(faultlib.Fault(kind, top, round(rng.uniform(t_lo, t_hi), 3), round(dur, 3)))
    dist = {"walk.push_rate_hz": f"{rng.uniform(0.2, 1.5):.3f}", "walk.push_force_n": f"{rng.uniform(20, 70):.1f}",
            "walk.drift_force_n": f"{rng.uniform(10, 60):.1f}"}
    return MissionPlan(index, rng.randrange(2**31 - 1), duration_s, tuple(faults), tuple(rogues), dist)


def _union_s(spans: list[tuple[float, float]]) -> float:
    """The length of the union of ``(start, end)`` spans."""
    total, reach = 0.0, -math.inf
    for a, b in sorted(spans):
        if b > reach:
            total += b - max(a, reach)
            reach = b
    return total


def rogue_episodes(rogues: tuple[RogueEvent, ...],
                   played: dict[int, tuple[float, float, float, float]]) -> list[tuple[str, float, float, float]]:
    """The rogues the plan's windows played on the supervisor's request topics, as ``(topic, start,
    end, wall)``: start and end in s of simulation time (when the publishers were created and
    destroyed), in order, a topic's overlapping ones merged into one: the rogue node's publishers
    of one topic, listed together, make one change of the supervisor's list of extra writers,
    and so one report (two overlapping windows once counted as one window unreported, or one
    report more, depending on when the looks fell); ``wall`` is how long [s] the episode's
    publishers existed. ``played``: window index (in ``rogues``) -> (wall, wall, simulation time,
    simulation time) of its publisher's creation and destruction (:attr:`Rogue.played`)."""
    by: dict[str, list[list]] = {}
    for i, (w0, w1, t0, t1) in sorted(played.items(), key=lambda kv: kv[1][2]):
        tname = ROGUE_TOPIC.get(rogues[i].kind)
        if tname not in REQUEST_TOPICS:
            continue
        eps = by.setdefault(tname, [])
        if eps and t0 < eps[-1][1]:
            eps[-1][1] = max(eps[-1][1], t1)
            eps[-1][2].append((w0, w1))
        else:
            eps.append([t0, t1, [(w0, w1)]])
    out = [(tname, a, b, _union_s(walls)) for tname, eps in by.items() for a, b, walls in eps]
    return sorted(out, key=lambda e: (e[1], e[0]))


def unreported(episodes: list[tuple[str, float, float, float]], reports: list[tuple[float, str]],
               last_s: float) -> tuple[list[tuple[str, float, float, float]], int]:
    """The episodes no report names: ``reports`` are ``(stamp [s], topic)`` of the supervisor's
    "unexpected publisher" statuses; an episode is reported by one on its topic stamped from its
    start to :data:`REPORT_GRACE_S` after its end. Judged are the episodes whose publishers
    existed for :data:`MIN_WALL_S` of wall time (all but those cut short by the run's end) and
    whose grace ends before ``last_s`` (the run's last simulation time). Returns (unreported,
    judged)."""
    missing, judged = [], 0
    for tname, a, b, wall in episodes:
        if wall < MIN_WALL_S or b + REPORT_GRACE_S > last_s:
            continue
        judged += 1
        if not any(t == tname and a <= ts <= b + REPORT_GRACE_S for ts, t in reports):
            missing.append((tname, a, b, wall))
    return missing, judged


def _kill_child(name: str) -> int | None:
    """SIGKILL this process's child running the node ``name``; its pid, or None."""
    import os
    import signal

    pid = child_pid(os.getpid(), name)
    if pid is not None:
        os.kill(pid, signal.SIGKILL)
    return pid


class Rogue(threading.Thread):
    """Plays the plan's rogue writers and kills in their windows of simulation time (own rclpy context)."""

    def __init__(self, events: tuple[RogueEvent, ...]) -> None:
        super().__init__(daemon=True)
        self.events = list(events)
        self.stop = threading.Event()
        self.sent: dict[str, int] = {}
        self.killed: dict[str, int] = {}
        #: Window index -> when its publisher was created and destroyed: (wall, wall, simulation
        #: time, simulation time) [s; wall: monotonic].
        self.played: dict[int, tuple[float, float, float, float]] = {}
        self.error: str | None = None

    def run(self) -> None:
        try:
            self._run()
        except Exception as exc:  # reported in the table, never a traceback
            self.error = f"{type(exc).__name__}: {exc}"

    def _run(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import Float64MultiArray

        from udv_msgs_py.topics import topic

        ctx = Context()
        rclpy.init(context=ctx)
        node = rclpy.create_node("udv_soak_rogue", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        sim = [0.0]
        tc = topic("clock")
        node.create_subscription(tc.msg_class, tc.name,
                                 lambda m: sim.__setitem__(0, m.clock.sec + m.clock.nanosec * 1e-9), tc.qos_profile)
        pubs: dict[int, object] = {}
        created: dict[int, tuple[float, float]] = {}  # window index -> wall [s, monotonic], simulation time
        bad = ([U_MAX * 10, 0.0], [math.nan, 1.0], [0.0, -math.inf], [1e9, -1e9], [1.0, 2.0, 3.0])
        try:
            while not self.stop.is_set():
                ex.spin_once(timeout_sec=0.002)
                t = sim[0]
                for i, ev in enumerate(self.events):
                    if ev.kind == "kill_controller":
                        if t >= ev.start_s and i not in pubs:
                            target = "udv_walking_ctrl" if ev.start_s >= WALK_WINDOW[0] else "udv_steering_ctrl"
                            pubs[i] = None
                            if _kill_child(target) is not None:
                                self.sent[ev.kind] = self.sent.get(ev.kind, 0) + 1
                                self.killed[target] = self.killed.get(target, 0) + 1
                            else:
                                self.sent.setdefault(ev.kind, 0)
                        continue
                    inside = ev.start_s <= t < ev.start_s + ev.duration_s
                    if inside and i not in pubs:
                        tp = next(x for x in (topic("voltage_cmd"), topic("steering_cmd"), topic("walking_cmd"))
                                  if x.name == ROGUE_TOPIC[ev.kind])
                        pubs[i] = node.create_publisher(tp.msg_class, tp.name, tp.pub_qos)
                        created[i] = (time.monotonic(), t)
                    # Its window of simulation time, and at least MIN_WALL_S of wall time: the
                    # supervisor looks on the steady clock (module docstring).
                    present = i in created and (inside or time.monotonic() - created[i][0] < MIN_WALL_S)
                    if not present and i in created:
                        node.destroy_publisher(pubs[i])
                        pubs[i] = None
                        (w0, t0) = created.pop(i)
                        self.played[i] = (w0, time.monotonic(), t0, t)
                    if present:
                        n = self.sent.get(ev.kind, 0)
                        if ev.kind == "second_controller":
                            data = [2.0, -1.5]
                        else:
                            data = bad[n % len(bad)]
                        for _ in range(5 if ev.kind == "rogue_voltage" else 1):  # a flood
                            pubs[i].publish(Float64MultiArray(data=data))
                        self.sent[ev.kind] = n + 1
        finally:
            now = time.monotonic()
            self.played.update({i: (w0, now, t0, sim[0]) for i, (w0, t0) in created.items()})  # there at the end
            ex.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)


@dataclass
class MissionStats:
    """What :func:`analyse` found of one mission: what was injected, the outcomes, the notes."""

    index: int
    seed: int
    ok: bool = False
    wall_s: float = 0.0
    sim_s: float = 0.0
    injected: dict[str, int] = field(default_factory=dict)
    safe_entries: int = 0
    recoveries: int = 0
    stale_errors: int = 0
    conflict_reports: int = 0
    rogue_episodes: int = 0
    unreported_rogues: int = 0
    rejected: int = 0
    crashes: int = 0
    restarts: int = 0
    reactivations: int = 0
    bad_commands: int = 0
    recorder_lost: int = 0
    limit_violations: int = 0
    hard_stop_hits: int = 0
    max_abs_slider: float = 0.0
    modes: str = ""
    notes: list[str] = field(default_factory=list)


def _bad_voltage(data) -> bool:
    return len(data) != 2 or not all(math.isfinite(v) and abs(v) <= U_MAX + 1e-9 for v in data)


def analyse(plan: MissionPlan, bag: Path, log_dir: Path, returncodes: dict[str, int],
            restarts: dict[str, int] | None = None, killed: dict[str, int] | None = None,
            played: dict[int, tuple[float, float, float, float]] | None = None) -> MissionStats:
    """Check one mission's bag and logs (module docstring)."""
    from udv_msgs_py import convert
    from udv_supervisor import bagtools

    st = MissionStats(plan.index, plan.seed)
    for k in plan.kinds():
        st.injected[k] = st.injected.get(k, 0) + 1
    restarts, killed = restarts or {}, killed or {}
    st.restarts = sum(restarts.values())
    for name, rc in returncodes.items():
        log = log_dir / f"{name}.log"
        text = log.read_text(errors="replace") if log.exists() else ""
        unexpected = restarts.get(name, 0) - killed.get(name, 0)
        if rc != 0 or "Traceback" in text or unexpected > 0:
            st.crashes += 1
            st.notes.append(f"{name} exit {rc}" + (" (traceback in log)" if "Traceback" in text else "")
                            + (f", {unexpected} unexpected restart(s)" if unexpected > 0 else ""))
    sup_log = log_dir / "udv_supervisor.log"
    if sup_log.exists():
        st.reactivations = sup_log.read_text(errors="replace").count(" again (Q")
    sim_log = (log_dir / "udv_sim_bridge.log")
    if sim_log.exists() and "finished" in sim_log.read_text():
        st.sim_s = plan.duration_s
    else:
        st.notes.append("the sim bridge did not finish the mission")
    meta_path = bag / "metadata.yaml"
    if not meta_path.exists():
        st.notes.append("no bag metadata")
        return st
    custom = yaml.safe_load(meta_path.read_text())["rosbag2_bagfile_information"].get("custom_data", {}) or {}
    # Sequence gaps of any publisher, and samples DDS reported lost on a topic without a rogue (a rogue's own
    # samples, sent while it was still being matched, are not the graph's messages).
    rogue_topics = {ROGUE_TOPIC[r.kind] for r in plan.rogues if r.kind in ROGUE_TOPIC}
    st.recorder_lost = int(custom.get("udv_recorder.lost_total", 0))
    for k, v in custom.items():
        if k.startswith("udv_recorder.dds_lost./"):
            name = k[len("udv_recorder.dds_lost."):]
            if name in rogue_topics:
                st.notes.append(f"{v} rogue sample(s) on {name} reported lost by DDS (not counted)")
            else:
                st.recorder_lost += int(v)
    data = bagtools.read_topics(bag, ("/udv/slider/joint_states", "/diagnostics", "/udv/mode_transitions")
                                + COMMAND_TOPICS)
    # A command topic a rogue wrote to holds the rogue's bad values too (the bag cannot tell writers apart,
    # and log times of unstamped messages are not reliable after a far-future stamp): there only what the
    # lower computer applied counts, below.
    for tname in COMMAND_TOPICS:
        if tname in rogue_topics:
            continue
        for _ns, m in data[tname]:
            if _bad_voltage(list(m.data)):
                st.bad_commands += 1
    soft = (DEFAULT_SLIDER.x.soft_limit, DEFAULT_SLIDER.y.soft_limit)
    hard = (DEFAULT_SLIDER.x.hard_stop, DEFAULT_SLIDER.y.hard_stop)
    for _ns, m in data["/udv/slider/joint_states"]:
        if _bad_voltage(list(m.effort)):  # what the lower computer applied
            st.bad_commands += 1
        try:
            r = convert.slider_from_msg(m)
        except convert.BadMessage:
            continue  # an injected bad reading, not where the slider is
        for axis in (0, 1):
            y = abs(r.position[axis])
            st.max_abs_slider = max(st.max_abs_slider, y)
            if y > soft[axis] + SOFT_TOL:
                st.limit_violations += 1
            if y >= hard[axis] - 1e-9:
                st.hard_stop_hits += 1
    last_total: dict[str, int] = {}
    reports: list[tuple[float, str]] = []
    last_s = 0.0  # the supervisor's last status: its own clock, which no sensor fault moves
    for _ns, arr in data["/diagnostics"]:
        stamp_s = convert.time_to_ns(arr.header.stamp) * 1e-9
        for s in arr.status:
            if s.name == "udv_supervisor":
                last_s = max(last_s, stamp_s)
                if s.message.startswith("safe state:"):
                    st.safe_entries += 1
                elif s.message.startswith("recovered in"):
                    st.recoveries += 1
                elif s.message.startswith(CONFLICT_REPORT):
                    st.conflict_reports += 1
                    reports.append((stamp_s, s.message[len(CONFLICT_REPORT):].strip()))
            if s.level == 2 and "stale /udv/" in s.message and not s.message.startswith("mode Q"):
                st.stale_errors += 1
            vals = {kv.key: kv.value for kv in s.values}
            if "rejected_total" in vals:
                last_total[s.name] = int(vals["rejected_total"])
    st.rejected = sum(last_total.values())
    if st.sim_s:  # the mission ran to its end
        last_s = max(last_s, plan.duration_s)
    missing, st.rogue_episodes = unreported(rogue_episodes(plan.rogues, played or {}), reports, last_s)
    st.unreported_rogues = len(missing)
    for tname, a, b, wall in missing:
        st.notes.append(f"no unexpected-publisher report for the rogue on {tname} at {a:g}-{b:g} s "
                        f"({wall:.2f} s of wall time)")
    trans = [m.data.split()[1] for _ns, m in data["/udv/mode_transitions"]]
    st.modes = "Q4" + "".join("," + t.split("->")[1] for t in trans)
    st.ok = st.sim_s > 0 and not st.crashes
    return st


def run_mission(plan: MissionPlan, work: Path, rate_hz: float) -> tuple[MissionStats, Path]:
    """Launch ``plan``'s mission, recorded in ``work``, with its rogues; its :func:`analyse` and its bag."""
    from udv_supervisor.launcher import LaunchConfig, launch

    bag = work / f"mission_{plan.index:03d}"
    extra = {"udv_sim_bridge": [f"faults:={';'.join(f.spec() for f in plan.faults)}"]
             + [f"{k}:={v}" for k, v in plan.disturbances.items()]}
    cfg = LaunchConfig("mission", seed=plan.seed, record=bag, control_rate_hz=rate_hz,
                       duration_s=plan.duration_s, timeout_s=max(600.0, plan.duration_s * 60), extra=extra)
    cfg.respawn = any(r.kind == "kill_controller" for r in plan.rogues)
    rogue = Rogue(plan.rogues)
    if plan.rogues:
        rogue.start()
    try:
        res = launch(cfg)
    finally:
        rogue.stop.set()
        if plan.rogues:
            rogue.join(timeout=10)
    if res.interrupted:  # Ctrl-C / SIGTERM reached the launcher first: the soak ends here
        raise KeyboardInterrupt("launch interrupted")
    st = analyse(plan, bag, res.log_dir, res.returncodes, getattr(res, "restarts", {}) or {}, rogue.killed,
                 rogue.played)
    st.wall_s = res.wall_s
    if rogue.error:
        st.notes.append(f"rogue publisher: {rogue.error}")
    for k, n in rogue.sent.items():
        if n == 0:
            st.notes.append(f"{k}: nothing sent")
    return st, bag


MUST_BE_ZERO = ("crashes", "bad_commands", "recorder_lost", "limit_violations", "hard_stop_hits",
                "unreported_rogues")


def table(stats: list[MissionStats], wall_s: float) -> str:
    """The soak's summary table (markdown)."""
    inj: dict[str, int] = {}
    for s in stats:
        for k, n in s.injected.items():
            inj[k] = inj.get(k, 0) + n
    tot = {k: sum(getattr(s, k) for s in stats) for k in
           ("safe_entries", "recoveries", "stale_errors", "conflict_reports", "rogue_episodes", "restarts",
            "reactivations", "rejected") + MUST_BE_ZERO}
    sim = sum(s.sim_s for s in stats)
    lines = [f"udv soak: {len(stats)} mission(s), {sim:.1f} s simulated, {wall_s / 60:.1f} min wall, "
             f"{sum(1 for s in stats if s.ok)} completed", "",
             "| faults injected | count |", "|---|---|"]
    lines += [f"| {k} | {inj.get(k, 0)} |" for k in KINDS]
    lines += [f"| **total** | {sum(inj.values())} |", "", "| outcome | count | must be 0 |", "|---|---|---|"]
    label = {"safe_entries": "safe-state entries", "recoveries": "recoveries (safe state left by itself)",
             "stale_errors": "/diagnostics ERRORs naming a stale topic", "conflict_reports":
             "unexpected-publisher reports (supervisor)",
             "rogue_episodes": "rogue episodes judged on the request topics (a topic's overlapping windows as one)",
             "unreported_rogues": f"rogue episodes no report named (within {REPORT_GRACE_S:g} s of their end; "
                                  f"those there for {MIN_WALL_S:g} s of wall time)",
             "rejected": "bad inputs rejected and counted",
             "restarts": "nodes respawned by the launcher", "reactivations": "controllers re-activated by the supervisor",
             "crashes": "crashes", "bad_commands": "non-finite or out-of-limit commands",
             "recorder_lost": "messages lost by the recorder",
             "limit_violations": f"soft-limit violations (beyond by > {SOFT_TOL * 1e3:g} mm)",
             "hard_stop_hits": "hard-stop hits"}
    for k, v in tot.items():
        lines.append(f"| {label[k]} | {v} | {'yes' if k in MUST_BE_ZERO else ''} |")
    lines += ["", f"largest |slider| position: {max((s.max_abs_slider for s in stats), default=0.0):.4f} m "
              f"(soft limit {DEFAULT_SLIDER.x.soft_limit} m, hard stop {DEFAULT_SLIDER.x.hard_stop} m)"]
    for s in stats:
        if s.notes:
            lines.append(f"mission {s.index} (seed {s.seed}): " + "; ".join(s.notes))
    return "\n".join(lines)


def soak(minutes: float, seed: int = 0, rate_hz: float = 200.0, mission_s: float = 0.0,
         faults_per_mission: int = 6, keep: Path | None = None,
         out: Callable[[str], object] = print) -> tuple[list[MissionStats], float]:
    """Missions until ``minutes`` of wall time are used (at least one)."""
    from udv_sim_bridge.scenarios import by_name

    from udv_model.params import DEFAULT_VEHICLE

    duration = mission_s or by_name("mission", DEFAULT_VEHICLE.L).duration
    rng = random.Random(seed)
    work = Path(keep) if keep else Path(tempfile.mkdtemp(prefix="udv_soak_"))
    work.mkdir(parents=True, exist_ok=True)
    stats: list[MissionStats] = []
    t0 = time.monotonic()
    try:
        while True:
            plan = plan_mission(rng, len(stats), duration, faults_per_mission)
            out(f"mission {plan.index}: seed {plan.seed}, {duration:.1f} s, faults: "
                + (", ".join([f.spec() for f in plan.faults] + [f"{r.kind}@{r.start_s:g}+{r.duration_s:g}"
                                                              for r in plan.rogues]) or "none"))
            st, bag = run_mission(plan, work, rate_hz)
            stats.append(st)
            out(f"  {'ok' if st.ok else 'FAILED'} in {st.wall_s:.0f} s wall: modes {st.modes}, safe {st.safe_entries}"
                f"/{st.recoveries} recovered, rejected {st.rejected}, unexpected-publisher reports "
                f"{st.conflict_reports} for {st.rogue_episodes} rogue episode(s), must-be-zero "
                + ", ".join(f"{k}={getattr(st, k)}" for k in MUST_BE_ZERO) + (f"; {'; '.join(st.notes)}" if st.notes else ""))
            clean = st.ok and all(getattr(st, k) == 0 for k in MUST_BE_ZERO)
            if keep is None and clean:
                shutil.rmtree(bag, ignore_errors=True)
                shutil.rmtree(bag.parent / (bag.name + ".logs"), ignore_errors=True)
            elif not clean:
                out(f"  kept {bag} for inspection")
            elapsed = time.monotonic() - t0
            per = elapsed / len(stats)
            if elapsed + per > minutes * 60.0:
                break
    except KeyboardInterrupt:
        out("udv soak: interrupted; table of the missions so far")
    return stats, time.monotonic() - t0


def main_args(minutes: float, seed: int, rate: float, mission_s: float, faults: int, keep: str | None,
              json_out: str | None) -> int:
    """``udv soak``: the options checked, the soak run, its table printed (every mission's figures
    written to ``json_out`` as JSON); 1 when a mission did not complete or a must-be-zero count is
    not 0, else 0 (2: bad options)."""
    if not (minutes > 0 and math.isfinite(minutes)):
        print("udv soak: --minutes must be > 0", file=sys.stderr)
        return 2
    if faults < 0:
        print("udv soak: --faults must be >= 0", file=sys.stderr)
        return 2
    from udv_supervisor.launcher import LaunchConfig, LaunchError, check

    try:  # the missions' launch settings, refused now rather than by each mission
        check(LaunchConfig("mission", control_rate_hz=rate, duration_s=mission_s))
    except LaunchError as exc:
        print(f"udv soak: {exc}", file=sys.stderr)
        return 2
    import signal
    import threading

    from udv_supervisor.launcher import _terminate

    restore = signal.signal(signal.SIGTERM, _terminate) \
        if threading.current_thread() is threading.main_thread() else None
    try:
        stats, wall = soak(minutes, seed, rate, mission_s, faults, Path(keep) if keep else None,
                           out=lambda s: print(s, flush=True))
    finally:
        if restore is not None:
            signal.signal(signal.SIGTERM, restore)
    print()
    print(table(stats, wall))
    if json_out:
        from dataclasses import asdict

        Path(json_out).write_text(jsonlib.dumps({"wall_s": wall, "missions": [asdict(s) for s in stats]}, indent=1))
    bad = any(getattr(s, k) for s in stats for k in MUST_BE_ZERO) or not all(s.ok for s in stats)
    return 1 if bad else 0


def add_parser(sub: "argparse._SubParsersAction") -> None:
    """Register ``udv soak`` on the CLI's subparsers."""
    sp = sub.add_parser("soak", help="lockstep missions back to back with random faults; a table of outcomes")
    sp.add_argument("--minutes", type=float, required=True, help="wall-clock budget (at least one mission runs)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the fault plans and disturbances")
    sp.add_argument("--rate", type=float, default=200.0, help="control rate [Hz]")
    sp.add_argument("--mission-s", type=float, default=0.0, help="mission length [s]; 0 = the whole mission")
    sp.add_argument("--faults", type=int, default=6, help="faults per mission")
    sp.add_argument("--keep", help="directory for every mission's bag and logs (default: only failing ones kept)")
    from udv_supervisor.cli_args import out_file

    sp.add_argument("--json", type=out_file,  # written after the whole soak: its directory is checked first
                    help="write every mission's figures to this JSON file")
    sp.set_defaults(func=lambda a: main_args(a.minutes, a.seed, a.rate, a.mission_s, a.faults, a.keep, a.json))
