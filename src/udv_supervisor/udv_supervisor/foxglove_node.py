"""udv_foxglove: the live view, every contract topic on a local Foxglove WebSocket.

``udv launch SCENARIO --foxglove`` starts this node beside the graph; the
Foxglove app connects to ``ws://localhost:8765`` (Open connection ->
Foxglove WebSocket). The server is foxglove-sdk's (``foxglove.start_server``,
protocol ``foxglove.websocket.v1``), bound to 127.0.0.1 unless ``host`` says
otherwise.

Every topic of :data:`udv_msgs_py.topics.TOPICS` gets one Foxglove channel,
advertised at start: schema name = the ROS 2 type (``sensor_msgs/msg/Imu``),
schema encoding ``ros2msg`` with the full message definition that the bags
embed (:func:`udv_supervisor.mcap_bag.message_definition`), message encoding
``cdr``. Messages are taken raw and forwarded as they are (no decoding, no
re-encoding). Log time: the message's header stamp when it has one,
otherwise the node's clock (sim time in lockstep, as the recorder does). The
server advertises the ``time`` capability and broadcasts that clock, so the
app's timeline follows sim time in lockstep.

Never in the lockstep's way: the readers of control data are best-effort,
keep-last (``depth``), so a slow live view loses samples instead of holding
a writer back (a keep-last reliable writer never waits for a reader
either); latched topics (mode, transitions) are read reliable and
transient-local so that a client sees the current mode at once. The sim
bridge's start gate counts this node's readers (the launcher raises its
expected counts by this node's share), so they never stand in for a node
the lockstep waits for. Client connections and subscriptions are handled
by the SDK's own threads; nothing a client does reaches the ROS side except
the subscription counters of the listener, which never raise.

Health on ``/diagnostics`` (``udv_foxglove``) every second: clients,
subscribed channels, messages received and forwarded per second.
"""

from __future__ import annotations

import socket
import threading
import time
from collections import deque
from copy import copy
from dataclasses import dataclass

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from udv_model.config import ParameterError, param
from udv_msgs_py.node_tools import Diagnostics, declare_and_load, run_node
from udv_msgs_py.topics import TOPICS, Topic
from udv_supervisor.mcap_bag import message_definition
from udv_supervisor.recorder_node import TAKE_BATCH, UNSET_STAMP_AFTER_NS, leads_with_time, stamp_from_cdr

#: What a Foxglove ROS 2 channel carries (foxglove_bridge and rosbag2 MCAP use the same).
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
DEFAULT_PORT = 8765


@dataclass(frozen=True)
class FoxgloveParams:
    host: str = param("127.0.0.1", "address the WebSocket server binds to (127.0.0.1: this machine only)")
    port: int = param(DEFAULT_PORT, "WebSocket port (0: any free port, printed at start)", lo=0, hi=65535)
    depth: int = param(10, "reader history per topic (keep last); older samples are dropped, never waited for",
                       lo=1, hi=10000)
    time_broadcast_hz: float = param(20.0, "how often the server tells clients the current (sim) time",
                                     lo=0.1, hi=1000.0, unit="Hz")
    backlog: int = param(1024, "outgoing messages buffered per client; the oldest is dropped when full",
                         lo=16, hi=1_000_000)


def port_problem(host: str, port: int) -> str | None:
    """Why ``host:port`` cannot be listened on (None when it can); for a clear error before launching."""
    if not 0 <= port <= 65535:
        return f"port {port} is not in 0..65535"
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except OSError as exc:
        return f"cannot resolve {host!r}: {exc}"
    fam, _, _, _, addr = infos[0]
    with socket.socket(fam, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(addr)
        except OSError as exc:
            return f"cannot listen on {host}:{port}: {exc.strerror or exc}"
    return None


def reader_qos(t: Topic, depth: int) -> QoSProfile:
    """The live view's reader QoS: best-effort keep-last, except latched topics (reliable, transient-local)."""
    q = copy(t.qos_profile)
    if q.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        return q
    q.reliability = ReliabilityPolicy.BEST_EFFORT
    q.depth = depth
    return q


def make_channels(context=None) -> dict[str, object]:
    """One foxglove-sdk channel per contract topic: ROS 2 schema, CDR messages."""
    import foxglove

    chans = {}
    for t in TOPICS:
        text, rihs01 = message_definition(t.type_name)
        schema = foxglove.Schema(name=t.type_name, encoding=SCHEMA_ENCODING, data=text.encode())
        chans[t.name] = foxglove.Channel(t.name, schema=schema, message_encoding=MESSAGE_ENCODING,
                                         context=context, metadata={"topic_type_hash": rihs01})
    return chans


class _Listener:
    """Counts clients and subscriptions (the SDK calls it from its own threads); never raises."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.subs: dict[int, set[int]] = {}  # client id -> channel ids
        self.connects = 0
        #: Channels a client subscribed to since the last :meth:`take_new` (their latched state is resent).
        self.new: set[int] = set()

    def on_subscribe(self, client, channel) -> None:
        try:
            with self.lock:
                if client.id not in self.subs:
                    self.connects += 1
                self.subs.setdefault(client.id, set()).add(channel.id)
                self.new.add(channel.id)
        except Exception:
            pass

    def take_new(self) -> set[int]:
        with self.lock:
            new, self.new = self.new, set()
        return new

    def on_unsubscribe(self, client, channel) -> None:
        try:
            with self.lock:
                s = self.subs.get(client.id)
                if s is not None:
                    s.discard(channel.id)
                    if not s:
                        del self.subs[client.id]
        except Exception:
            pass

    def snapshot(self) -> tuple[int, int, int]:
        """(clients with a subscription, subscriptions, clients seen so far)."""
        with self.lock:
            return len(self.subs), sum(len(s) for s in self.subs.values()), self.connects


class FoxgloveNode(Node):
    def __init__(self) -> None:
        super().__init__("udv_foxglove")
        self.p: FoxgloveParams = declare_and_load(self, FoxgloveParams)
        problem = port_problem(self.p.host, self.p.port) if self.p.port else None
        if problem:
            raise ParameterError(f"parameter 'port': {problem}")
        import foxglove
        from foxglove.websocket import Capability

        self.fg_context = foxglove.Context()
        self.channels = make_channels(self.fg_context)
        self.listener = _Listener()
        try:
            self.server = foxglove.start_server(
                name="udv", host=self.p.host, port=self.p.port, capabilities=[Capability.Time],
                server_listener=self.listener, context=self.fg_context, message_backlog_size=self.p.backlog)
        except Exception as exc:  # the SDK raises its own error types
            raise ParameterError(f"parameters 'host'/'port': cannot serve on {self.p.host}:{self.p.port}: {exc}") from exc
        self.stamped = {t.name: leads_with_time(t.msg_class) for t in TOPICS}
        #: Latched topics: what a late-joining ROS reader would get, resent to a client that subscribes.
        self.latched = {t.name: deque(maxlen=t.qos_profile.depth) for t in TOPICS
                        if t.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL}
        self.by_channel = {ch.id(): name for name, ch in self.channels.items()}
        self.received = 0
        self.forwarded = 0
        self.last_ns = 0
        self.diag = Diagnostics(self, "udv_foxglove")
        self.subs = {}
        for t in TOPICS:
            self.subs[t.name] = self.create_subscription(
                t.msg_class, t.name, lambda raw, t=t: self._on_raw(t, raw), reader_qos(t, self.p.depth), raw=True)
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # with use_sim_time a ROS timer would wait for /clock
        self.create_timer(1.0 / self.p.time_broadcast_hz, self._broadcast_time, clock=steady)
        self.create_timer(1.0, self._diag_tick, clock=steady)
        self._diag_prev = (time.monotonic(), 0, 0)
        # The launcher waits for this line.
        self.get_logger().info(f"serving {len(TOPICS)} topics on ws://{self.p.host}:{self.server.port} "
                               f"(Foxglove: Open connection -> Foxglove WebSocket)")

    # -- messages ------------------------------------------------------------
    def _on_raw(self, t: Topic, raw: bytes) -> None:
        self._forward(t, raw)
        sub = self.subs[t.name]
        try:  # take what else is queued: one executor wake-up per message costs more than forwarding
            with sub.handle:
                for _ in range(TAKE_BATCH):
                    r = sub.handle.take_message(sub.msg_type, True)
                    if r is None:
                        break
                    self._forward(t, r[0])
        except Exception:  # InvalidHandle while shutting down
            pass

    def _forward(self, t: Topic, raw: bytes) -> None:
        self.received += 1
        ns = stamp_from_cdr(raw) if self.stamped[t.name] else None
        if ns is not None:
            self.last_ns = max(self.last_ns, ns)
        ch = self.channels[t.name]
        latched = self.latched.get(t.name)
        live = ch.has_sinks()  # no client subscribed: nothing to do (the SDK would drop it too)
        if not live and latched is None:
            return
        if ns is None or ns < 0 or (ns == 0 and self.get_clock().now().nanoseconds > UNSET_STAMP_AFTER_NS):
            ns = max(self.get_clock().now().nanoseconds, 0)
        if latched is not None:
            latched.append((raw, ns))
        if live:
            ch.log(raw, log_time=ns)
            self.forwarded += 1

    def _resend_latched(self) -> None:
        """The current state of latched topics (mode, transitions) for clients that just subscribed.

        The server has one sink for all clients, so clients subscribed
        before see the state once more: harmless for a state.
        """
        for cid in self.listener.take_new():
            name = self.by_channel.get(cid)
            if name in self.latched:
                for raw, ns in list(self.latched[name]):
                    self.channels[name].log(raw, log_time=ns)

    # -- time, health ----------------------------------------------------------
    def _now_ns(self) -> int:
        return max(self.get_clock().now().nanoseconds, self.last_ns)

    def _broadcast_time(self) -> None:
        try:
            self._resend_latched()
            self.server.broadcast_time(self._now_ns())
        except Exception as exc:  # a client going away mid-call must never stop the node
            self.get_logger().warning(f"live view: {exc}", throttle_duration_sec=10.0)

    def _diag_tick(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus

        clients, nsubs, seen = self.listener.snapshot()
        now = time.monotonic()
        t0, r0, f0 = self._diag_prev
        dt = max(now - t0, 1e-9)
        self._diag_prev = (now, self.received, self.forwarded)
        self.diag.values.update({
            "url": f"ws://{self.p.host}:{self.server.port}", "clients_subscribed": str(clients),
            "subscriptions": str(nsubs), "clients_seen": str(seen), "received": str(self.received),
            "forwarded": str(self.forwarded), "received_per_s": f"{(self.received - r0) / dt:.0f}",
            "forwarded_per_s": f"{(self.forwarded - f0) / dt:.0f}"})
        self.diag.publish(DiagnosticStatus.OK, f"serving, {clients} client(s)")

    def close(self) -> None:
        """Stop the server (clients see the connection close)."""
        server = getattr(self, "server", None)
        if server is not None:
            self.server = None
            try:
                server.stop()
            except Exception:
                pass


def main(args: list[str] | None = None) -> None:
    import sys

    sys.exit(run_node(FoxgloveNode, args))


if __name__ == "__main__":
    main()
