"""udv_foxglove: the live view, every contract topic on a local Foxglove WebSocket.

``udv launch SCENARIO --foxglove`` starts this node beside the graph; the
Foxglove app connects to ``ws://localhost:8765`` (Open connection ->
Foxglove WebSocket). The server is foxglove-sdk's (``foxglove.start_server``,
the Foxglove WebSocket protocol, subprotocol ``foxglove.sdk.v1`` in SDK
0.30), bound to 127.0.0.1 unless ``host`` says otherwise.

Every topic of :data:`udv_msgs_py.topics.TOPICS` gets one Foxglove channel,
advertised at start: schema name = the ROS 2 type (``sensor_msgs/msg/Imu``),
schema encoding ``ros2msg`` with the full message definition that the bags
embed (:func:`udv_supervisor.mcap_bag.message_definition`), message encoding
``cdr``. Messages are taken raw and forwarded as they are (no decoding, no
re-encoding). Log time: the message's header stamp when it has one;
otherwise its publication time (DDS source timestamp), in lockstep mapped
to sim time through ``/clock`` (:class:`SimClockMap`). The server
advertises the ``time`` capability and broadcasts that clock, so the app's
timeline follows sim time in lockstep. A client that subscribes to a
latched topic (mode, transitions) gets its current state at once.

A client that reads slower than the graph publishes falls behind (what it
has not read waits in the sockets and in the server's ``backlog``, which
drops the oldest when full), as a Python client on a loaded 2-core machine
did by tens of seconds. ``max_rate_hz`` thins each topic evenly on log time
for such a client or a slow link (:class:`Thinning`); latched topics are
never thinned.

Never in the lockstep's way: the readers of control data are best-effort,
keep-last (``depth``), so a slow live view loses samples instead of holding
a writer back (a keep-last reliable writer never waits for a reader
either); latched topics are read reliable and transient-local. There is no
executor: a loop empties every reader ``poll_hz`` times a second, so the
node's cost is one take per message, not one executor wake-up (and wait-set
rebuild over two dozen readers) per message. The sim bridge's start gate
counts this node's readers (the launcher raises its expected counts by this
node's share), so they never stand in for a node the lockstep waits for.
Client connections and subscriptions are handled by the SDK's own threads;
the listener only counts them and never raises.

The ``parameters`` capability (parameter ``parameters``, on by default) serves the stack's
nodes' parameters to Foxglove's Parameters panel and sets the tunable ones through each node's
parameter services (:mod:`udv_supervisor.param_client`).

Health on ``/diagnostics`` (``udv_foxglove``) every second: clients,
subscriptions, messages received and forwarded per second, parameter requests.
"""

from __future__ import annotations

import socket
import threading
import time
from collections import deque
from copy import copy
from dataclasses import dataclass
from typing import TYPE_CHECKING

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from udv_model.config import PARAMETER_ERROR_EXIT, ParameterError, param
from udv_msgs_py.cdr import cdr_stamp_ns
from udv_msgs_py.node_tools import Diagnostics, declare_and_load, handle_each, take_queued
from udv_msgs_py.topics import TOPICS, Topic
from udv_supervisor.mcap_bag import message_definition
from udv_supervisor.recorder_node import TAKE_BATCH, UNSET_STAMP_AFTER_NS, leads_with_time

if TYPE_CHECKING:
    import foxglove

#: What a Foxglove ROS 2 channel carries (foxglove_bridge and rosbag2 MCAP use the same).
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
DEFAULT_PORT = 8765


@dataclass(frozen=True)
class FoxgloveParams:
    """Parameters of :class:`FoxgloveNode`; the ``udv_foxglove`` node's parameters."""

    host: str = param("127.0.0.1", "address the WebSocket server binds to (127.0.0.1: this machine only)")
    port: int = param(DEFAULT_PORT, "WebSocket port (0: any free port, printed at start)", lo=0, hi=65535)
    depth: int = param(100, "reader history per topic (keep last) between two polls; older samples are dropped, "
                            "never waited for", lo=1, hi=100000)
    poll_hz: float = param(100.0, "how often the readers are emptied (the live view's latency is one period)",
                           lo=1.0, hi=1000.0, unit="Hz")
    time_broadcast_hz: float = param(20.0, "how often the server tells clients the current (sim) time",
                                     lo=0.1, hi=1000.0, unit="Hz")
    backlog: int = param(1024, "outgoing messages buffered per client; the oldest is dropped when full",
                         lo=16, hi=1_000_000)
    max_rate_hz: float = param(0.0, "at most this many messages a second of log time (sim time in lockstep) per "
                               "topic go to the clients, evenly spaced (0: every message); for a slow client or "
                               "link, which otherwise falls behind; latched topics are never thinned",
                               lo=0.0, hi=1_000_000.0, unit="Hz")
    parameters: bool = param(True, "serve the stack's parameters to Foxglove's Parameters panel (read every one, "
                             "set the tunable ones: udv_supervisor.param_client)")


#: The nodes whose parameters the live view serves (the recorder and the live view have none to tune).
PARAMETER_NODES = ("udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl", "udv_sim_bridge", "udv_driver")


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


def make_channels(context: foxglove.Context | None = None) -> dict[str, object]:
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
    """Counts clients and subscriptions and answers parameter requests (the SDK calls it from its
    own threads); never raises."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.subs: dict[int, set[int]] = {}  # client id -> channel ids
        self.connects = 0
        #: Channels a client subscribed to since the last :meth:`take_new` (their latched state is resent).
        self.new: set[int] = set()
        #: A ParameterBridge when the live view serves parameters; the server, for status messages.
        self.params = None
        self.server = None
        self.param_counts = {"gets": 0, "sets": 0, "refused": 0, "failed": 0, "updates": 0}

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

    # -- parameters (Capability.Parameters; udv_supervisor.param_client) ----------------------
    def _warn(self, text: str) -> None:
        from foxglove.websocket import StatusLevel

        try:
            if self.server is not None:
                self.server.publish_status(text, StatusLevel.Warning)
        except Exception:
            pass

    def publish_values(self, values: list) -> None:
        """New values of served parameters to the clients subscribed to them (the bridge's thread)."""
        from foxglove.websocket import Parameter

        try:
            if self.server is not None:
                self.server.publish_parameter_values([Parameter(n, value=v) for n, v in values])
                self.param_counts["updates"] += 1
        except Exception:
            pass

    def on_get_parameters(self, client, param_names, request_id=None) -> list:
        from foxglove.websocket import Parameter

        try:
            self.param_counts["gets"] += 1
            return [Parameter(n, value=v) for n, v in self.params.get(list(param_names))]
        except Exception as exc:  # a node gone, a bad name: the client hears why, the server goes on
            self.param_counts["failed"] += 1
            self._warn(f"parameters: {exc}")
            return []

    def on_set_parameters(self, client, parameters, request_id=None) -> list:
        from foxglove.websocket import Parameter

        try:
            self.param_counts["sets"] += 1
            held, refused = self.params.set([(p.name, p.get_value()) for p in parameters])
            for line in refused:
                self.param_counts["refused"] += 1
                self._warn(f"parameter refused: {line}")
            return [Parameter(n, value=v) for n, v in held]
        except Exception as exc:
            self.param_counts["failed"] += 1
            self._warn(f"parameters: {exc}")
            return []


class SimClockMap:
    """Sim time of an unstamped message from its DDS source timestamp (wall time of publication).

    In lockstep the sim bridge publishes ``/clock`` before each step's
    sensors, and every unstamped message of a step (a command, the mode) is
    published after them: its sim time is that of the latest ``/clock``
    published before it. Pure (no rclpy).
    """

    def __init__(self, keep: int = 20000) -> None:
        self.wall: list[int] = []
        self.sim: list[int] = []
        self.keep = keep

    def add(self, wall_ns: int, sim_ns: int) -> None:
        """Note a ``/clock`` of sim time ``sim_ns`` published at wall time ``wall_ns`` [ns]; one out of
        order is ignored."""
        if self.wall and wall_ns < self.wall[-1]:
            return  # out of order (a second clock publisher): keep the map monotonic
        self.wall.append(wall_ns)
        self.sim.append(sim_ns)
        if len(self.wall) > 2 * self.keep:
            del self.wall[:-self.keep], self.sim[:-self.keep]

    def at(self, wall_ns: int) -> int | None:
        """Sim time at ``wall_ns``; None before the first clock."""
        from bisect import bisect_right

        i = bisect_right(self.wall, wall_ns)
        return self.sim[i - 1] if i else None

    def latest(self) -> int:
        """Sim time of the latest clock [ns]; 0 before the first."""
        return self.sim[-1] if self.sim else 0


class Thinning:
    """At most one message per topic every ``1 / max_rate_hz`` of log time (0: every message):
    a client sees each topic evenly spaced on its timeline, whatever the graph's rate. A log time
    going back (a new run; a replay started again) starts the topic afresh."""

    def __init__(self, max_rate_hz: float) -> None:
        self.period_ns = int(round(1e9 / max_rate_hz)) if max_rate_hz > 0 else 0
        self.last: dict[str, int] = {}
        #: Messages held back, in all.
        self.skipped = 0

    def admit(self, name: str, log_ns: int) -> bool:
        """Whether the message of topic ``name`` at log time ``log_ns`` goes to the clients."""
        if not self.period_ns:
            return True
        last = self.last.get(name)
        if last is not None and last <= log_ns < last + self.period_ns:
            self.skipped += 1
            return False
        self.last[name] = log_ns
        return True


class FoxgloveNode(Node):
    """Readers of every contract topic, polled (no executor), and the foxglove-sdk server."""

    def __init__(self) -> None:
        super().__init__("udv_foxglove", start_parameter_services=False)
        self.p: FoxgloveParams = declare_and_load(self, FoxgloveParams)
        problem = port_problem(self.p.host, self.p.port) if self.p.port else None
        if problem:
            raise ParameterError(f"parameter 'port': {problem}")
        import foxglove
        from foxglove.websocket import Capability

        self.fg_context = foxglove.Context()
        self.channels = make_channels(self.fg_context)
        self.listener = _Listener()
        capabilities = [Capability.Time]
        if self.p.parameters:
            from udv_supervisor.param_client import ParameterBridge

            self.listener.params = ParameterBridge(PARAMETER_NODES, on_change=self.listener.publish_values)
            capabilities.append(Capability.Parameters)
        try:
            self.server = foxglove.start_server(
                name="udv", host=self.p.host, port=self.p.port, capabilities=capabilities,
                server_listener=self.listener, context=self.fg_context, message_backlog_size=self.p.backlog)
        except Exception as exc:  # the SDK raises its own error types
            raise ParameterError(f"parameters 'host'/'port': cannot serve on {self.p.host}:{self.p.port}: {exc}") from exc
        self.listener.server = self.server
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.clock_map = SimClockMap()
        self.stamped = {t.name: leads_with_time(t.msg_class) for t in TOPICS}
        #: Latched topics: what a late-joining ROS reader would get, resent to a client that subscribes.
        self.latched = {t.name: deque(maxlen=t.qos_profile.depth) for t in TOPICS
                        if t.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL}
        self.by_channel = {ch.id(): name for name, ch in self.channels.items()}
        self.received = 0
        self.forwarded = 0
        self.thinning = Thinning(self.p.max_rate_hz)
        self.last_ns = 0
        self.diag = Diagnostics(self, "udv_foxglove", stamp_ns=self._now_ns)
        self.subs = []
        for t in TOPICS:  # /clock first: a poll maps the unstamped messages with the clocks it just took
            sub = self.create_subscription(t.msg_class, t.name, lambda _m: None, reader_qos(t, self.p.depth),
                                           raw=True)
            self.subs.append((t, sub))
        self._diag_prev = (time.monotonic(), 0, 0)
        # The launcher waits for this line.
        self.get_logger().info(f"serving {len(TOPICS)} topics on ws://{self.p.host}:{self.server.port} "
                               f"(Foxglove: Open connection -> Foxglove WebSocket)")

    # -- messages ------------------------------------------------------------
    def poll(self) -> int:
        """Take and forward everything queued on every topic; the number of messages taken."""
        n = 0
        for t, sub in self.subs:  # InvalidHandle while shutting down; never stop the live view
            n += handle_each(take_queued(sub, TAKE_BATCH), lambda raw, info, t=t: self._forward(t, raw, info),
                             lambda exc, t=t: self.get_logger().warning(f"{t.name}: {exc}", throttle_duration_sec=10.0))
        return n

    def _forward(self, t: Topic, raw: bytes, info: dict | None) -> None:
        self.received += 1
        src = int((info or {}).get("source_timestamp") or 0)
        ns = cdr_stamp_ns(raw) if self.stamped[t.name] else None
        if ns is not None and ns == 0 and not self.sim_time and src > UNSET_STAMP_AFTER_NS:
            ns = None  # a stamp never filled in
        if t.name == "/clock" and ns is not None and src:
            self.clock_map.add(src, ns)
        ch = self.channels[t.name]
        latched = self.latched.get(t.name)
        live = ch.has_sinks()  # no client subscribed: nothing to do (the SDK would drop it too)
        if not live and latched is None:
            return
        if ns is None or ns < 0:
            ns = self._unstamped_ns(src)
        self.last_ns = max(self.last_ns, ns)
        if latched is not None:
            latched.append((raw, ns))
        if live and (latched is not None or self.thinning.admit(t.name, ns)):
            ch.log(raw, log_time=ns)
            self.forwarded += 1

    def _unstamped_ns(self, src: int) -> int:
        """Log time of a message without a header: sim time at its publication, or its publication time."""
        if self.sim_time:
            sim = self.clock_map.at(src) if src else None
            return sim if sim is not None else self.clock_map.latest()
        return src or time.time_ns()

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
        return self.clock_map.latest() if self.sim_time else time.time_ns()

    def tick_time(self) -> None:
        """Resend the latched state to new subscribers and tell clients the current time; never raises."""
        try:
            self._resend_latched()
            self.server.broadcast_time(self._now_ns())
        except Exception as exc:  # a client going away mid-call must never stop the node
            self.get_logger().warning(f"live view: {exc}", throttle_duration_sec=10.0)

    def tick_diag(self) -> None:
        """Publish health on ``/diagnostics``: clients, subscriptions, messages received, forwarded and
        thinned, and the rates [1/s]."""
        from diagnostic_msgs.msg import DiagnosticStatus

        clients, nsubs, seen = self.listener.snapshot()
        now = time.monotonic()
        t0, r0, f0 = self._diag_prev
        dt = max(now - t0, 1e-9)
        self._diag_prev = (now, self.received, self.forwarded)
        self.diag.values.update({
            "url": f"ws://{self.p.host}:{self.server.port}", "clients_subscribed": str(clients),
            "subscriptions": str(nsubs), "clients_seen": str(seen), "received": str(self.received),
            "forwarded": str(self.forwarded), "thinned": str(self.thinning.skipped),
            "received_per_s": f"{(self.received - r0) / dt:.0f}",
            "forwarded_per_s": f"{(self.forwarded - f0) / dt:.0f}"})
        if self.listener.params is not None:
            self.diag.values.update({f"parameters.{k}": str(v) for k, v in self.listener.param_counts.items()})
        self.diag.publish(DiagnosticStatus.OK, f"serving, {clients} client(s)")

    def run(self, stop: list) -> None:
        """Poll at ``poll_hz``, tell clients the time at ``time_broadcast_hz``, report health every second."""
        period = 1.0 / self.p.poll_hz
        t_time = 1.0 / self.p.time_broadcast_hz
        now = time.monotonic()
        next_poll, next_time, next_diag = now, now, now + 1.0
        while not stop:
            self.poll()
            now = time.monotonic()
            if now >= next_time:
                self.tick_time()
                next_time = max(next_time + t_time, now)
            if now >= next_diag:
                self.tick_diag()
                next_diag = max(next_diag + 1.0, now)
            next_poll = max(next_poll + period, now)
            time.sleep(max(0.0, next_poll - time.monotonic()))

    def close(self) -> None:
        """Stop the server (clients see the connection close)."""
        server = getattr(self, "server", None)
        if server is not None:
            self.server = None
            self.listener.server = None
            try:
                server.stop()
            except Exception:
                pass
        bridge = getattr(getattr(self, "listener", None), "params", None)
        if bridge is not None:
            self.listener.params = None
            bridge.close()


def main(args: list[str] | None = None) -> None:
    """No executor: a poll loop takes what every reader holds, so the cost does not grow with the
    message rate's wake-ups (an executor rebuilds its wait set of two dozen readers per message).
    SIGINT/SIGTERM end the loop; the server is stopped and the exit code is 0."""
    import signal
    import sys

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop: list[int] = []
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    node = None
    code = 0
    try:
        node = FoxgloveNode()
        node.run(stop)
    except ParameterError as exc:
        print(f"[udv_foxglove] parameter error: {exc}", file=sys.stderr)
        code = PARAMETER_ERROR_EXIT
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == "__main__":
    main()
