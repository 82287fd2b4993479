"""The middleware's own limit: a bare two-process rclpy ping-pong, and a blaster.

``python -m udv_supervisor.bench.pingpong echo`` answers every step;
``... ping --steps N`` plays the sim bridge: per step it publishes what the
bridge publishes in lockstep (``/clock``, the eight sensor messages of
``udv_sim_bridge.node.STEP_KEYS`` and, every ``GROUND_TRUTH_DECIMATION``-th
step, the ground truth; same types, sizes and QoS as the topic contract,
pre-built, only the stamps change), waits for the two commands
(``voltage_cmd``, ``cmd_drive``, same types and QoS) and goes on. Nothing else runs, so its steps per second bound
a lockstep graph on this machine, and its per-step round trip bounds the
sensor-to-command latency. Topics live under ``/bench`` so that nothing else
answers. ``ping`` prints one JSON line: steps/s and the round trips. ``--period P``:
paced like a real-time lower computer's loop (:func:`next_slot`), one step every ``P``
s, with the round trips longer than ``P`` counted: what the middleware alone gives at
a real-time control rate.

``--serialized`` (both sides): the same messages, serialized once and published
as bytes with their stamps patched, and taken raw (the stamp read from the
bytes), as the graph's nodes do (``udv_sim_bridge.step_messages.StepBytes``,
``udv_msgs_py.cdr``, ``udv_msgs_py.patched_bytes``): what the middleware allows
without rclpy's message conversion, a tighter bound than typed messages.

``... blast --rate R --seconds S`` publishes the five sensor topics on their
contract names round-robin at ``R`` messages/s in total (1 ms batches), after
each has a matched reader; it prints one JSON line with the count sent per
topic, for the recorder's loss test (:mod:`udv_supervisor.bench.graph`).

``... publish-cost --reader remote|local|none --count N`` times one raw publish of the
slider command (``patched_bytes.SliderCmdBytes``, the contract's publisher QoS) to a reader
in another process (``sink``, started by it), to one in the same process, or to none:
what the supervisor's command costs the publishing thread. One publish every 0.5 ms; prints
one JSON line with the percentiles in µs and whether every reader acknowledged the last.

``... timer-cost --timers N --period P --seconds S`` spins one node with ``N`` steady-clock
timers of period ``P`` (each callback does nothing) for ``S`` seconds, spun as the nodes spin
(``node_tools.spin``), and prints one JSON line with the calls per second and the process's
CPU share of a core: what a timer costs an otherwise idle executor (under the EventsExecutor
on this machine, one at 1 kHz 8-10 % of a core, four 15-16 %).

Each runs under the nodes' executor (``node_tools.make_executor``, ``UDV_EXECUTOR``):
the benchmark runs the ping-pong with the one the lockstep graph uses. ``ping`` and ``echo``
time their callbacks and publishes with ``UDV_CALLBACK_TIMES=DIR`` as the nodes do
(``node_tools.CallbackTimes``; ``udv_bench_ping.callbacks.json``, ``udv_bench_echo...``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from udv_msgs_py import cdr

#: The bridge's step (``udv_sim_bridge.node.STEP_KEYS``; a test holds the two equal).
SENSOR_KEYS = ("imu", "wheels", "steering", "slider", "drive_status", "legs", "load_cells", "gait_clock")
COMMAND_KEYS = ("voltage_cmd", "cmd_drive")
#: The blaster's topics: the five vehicular sensor topics, as in every earlier recorder figure.
BLAST_KEYS = SENSOR_KEYS[:5]
#: The sim bridge's default ``ground_truth_decimation``; the ground truth has no reader here, as in the bench's graph.
GROUND_TRUTH_DECIMATION = 10
PREFIX = "/bench"


def _messages(ns: int) -> dict:
    """One step's sensor messages as the sim bridge builds them."""
    from udv_model.signals import DriveStatus, ImuReading, SliderReading, SteeringReading, WheelReading
    from udv_msgs_py import convert

    t = ns * 1e-9
    return {"clock": convert.clock_msg(ns),
            "imu": convert.imu_to_msg(ns, ImuReading(t, 0.2, 0.01, 2.9)),
            "wheels": convert.wheels_to_msg(ns, WheelReading(t, (1.0, 1.1, 1.2, 1.3), (60.0,) * 4)),
            "steering": convert.steering_to_msg(ns, SteeringReading(t, 0.02)),
            "slider": convert.slider_to_msg(ns, SliderReading(t, (0.01, -0.02), (0.0, 0.0)), (1.0, 0.0)),
            "drive_status": convert.drive_status_to_msg(ns, DriveStatus(t, True)),
            "legs": convert.legs_to_msg(ns, [0.1] * len(convert.LEG_JOINT_NAMES), [0.0] * len(convert.LEG_JOINT_NAMES)),
            "load_cells": convert.load_cells_to_msg(ns, [250.0] * len(convert.CELL_NAMES)),
            "gait_clock": convert.gait_clock_to_msg(ns, False),
            "ground_truth": _odometry(ns)}


def _odometry(ns: int):
    """The bridge's ground-truth message (``convert.odometry_to_msg``; the bridge sends it as
    ``patched_bytes.OdometryBytes``)."""
    from udv_msgs_py import convert

    return convert.odometry_to_msg(ns, (8.0, 0.0, 0.0, 0.0, 1.0, 2.0))


def _set_stamp(key: str, msg, ns: int) -> None:
    sec, nsec = divmod(ns, 1_000_000_000)
    st = msg.clock if key == "clock" else msg.header.stamp
    st.sec, st.nanosec = sec, nsec


def _serialized(msgs: dict) -> dict:
    """Each message serialized (cut to the message, as the bridge's templates are), as a bytearray."""
    from rclpy.serialization import serialize_message

    from udv_msgs_py.topics import topic

    out = {}
    for k, m in msgs.items():
        data = serialize_message(m)
        assert data[:2] == b"\x00\x01", "little-endian CDR expected"  # what _patch_stamp writes
        t = topic(k).type_name
        out[k] = bytearray(cdr.trimmed(t, data) if t in cdr.DECODERS else data)
    return out


def _patch_stamp(buf: bytearray, ns: int) -> bytes:
    """The serialized message with its stamp (``header.stamp`` or ``/clock``'s time, both at offset 4) set."""
    cdr.stamp_into(buf, 4, *divmod(ns, 1_000_000_000))
    return bytes(buf)


def _wait(executor, cond, timeout: float) -> bool:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            return False
        executor.spin_once(timeout_sec=0.01)
    return True


def echo(serialized: bool = False) -> int:
    """Answer each complete step (``/clock`` and the sensor messages, one stamp) with both commands
    (``serialized``: taken raw, answered with bytes).

    A step that completes before both command writers have matched a reader is answered once they
    have (a 10 ms timer checks, cancelled then): the ping's readers can have matched these writers
    while these writers have not matched them yet, and a volatile answer published then is lost
    (a CI run's ping waited for step 0 in vain). Once matched, a step is answered at once."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from udv_model.signals import DriveCommand, SliderCommand
    from udv_msgs_py.cdr import cdr_stamp_ns
    from udv_msgs_py.node_tools import CallbackTimes, make_executor, spin
    from udv_msgs_py import convert
    from udv_msgs_py.topics import topic

    rclpy.init()
    node = rclpy.create_node("udv_bench_echo")
    pubs = {k: node.create_publisher(topic(k).msg_class, PREFIX + topic(k).name, topic(k).pub_qos)
            for k in COMMAND_KEYS}
    volt = convert.slider_cmd_to_msg(SliderCommand((1.0, -0.5)))
    drive = convert.drive_cmd_to_msg(DriveCommand(1.0, 0.05, True))
    if serialized:
        from rclpy.serialization import serialize_message

        volt, drive = serialize_message(volt), serialize_message(drive)
    pending: dict[int, int] = {}
    held = [0]  # complete steps not answered yet: the writers had no reader when they completed
    ready = [False]

    def answer() -> None:
        pubs["voltage_cmd"].publish(volt)
        pubs["cmd_drive"].publish(drive)

    def release() -> None:
        if not ready[0] and all(p.get_subscription_count() > 0 for p in pubs.values()):
            ready[0] = True
            gate.cancel()
            for _ in range(held[0]):
                answer()
            held[0] = 0

    gate = node.create_timer(0.01, release)

    def cb(key: str):
        def f(msg) -> None:
            if serialized:
                ns = cdr_stamp_ns(msg)
            else:
                st = msg.clock if key == "clock" else msg.header.stamp
                ns = st.sec * 1_000_000_000 + st.nanosec
            c = pending.get(ns, 0) + 1
            if c == 1 + len(SENSOR_KEYS):
                pending.pop(ns, None)
                if not ready[0]:
                    release()
                if ready[0]:
                    answer()
                else:
                    held[0] += 1
            else:
                pending[ns] = c
        return f

    for k in ("clock",) + SENSOR_KEYS:
        t = topic(k)
        node.create_subscription(t.msg_class, PREFIX + t.name, cb(k), t.qos_profile, raw=serialized)
    timed = CallbackTimes.from_env([node], "udv_bench_echo")  # as the nodes' UDV_CALLBACK_TIMES
    ex = make_executor()
    ex.add_node(node)
    try:
        spin(ex)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if timed is not None:
            timed.write()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def next_slot(t_start: float, period: float, slot: int, t_call: float) -> int:
    """The paced ping's next slot (index on the grid ``t_start + k * period``) after slot ``slot``'s
    step started at ``t_call``, as an rcl timer sets it: one period on, or where the call started
    more than a period late, the first slot after the call (the periods between are skipped, never
    run twice to catch up). A step whose slot is already past starts at once."""
    return max(slot + 1, math.floor((t_call - t_start) / period) + 1)


def ping(steps: int, warmup: int, timeout: float, serialized: bool = False, period: float = 0.0) -> int:
    """Play the bridge for ``warmup + steps`` steps; print the JSON result (``serialized``:
    publish bytes, take the commands raw). ``period`` > 0: paced like a real-time lower
    computer's timer (:func:`next_slot`), the steps after the warm-up on a grid of ``period``;
    ``late`` counts the round trips longer than a period (the answer came after the next
    step was due: an overrun), ``missed_slots`` the slots skipped."""
    import rclpy

    from udv_msgs_py.node_tools import CallbackTimes, make_executor
    from udv_msgs_py.topics import topic

    rclpy.init()
    node = rclpy.create_node("udv_bench_ping")
    keys = ("clock",) + SENSOR_KEYS
    pubs = {k: node.create_publisher(topic(k).msg_class, PREFIX + topic(k).name, topic(k).pub_qos)
            for k in keys + ("ground_truth",)}
    readers = {k: pubs[k] for k in keys}  # the ground truth has none
    got = {"n": 0}

    def cb(_msg) -> None:
        got["n"] += 1

    for k in COMMAND_KEYS:
        t = topic(k)
        node.create_subscription(t.msg_class, PREFIX + t.name, cb, t.qos_profile, raw=serialized)
    timed = CallbackTimes.from_env([node], "udv_bench_ping")  # as the nodes' UDV_CALLBACK_TIMES
    ex = make_executor()
    ex.add_node(node)
    out: dict = {}
    try:
        matched = _wait(ex, lambda: all(p.get_subscription_count() > 0 for p in readers.values())
                        and all(node.count_publishers(PREFIX + topic(k).name) > 0 for k in COMMAND_KEYS), timeout)
        if not matched:
            print(json.dumps({"error": "echo not matched"}), flush=True)
            return 1
        msgs = _serialized(_messages(0)) if serialized else _messages(0)

        def stamped(k: str, ns: int):
            """Step ``ns``'s message of ``k``: patched bytes, or the message with its stamp set."""
            if serialized:
                return _patch_stamp(msgs[k], ns)
            _set_stamp(k, msgs[k], ns)
            return msgs[k]

        rtts = []
        late = missed = slot = 0
        t_start = 0.0
        for i in range(warmup + steps):
            if i == warmup:
                t_start = time.perf_counter()
            if period > 0.0 and i >= warmup:
                while (wait := t_start + slot * period - time.perf_counter()) > 0.0:
                    ex.spin_once(timeout_sec=wait)
            ns = (i + 1) * 1_000_000
            want = got["n"] + len(COMMAND_KEYS)
            t0 = time.perf_counter()
            step_keys = keys + ("ground_truth",) if i % GROUND_TRUTH_DECIMATION == 0 else keys
            for k in step_keys:
                pubs[k].publish(stamped(k, ns))
            while got["n"] < want:
                ex.spin_once(timeout_sec=timeout)
                if got["n"] < want and time.perf_counter() - t0 > timeout:
                    print(json.dumps({"error": f"step {i} unanswered for {timeout} s"}), flush=True)
                    return 1
            if i >= warmup:
                rtts.append(time.perf_counter() - t0)
                if period > 0.0:
                    late += rtts[-1] > period
                    nxt = next_slot(t_start, period, slot, t0)
                    missed += nxt - slot - 1
                    slot = nxt
        wall = time.perf_counter() - t_start
        out = {"steps": steps, "wall_s": wall, "steps_per_s": steps / wall, "rtt_s": rtts, "period_s": period,
               "late": late, "missed_slots": missed}
        print(json.dumps(out), flush=True)
    finally:
        if timed is not None:
            timed.write()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def blast(rate: float, seconds: float, timeout: float) -> int:
    """Publish the sensor topics at ``rate`` msgs/s in total; print what was sent."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from udv_msgs_py.topics import topic

    rclpy.init()
    node = rclpy.create_node("udv_bench_blast")
    pubs = {k: node.create_publisher(topic(k).msg_class, topic(k).name, topic(k).pub_qos) for k in BLAST_KEYS}
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:
        if not _wait(ex, lambda: all(p.get_subscription_count() > 0 for p in pubs.values()), timeout):
            print(json.dumps({"error": "recorder not matched"}), flush=True)
            return 1
        time.sleep(0.5)  # let the reader's side of the match settle too
        msgs = _messages(0)
        n_total = int(rate * seconds)
        sent = dict.fromkeys(BLAST_KEYS, 0)
        per_ms = rate / 1000.0
        t0 = time.perf_counter()
        i = 0
        while i < n_total:
            due = min(n_total, int((time.perf_counter() - t0) * 1000.0 * per_ms) + 1)
            while i < due:
                k = BLAST_KEYS[i % len(BLAST_KEYS)]
                ns = 1_000_000 * (1 + i // len(BLAST_KEYS))
                _set_stamp(k, msgs[k], ns)
                pubs[k].publish(msgs[k])
                sent[k] += 1
                i += 1
            if i < n_total:
                time.sleep(0.0005)
        wall = time.perf_counter() - t0
        ex.spin_once(timeout_sec=0.0)
        time.sleep(1.0)  # keep the writers alive while the reader catches up (reliable resends)
        print(json.dumps({"sent": sent, "wall_s": wall, "rate": n_total / wall}), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _cost_topic():
    from udv_msgs_py.topics import topic

    t = topic("voltage_cmd")
    return t, PREFIX + "/publish_cost"


def sink() -> int:
    """A raw reader of the publish-cost topic, spinning until SIGINT / SIGTERM."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from udv_msgs_py.node_tools import make_executor, spin

    t, name = _cost_topic()
    rclpy.init()  # rclpy's own handlers end the spin on SIGINT and SIGTERM
    node = rclpy.create_node("udv_bench_sink")
    node.create_subscription(t.msg_class, name, lambda _d: None, t.qos_profile, raw=True)
    ex = make_executor()
    ex.add_node(node)
    try:
        spin(ex)
    except (KeyboardInterrupt, ExternalShutdownException):  # SIGINT, or SIGTERM's shutdown
        pass
    finally:
        rclpy.try_shutdown()
    return 0


def publish_cost(reader: str, count: int, timeout: float) -> int:
    """Time ``count`` raw publishes of the slider command (module docstring)."""
    import subprocess

    import rclpy
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor

    from udv_model.signals import SliderCommand
    from udv_msgs_py.patched_bytes import SliderCmdBytes
    from udv_supervisor.bench import percentile

    t, name = _cost_topic()
    proc = None
    if reader == "remote":
        proc = subprocess.Popen([sys.executable, "-m", "udv_supervisor.bench.pingpong", "sink"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    rclpy.init()
    node = rclpy.create_node("udv_bench_publish_cost")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    got = [0]
    local = None
    if reader == "local":
        local = rclpy.create_node("udv_bench_local_sink")
        local.create_subscription(t.msg_class, name, lambda _d: got.__setitem__(0, got[0] + 1), t.qos_profile,
                                  raw=True)
        ex.add_node(local)
    try:
        pub = node.create_publisher(t.msg_class, name, t.pub_qos)
        want = 0 if reader == "none" else 1
        if not _wait(ex, lambda: pub.get_subscription_count() >= want, timeout):
            print(json.dumps({"error": f"no reader matched within {timeout:g} s"}), flush=True)
            return 1
        time.sleep(0.5)  # the reader's side of the match
        write = SliderCmdBytes()
        durs = []
        for k in range(count):
            data = write(SliderCommand((1e-3 * (k % 1000), 0.0)))
            a = time.perf_counter()
            pub.publish(data)
            durs.append(time.perf_counter() - a)
            ex.spin_once(timeout_sec=0.0005)
        acked = pub.wait_for_all_acked(Duration(seconds=timeout))
        out = {"reader": reader, "count": count, "acked": bool(acked),
               **{f"p{q}_us": percentile(durs, q) * 1e6 for q in (50, 90, 99)}}
        if reader == "local":
            _wait(ex, lambda: got[0] >= count, timeout)
            out["delivered"] = got[0]
        if proc is not None:
            out["sink_pid"] = proc.pid
        print(json.dumps(out), flush=True)
    finally:
        for n in (node, local):
            if n is not None:
                n.destroy_node()
        rclpy.try_shutdown()
        if proc is not None:
            from udv_supervisor.launcher import stop_group

            stop_group(proc, grace=5.0)
    return 0


def timer_cost(timers: int, period: float, seconds: float) -> int:
    """``timers`` idle timers of ``period`` spun for ``seconds`` (module docstring)."""
    import resource
    import threading

    import rclpy
    from rclpy.clock import Clock, ClockType

    from udv_msgs_py.node_tools import finish, make_executor, spin

    rclpy.init()
    node = rclpy.create_node("udv_bench_timers")
    calls = [0]

    def tick() -> None:
        calls[0] += 1

    for _ in range(timers):
        node.create_timer(period, tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    ex = make_executor()
    ex.add_node(node)
    stop = node.create_timer(seconds, finish, clock=Clock(clock_type=ClockType.STEADY_TIME))
    r0, t0 = resource.getrusage(resource.RUSAGE_SELF), time.monotonic()
    try:
        spin(ex)
    finally:
        r1, wall = resource.getrusage(resource.RUSAGE_SELF), time.monotonic() - t0
        stop.cancel()
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    print(json.dumps({"timers": timers, "period_s": period, "wall_s": round(wall, 3),
                      "calls_per_s": round(calls[0] / wall, 1), "core_share": round(cpu / wall, 4),
                      "threads": threading.active_count()}), flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    """The command line: runs the chosen role; its exit code."""
    ap = argparse.ArgumentParser(prog="python -m udv_supervisor.bench.pingpong", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="role", required=True)
    ec = sub.add_parser("echo")
    ec.add_argument("--serialized", action="store_true", help="take raw, answer with bytes")
    pi = sub.add_parser("ping")
    pi.add_argument("--serialized", action="store_true", help="publish bytes, take raw")
    pi.add_argument("--steps", type=int, default=2000)
    pi.add_argument("--warmup", type=int, default=200)
    pi.add_argument("--timeout", type=float, default=10.0)
    pi.add_argument("--period", type=float, default=0.0, help="paced: one step every PERIOD s (0: back to back)")
    bl = sub.add_parser("blast")
    bl.add_argument("--rate", type=float, required=True)
    bl.add_argument("--seconds", type=float, default=2.0)
    bl.add_argument("--timeout", type=float, default=20.0)
    pc = sub.add_parser("publish-cost")
    pc.add_argument("--reader", choices=("remote", "local", "none"), default="remote")
    pc.add_argument("--count", type=int, default=3000)
    pc.add_argument("--timeout", type=float, default=10.0)
    sub.add_parser("sink")
    tc = sub.add_parser("timer-cost")
    tc.add_argument("--timers", type=int, default=1)
    tc.add_argument("--period", type=float, default=0.001)
    tc.add_argument("--seconds", type=float, default=5.0)
    a = ap.parse_args(argv)
    if a.role == "timer-cost":
        return timer_cost(a.timers, a.period, a.seconds)
    if a.role == "publish-cost":
        return publish_cost(a.reader, a.count, a.timeout)
    if a.role == "sink":
        return sink()
    if a.role == "echo":
        return echo(a.serialized)
    if a.role == "ping":
        return ping(a.steps, a.warmup, a.timeout, a.serialized, a.period)
    return blast(a.rate, a.seconds, a.timeout)


if __name__ == "__main__":
    sys.exit(main())
