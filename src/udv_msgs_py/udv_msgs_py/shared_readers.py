"""One DDS reader per topic and process: the readers of a composed process, shared.

rclcpp's component containers can hand a message to the subscriptions of the
same process without the middleware (intra-process communication); rclpy
has nothing like it, and each subscription is a DDS reader of its own. In
the composed onboard process (``udv launch --compose``) the sensor topics
had two or three readers each (the supervisor's, the steering controller's,
the walking controller's) and ``/clock`` three (one per node's time source).
Each reader costs the publisher a delivery and the executor an event and a
callback, one after another on the lockstep's critical path.

A :class:`ReaderHub` (installed by ``udv_compose`` with :func:`install`)
owns one raw subscription per topic, on a node of its own named after the
process (``udv_onboard``, ``udv_lower``), and hands each serialized message
to the callbacks of every node that subscribed, in the order they did. The
nodes stay separate nodes; they subscribe with :func:`subscribe`, which
without a hub (a node in its own process) is a plain raw subscription of
the node. The hub's reader has the topic's contract QoS.

:meth:`ReaderHub.share_clock` does the same for the time sources: the
member nodes on ``use_sim_time`` give up their own ``/clock`` subscription
(rclpy's ``TimeSource``), and the hub's raw ``/clock`` reader sets every
one of their clocks, as rclpy's ``TimeSource.clock_callback`` does (same
:class:`rclpy.time.Time`, same jump callbacks). A node's ``use_sim_time``
is therefore read once, when the process starts; changing it at run time
has no effect in a composed process.

**Delivery inside the process.** A member's publisher of a topic the hub reads is a
:class:`LocalPublisher` (:func:`publisher`). While the hub's reader is the topic's only
matched reader (no other process reads it, nor a node's own subscription in this one: Fast
DDS matches a process's own endpoints as they are created, so the count is exact), a
serialized message is not published: its bytes object is queued for the hub's callbacks of
the topic (:meth:`ReaderHub.deliver`), as rclcpp's intra-process communication hands a
message to the subscriptions of its own process. With any other reader (the recorder, the
live view, a probe) the message is published and comes back through the hub's reader as
before, once; typed messages are always published. The queue is handed on when the
outermost callback of the process returns (every subscription and timer callback of the
members and of the hub is wrapped, :meth:`ReaderHub.guard`), in the order it was filled, so
no reader runs inside the callback that published to it; a publish outside any callback
(a service's, a client's future) is handed on by an executor task. A lockstep graph
answers itself forever (a step's messages, then the commands, then the next step's), so
at most :data:`DRAIN_MAX` messages are handed on before the executor runs again (its
timers and the middleware's events). What it saves: each message's write into Fast DDS,
its take and the executor's dispatch (4-5 µs a hop, and about 12 a lockstep step in one
process). What it changes for a reader: not the content, and not the order of a topic's
messages while their way stays the same; the same bytes object goes to every member. When
the last outside reader leaves, the first message handed on inside can overtake the last
one published, which is still in the executor's queue (once per topic and leave; the
assemblers group a step's messages by stamp and count one that goes back).
``UDV_LOCAL_DELIVERY=0`` switches it off (everything
published, as until session 21; ``udv launch --compose`` sets it, since the two composed
processes gained nothing by it: ``udv_supervisor.launcher.run_env``); at the end of the run the process's log says how many
messages went which way (:meth:`ReaderHub.summary`). The writer checks are unchanged: a
local publisher is still a DDS writer its readers match and count.

What the graph shows: ``ros2 topic info -v`` lists the hub node as the
topic's one reader in the process, and the member nodes without it. The
launcher counts the sim bridge's expected readers the same way
(``udv_supervisor.launcher.expected_readers``). The sim bridge's command readers and the
supervisor's request readers are shared the same way. Remapping: a reader is shared
by the nodes that resolve a topic to the same name, each with its own remaps
(``-r /udv/imu:=/x`` for the process, ``-r udv_supervisor:/udv/imu:=/x`` for
one node); the hub node itself takes no command-line arguments, so no remap
applies twice.
"""

from __future__ import annotations

import os
from collections import deque
from typing import Callable

from rclpy.clock import ClockType, ROSClock
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.serialization import deserialize_message
from rclpy.time import Time

from udv_msgs_py import convert
from udv_msgs_py.cdr import cdr_stamp_ns
from udv_msgs_py.topics import Topic, topic

RawCallback = Callable[[bytes], None]

_HUB: "ReaderHub | None" = None


class ReaderHub:
    """The shared readers of one process, on ``node`` (module docstring; :func:`hub_node` makes one)."""

    def __init__(self, node: Node) -> None:
        self.node = node
        #: Resolved topic name -> (the subscription, the callbacks in subscription order, the
        #: contract topic, the matched-event callbacks or None when the reader has no such event).
        self.readers: dict[str, tuple[object, list[RawCallback], Topic, list | None]] = {}
        #: The clocks the hub's /clock reader sets (:meth:`share_clock`).
        self.clocks: list[ROSClock] = []
        #: Hand a member's serialized message to the process's readers without the middleware
        #: when the hub's reader is its only reader (:class:`LocalPublisher`).
        self.local = os.environ.get("UDV_LOCAL_DELIVERY", "1") != "0"
        #: Messages delivered in the process, not yet handed on: (the topic's callbacks, the bytes).
        self.queue: deque = deque()
        #: How many guarded callbacks are running (:meth:`guard`): the outermost one drains the queue.
        self.depth = 0
        self.executor = None
        self._task_pending = False
        #: The members' serialized messages handed on inside the process, and those published
        #: (another reader, or a typed message): reported when the process stops (:meth:`summary`).
        self.handed_on = 0
        self.published = 0

    def subscribe(self, t: Topic, callback: RawCallback, name: str | None = None,
                  on_matched: Callable[[object], None] | None = None) -> object:
        """Deliver every serialized message of ``t`` (under the resolved topic ``name``, default
        the contract's) to ``callback``; the shared subscription. ``on_matched``: called with
        the reader's matched status at each match or unmatch of a writer (:func:`subscribe`);
        the reader is made with that event when its first member asks for it."""
        name = t.name if name is None else name
        entry = self.readers.get(name)
        if entry is None:
            callbacks: list[RawCallback] = []
            matched: list[Callable[[object], None]] | None = [] if on_matched is not None else None

            def fan_out(data: bytes, cbs=callbacks) -> None:
                for cb in cbs:
                    cb(data)

            sub = self.node.create_subscription(t.msg_class, name, self.guard(fan_out), t.qos_profile, raw=True,
                                                event_callbacks=_matched_events(matched))
            entry = self.readers[name] = (sub, callbacks, t, matched)
        elif entry[2] != t:
            raise ValueError(f"{name}: subscribed as {t} and as {entry[2]}")
        if on_matched is not None:
            if entry[3] is None:
                raise ValueError(f"{name}: the shared reader was made without its matched event")
            entry[3].append(on_matched)
        entry[1].append(callback)
        return entry[0]

    # -- delivery inside the process -------------------------------------------------
    def deliver(self, callbacks: list[RawCallback], data: bytes) -> None:
        """Queue ``data`` for ``callbacks`` (a topic's readers in the process); handed on when the
        outermost guarded callback returns, or by an executor task when none is running."""
        self.queue.append((callbacks, data))
        self.handed_on += 1
        if self.depth == 0:
            self._schedule()

    def _schedule(self) -> None:
        """One executor task to drain the queue, unless one is pending already."""
        if self.executor is None or self._task_pending:  # before the spin: start() schedules what is queued
            return
        self._task_pending = True
        self.executor.create_task(self._drain_task)

    def _drain_task(self) -> None:
        self._task_pending = False
        self.drain()

    def guard(self, callback: Callable) -> Callable:
        """``callback`` that, as the outermost one running, hands on what it delivered when it returns."""
        def guarded(*args):
            self.depth += 1
            try:
                return callback(*args)
            finally:
                self.depth -= 1
                if self.depth == 0 and self.queue:
                    self.drain()
        return guarded

    def drain(self) -> None:
        """Hand on up to :data:`DRAIN_MAX` queued messages, and what their callbacks deliver in turn;
        the rest in an executor task, so that timers and the middleware's events are not kept waiting."""
        q, n = self.queue, DRAIN_MAX
        self.depth += 1
        try:
            while q and n:
                callbacks, data = q.popleft()
                n -= 1
                for cb in callbacks:
                    cb(data)
        finally:
            self.depth -= 1
            if q:
                self._schedule()

    def guard_nodes(self, nodes: list[Node]) -> None:
        """Guard the subscription and timer callbacks the member ``nodes`` have now (:meth:`guard`)."""
        from udv_msgs_py.node_tools import wrap_callbacks

        wrap_callbacks(nodes, lambda callback, _label: self.guard(callback))

    def start(self, executor: Executor) -> None:
        """The executor is spinning the hub's node: queued messages can be handed on."""
        self.executor = executor
        if self.queue:
            self._schedule()

    def summary(self) -> str:
        """How many of the members' messages went which way (logged when the process stops)."""
        return (f"{self.handed_on} messages handed on inside the process, {self.published} published "
                f"(local delivery {'on' if self.local else 'off: UDV_LOCAL_DELIVERY=0'})")

    def share_clock(self, nodes: list[Node]) -> int:
        """Drive the clocks of the ``use_sim_time`` nodes among ``nodes`` from one ``/clock`` reader;
        how many there are. Their own time sources' subscriptions are destroyed."""
        shared = []
        for node in nodes:
            if not node.get_parameter("use_sim_time").value:
                continue
            node._time_source.detach_node()  # rclpy's Node owns one TimeSource; this drops its /clock reader
            shared.append(node.get_clock())
        if shared and not self.clocks:
            self.subscribe(topic("clock"), self._on_clock)
        self.clocks.extend(shared)
        return len(shared)

    def _on_clock(self, data: bytes) -> None:
        try:
            ns = clock_ns(data)
        except Exception as exc:  # no valid serialization of a Clock: the clocks keep their time
            self.node.get_logger().warning(f"/clock: undecodable message ({len(data)} bytes): {exc}",
                                           throttle_duration_sec=10.0)
            return
        if ns < 0:  # rclpy's Time holds no time before the epoch
            self.node.get_logger().warning(f"/clock: negative time {ns} ns ignored", throttle_duration_sec=10.0)
            return
        now = Time(nanoseconds=ns, clock_type=ClockType.ROS_TIME)
        for clock in self.clocks:
            clock.set_ros_time_override(now)


#: At most this many messages are handed on in the process before the executor runs again.
DRAIN_MAX = 128


class LocalPublisher:
    """A member node's publisher of a topic the hub reads: a serialized message goes to the
    hub's callbacks directly (:meth:`ReaderHub.deliver`) while the hub's reader is the topic's only
    matched reader (Fast DDS matches a process's own endpoints when they are created); with any
    other reader (another process's, or a typed one of this process) it is published. Anything
    else is the rclpy publisher's."""

    def __init__(self, pub, hub: ReaderHub, name: str) -> None:
        self._pub, self._hub, self._name = pub, hub, name
        self._count = pub.handle.get_subscription_count

    def publish(self, msg: object) -> None:
        """Hand ``msg`` (serialized bytes) to the hub's readers while the hub's reader is the
        topic's only matched one; else publish it (bytes or a typed message)."""
        entry = self._hub.readers.get(self._name)
        if entry is not None and type(msg) is bytes and self._hub.local and self._count() == 1:
            self._hub.deliver(entry[1], msg)
        else:
            self._hub.published += 1
            self._pub.publish(msg)

    def __getattr__(self, name: str):  # the rest of rclpy's Publisher (counts, handle, topic_name, ...)
        if name.startswith("_"):  # never for its own fields (copy, pickle: not yet set)
            raise AttributeError(name)
        return getattr(self._pub, name)


def publisher(node: Node, t: Topic) -> LocalPublisher | Publisher:
    """A publisher of ``t`` for ``node``: a :class:`LocalPublisher` where a hub is installed, else
    the node's own rclpy publisher."""
    pub = Node.create_publisher(node, t.msg_class, t.name, t.pub_qos)  # never a lifecycle publisher
    if _HUB is not None:
        return LocalPublisher(pub, _HUB, node.resolve_topic_name(t.name))
    return pub


def clock_ns(data: bytes) -> int:
    """The time of a serialized ``rosgraph_msgs/Clock`` in ns: read from the CDR bytes, or by
    rclpy for another encapsulation. Raises (ValueError, or what rclpy raises) on bytes that
    are no Clock."""
    ns = cdr_stamp_ns(data)  # its one field, builtin_interfaces/Time, lies where a header's stamp does
    if ns is None:
        ns = convert.time_to_ns(deserialize_message(data, topic("clock").msg_class).clock)
    return ns


def hub_node(name: str) -> Node:
    """The hub's node: no command-line arguments (the members' remaps are already in the names it
    subscribes to, and it has no parameters of its own; without ``use_sim_time`` its own time
    source reads no ``/clock``)."""
    return Node(name, use_global_arguments=False)


def install(hub: ReaderHub | None) -> None:
    """Make ``hub`` the process's shared readers (None: every node subscribes on its own)."""
    global _HUB
    _HUB = hub


def _matched_events(callbacks: list | None):
    """The subscription event callbacks that call each of ``callbacks`` at a matched event
    (None: no event handler, nothing added to the executor)."""
    if callbacks is None:
        return None
    from rclpy.event_handler import SubscriptionEventCallbacks

    def matched(info) -> None:
        for cb in callbacks:
            cb(info)

    return SubscriptionEventCallbacks(matched=matched)


def subscribe(node: Node, t: Topic, callback: RawCallback,
              on_matched: Callable[[object], None] | None = None) -> object:
    """A raw subscription of ``t`` for ``node``: the process's shared reader where a hub is
    installed, else the node's own. ``on_matched``: called with the reader's matched status
    (rclpy's ``QoSSubscriptionMatchedInfo``: total and current counts, and their changes) each
    time a writer is matched or unmatched, also when one replaced another and the number stayed
    the same."""
    if _HUB is not None:
        return _HUB.subscribe(t, callback, node.resolve_topic_name(t.name), on_matched)
    return node.create_subscription(t.msg_class, t.name, callback, t.qos_profile, raw=True,
                                    event_callbacks=_matched_events([on_matched] if on_matched else None))
