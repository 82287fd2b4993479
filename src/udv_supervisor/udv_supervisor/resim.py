"""``udv resim``: re-run a controller on a recorded run, compare its outputs.

Approach (the real node, in lockstep, on bag time). The controller runs as
its own process, the same console script ``udv launch`` starts, with
``use_sim_time`` and the given parameter file, on a private DDS domain
(``--domain-id``, default a free-looking one chosen by process id, with
localhost discovery; ``sensor.grace_s`` raised, see ``RESIM_OVERRIDES``; resim refuses to run when it finds any other node or
publisher there, so it never feeds sensor data to a live graph). This
process then plays the supervisor's part, step by step:

1. Steps: the recorded input messages (the node's stamped sensor topics:
   steering: IMU, wheels, steering angle, slider, drive status; walking:
   load cells, slider, gait clock) grouped by header stamp; a step whose
   inputs are not all in the bag is skipped (counted).
2. When the controller is on: the recorded mode topic says so. The
   supervisor activates a controller *after* the step on which it entered
   the controller's mode and deactivates it *after* the step on which it
   left, so the controller answers the steps ``(t_on, t_off]``. ``t`` comes
   from ``/udv/mode_transitions`` (matched to the nearest step), or from
   ``/udv/mode``'s log time when that topic is missing. Recorded outputs
   are placed on steps by the steering state's ``t`` (and the activity is
   checked against them); the walking node's command and state carry no
   step time, so the k-th recorded one answers the k-th active step (its
   ZMPs are stamped and placed by stamp); a count that disagrees, or a gap
   in the recorded steps, is reported.
3. For each step: lifecycle transition if the activity changes (waiting
   for its answer), ``/clock`` = the step stamp, then, while active, the
   step's recorded sensor messages (the raw CDR bytes of the bag), then a
   wait for the step's outputs (one message per output topic; the
   walking node's ZMPs, published only on some steps, are collected by
   stamp). Steps while
   inactive get only ``/clock``: the node would ignore their sensors, and
   not sending them leaves no message in flight across an activation, which
   is what makes the run deterministic.

The controller's code sees the same doubles in the same order as on the
recorded run, so with unchanged parameters its outputs are bit-identical:
the float bound of the comparison is 0 (the report says "identical").
Open loop: the plant is not re-simulated, so with changed parameters the
difference is that of the controller's response to the recorded motion.

Output bag (``--out``, default ``DIR_resim_NODE``, numbered if taken): every
topic of the recorded bag copied verbatim, except the controller's output
topics, which hold the new outputs at their step stamps. It is a complete
bag for ``udv bag info``, ``udv replay`` and another ``udv resim``.
The recorded bag is only read.
"""

from __future__ import annotations

import argparse
import bisect
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from udv_msgs_py.cdr import cdr_stamp_ns
from udv_supervisor import json_out
from udv_supervisor.mcap_bag import BagError  # bagtools re-exports it; this spares its imports (scipy)
from udv_supervisor.replay import BagSource


# -- what a controller node is -------------------------------------------------

@dataclass(frozen=True)
class NodeSpec:
    """How resim drives one controller node."""

    key: str  # --node value
    executable: str  # console script
    node_name: str  # ROS node name: parameter-file section, lifecycle services
    controller: str  # automaton.controller_for() name of the modes it runs in
    inputs: tuple[str, ...]  # contract keys of the stamped per-step inputs
    outputs: tuple[str, ...]  # contract keys published exactly once per active step
    step_time_output: str | None  # output key whose data[0] is the step time [s]; None: pair by order
    stamped_outputs: tuple[str, ...] = ()  # at most once per active step, header stamp = the step


NODES: dict[str, NodeSpec] = {
    "steering": NodeSpec("steering", "udv_steering_ctrl", "udv_steering_ctrl", "steering",
                         ("imu", "wheels", "steering", "slider", "drive_status"),
                         ("steering_cmd", "steering_state"), "steering_state"),
    "walking": NodeSpec("walking", "udv_walking_ctrl", "udv_walking_ctrl", "walking",
                        ("load_cells", "slider", "gait_clock"), ("walking_cmd", "walking_state"), None,
                        ("zmp_desired", "zmp_measured")),
}


def topic_name(key: str) -> str:
    """The topic name of contract key ``key``."""
    from udv_msgs_py.topics import topic

    return topic(key).name


# -- the plan, from the bag (pure: rosbags only) -------------------------------

def _transition(text: str):
    """A recorded transition (``convert.transition_from_text``), None for other text."""
    from udv_msgs_py import convert

    try:
        return convert.transition_from_text(text)
    except convert.BadMessage:
        return None


@dataclass
class Plan:
    """Everything resim needs from the recorded bag."""

    steps: list[int]  # stamps [ns] of complete sensor steps, increasing
    inputs: list[list[tuple[str, bytes]]]  # per step: (topic, raw) in bag order
    active: list[bool]  # per step: the controller answers it
    recorded: dict[str, dict[int, list[float]]]  # output topic -> step stamp -> values
    labels: dict[str, list[str]]  # output topic -> value labels
    control_rate_hz: float
    incomplete_steps: int = 0
    unmatched_recorded: dict[str, int] = field(default_factory=dict)  # outputs of steps not in the bag
    activity_mismatch: list[int] = field(default_factory=list)  # steps answered here xor there
    recorded_answers: int = 0  # steps the recorded controller answered
    warnings: list[str] = field(default_factory=list)


def _decode(store, raw: bytes, msgtype: str):
    return store.deserialize_cdr(raw, msgtype)


def nearest_step(steps: list[int], ns: int, tol_ns: int) -> int | None:
    """Index of the step stamp nearest ``ns`` if within ``tol_ns``."""
    i = bisect.bisect_left(steps, ns)
    best = None
    for j in (i - 1, i):
        if 0 <= j < len(steps) and (best is None or abs(steps[j] - ns) < abs(steps[best] - ns)):
            best = j
    if best is None or abs(steps[best] - ns) > tol_ns:
        return None
    return best


def activity(steps: list[int], initial_mode: int, transitions: list[tuple[int, int]], controller: str) -> list[bool]:
    """Per step: is ``controller`` in charge? ``transitions``: (step stamp, new mode).

    The supervisor expects a step's command from the controller of the mode
    in force *before* that step's decision: steps ``(t_on, t_off]``.
    """
    from udv_supervisor.automaton import controller_for

    trs = sorted(transitions)
    out = []
    k = 0
    mode = initial_mode
    for s in steps:
        while k < len(trs) and trs[k][0] < s:
            mode = trs[k][1]
            k += 1
        out.append(controller_for(mode) == controller)
    return out


def make_plan(src: BagSource, spec: NodeSpec) -> Plan:
    """Read the steps, the mode timeline and the recorded outputs."""
    from rosbags.typesys import Stores, get_typestore

    from udv_msgs_py.topics import topic

    store = get_typestore(Stores.ROS2_JAZZY)
    in_topics = {topic(k).name for k in spec.inputs}
    out_topics = [topic(k).name for k in spec.outputs]
    stamped_topics = [topic(k).name for k in spec.stamped_outputs]
    mode_t, tr_t = topic("mode").name, topic("transitions").name
    have = set(src.topics())
    missing = sorted(in_topics - have)
    if missing:
        raise BagError(f"{src.path}: no {', '.join(missing)} in the bag: nothing to feed the {spec.key} controller")
    if mode_t not in have and tr_t not in have:
        raise BagError(f"{src.path}: neither {mode_t} nor {tr_t} in the bag: cannot tell when the controller ran")
    by_stamp: dict[int, list[tuple[str, bytes]]] = {}
    modes: list[tuple[int, int]] = []
    trans: list[tuple[float, int]] = []
    rec_raw: dict[str, list[tuple[int, object]]] = {t: [] for t in out_topics + stamped_topics}
    diag_t = topic("diagnostics").name
    diag_reports: list[tuple[str, dict[str, str]]] = []  # the node's, for bagtools.retunes
    for conn, ns, raw in src.messages(in_topics | {mode_t, tr_t, diag_t} | set(rec_raw)):
        if conn.topic == diag_t:
            for st in _decode(store, raw, conn.msgtype).status:
                if st.name == spec.node_name:
                    diag_reports.append((st.name, {kv.key: kv.value for kv in st.values}))
        elif conn.topic in in_topics:
            h = _decode(store, raw, conn.msgtype).header.stamp
            by_stamp.setdefault(int(h.sec) * 1_000_000_000 + int(h.nanosec), []).append((conn.topic, raw))
        elif conn.topic == mode_t:
            modes.append((ns, int(_decode(store, raw, conn.msgtype).data)))
        elif conn.topic == tr_t:
            rec = _transition(_decode(store, raw, conn.msgtype).data)
            if rec is not None:
                trans.append((rec.t, rec.target))
        else:
            rec_raw[conn.topic].append((ns, _decode(store, raw, conn.msgtype)))
    complete = sorted(s for s, parts in by_stamp.items() if {t for t, _ in parts} == in_topics)
    if len(complete) < 2:
        raise BagError(f"{src.path}: fewer than two complete sensor steps ({', '.join(sorted(in_topics))})")
    periods = sorted(b - a for a, b in zip(complete, complete[1:]))
    period = periods[len(periods) // 2]
    rate = round(1e9 / period, 6)
    half = period // 2
    if trans:
        tr_steps = []
        for t, dst in trans:
            i = nearest_step(complete, int(round(t * 1e9)), half)
            if i is not None:
                tr_steps.append((complete[i], dst))
    else:  # the mode's log time is the supervisor's clock at the step
        tr_steps = []
        for (ns, m), (_ns0, m0) in zip(modes[1:], modes[:-1]):
            if m != m0:
                i = bisect.bisect_right(complete, ns) - 1
                tr_steps.append((complete[max(i, 0)], m))
    initial = modes[0][1] if modes else _initial_from(src, store, tr_t)
    act = activity(complete, initial, tr_steps, spec.controller)
    # Recorded outputs by step. The once-per-step outputs were published
    # together, one each per step: the step-time output's t places them, or,
    # without one, their order does (the k-th answers the k-th active step).
    recorded: dict[str, dict[int, list[float]]] = {t: {} for t in rec_raw}
    labels: dict[str, list[str]] = {}
    if spec.step_time_output is not None:
        stamps_in_order: list[int | None] = []
        for _ns, msg in rec_raw[topic(spec.step_time_output).name]:
            i = nearest_step(complete, int(round(float(msg.data[0]) * 1e9)), half)
            stamps_in_order.append(complete[i] if i is not None else None)
    else:
        stamps_in_order = [s for s, a in zip(complete, act) if a]
    unmatched = {}
    for t in out_topics:
        n_un = 0
        for k, (_ns, msg) in enumerate(rec_raw[t]):
            if t not in labels and msg.layout.dim:
                labels[t] = msg.layout.dim[0].label.split(",")
            s = stamps_in_order[k] if k < len(stamps_in_order) else None
            if s is None:
                n_un += 1
            else:
                recorded[t][s] = [float(v) for v in msg.data]
        unmatched[t] = n_un
    complete_set = set(complete)
    for t in stamped_topics:
        n_un = 0
        for _ns, msg in rec_raw[t]:
            st = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
            if st in complete_set:
                recorded[t][st] = stamped_values(msg)
            else:
                n_un += 1
        unmatched[t] = n_un
        labels[t] = ["x", "y", "z"]
    n_rec = len(rec_raw[out_topics[0]])
    if spec.step_time_output is not None:
        answered = set(recorded[topic(spec.step_time_output).name])
        mismatch = [s for s, a in zip(complete, act) if a != (s in answered)]
    warnings = []
    if spec.step_time_output is None:  # paired by order: counts and gaps can disagree
        mismatch = []
        n_act = sum(act)
        if n_rec != n_act:
            warnings.append(f"the recorded controller answered {n_rec} steps, the mode timeline gives {n_act} "
                            f"with complete sensor data in the bag; the first {min(n_rec, n_act)} are paired in order")
        holes = [a for (a, b), x in zip(zip(complete, complete[1:]), act[1:]) if x and b - a > 1.5 * period]
        if holes:
            warnings.append(f"{len(holes)} gap(s) in the bag's sensor steps while the controller ran (first after "
                            f"t={holes[0] * 1e-9:.6f} s): recorded outputs after it may be paired with the wrong step")
    elif mismatch:
        warnings.append(f"on {len(mismatch)} step(s) the mode timeline and the recorded outputs disagree on "
                        f"whether the controller ran (first t={mismatch[0] * 1e-9:.6f} s)")
    from udv_supervisor.bagtools import retunes

    retuned = retunes(diag_reports).get(spec.node_name)
    if retuned:
        latest = "; ".join(f"{k} = {v}" for k, v in retuned["latest"].items())
        warnings.append(f"the recorded {spec.node_name} was retuned while it ran ({retuned['count']} time(s); "
                        f"latest: {latest}; every change is in its log): resim runs the parameters given "
                        f"throughout, so its outputs differ from the first change on")
    return Plan(complete, [by_stamp[s] for s in complete], act, recorded, labels, rate,
                incomplete_steps=len(by_stamp) - len(complete), unmatched_recorded=unmatched,
                activity_mismatch=mismatch, recorded_answers=n_rec, warnings=warnings)


def stamped_values(msg: Any) -> list[float]:
    """The compared values of a stamped output (PointStamped: x, y, z)."""
    p = msg.point
    return [float(p.x), float(p.y), float(p.z)]


def _initial_from(src: BagSource, store, tr_t: str) -> int:
    for conn, _ns, raw in src.messages({tr_t}):
        rec = _transition(_decode(store, raw, conn.msgtype).data)
        if rec is not None:
            return rec.source
    return 4  # the automaton's Init


# -- comparison (pure) ---------------------------------------------------------

@dataclass
class TopicDiff:
    """How one output topic's resim values differ from the recorded ones (:func:`compare`)."""

    topic: str
    compared: int  # steps present in both
    only_recorded: int
    only_resim: int
    max_abs: float
    rms: float
    per_field: dict[str, tuple[float, float]]  # label -> (max_abs, rms)

    @property
    def identical(self) -> bool:
        """Some steps compared, every value equal, and no step on one side only."""
        return self.compared > 0 and self.max_abs == 0.0 and not self.only_recorded and not self.only_resim


def _d(a: float, b: float) -> float:
    if math.isnan(a) and math.isnan(b):
        return 0.0
    if a == b:  # also equal infinities
        return 0.0
    d = abs(a - b)
    return d if math.isfinite(d) else math.inf


def compare(name: str, recorded: dict[int, list[float]], resim: dict[int, list[float]],
            labels: list[str] | None = None) -> TopicDiff:
    """Max and RMS of |resim - recorded| over every value of the common steps."""
    common = sorted(set(recorded) & set(resim))
    n_fields = max([len(recorded[s]) for s in common] + [len(resim[s]) for s in common] + [0])
    labels = list(labels or [])
    labels += [f"[{i}]" for i in range(len(labels), n_fields)]
    sq = [0.0] * n_fields
    mx = [0.0] * n_fields
    cnt = [0] * n_fields
    for s in common:
        a, b = recorded[s], resim[s]
        for i in range(n_fields):
            d = _d(a[i], b[i]) if i < len(a) and i < len(b) else math.inf
            mx[i] = max(mx[i], d)
            sq[i] += d * d
            cnt[i] += 1
    per = {labels[i]: (mx[i], math.sqrt(sq[i] / cnt[i]) if cnt[i] else 0.0) for i in range(n_fields)}
    tot = sum(cnt)
    return TopicDiff(name, len(common), len(set(recorded) - set(resim)), len(set(resim) - set(recorded)),
                     max(mx, default=0.0), math.sqrt(sum(sq) / tot) if tot else 0.0, per)


# -- the lockstep run ----------------------------------------------------------

class ResimError(RuntimeError):
    """The controller process did not behave (start-up, an unanswered step)."""


def default_domain() -> int:
    """A domain away from the usual 0 and the tests' 1..100, by process id."""
    return 120 + os.getpid() % 100


#: Node parameters resim sets unless the parameter file does. Every step is
#: sent whole, so no part is ever missing: the steady-clock grace after
#: which a node completes a step without a silent topic (0.25 s) would only
#: make a stalled machine change the result.
RESIM_OVERRIDES = {"sensor.grace_s": 60.0}


def node_args(spec: NodeSpec, params_file: Path | None, rate_hz: float, file_values: dict) -> list[str]:
    """The controller process's command line: sim time, the parameter file, and the control rate
    and :data:`RESIM_OVERRIDES` where the file (``file_values``) does not set them."""
    from udv_supervisor.launcher import executable

    args = [executable(spec.executable), "--ros-args"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    args += ["-p", "use_sim_time:=true"]
    if "control_rate_hz" not in file_values:
        args += ["-p", f"control_rate_hz:={rate_hz!r}"]
    for k, v in RESIM_OVERRIDES.items():
        if k not in file_values:
            args += ["-p", f"{k}:={v!r}"]
    return args


def run_lockstep(plan: Plan, spec: NodeSpec, params_file: Path | None, file_values: dict,
                 domain_id: int, log_path: Path, step_timeout_s: float = 10.0,
                 start_timeout_s: float = 60.0) -> dict[str, dict[int, bytes]]:
    """Drive a fresh controller process through the plan; raw outputs per step."""
    import rclpy
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from udv_msgs_py import convert
    from udv_msgs_py.topics import topic

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    env.pop("ROS_STATIC_PEERS", None)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("udv_resim", context=ctx)
    t_created = time.monotonic()
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    proc = None
    log = open(log_path, "w")
    try:
        ct = topic("clock")
        clock_pub = node.create_publisher(ct.msg_class, ct.name, ct.pub_qos)
        in_pubs = {topic(k).name: node.create_publisher(topic(k).msg_class, topic(k).name, topic(k).pub_qos)
                   for k in spec.inputs}
        got: dict[str, list[bytes]] = {}
        extra: dict[str, list[bytes]] = {}  # stamped outputs, placed by their stamp
        subs = []
        for k in spec.outputs + spec.stamped_outputs:
            t = topic(k)
            box = (got if k in spec.outputs else extra).setdefault(t.name, [])
            subs.append(node.create_subscription(t.msg_class, t.name, box.append, t.pub_qos, raw=True))
        client = node.create_client(ChangeState, f"/{spec.node_name}/change_state")
        proc = subprocess.Popen(node_args(spec, params_file, plan.control_rate_hz, file_values), stdout=log,
                                stderr=subprocess.STDOUT, env=env, start_new_session=True)

        def spin_until(cond, timeout: float, what: str) -> None:
            t0 = time.monotonic()
            while not cond():
                if proc.poll() is not None:
                    raise ResimError(f"{spec.executable} exited (code {proc.returncode}) {what}; "
                                     f"its log:\n{_tail(log_path)}")
                if time.monotonic() - t0 > timeout:
                    raise ResimError(f"{spec.executable} did not respond within {timeout:g} s {what}; "
                                     f"its log:\n{_tail(log_path)}")
                ex.spin_once(timeout_sec=0.005)

        spin_until(lambda: client.service_is_ready() and all(p.get_subscription_count() >= 1 for p in in_pubs.values())
                   and clock_pub.get_subscription_count() >= 1 and all(s.get_publisher_count() >= 1 for s in subs),
                   start_timeout_s, "at start")
        def guard() -> None:
            """Nobody else on the domain: a live graph must never get recorded sensor data."""
            others = sorted(set(node.get_node_names()) - {"udv_resim", spec.node_name})
            crowd = [n for n, p in in_pubs.items() if p.get_subscription_count() > 1 or node.count_publishers(n) > 1]
            if others or crowd:
                raise ResimError(f"DDS domain {domain_id} is in use (nodes {others}, shared topics {crowd}); "
                                 "pass another --domain-id")

        # Discovery announcements repeat at start-up: give others time to show.
        spin_until(lambda: time.monotonic() - t_created >= GUARD_DISCOVERY_S, start_timeout_s, "at start")
        guard()
        last_guard = time.monotonic()

        def change(transition: int) -> None:
            req = ChangeState.Request()
            req.transition.id = transition
            fut = client.call_async(req)
            spin_until(fut.done, step_timeout_s, "to a lifecycle transition")
            if not fut.result().success:
                raise ResimError(f"{spec.node_name} refused lifecycle transition {transition}")

        out: dict[str, dict[int, bytes]] = {t: {} for t in got}
        active = False
        for stamp, parts, want in zip(plan.steps, plan.inputs, plan.active):
            if want != active:
                change(Transition.TRANSITION_ACTIVATE if want else Transition.TRANSITION_DEACTIVATE)
                active = want
            if time.monotonic() - last_guard > 1.0:
                guard()
                last_guard = time.monotonic()
            clock_pub.publish(convert.clock_msg(stamp))
            if not active:
                continue
            n0 = {t: len(v) for t, v in got.items()}
            for name, raw in parts:
                in_pubs[name].publish(raw)
            spin_until(lambda: all(len(v) > n0[t] for t, v in got.items()), step_timeout_s,
                       f"to the step t={stamp * 1e-9:.6f} s")
            for t, v in got.items():
                if len(v) != n0[t] + 1:
                    raise ResimError(f"{spec.node_name} published {len(v) - n0[t]} messages on {t} for one step")
                out[t][stamp] = v[-1]
        if active:
            change(Transition.TRANSITION_DEACTIVATE)
        # A participant that missed the first announcements shows at the next periodic one.
        spin_until(lambda: time.monotonic() - t_created >= GUARD_SETTLE_S, start_timeout_s + GUARD_SETTLE_S,
                   "at the end")
        guard()
        if extra:  # the last step's stamped outputs may trail (another writer, another order)
            t_end = time.monotonic() + DRAIN_S
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.01)
        steps = set(plan.steps)
        for t, v in extra.items():
            out[t] = {}
            for raw in v:
                st = cdr_stamp_ns(raw)
                if st not in steps or st in out[t]:
                    raise ResimError(f"{spec.node_name} published {t} with stamp {st} (not one per step)")
                out[t][st] = raw
        return out
    finally:
        if proc is not None and proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        log.close()
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


#: The domain check runs no earlier than this after resim joined the domain
#: (and again every second of the run).
GUARD_DISCOVERY_S = 1.5
#: ... and once more at the end, no earlier than this after joining: Fast DDS
#: (LOCALHOST discovery) sometimes misses the first participant announcements
#: and another participant then shows only at the next periodic one, 3 s after
#: the start (measured: 3.13 s in 3 of 10 tries); resim writes no output until
#: that check has passed.
GUARD_SETTLE_S = 4.0

#: After the last step: how long to collect trailing stamped outputs.
DRAIN_S = 0.5


def _tail(path: Path, n: int = 15) -> str:
    try:
        return "\n".join(path.read_text().splitlines()[-n:])
    except OSError:
        return "(no log)"


# -- the output bag --------------------------------------------------------------

def write_bag(src: BagSource, out: Path, new: dict[str, dict[int, bytes]]) -> int:
    """Copy ``src`` to ``out`` with the topics of ``new`` replaced; message count."""
    import heapq

    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    from udv_msgs_py.topics import BY_NAME

    store = get_typestore(Stores.ROS2_JAZZY)
    w = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    n = 0
    try:
        conns = {}
        for c in src.connections:
            if c.topic in conns:
                continue
            conns[c.topic] = w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, rihs01=c.digest,
                                              serialization_format=c.ext.serialization_format,
                                              offered_qos_profiles=list(c.ext.offered_qos_profiles))
        for name in new:
            if name not in conns:  # the recorded bag lacks the topic: the contract's QoS
                t = BY_NAME[name]
                conns[name] = w.add_connection(name, t.type_name, typestore=store,
                                               offered_qos_profiles=[_rosbags_qos(t.pub_qos)])
        kept = ((ns, c.topic, raw) for c, ns, raw in src.messages(set(src.topics()) - set(new)))
        made = sorted((ns, name, raw) for name, d in new.items() for ns, raw in d.items())
        for ns, name, raw in heapq.merge(kept, made, key=lambda m: m[0]):
            w.write(conns[name], ns, raw)
            n += 1
    finally:
        w.close()
    return n


def _rosbags_qos(p):
    """An rclpy QoSProfile as the rosbags ``Qos`` of metadata.yaml."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    zero = QosTime(sec=0, nsec=0)
    return Qos(history=QosHistory(int(p.history)), depth=p.depth, reliability=QosReliability(int(p.reliability)),
               durability=QosDurability(int(p.durability)), deadline=zero, lifespan=zero,
               liveliness=QosLiveliness(int(p.liveliness)), liveliness_lease_duration=zero,
               avoid_ros_namespace_conventions=False)


def default_out(bag: Path, node: str) -> Path:
    """``DIR_resim_NODE`` beside ``bag``, numbered (``_2``, ``_3``, ...) if taken."""
    base = bag.parent / f"{bag.name}_resim_{node}"
    out, k = base, 2
    while out.exists():
        out = base.with_name(f"{base.name}_{k}")
        k += 1
    return out


# -- the command -------------------------------------------------------------------

@dataclass
class ResimResult:
    """What :func:`resim` did: the new bag, the plan, the per-topic differences, messages written, wall time."""

    out: Path
    plan: Plan
    diffs: list[TopicDiff]
    messages_written: int
    wall_s: float

    def as_json(self) -> dict:
        """The result for ``udv resim --json``."""
        p = self.plan
        return {"out": str(self.out), "steps": len(p.steps), "active_steps": sum(p.active),
                "control_rate_hz": p.control_rate_hz, "incomplete_steps": p.incomplete_steps,
                "activity_mismatch_steps": len(p.activity_mismatch), "recorded_answers": p.recorded_answers,
                "warnings": p.warnings, "wall_s": self.wall_s,
                "topics": {d.topic: {"compared": d.compared, "only_recorded": d.only_recorded,
                                     "only_resim": d.only_resim, "max_abs": d.max_abs, "rms": d.rms,
                                     "identical": d.identical,
                                     "fields": {k: {"max_abs": v[0], "rms": v[1]} for k, v in d.per_field.items()}}
                           for d in self.diffs}}

    def text(self) -> str:
        """The report ``udv resim`` prints: the run, warnings, and a table of the differences per topic."""
        p = self.plan
        lines = [f"resim: {sum(p.active)} of {len(p.steps)} steps with the controller on, "
                 f"{p.control_rate_hz:g} Hz, {self.wall_s:.1f} s wall; new bag {self.out} "
                 f"({self.messages_written} messages)"]
        if p.incomplete_steps:
            lines.append(f"  {p.incomplete_steps} recorded step(s) lack a sensor topic: skipped")
        for t, k in p.unmatched_recorded.items():
            if k:
                lines.append(f"  {k} recorded message(s) on {t} belong to steps whose sensors are not in the bag")
        for w in p.warnings:
            lines.append(f"  WARNING: {w}")
        lines.append(f"  {'topic':34s} {'steps':>6s} {'max |diff|':>12s} {'RMS diff':>12s}")
        for d in self.diffs:
            verdict = "identical" if d.identical else ""
            lines.append(f"  {d.topic:34s} {d.compared:6d} {d.max_abs:12.6g} {d.rms:12.6g}  {verdict}")
            if not d.identical:
                for k, (mx, rms) in d.per_field.items():
                    if mx > 0:
                        lines.append(f"      {k:30s} {'':6s} {mx:12.6g} {rms:12.6g}")
            if d.only_recorded or d.only_resim:
                lines.append(f"      steps only in the recorded bag: {d.only_recorded}, only in resim: {d.only_resim}")
        return "\n".join(lines)


def resim(bag: Path, node: str, params_file: Path | None = None, out: Path | None = None,
          domain_id: int | None = None) -> ResimResult:
    """Re-run ``node`` on ``bag``; raises BagError / ParameterError / ResimError / ValueError."""
    if node not in NODES:
        raise ValueError(f"--node must be one of {', '.join(NODES)}, not {node!r}")
    spec = NODES[node]
    bag = Path(bag)
    from udv_supervisor.param_files import node_values

    file_values = node_values(params_file, spec.node_name)  # what the node reads of it, checked
    if out is not None:
        out = Path(out)
        if out.exists():
            raise FileExistsError(f"output bag {out} already exists")
        if bag.resolve() in out.resolve().parents:
            raise ValueError(f"output bag {out} must not be inside the recorded bag {bag}")
    if domain_id is not None and not 0 <= domain_id <= 232:
        raise ValueError(f"--domain-id must be in 0..232, not {domain_id}")
    t0 = time.monotonic()
    with BagSource(bag) as src:
        plan = make_plan(src, spec)
        if not any(plan.active):
            raise BagError(f"{bag}: the {spec.key} controller never ran in this bag (mode timeline)")
        out = out or default_out(bag, node)
        with tempfile.TemporaryDirectory(prefix="udv_resim_") as tmp:
            log_path = Path(tmp) / f"{spec.executable}.log"
            raw = run_lockstep(plan, spec, Path(params_file) if params_file else None, file_values,
                               default_domain() if domain_id is None else domain_id, log_path)
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        from udv_msgs_py.topics import BY_NAME

        diffs = []
        stamped = {topic_name(k) for k in spec.stamped_outputs}
        for name, per_step in raw.items():
            msgs = {s: store.deserialize_cdr(r, BY_NAME[name].type_name) for s, r in per_step.items()}
            vals = {s: stamped_values(m) if name in stamped else [float(v) for v in m.data]
                    for s, m in msgs.items()}
            diffs.append(compare(name, plan.recorded.get(name, {}), vals, plan.labels.get(name)))
        try:
            written = write_bag(src, out, raw)
        except BaseException:  # interrupted or failed: leave no half bag behind
            import shutil

            shutil.rmtree(out, ignore_errors=True)
            raise
    return ResimResult(out, plan, diffs, written, time.monotonic() - t0)


def cmd_resim(a: argparse.Namespace) -> int:
    """CLI entry (see :func:`udv_supervisor.cli.build_parser`)."""
    from udv_model.config import ParameterError

    import threading

    restore = None
    if threading.current_thread() is threading.main_thread():
        def _term(signum, frame):  # SIGTERM too stops the controller process it started
            raise KeyboardInterrupt(f"signal {signum}")

        restore = signal.signal(signal.SIGTERM, _term)
    try:
        res = resim(Path(a.dir), a.node, Path(a.params) if a.params else None,
                    Path(a.out) if a.out else None, a.domain_id)
    except (BagError, ParameterError, ResimError, ValueError, FileExistsError, FileNotFoundError) as exc:
        print(f"udv resim: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("udv resim: interrupted; no bag written", file=sys.stderr)
        return 130
    finally:
        if restore is not None:
            signal.signal(signal.SIGTERM, restore)
    print(json_out.dumps(res.as_json()) if a.json else res.text())
    return 0


def add_parser(sub: "argparse._SubParsersAction") -> None:
    """Register ``udv resim`` on the CLI's subparsers."""
    p = sub.add_parser("resim", help="re-run a controller on a recorded bag, compare its outputs")
    p.add_argument("dir", help="recorded rosbag2 directory")
    p.add_argument("--node", required=True, choices=["steering", "walking"])
    p.add_argument("--params", help="ROS 2 parameter YAML for the controller (default: its defaults)")
    p.add_argument("--out", help="output bag directory (default DIR_resim_NODE)")
    p.add_argument("--domain-id", type=int, default=None, help="private DDS domain (default 120 + pid %% 100)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_resim)
