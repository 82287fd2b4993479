"""Helpers shared by the thin rclpy adapters: parameters, sync, diagnostics.

* :func:`declare_and_load` declares a node's parameters from its frozen
  dataclass (types, ranges, descriptions) and builds the validated instance;
  a bad value raises :class:`udv_model.config.ParameterError` naming it.
* :class:`StepSync` collects one message per topic for the same stamp (one
  control step) and hands the complete set on, so that what a node computes
  never depends on the order in which DDS delivered the topics.
* :class:`Diagnostics` keeps counters and publishes ``/diagnostics``;
  :meth:`Diagnostics.timing` adds a :class:`StepTiming` (loop period and
  sensor-to-command latency, ``udv_msgs_py.timing``) to every report.
* :func:`run_node` is the common ``main()``: spin, catch shutdown, exit
  with a message (not a traceback) on a parameter error.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
import typing
from typing import TYPE_CHECKING, Any, Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.task import Future

from udv_model import config
from udv_model.config import PARAMETER_ERROR_EXIT, ParameterError
from udv_msgs_py import cdr
from udv_msgs_py.timing import LatencyStats, LoopStats
from udv_msgs_py.writers import UNKNOWN_NODE

if TYPE_CHECKING:
    from udv_msgs_py.shared_readers import LocalPublisher


def _ptype(tp: Any) -> int:
    if tp is bool:
        return ParameterType.PARAMETER_BOOL
    if tp is int:
        return ParameterType.PARAMETER_INTEGER
    if tp is float:
        return ParameterType.PARAMETER_DOUBLE
    if tp is str:
        return ParameterType.PARAMETER_STRING
    if typing.get_origin(tp) is tuple:
        elem = typing.get_args(tp)[0]
        return {float: ParameterType.PARAMETER_DOUBLE_ARRAY, int: ParameterType.PARAMETER_INTEGER_ARRAY,
                str: ParameterType.PARAMETER_STRING_ARRAY, bool: ParameterType.PARAMETER_BOOL_ARRAY}[elem]
    raise ParameterError(f"unsupported parameter type {tp!r}")


def declare_and_load(node: Node, cls: type, extra_ok: tuple[str, ...] = ("use_sim_time",)) -> Any:
    """Declare every field of ``cls`` as a ROS parameter; return the instance."""
    dflt = config.defaults(cls)
    for name, tp, f in config.flat_fields(cls):
        m = f.metadata
        desc = ParameterDescriptor(name=name, type=_ptype(tp), read_only=not m.get("tunable"),
                                   description=(m.get("description", "") +
                                                (f" [{m['unit']}]" if m.get("unit") else "")))
        lo, hi = m.get("lo"), m.get("hi")
        if (lo is not None or hi is not None) and tp in (int, float):
            if tp is float:
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(lo if lo is not None else -1e300),
                    to_value=float(hi if hi is not None else 1e300), step=0.0)]
            else:
                desc.integer_range = [IntegerRange(from_value=int(lo if lo is not None else -2**62),
                                                   to_value=int(hi if hi is not None else 2**62), step=0)]
        default = dflt[name]
        if isinstance(default, tuple):
            default = list(default)
        try:
            node.declare_parameter(name, default, desc)
        except Exception as exc:  # rclpy raises several types for bad overrides
            raise ParameterError(f"parameter '{name}': {exc}") from exc
    values = {}
    for name, _tp, _f in config.flat_fields(cls):
        v = node.get_parameter(name).value
        values[name] = v
    return config.build(cls, values)


class Retuning:
    """A node's tunable parameters (``config.param(tunable=True)``: a controller's gains) taken
    while it runs, as ``ros2 param set`` sends them. Every other parameter is read-only, which
    rclpy refuses by itself.

    A request is checked whole before anything changes: the new dataclass is built from the
    current values and the request (``config.build``: types, ranges, the cross-field checks)
    and handed to ``check`` (the core's ``check_retune``); a refusal names the parameter and
    the reason and leaves the node as it was. Accepted, ``apply`` gets the new dataclass once
    rclpy has stored the values (its post-set callback): callbacks of one executor never run
    inside a control step, so the change takes effect from the node's next step. Each change
    is logged (name, old and new value, the node's clock) and counted on ``/diagnostics``
    (``retunes``, and ``retuned.<name>``: the latest value and when), which the recorder
    keeps, so a bag says that and when a run's gains changed.
    """

    def __init__(self, node: Node, cls: type, current: Callable[[], Any], check: Callable[[Any], None],
                 apply: Callable[[Any], None], diag: "Diagnostics | None" = None) -> None:
        self.node, self.cls, self.current, self.check, self.apply, self.diag = node, cls, current, check, apply, diag
        self.names = frozenset(config.tunable_names(cls))
        self.count = 0
        self._pending: Any = None
        if diag is not None:
            diag.values["retunes"] = "0"
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def proposal(self, changes: dict[str, Any]) -> Any:
        """The dataclass ``changes`` (``{dotted name: value}``, tunable names only) would give;
        :class:`ParameterError` or ``ValueError`` naming the parameter where it is refused."""
        values = config.values_of(self.current())
        for name, v in changes.items():
            values[name] = tuple(v) if isinstance(v, list) else v
        new = config.build(self.cls, values)  # types, ranges, finite, the cross-field checks
        try:
            self.check(new)
        except ValueError as exc:
            raise ParameterError(f"parameter(s) {', '.join(sorted(changes))}: {exc}") from exc
        return new

    def _on_set(self, params: list) -> Any:
        changes = {p.name: p.value for p in params if p.name in self.names}
        self._pending = None
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self._pending = (self.proposal(changes), changes)
        except (ParameterError, ValueError) as exc:
            self.node.get_logger().warning(f"retune refused: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _post_set(self, _params: list) -> None:
        if self._pending is None:
            return
        (new, changes), self._pending = self._pending, None
        old = config.values_of(self.current())
        self.apply(new)
        self.count += 1
        t = self.node.get_clock().now().nanoseconds * 1e-9
        for name in sorted(changes):
            self.node.get_logger().info(f"retuned {name}: {old[name]!r} -> {changes[name]!r} (t={t:.3f} s)")
            if self.diag is not None:
                self.diag.values[f"retuned.{name}"] = f"{changes[name]!r} at t={t:.3f}"
        if self.diag is not None:
            self.diag.values["retunes"] = str(self.count)


class StepSync:
    """Group messages of several topics by control-step stamp.

    ``add(key, stamp_ns, value)`` stores one part; once every key in
    ``keys`` has a part for a stamp, ``on_complete(stamp_ns, parts)`` runs.
    Incomplete older steps are dropped (and counted) when a newer step
    completes: the graph never acts on a mix of two steps.
    """

    def __init__(self, keys: tuple[str, ...], on_complete: Callable[[int, dict], None],
                 max_pending: int = 64) -> None:
        self.keys = keys
        self.on_complete = on_complete
        self.max_pending = max_pending
        self.pending: dict[int, dict[str, Any]] = {}
        self.last_done: int | None = None
        self.dropped = 0
        self.duplicates = 0
        self.late = 0

    def add(self, key: str, stamp_ns: int, value: Any) -> None:
        """Store ``value`` as ``key``'s part of step ``stamp_ns``; ``on_complete`` runs once the step
        has every key. A stamp not newer than the last completed step is counted late and dropped."""
        if self.last_done is not None and stamp_ns <= self.last_done:
            self.late += 1
            return
        parts = self.pending.setdefault(stamp_ns, {})
        if key in parts:
            self.duplicates += 1
        parts[key] = value
        if len(parts) == len(self.keys):
            del self.pending[stamp_ns]
            stale = [s for s in self.pending if s < stamp_ns]
            for s in stale:
                del self.pending[s]
            self.dropped += len(stale)
            self.last_done = stamp_ns
            self.on_complete(stamp_ns, parts)
        elif len(self.pending) > self.max_pending:
            oldest = min(self.pending)
            del self.pending[oldest]
            self.dropped += 1


class StepTiming:
    """Real-time figures of one node's control step, for ``/diagnostics``.

    Call :meth:`step` once per handled step, when its command goes out, with
    the step's sensor stamp: the wall-clock period between steps goes to a
    :class:`LoopStats`, and (in real time, where stamps are wall-clock times)
    the stamp's age to a :class:`LatencyStats`. In lockstep the stamps are
    simulation time, so only the period is kept (it says how fast the graph
    steps, not whether it is late).
    """

    def __init__(self, period_s: float, realtime: bool, window: int = 2000, latency: bool = True) -> None:
        self.realtime = realtime
        self.with_latency = latency
        self.loop = LoopStats(period_s, window)
        self.latency = LatencyStats(window)

    def step(self, stamp_ns: int | None = None) -> None:
        """One handled step, its command out now; ``stamp_ns``: its sensor stamp [ns], for the
        latency (real time only)."""
        self.loop.tick(time.monotonic())
        if self.realtime and stamp_ns is not None:
            self.latency.add((time.time_ns() - stamp_ns) * 1e-9)

    def values(self) -> dict[str, str]:
        """The figures as ``/diagnostics`` key-values: the clock, the loop period and, in real time
        with ``latency``, the sensor-to-command latency."""
        vals = {"timing.clock": "wall" if self.realtime else "lockstep"}
        vals.update(self.loop.as_values("loop_period"))
        if self.realtime and self.with_latency:
            vals.update(self.latency.as_values("sensor_to_command"))
        return vals


class Diagnostics:
    """Counters for rejected input and a ``/diagnostics`` publisher."""

    def __init__(self, node: Node, name: str, hardware_id: str = "udv",
                 stamp_ns: Callable[[], int] | None = None) -> None:
        from udv_msgs_py.topics import topic

        t = topic("diagnostics")
        self.node = node
        self.name = name
        self.hardware_id = hardware_id
        # Node.create_publisher: never lifecycle-managed, health is always reported.
        self.pub = Node.create_publisher(node, t.msg_class, t.name, t.pub_qos)
        self.rejected: dict[str, int] = {}
        self.last_reject = ""
        self.values: dict[str, str] = {}
        self.level = DiagnosticStatus.OK
        self.message = "ok"
        #: Where the header stamp comes from (default: the node's clock).
        self.stamp_ns = stamp_ns
        self.step_timing: StepTiming | None = None

    def timing(self, period_s: float, realtime: bool, latency: bool = True) -> StepTiming:
        """Attach a :class:`StepTiming`; its figures go into every report."""
        self.step_timing = StepTiming(period_s, realtime, latency=latency)
        return self.step_timing

    def reject(self, what: str, why: str) -> None:
        """Count a rejected input of kind ``what``, log why (its 1st, 10th, 100th, 1000th and every
        10000th time) and publish a WARN report saying so."""
        self.rejected[what] = self.rejected.get(what, 0) + 1
        self.last_reject = f"{what}: {why}"
        if self.rejected[what] in (1, 10, 100, 1000) or self.rejected[what] % 10000 == 0:
            self.node.get_logger().warning(f"rejected {what} (#{self.rejected[what]}): {why}")
        self.publish(DiagnosticStatus.WARN, f"rejected {what}: {why}")

    def publish(self, level: int | bytes | None = None, message: str | None = None) -> None:
        """Publish a report: :attr:`values`, the timing and the rejection counts, at ``level`` with
        ``message`` (default :attr:`level` and :attr:`message`), stamped by ``stamp_ns`` (default the
        node's clock)."""
        vals = dict(self.values)
        if self.step_timing is not None:
            vals.update(self.step_timing.values())
        vals["rejected_total"] = str(sum(self.rejected.values()))
        for k, v in sorted(self.rejected.items()):
            vals[f"rejected.{k}"] = str(v)
        if self.last_reject:
            vals["last_rejection"] = self.last_reject
        ns = self.stamp_ns() if self.stamp_ns is not None else self.node.get_clock().now().nanoseconds
        level = self.level if level is None else level
        status = (level[0] if isinstance(level, bytes) else int(level), self.name,
                  self.message if message is None else message, self.hardware_id,
                  [(str(k), str(v)) for k, v in vals.items()])
        # Serialized here (cdr.diagnostic_array_bytes, the message rclpy would build): about a
        # quarter of the typed message's cost, a stall of the node's thread once a second.
        self.pub.publish(cdr.diagnostic_array_bytes(ns, [status]))




class PublisherWatch:
    """The publishers of one topic, as ``Node.get_publishers_info_by_topic`` lists them, listed
    again only when they may have changed: when their number (``Node.count_publishers``) is not
    that of the last list, after :meth:`changed` (the caller's reader matched or unmatched a
    writer: one that replaced another between two looks leaves the number as it was), while
    the last list holds an endpoint whose node is not known yet, and at least every
    ``full_every_s``.

    The list is a graph query that builds a Python object per endpoint, and the executor's
    thread stands still meanwhile: in the one-process graph at 1 kHz (real time) 170 µs median,
    390 µs at most, two at each of the supervisor's ten checks a second and one at each of the
    sim bridge's five, each a period answered late. Between two lists a look returns the last
    one, and the callers' checks, which depend on the list alone, then decide what a fresh
    query would have made them decide.

    ``count`` (a caller that subscribes to the topic: its subscription's
    ``get_publisher_count``, the writers its DDS reader has matched, 1-2 µs) tells a change
    instead of the graph's count: ``Node.count_publishers`` walks the process's whole graph
    cache, every endpoint of every node, services included, and took 107 µs (median) in the
    one-process graph, nearly what the list takes. A writer the graph lists but the reader
    never matches (an incompatible QoS) makes the two numbers differ, and the topic is then
    listed at every look, as while a node is unknown."""

    def __init__(self, node: Node, topic_name: str, full_every_s: float = 1.0,
                 count: Callable[[], int] | None = None) -> None:
        self.node = node
        self.topic_name = topic_name
        #: The name the list is taken on (expanded and remapped, as the list's own query does).
        self.resolved = node.resolve_topic_name(topic_name)
        self.full_every_s = full_every_s
        self.count = count if count is not None else (lambda: node.count_publishers(self.resolved))
        self.infos: list | None = None
        self.listed_at = -math.inf
        #: Graph queries made (the looks are more).
        self.queries = 0
        self._changed = False

    def changed(self, _info: object = None) -> None:
        """The topic's writers changed (a matched event of the caller's reader: pass this as
        ``shared_readers.subscribe``'s ``on_matched``): the next look lists them again."""
        self._changed = True

    def get(self, now: float) -> list:
        """The publishers at steady time ``now`` [s]."""
        infos = self.infos
        if (infos is None or self._changed or now - self.listed_at >= self.full_every_s
                or self.count() != len(infos)
                or any(i.node_name == UNKNOWN_NODE for i in infos)):
            self._changed = False  # before the query: a match during it is listed at the next look
            infos = self.infos = self.node.get_publishers_info_by_topic(self.topic_name)
            self.listed_at = now
            self.queries += 1
        return infos


def readers_unmatched(node: Node, pub: Publisher | LocalPublisher, infos: list | None = None) -> int:
    """How many readers of ``pub``'s topic the ROS graph knows of that ``pub`` has not matched yet
    (``infos``: the topic's subscriptions, if already fetched).

    DDS matches a writer and a reader on each side separately: the reader
    (say, the recorder's) may see the writer while the writer does not see
    the reader yet, and what the writer sends in between never reaches it.
    """
    if infos is None:
        infos = node.get_subscriptions_info_by_topic(pub.topic_name)
    return max(0, len(infos) - pub.get_subscription_count())


def hold_first_publish(node: Node, pub: Publisher | LocalPublisher, timeout_s: float = 5.0,
                       readers: str = "") -> None:
    """Make ``pub``'s first message wait until every known reader has matched ``pub``.

    For lockstep: a run's first messages are sent milliseconds after the
    recorder said it was ready (its readers matched every writer), so a
    writer whose own side of the match is still in flight would lose its
    first steps for the recorder (counted as ``before_join``). The wait
    polls :func:`readers_unmatched` (matching runs in the middleware's
    threads, not in the executor); after ``timeout_s`` (a reader with an
    incompatible QoS never matches) the message goes out with a warning
    naming the topic. Later messages are published at once.

    ``readers`` (comma-separated node names, e.g. ``udv_recorder``): also wait
    until the graph lists a reader of each of these nodes on the topic. The
    writer's participant may not know the recorder at all yet (Fast DDS can
    miss the first discovery announcements; the next come 0.5 s later in a launched run,
    ``udv_supervisor.launcher.ANNOUNCE_S``, 3 s by Fast DDS's default), while
    the recorder already matched the writer; 28 steps were lost that way.
    """
    publish = pub.publish
    need = {n.strip() for n in readers.split(",") if n.strip()}

    def waiting() -> str:
        infos = node.get_subscriptions_info_by_topic(pub.topic_name)
        missing = sorted(need - {i.node_name for i in infos})
        if missing:
            return f"no reader of {', '.join(missing)} known"
        left = readers_unmatched(node, pub, infos)
        return f"{left} known reader(s) not matched" if left else ""

    def first(msg) -> None:
        pub.publish = first.after  # from the second message on: the plain publish
        t0 = time.monotonic()
        while (why := waiting()) and time.monotonic() - t0 < timeout_s:
            time.sleep(0.0005)
        if why:
            node.get_logger().warning(f"{pub.topic_name}: {why} after {timeout_s:g} s; publishing anyway")
        first.after(msg)

    first.after = publish  # what takes over after the hold (CallbackTimes times it)
    pub.publish = first


class Finished(Exception):
    """Raised where a node's run is complete (clean exit 0). From a callback, call
    :func:`finish` instead: an exception raised through the EventsExecutor is logged first."""


#: The future :func:`spin` waits on; :func:`finish` completes it.
_FINISH: "Future | None" = None


def finish() -> None:
    """End this process's spin from inside a callback, cleanly (exit 0): the run is complete.

    A callback used to raise :class:`Finished`. The EventsExecutor logs every exception that
    a callback raises, at FATAL with its traceback ("Exception in 'timers' callback", "Error
    occurred at"), before it passes it on: every run's normal end read as a crash in the sim
    bridge's log. Completing the future that :func:`spin` waits on ends the spin instead,
    with nothing raised. The callback returns as usual (guard what must not run after it).
    Outside :func:`spin` (no future to complete) it raises :class:`Finished`, as before."""
    if _FINISH is None:
        raise Finished()
    if not _FINISH.done():
        _FINISH.set_result(True)


class Failed(Exception):
    """Raised from a callback when a node's run cannot go on: its message is logged as an
    error and the process exits with 1 (a run that never started is not a run that finished)."""


def make_executor() -> Executor:
    """The nodes' executor: the SingleThreadedExecutor, or rclpy's
    EventsExecutor (``rclpy.experimental``) with ``UDV_EXECUTOR=events``.

    The EventsExecutor is faster: in lockstep (steady turn, 1 kHz, 2 cores)
    182 steps/s against 114, because half of a node's CPU under the
    SingleThreadedExecutor is the executor rebuilding and scanning its wait
    set in Python (py-spy). On Jazzy 7.1.6, spun with ``spin_once``, it
    failed in two of our fault tests (a respawned controller was never
    activated again; in real time after an overload the supervisor's safe
    state never cleared); spun with :func:`spin` every integration test
    passes under it, and so did a 12-minute soak (33 missions, 11 respawns).
    The launcher picks it for every run (README, "Executors"); the recorder
    keeps the SingleThreadedExecutor. Run either with :func:`spin`."""
    kind = os.environ.get("UDV_EXECUTOR", "single")
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind != "single":
        raise ParameterError(f"UDV_EXECUTOR must be 'single' or 'events', got {kind!r}")
    return SingleThreadedExecutor()


#: A node process still there this long after its stop began (a stop signal, or the end of
#: its spin) writes every thread's Python stack to its log and exits with status 1
#: (``faulthandler``, whose watchdog is a C thread: it works while a thread holds the GIL). Once
#: in some hundreds of CI runs a controller never exited after the run's end, and the
#: launcher killed it 35 s later (its grace) with nothing in its log to say where it hung:
#: the middleware's teardown can deadlock (ros2/rclpy#456's futex waits). The stack says
#: where; the run still fails, as it should. ``UDV_STOP_HANG_S`` sets it (tests).
STOP_HANG_S = float(os.environ.get("UDV_STOP_HANG_S", "20"))


def _arm_stop_watchdog() -> None:
    """(Re)start the stop watchdog (:data:`STOP_HANG_S`)."""
    import faulthandler

    faulthandler.dump_traceback_later(STOP_HANG_S, exit=True, file=sys.stderr)


def _on_stop_signal(signum: int, _frame) -> None:
    """SIGINT/SIGTERM in a node process (installed by :func:`run_nodes`).

    While the executor spins, the stop ends the spin as :func:`finish` does: between two
    callbacks, with the context still valid. rclpy's own handler shut the context down at
    once and then raised ``KeyboardInterrupt`` wherever the main thread was; a callback that
    was running then failed to publish ("publisher's context is invalid") or took the
    ``KeyboardInterrupt``, and the EventsExecutor logged either at FATAL with its traceback,
    at the end of every run a node was stopped in the middle of a callback (4 of 10 real-time
    runs at 1 kHz, where the supervisor's 1 kHz watchdog keeps it in callbacks often). While
    the nodes are being built there is no spin to end: it raises ``KeyboardInterrupt`` as
    before, and ``run_nodes`` stops."""
    _arm_stop_watchdog()
    if _FINISH is not None:
        if not _FINISH.done():
            _FINISH.set_result(True)
    elif not _CLEANING_UP:
        raise KeyboardInterrupt(f"signal {signum}")


#: True while :func:`run_nodes` destroys its nodes: a second stop signal then changes nothing.
_CLEANING_UP = False


def spin(executor: Executor) -> None:
    """Spin until shutdown, or until a callback calls :func:`finish`. The
    EventsExecutor's own ``spin()`` on Jazzy 7.1.6 never fires timers and
    ignores SIGINT (on 7.1.5 it also ignores ``shutdown()``).
    ``spin_until_future_complete`` on :func:`finish`'s future, in 0.1 s
    slices, fires timers, ends on SIGINT and lets a callback's exception out,
    like the ``spin_once`` loop before it, and it handles every ready event in
    one call instead of one per call: a composed lockstep mission ran about
    10 % faster with it (interleaved runs; README, *Performance*). The
    SingleThreadedExecutor spins once at a time, for at most 0.1 s each, until the same future
    is done: a stop signal's Python handler (:func:`_on_stop_signal`) runs only once the main
    thread is back from the middleware's wait, so the wait must end even with nothing to do."""
    global _FINISH
    _FINISH = done = Future()
    try:
        if not isinstance(executor, SingleThreadedExecutor):  # the EventsExecutor
            while rclpy.ok(context=executor.context) and not done.done():
                executor.spin_until_future_complete(done, timeout_sec=0.1)
        else:
            while rclpy.ok(context=executor.context) and not done.done():
                executor.spin_once(timeout_sec=0.1)
    finally:
        _FINISH = None


def wrap_callbacks(nodes: typing.Iterable[Node], wrap: Callable[[Callable, str], Callable]) -> int:
    """Replace the callback of every subscription and timer that ``nodes`` have now by
    ``wrap(callback, label)`` (label ``node:/topic`` or ``node:timer<period in µs>``); how many.
    The shared readers' guard and the callback timing both wrap this way."""
    n = 0
    for node in nodes:
        for sub in list(node.subscriptions):
            sub.callback = wrap(sub.callback, f"{node.get_name()}:{sub.topic_name}")
            n += 1
        for timer in list(node.timers):
            timer.callback = wrap(timer.callback, f"{node.get_name()}:timer{timer.timer_period_ns // 1000}")
            n += 1
    return n


class CallbackTimes:
    """Developer aid (``UDV_CALLBACK_TIMES=DIR``): every subscription and timer callback of the
    process's nodes timed, start and duration on the steady clock, written to
    ``DIR/<nodes>.callbacks.json`` when the process stops; ``python -m
    udv_supervisor.bench.callbacks FILE`` sums them up per callback (the 99th percentile of
    the sensor-to-command latency is one period in a hundred: what matters is which callback
    takes long how often). The wrapper adds about a microsecond to each callback. In a process
    with a hub, a callback's time includes the readers of the messages it handed on inside
    the process (:meth:`udv_msgs_py.shared_readers.ReaderHub.guard`); ``UDV_LOCAL_DELIVERY=0``
    times each reader as a callback of its own.

    Every middleware publish of the nodes is timed too, as ``node:publish:/topic``: the write
    into Fast DDS, which delivers to the readers in the process and wakes those in others on
    the publishing thread (a publish's time is inside the time of the callback that made it; a
    message handed on inside the process is no publish)."""

    def __init__(self, path: str | None = None) -> None:
        #: (start [s, perf_counter], duration [s], "node:topic", "node:timer<period in us>" or
        #: "node:publish:topic")
        self.records: list[tuple[float, float, str]] = []
        #: Where :meth:`write` writes by default.
        self.path = path

    def wrap(self, nodes: typing.Iterable[Node]) -> int:
        """Time every callback and every publisher's ``publish`` of ``nodes`` from now on (a
        publisher made later is not timed); how many were wrapped."""
        nodes = list(nodes)
        n = wrap_callbacks(nodes, self._timed)
        for node in nodes:
            for pub in list(node.publishers):
                name = f"{node.get_name()}:publish:{pub.topic_name}"
                held = pub.publish
                if hasattr(held, "after"):  # hold_first_publish: time the publish that follows the hold
                    held.after = self._timed(held.after, name)
                else:  # an instance attribute, looked up before the class's method
                    pub.publish = self._timed(held, name)
                n += 1
        return n

    @classmethod
    def from_env(cls, nodes: typing.Sequence[Node], label: str) -> "CallbackTimes | None":
        """With ``UDV_CALLBACK_TIMES=DIR``: one timing ``nodes`` (:meth:`wrap`) that writes to
        ``DIR/<label>.callbacks.json``; else None."""
        times_dir = os.environ.get("UDV_CALLBACK_TIMES")
        if not times_dir:
            return None
        os.makedirs(times_dir, exist_ok=True)
        times = cls(os.path.join(times_dir, f"{label}.callbacks.json"))
        times.wrap(nodes)
        return times

    def _timed(self, callback: Callable, name: str) -> Callable:
        records, clock = self.records, time.perf_counter

        def timed(*args):
            t = clock()
            try:
                return callback(*args)
            finally:
                records.append((t, clock() - t, name))

        return timed

    def write(self, path: str | None = None) -> None:
        """Write the records as JSON to ``path`` (default :attr:`path`)."""
        import json

        with open(path or self.path, "w") as fh:
            json.dump(self.records, fh)


def take_queued(sub: Subscription, limit: int) -> typing.Iterator[tuple[bytes, dict]]:
    """``(raw, info)`` of what is queued on a raw subscription (``raw=True``) now, at most
    ``limit`` messages, taken past the executor: one executor wake-up per message costs more
    than what the recorder or the live view does with it. Raises what rclpy raises (an
    ``InvalidHandle`` while shutting down); the callers decide."""
    with sub.handle:
        for _ in range(limit):
            r = sub.handle.take_message(sub.msg_type, True)
            if r is None:
                return
            yield r[0], r[1]


def handle_each(items: typing.Iterable[tuple[bytes, dict]], handle: Callable[[bytes, dict], None],
                on_error: Callable[[Exception], None]) -> int:
    """``handle(raw, info)`` for each of ``items`` (:func:`take_queued`'s, say); how many were
    taken. An exception, from the take or from ``handle``, ends the batch and goes to
    ``on_error``: the message it was on is lost, the rest stays queued for the next call."""
    n = 0
    try:
        for raw, info in items:
            n += 1
            handle(raw, info)
    except Exception as exc:
        on_error(exc)
    return n


def undeclared(node: Node) -> list[str]:
    """Parameters given to ``node`` (a parameter file, ``-p``) that it does not declare, which
    rclpy ignores: a misspelt name, or a ``/**`` entry meant for another node."""
    return sorted(set(node._parameter_overrides) - set(node._parameters))


def warn_undeclared(node: Node) -> None:
    """Log :func:`undeclared` once at start-up (``udv launch`` refuses such a file before it
    starts anything: ``udv_supervisor.param_files``; a node started by hand only says so)."""
    names = undeclared(node)
    if names:
        node.get_logger().warning(f"parameter(s) given but not declared by this node, ignored: {', '.join(names)} "
                                  "(misspelt? the node's parameters: udv params)")


def exit_process(code: int) -> None:
    """A node process's last call, ``exit_process(run_node(...))``: :func:`sys.exit`, with the
    stop watchdog (:data:`STOP_HANG_S`) armed again when the interpreter's exit begins (an
    ``atexit`` handler), since that exit (the other atexit handlers, the middleware's
    destructors) can hang as well. Armed at the exit itself, not here: a caller that catches
    the ``SystemExit`` (a test of a node's ``main``) must not be killed 20 s later."""
    import atexit

    atexit.register(_arm_stop_watchdog)
    sys.exit(code)


def profiled(name: str, fn: Callable, *args: Any) -> Any:
    """``fn(*args)``; with ``UDV_PROFILE_DIR`` set (a developer aid), under cProfile, the stats
    written to ``DIR/NAME.prof`` when it returns or raises (README, *Performance*)."""
    prof_dir = os.environ.get("UDV_PROFILE_DIR")
    if not prof_dir:
        return fn(*args)
    import cProfile

    prof = cProfile.Profile()
    os.makedirs(prof_dir, exist_ok=True)
    try:
        return prof.runcall(fn, *args)  # the same loop as without profiling
    finally:
        prof.dump_stats(os.path.join(prof_dir, name + ".prof"))


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Common ``main``: init, build, spin, shut down cleanly; exit code."""
    return run_nodes((factory,), args)


def run_nodes(factories: typing.Sequence[Callable[[], Node]], args: list[str] | None = None,
              hub_name: str | None = None) -> int:
    """Several nodes in one process and one executor (a composed process, as a
    ROS 2 component container runs them): init, build each, spin, shut all
    down cleanly; exit code. A node's :class:`Finished` ends them all.

    ``hub_name``: the nodes share one reader per sensor topic and one
    ``/clock`` reader (:mod:`udv_msgs_py.shared_readers`), on a node of that name.

    SIGINT and SIGTERM stop the process cleanly (exit 0) with the nodes' own handler
    (:func:`_on_stop_signal`), not rclpy's: the callback that is running completes, the spin
    ends, and the nodes are closed and destroyed before the context is shut down. The
    previous handlers are back when it returns."""
    from udv_msgs_py import shared_readers

    global _CLEANING_UP
    timed: CallbackTimes | None = None
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    previous = {sig: signal.signal(sig, _on_stop_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    nodes: list[Node] = []
    code = 0
    executor = None
    hub = None
    try:
        if hub_name is not None:
            hub = shared_readers.ReaderHub(shared_readers.hub_node(hub_name))
            shared_readers.install(hub)
        for factory in factories:
            nodes.append(factory())
            warn_undeclared(nodes[-1])
        if hub is not None:
            hub.share_clock(nodes)
        executor = make_executor()
        for node in ([hub.node] if hub is not None else []) + nodes:
            executor.add_node(node)
        if hub is not None:
            hub.guard_nodes(nodes)
            hub.start(executor)
        # Developer aid: every callback and publish timed, written at exit (CallbackTimes).
        timed = CallbackTimes.from_env(([hub.node] if hub is not None else []) + nodes,
                                       "+".join(n.get_name() for n in nodes))
        profiled("+".join(n.get_name() for n in nodes), spin, executor)
    except ParameterError as exc:
        # Raised while a node declares its parameters: name the node being built.
        where = factories[min(len(nodes), len(factories) - 1)]
        name = getattr(where, "__qualname__", "udv").split(".")[0]
        print(f"[{name}] parameter error: {exc}", file=sys.stderr)
        code = PARAMETER_ERROR_EXIT
    except (KeyboardInterrupt, ExternalShutdownException, Finished):
        pass
    except Failed as exc:
        print(f"[{'+'.join(n.get_name() for n in nodes) or 'udv'}] failed: {exc}", file=sys.stderr)
        code = 1
    except RCLError as exc:
        # The context shut down from elsewhere while the executor builds its wait set (until
        # session 13 rclpy's SIGINT handler did that): spin() raises this instead of
        # ExternalShutdownException. A clean stop.
        if rclpy.ok():
            raise
        del exc
    finally:
        _CLEANING_UP = True
        _arm_stop_watchdog()  # the teardown must end (STOP_HANG_S)
        try:
            if executor is not None:
                # rclpy's order: the executor first (it drops its half-run wait generator and its
                # nodes), then the nodes. A hang in destroy_node was seen once in the bench's probe,
                # which skipped this; it was not reproduced, so this is the documented order, not a
                # proven fix.
                executor.shutdown(timeout_sec=1.0)
            for node in reversed(nodes):
                close = getattr(node, "close", None)
                if callable(close):
                    close()
                node.destroy_node()
            if hub is not None:
                if hub.executor is not None:
                    print(f"[{hub.node.get_name()}] {hub.summary()}", file=sys.stderr, flush=True)
                shared_readers.install(None)
                hub.node.destroy_node()
            rclpy.try_shutdown()
            if timed is not None:
                timed.write()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        finally:
            _CLEANING_UP = False
            import faulthandler

            faulthandler.cancel_dump_traceback_later()  # a process that goes on is never killed by it
    return code
