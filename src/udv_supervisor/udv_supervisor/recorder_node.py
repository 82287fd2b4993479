"""udv_recorder: records every topic of the contract to a crash-safe rosbag2 MCAP bag.

The bag is a rosbag2 directory (``metadata.yaml`` + ``<name>.mcap``,
storage ``mcap``) written by :class:`udv_supervisor.mcap_bag.BagWriter`: the
full ROS 2 message definitions embedded, each topic's offered QoS in its
channel metadata and in ``metadata.yaml``, so that rosbags, the mcap reader
and Foxglove open it without our code.

Crash safety: chunks are closed and handed to the OS every
``flush_period_s`` (50 ms, wall time or log time), so a SIGKILL loses at
most that much of what the recorder had taken, plus what was still queued
for it; ``udv bag repair`` rebuilds summary and ``metadata.yaml``. On
SIGINT/SIGTERM the recorder keeps taking what was published before the
signal until none of it arrived for ``DRAIN_QUIET_S``, then closes the bag
and writes ``metadata.yaml``: nothing sent before the stop is lost.

A bag that cannot be written any further (the disk full, the file at its size limit, an I/O
error: any ``OSError`` from a write) stops the recording, not the recorder: it logs why and
after how many messages, says ERROR ``recording stopped: ...`` on ``/diagnostics`` from then on,
counts what it receives as ``unrecorded``, withdraws its lockstep progress (so the sim bridge
no longer waits for it, and the run goes on), leaves the file as a crash would (``udv bag
repair`` recovers what is on disk) and exits 1 at the end, with the accounting in its last
line. The vehicle's control does not depend on its logger.

Messages are taken raw (the CDR bytes, no re-encoding), several per
executor wake-up. Log time: the message's header stamp when it has one (so
that in lockstep a step's messages share the step's time, whatever order
the recorder takes them in), otherwise the node's clock (sim time in
lockstep, as rosbag2 does with ``use_sim_time``), never before the last log
time. A stamp more than ``stamp_future_tolerance_s`` ahead of the clock is
not believed (receive time instead, counted as ``future_stamps``), so one
far-future stamp cannot carry the later unstamped messages with it. The MCAP message's
``sequence`` is the publisher's DDS sequence number. A channel is created
at its topic's first message with the QoS its publishers offer (as rosbag2
does); topics nobody published are listed at close with the contract's.

Accounting (both modes, on ``/diagnostics`` every second and in
``metadata.yaml``'s ``custom_data`` as ``udv_recorder.*``): per topic the
messages received, ``lost`` (gaps in a publisher's sequence numbers, see
:mod:`udv_supervisor.seqtrack`), ``before_join`` (numbers before the first
one received from a publisher: sent before the recorder matched it, or lost
at the very start of its stream), ``sent`` (what the publishers numbered up
to the last message received) and ``dds_lost`` (samples the middleware
itself reported lost, the ``message_lost`` QoS event). In lockstep ``lost``
must be zero; any loss turns the status to WARN. Not detectable: messages
of a publisher whose every sample was lost, and what is published after
the last sample the recorder received.
"""

from __future__ import annotations

import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node

from udv_model.config import PARAMETER_ERROR_EXIT, ParameterError, param
from udv_msgs_py.cdr import cdr_stamp_ns
from udv_msgs_py.node_tools import Diagnostics, declare_and_load, handle_each, profiled, take_queued
from udv_msgs_py.topics import RECORDER_PROGRESS_EVERY, TOPICS, Topic, topic
from udv_supervisor.mcap_bag import BagWriter, qos_profile_dict
from udv_supervisor.seqtrack import SequenceTracker

if TYPE_CHECKING:
    from rclpy.qos import QoSProfile

def leads_with_time(msg_class: type) -> bool:
    """Whether a message type's first field is a Header or a builtin_interfaces/Time."""
    fields = list(msg_class.get_fields_and_field_types().values())
    return bool(fields) and fields[0] in ("std_msgs/Header", "builtin_interfaces/Time")


_INFINITE_NS = 2**63 - 1


def _dur_ns(d) -> int:
    """A QoS duration in ns; infinite is stored as 0 (rmw's 'default' = infinite)."""
    ns = int(d.nanoseconds)
    return 0 if ns >= _INFINITE_NS or ns < 0 else ns


def offered_qos(profile: QoSProfile, contract: Topic) -> dict:
    """A discovered publisher's QoS as rosbag2 stores it.

    DDS discovery carries reliability, durability, liveliness and the
    durations but not the history: rmw reports UNKNOWN and depth 0, so the
    history and depth are the contract's publisher QoS (what every project
    publisher uses).
    """
    pq = contract.pub_qos
    return qos_profile_dict(pq.history.name.lower(), pq.depth, profile.reliability.name.lower(),
                            profile.durability.name.lower(), profile.liveliness.name.lower(),
                            _dur_ns(profile.deadline), _dur_ns(profile.lifespan),
                            _dur_ns(profile.liveliness_lease_duration))


def contract_qos(t: Topic) -> dict:
    """The contract's publisher QoS (for a topic nobody published)."""
    q = t.pub_qos
    return qos_profile_dict(q.history.name.lower(), q.depth, q.reliability.name.lower(),
                            q.durability.name.lower(), q.liveliness.name.lower())


#: A zero header stamp counts as "not filled in" once the clock is past this.
UNSET_STAMP_AFTER_NS = 10**9


#: Reader history of the recorder: it may fall this many messages behind a
#: publisher without losing one (the contract's depth is for the controllers).
RECORDER_DEPTH = 20000
#: Messages taken from one subscription per executor wake-up.
TAKE_BATCH = 500


def recorder_qos(t: Topic) -> QoSProfile:
    """The contract's QoS with a deep reader history."""
    from copy import copy

    q = copy(t.qos_profile)
    q.depth = max(q.depth, RECORDER_DEPTH)
    return q


@dataclass(frozen=True)
class RecorderParams:
    """Parameters of :class:`RecorderNode`; the ``udv_recorder`` node's parameters."""

    output: str = param("", "bag directory to create (must not exist)")
    ready_topics: str = param("", "comma-separated topics that must have a matched publisher before "
                                  "/udv/recorder/ready is published")
    flush_period_s: float = param(0.05, "close the open chunk and flush it to the OS at least this often "
                                        "(wall time and log time); bounds the loss on SIGKILL",
                                  lo=0.001, hi=10.0, unit="s")
    chunk_kib: int = param(64, "MCAP chunk size", lo=1, hi=65536, unit="KiB")
    batch_s: float = param(0.005, "after a wake-up that took messages, wait this long for the next ones to "
                           "gather (one executor wake-up a batch); 0: take each as it comes", lo=0.0, hi=0.02, unit="s")
    compression: str = param("none", "MCAP chunk compression", choices=("none", "zstd", "lz4"))
    stamp_future_tolerance_s: float = param(
        60.0, "a header stamp further ahead of the recorder's clock than this is not used as log time "
        "(the receive time is, and it is counted as future_stamps): one far-future stamp must not "
        "move the log times of the messages after it. Above the recorder's worst lag in lockstep",
        lo=0.001, hi=1e6, unit="s")


class RecorderNode(Node):
    """Raw readers of every contract topic, written to the bag as they are taken."""

    def __init__(self) -> None:
        super().__init__("udv_recorder")
        self.p: RecorderParams = declare_and_load(self, RecorderParams)
        if not self.p.output:
            raise ParameterError("parameter 'output': a bag directory is required")
        out = Path(self.p.output)
        if out.exists():
            raise ParameterError(f"parameter 'output': {out} already exists (rosbag2 never overwrites)")
        self.ready_wait = [n.strip() for n in self.p.ready_topics.split(",") if n.strip()]
        names = {t.name for t in TOPICS}
        unknown = [n for n in self.ready_wait if n not in names]
        if unknown:
            raise ParameterError(f"parameter 'ready_topics': not recorded topics: {unknown}")
        out.parent.mkdir(parents=True, exist_ok=True)
        self.writer = BagWriter(out, chunk_bytes=self.p.chunk_kib * 1024, flush_period_s=self.p.flush_period_s,
                                compression=self.p.compression)
        self.lockstep = bool(self.get_parameter("use_sim_time").value)
        self.seq = SequenceTracker()
        self.dds_lost: dict[str, int] = {t.name: 0 for t in TOPICS}
        self.counts: dict[str, int] = {t.name: 0 for t in TOPICS}
        self.stamped = {t.name: leads_with_time(t.msg_class) for t in TOPICS}
        self.conns: dict[str, int] = {}
        self.subs = {}
        self.last_ns = 0
        self.future_tol_ns = int(self.p.stamp_future_tolerance_s * 1e9)
        self.future_stamps = 0
        self.last_msg_wall = time.monotonic()
        self.closed = False
        self.took = False  # the last executor wake-up took a message
        self.behind = False  # ... and left messages queued (a whole TAKE_BATCH on a topic)
        #: Why the bag cannot be written any more (None: it can); messages received since.
        self.write_error: str | None = None
        self.unrecorded = 0
        #: Wall time (ns, system clock) of SIGINT/SIGTERM: later messages are not recorded.
        self.stop_ns: int | None = None
        self.after_stop = 0
        self.diag = Diagnostics(self, "udv_recorder")
        for t in TOPICS:
            ev = SubscriptionEventCallbacks(message_lost=lambda info, t=t: self._on_lost(t, info))
            self.subs[t.name] = self.create_subscription(
                t.msg_class, t.name, lambda raw, info, t=t: self._on_raw(t, raw, info), recorder_qos(t),
                raw=True, event_callbacks=ev)
        # Wall clock for every timer: with use_sim_time a ROS timer would wait
        # for /clock, which only starts once this is ready.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._diag_tick, clock=steady)
        self.create_timer(self.p.flush_period_s / 2, self._tick, clock=steady)
        rt = topic("recorder_ready")
        self.ready_pub = self.create_publisher(rt.msg_class, rt.name, rt.pub_qos)
        self.ready_checks = 0
        self.ready_timer = self.create_timer(0.02, self._check_ready, clock=steady)
        # Lockstep: the newest step written, for the sim bridge's back-pressure.
        tp = topic("recorder_progress")
        self.progress_pub = self.create_publisher(tp.msg_class, tp.name, tp.pub_qos) if self.lockstep else None
        self.clock_name = topic("clock").name
        self.clocks_written = 0
        self.get_logger().info(f"recording {len(TOPICS)} topics to {out}")

    # -- messages ------------------------------------------------------------
    def _channel(self, t: Topic) -> int:
        cid = self.conns.get(t.name)
        if cid is None:
            # Registered at the first message, with the QoS its publishers offer (as rosbag2 does).
            infos = self.get_publishers_info_by_topic(t.name)
            profiles = [offered_qos(i.qos_profile, t) for i in infos] or [contract_qos(t)]
            cid = self.conns[t.name] = self.writer.add_topic(t.name, t.type_name, profiles)
        return cid

    def _on_raw(self, t: Topic, raw: bytes, info: dict) -> None:
        self.took = True
        handle_each(((raw, info),), lambda r, i: self._record(t, r, i), lambda exc: self._not_recorded(t, exc))
        self.drain()

    def drain(self) -> None:
        """Take and record what is queued on every topic now, at most TAKE_BATCH each: one
        executor wake-up per message, or per topic, costs more than the recording itself. A
        topic that gave a whole batch is behind: no ``batch_s`` wait then."""
        for t in TOPICS:
            n = handle_each(take_queued(self.subs[t.name], TAKE_BATCH), lambda r, i, t=t: self._record(t, r, i),
                            lambda exc, t=t: self._not_recorded(t, exc))
            if n == TAKE_BATCH:
                self.behind = True

    def _not_recorded(self, t: Topic, exc: Exception) -> None:
        """A fault in the recording loses the message it was on: logged (the rest of a queue
        waits for the next wake-up). InvalidHandle: shutting down, nothing to say."""
        if not isinstance(exc, InvalidHandle):
            self.get_logger().error(f"{t.name}: a message could not be recorded ({exc!r}); the rest of the "
                                    "queue is taken on the next wake-up", throttle_duration_sec=10.0)

    def _record(self, t: Topic, raw: bytes, info: dict) -> None:
        if self.closed:
            return
        if self.write_error is not None:
            self.unrecorded += 1
            return
        if self.stop_ns is not None and info and (info.get("source_timestamp") or 0) > self.stop_ns:
            self.after_stop += 1  # published after the stop request: not part of the recording
            return
        self.last_msg_wall = time.monotonic()
        ns = cdr_stamp_ns(raw) if self.stamped[t.name] else None
        now = self.get_clock().now().nanoseconds
        if ns is not None and ns > now + self.future_tol_ns:
            self.future_stamps += 1  # a stamp far ahead (a faulty clock, an injected fault)
            ns = None
        if ns is None or ns < 0 or (ns == 0 and now > UNSET_STAMP_AFTER_NS):
            # No stamp, or one never filled in (0 while the clock is far past 0;
            # in lockstep the first step's stamp 0 is a real time).
            ns = max(now, self.last_ns)
        self.last_ns = max(self.last_ns, ns)
        seq = info.get("publication_sequence_number") if info else None
        try:
            self.writer.write(self._channel(t), ns, raw, seq or 0)
        except OSError as exc:
            self._write_failed(exc)
            self.unrecorded += 1
            return
        self.counts[t.name] += 1
        if t.name == self.clock_name and self.progress_pub is not None:
            self._progress(raw)
        sub = self.subs[t.name]
        if self.seq.add(t.name, seq, sub.get_publisher_count):
            a = self.seq.account(t.name)
            if a.lost in (1, 10, 100, 1000) or a.lost % 10000 == 0:
                self.get_logger().warning(f"{t.name}: {a.lost} message(s) lost so far (sequence gaps)")

    def _progress(self, raw: bytes) -> None:
        """Every RECORDER_PROGRESS_EVERY-th ``/clock`` written: its time on ``/udv/recorder/progress``.

        The sim bridge publishes a step's ``/clock`` first; one taken here means the recorder is
        that far, give or take one batch of takes per topic (TAKE_BATCH), well within what the
        bridge allows (``recorder_lag_steps``) below the publishers' history."""
        self.clocks_written += 1
        if self.clocks_written % RECORDER_PROGRESS_EVERY:
            return
        ns = cdr_stamp_ns(raw)  # a Clock's time sits where a header's stamp does
        if ns is None:
            return
        msg = self.progress_pub.msg_type()
        msg.clock.sec, msg.clock.nanosec = divmod(ns, 10**9)
        self.progress_pub.publish(msg)

    def _tick(self) -> None:
        """Hand a chunk that is ``flush_period_s`` old to the OS (the crash safety's timer)."""
        if self.write_error is None and not self.closed:
            try:
                self.writer.tick()
            except OSError as exc:
                self._write_failed(exc)

    def _write_failed(self, exc: OSError) -> None:
        """The bag cannot be written any more: stop recording, say so, let the run go on."""
        self.write_error = str(exc)
        written = self.writer.message_count
        until = f"{self.last_ns * 1e-9:.3f} s"
        self.writer.abort()  # what a crash leaves; its last chunk may be cut short
        if self.progress_pub is not None:  # a lockstep sim bridge no longer waits for this recorder
            self.destroy_publisher(self.progress_pub)
            self.progress_pub = None
        self.get_logger().error(
            f"cannot write {self.writer.path}: {exc}; recording stopped after {written} messages (log time "
            f"{until}; those of the chunk being written, at most {self.p.flush_period_s:g} s or "
            f"{self.p.chunk_kib} KiB of them, may be cut short); the run goes on. `udv bag repair "
            f"{self.writer.dir}` recovers what is on disk")
        from diagnostic_msgs.msg import DiagnosticStatus

        self.diag.values.update(self.accounting())
        self.diag.publish(DiagnosticStatus.ERROR, f"recording stopped: {exc}")

    def _on_lost(self, t: Topic, info) -> None:
        self.dds_lost[t.name] = int(info.total_count)

    # -- readiness, health -----------------------------------------------------
    def _check_ready(self) -> None:
        missing = [n for n in self.ready_wait if self.subs[n].get_publisher_count() == 0]
        self.ready_checks += 1
        if missing and self.ready_checks % 100 == 0:
            self.get_logger().info(f"waiting for publishers of {missing}")
        if not missing:
            from std_msgs.msg import Bool

            self.ready_pub.publish(Bool(data=True))
            self.ready_timer.cancel()
            self.get_logger().info("every awaited publisher is matched: ready")

    def accounting(self) -> dict[str, str]:
        """Per-topic received / lost counts (the diagnostics and metadata.yaml's custom_data)."""
        vals: dict[str, str] = {"mode": "lockstep" if self.lockstep else "realtime"}
        lost = dds = 0
        for name in self.counts:
            a = self.seq.account(name)
            vals[f"received.{name}"] = str(self.counts[name])
            vals[f"sent.{name}"] = str(a.sent)
            vals[f"lost.{name}"] = str(a.lost)
            if a.before_join:
                vals[f"before_join.{name}"] = str(a.before_join)
            if self.dds_lost[name]:
                vals[f"dds_lost.{name}"] = str(self.dds_lost[name])
            lost += a.lost
            dds += self.dds_lost[name]
        vals["lost_total"] = str(lost)
        vals["dds_lost_total"] = str(dds)
        vals["received_total"] = str(sum(self.counts.values()))
        vals["chunks_flushed"] = str(self.writer.flushes)
        vals["future_stamps"] = str(self.future_stamps)
        if self.write_error is not None:
            vals["write_error"] = self.write_error
            vals["unrecorded"] = str(self.unrecorded)
        return vals

    def _diag_tick(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus

        vals = self.accounting()
        self.diag.values.update(vals)
        n = int(vals["lost_total"]) + int(vals["dds_lost_total"])
        if self.write_error is not None:
            self.diag.publish(DiagnosticStatus.ERROR, f"recording stopped: {self.write_error} "
                              f"({self.unrecorded} message(s) received since, not recorded)")
        elif n:
            self.diag.publish(DiagnosticStatus.WARN, f"{n} message(s) lost (see lost.* and dds_lost.*)")
        else:
            self.diag.publish(DiagnosticStatus.OK, "recording, nothing lost")

    def close(self) -> None:
        """Finish the bag once: every contract topic listed, summary and ``metadata.yaml`` with the
        accounting written; after a write error only what stopped it is said (on stderr)."""
        if not self.closed:
            self.closed = True
            if self.write_error is not None:
                vals = self.accounting()
                print(f"[udv_recorder] recording stopped: {self.write_error}; {self.writer.message_count} messages "
                      f"written before it, {self.unrecorded} received after it not recorded; the bag has no "
                      f"summary nor metadata.yaml: `udv bag repair {self.writer.dir}`. Accounting: "
                      + ", ".join(f"{k}={v}" for k, v in vals.items() if k.endswith("_total")), file=sys.stderr)
                return
            for t in TOPICS:  # every contract topic is listed, also those nobody published
                if t.name not in self.conns:
                    self.conns[t.name] = self.writer.add_topic(t.name, t.type_name, [contract_qos(t)])
            custom = {f"udv_recorder.{k}": v for k, v in self.accounting().items()}
            try:
                self.writer.close(custom)
            except OSError as exc:  # the summary or metadata.yaml could not be written
                self.write_error = str(exc)
                self.writer.abort()
                print(f"[udv_recorder] cannot finish {self.writer.path}: {exc}; every message was taken, the "
                      f"summary or metadata.yaml is missing: `udv bag repair {self.writer.dir}`", file=sys.stderr)
                return
            total = sum(self.counts.values())
            print(f"[udv_recorder] wrote {total} messages to {self.p.output} "
                  f"(lost: {custom['udv_recorder.lost_total']}, published after the stop and not recorded: "
                  f"{self.after_stop})", file=sys.stderr)


def main(args: list[str] | None = None) -> None:
    """Spin until SIGINT/SIGTERM, then drain what is still queued, then close.

    rclpy's own signal handler would shut the context down at once and drop
    the messages still in the reader queues; the recorder installs its own
    and keeps taking messages until none published before the signal
    (DDS source timestamp, same clock on one host) arrived for
    ``DRAIN_QUIET_S``: everything sent before the stop is in the bag, also
    when the rest of the graph keeps running.
    """
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = []
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(time.time_ns()))
    node = None
    code = 0
    try:
        node = RecorderNode()
        # Not the nodes' EventsExecutor: with raw (serialized) subscriptions its
        # spin_once raises "SystemError: null argument to internal routine" (Jazzy 7.1.6).
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        profiled("udv_recorder", _record_until_drained, node, ex, stop)
    except ParameterError as exc:
        print(f"[udv_recorder] parameter error: {exc}", file=sys.stderr)
        code = PARAMETER_ERROR_EXIT
    finally:
        if node is not None:
            node.close()
            if node.write_error is not None and code == 0:
                code = 1  # the recording is incomplete
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


def wait_after_wake(took: bool, behind: bool, batch_s: float) -> float:
    """How long the recorder waits after an executor wake-up: ``batch_s`` after one that took
    messages and emptied the queues (the next messages gather meanwhile, for one wake-up), none
    after a timer's or one that left messages queued (the recorder is behind)."""
    return batch_s if took and not behind else 0.0


def _record_until_drained(node: RecorderNode, ex, stop: list) -> None:
    """Spin until a stop signal, then drain (``main``). After a wake-up that took messages,
    wait ``batch_s`` for the next batch to gather in the readers' histories, unless it left
    messages queued (then the recorder is behind, and the next wake-up comes at once)."""
    def spin_once(timeout_s: float) -> None:
        node.took = node.behind = False
        ex.spin_once(timeout_sec=timeout_s)
        wait = wait_after_wake(node.took, node.behind, node.p.batch_s)
        if wait > 0.0:
            time.sleep(wait)

    while not stop:
        spin_once(0.1)
    node.stop_ns = stop[0]
    node.last_msg_wall = time.monotonic()
    t0 = time.monotonic()
    while time.monotonic() - node.last_msg_wall < DRAIN_QUIET_S and time.monotonic() - t0 < DRAIN_MAX_S:
        spin_once(0.02)


#: Drain on stop: until no message came for this long, at most DRAIN_MAX_S.
DRAIN_QUIET_S = 0.5
DRAIN_MAX_S = 30.0


if __name__ == "__main__":
    main()
