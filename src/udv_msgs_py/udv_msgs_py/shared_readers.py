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

What the graph shows: ``ros2 topic info -v`` lists the hub node as the
topic's one reader in the process, and the member nodes without it. The
launcher counts the sim bridge's expected readers the same way
(``udv_supervisor.launcher.expected_readers``). Remapping: a reader is shared
by the nodes that resolve a topic to the same name, each with its own remaps
(``-r /udv/imu:=/x`` for the process, ``-r udv_supervisor:/udv/imu:=/x`` for
one node); the hub node itself takes no command-line arguments, so no remap
applies twice.
"""

from __future__ import annotations

from typing import Callable

from rclpy.clock import ClockType, ROSClock
from rclpy.node import Node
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
        #: Resolved topic name -> (the subscription, the callbacks in subscription order, the contract topic).
        self.readers: dict[str, tuple[object, list[RawCallback], Topic]] = {}
        #: The clocks the hub's /clock reader sets (:meth:`share_clock`).
        self.clocks: list[ROSClock] = []

    def subscribe(self, t: Topic, callback: RawCallback, name: str | None = None) -> object:
        """Deliver every serialized message of ``t`` (under the resolved topic ``name``, default
        the contract's) to ``callback``; the shared subscription."""
        name = t.name if name is None else name
        entry = self.readers.get(name)
        if entry is None:
            callbacks: list[RawCallback] = []

            def fan_out(data: bytes, cbs=callbacks) -> None:
                for cb in cbs:
                    cb(data)

            sub = self.node.create_subscription(t.msg_class, name, fan_out, t.qos_profile, raw=True)
            entry = self.readers[name] = (sub, callbacks, t)
        elif entry[2] != t:
            raise ValueError(f"{name}: subscribed as {t} and as {entry[2]}")
        entry[1].append(callback)
        return entry[0]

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


def subscribe(node: Node, t: Topic, callback: RawCallback) -> object:
    """A raw subscription of ``t`` for ``node``: the process's shared reader where a hub is
    installed, else the node's own."""
    if _HUB is not None:
        return _HUB.subscribe(t, callback, node.resolve_topic_name(t.name))
    return node.create_subscription(t.msg_class, t.name, callback, t.qos_profile, raw=True)
