"""The live view: ``udv launch --foxglove`` serves every contract topic on a Foxglove WebSocket.

A real ``udv launch`` (lockstep, short) with the live view; a minimal
WebSocket client written here (no websocket package in the venv) speaks the
Foxglove protocol as the app does: ``serverInfo`` and ``advertise`` JSON,
``subscribe``, binary message data frames (opcode 0x01, subscription id,
log time, CDR payload). The payloads are decoded with rclpy into the
contract's types. One client drops its connection without a close frame in
the middle of the run, a second one connects after it: the run must still
finish cleanly (every node, the live view included, exits 0).
"""

from __future__ import annotations

import base64
import json
import os
import re
import signal
import socket
import struct
import subprocess
import time
from pathlib import Path

from rclpy.serialization import deserialize_message
from rosutil import node_process

from udv_msgs_py.topics import TOPICS, topic
from udv_supervisor.foxglove_node import SimClockMap, port_problem
from udv_supervisor.launcher import executable, stop_group
from udv_supervisor.recorder_node import leads_with_time

#: What the SDK's server accepts (0.30 speaks foxglove.sdk.v1; the app offers both).
MS = 1_000_000
SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")


class WsClient:
    """A minimal RFC 6455 client for the Foxglove protocol (text JSON out, text and binary in)."""

    def __init__(self, port: int, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while True:
            try:
                self.sock = socket.create_connection(("127.0.0.1", port), timeout=2.0)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                           f"Sec-WebSocket-Protocol: {', '.join(SUBPROTOCOLS)}\r\n\r\n").encode())
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            self.buf += self._read()
        head, self.buf = self.buf.split(b"\r\n\r\n", 1)
        lines = head.decode().split("\r\n")
        assert " 101 " in lines[0], head
        hdr = {k.strip().lower(): v.strip() for k, v in (ln.split(":", 1) for ln in lines[1:])}
        self.subprotocol = hdr.get("sec-websocket-protocol")

    def _read(self) -> bytes:
        chunk = self.sock.recv(65536)
        if not chunk:
            raise ConnectionError("server closed the connection")
        return chunk

    def _need(self, n: int) -> bytes:
        while len(self.buf) < n:
            self.buf += self._read()
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def _send(self, opcode: int, payload: bytes) -> None:
        mask = os.urandom(4)
        n = len(payload)
        head = bytes([0x80 | opcode])
        if n < 126:
            head += bytes([0x80 | n])
        elif n < 65536:
            head += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            head += bytes([0x80 | 127]) + struct.pack(">Q", n)
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))

    def send_json(self, obj: dict) -> None:
        self._send(0x1, json.dumps(obj).encode())

    def recv(self) -> tuple[int, bytes]:
        """One complete message: (opcode 1 = text / 2 = binary, payload); answers pings."""
        parts, first = [], None
        while True:
            b0, b1 = self._need(2)
            op, n = b0 & 0x0F, b1 & 0x7F
            if n == 126:
                (n,) = struct.unpack(">H", self._need(2))
            elif n == 127:
                (n,) = struct.unpack(">Q", self._need(8))
            payload = self._need(n)  # server frames are not masked
            if op == 0x9:
                self._send(0xA, payload)
                continue
            if op == 0x8:
                raise ConnectionError("server sent close")
            if op in (0x1, 0x2):
                first = op
            parts.append(payload)
            if b0 & 0x80:
                return first, b"".join(parts)

    def close_abruptly(self) -> None:
        """Drop the TCP connection without a close frame (a crashed or killed app)."""
        self.sock.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def handshake(c: WsClient, timeout: float) -> dict[int, dict]:
    """serverInfo, then advertisements until every contract topic is advertised; channel id -> channel."""
    c.sock.settimeout(timeout)
    op, data = c.recv()
    info = json.loads(data)
    assert op == 1 and info["op"] == "serverInfo", info
    assert "time" in info["capabilities"]
    chans: dict[int, dict] = {}
    names = {t.name for t in TOPICS}
    while not names <= {ch["topic"] for ch in chans.values()}:
        op, data = c.recv()
        if op == 1:
            msg = json.loads(data)
            if msg["op"] == "advertise":
                chans.update({ch["id"]: ch for ch in msg["channels"]})
    return chans


def subscribe_all(c: WsClient, chans: dict[int, dict]) -> dict[int, str]:
    """Subscribe to every channel (subscription id = channel id); subscription id -> topic."""
    c.send_json({"op": "subscribe", "subscriptions": [{"id": cid, "channelId": cid} for cid in chans]})
    return {cid: ch["topic"] for cid, ch in chans.items()}


def collect(c: WsClient, subs: dict[int, str], until, timeout: float) -> list[tuple[str, int, bytes]]:
    """Message data frames (topic, log time, CDR) until ``until(got)`` or the timeout."""
    got: list[tuple[str, int, bytes]] = []
    deadline = time.monotonic() + timeout
    c.sock.settimeout(1.0)
    while time.monotonic() < deadline and not until(got):
        try:
            op, data = c.recv()
        except socket.timeout:
            continue
        if op == 2 and data[0] == 0x01:
            sub_id, log_time = struct.unpack_from("<IQ", data, 1)
            got.append((subs[sub_id], log_time, data[13:]))
    return got


def count(got, name: str) -> int:
    return sum(1 for n, _, _ in got if n == name)


def _mode(raw: bytes) -> int:
    """The mode number in a ``/udv/mode`` message's CDR."""
    from std_msgs.msg import UInt8

    return deserialize_message(raw, UInt8).data


def check_decodes(got) -> None:
    """Every payload is the contract type's CDR; a header stamp equals the message's log time."""
    for name, log_time, raw in got:
        t = next(t for t in TOPICS if t.name == name)
        msg = deserialize_message(raw, t.msg_class)
        if leads_with_time(t.msg_class):
            st = msg.clock if name == "/clock" else msg.header.stamp
            assert st.sec * 10**9 + st.nanosec == log_time, name


def _wait_port(port: int, timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.1)
    return False


def test_sim_clock_map():
    m = SimClockMap(keep=3)
    assert m.at(100) is None and m.latest() == 0
    for wall, sim in ((100, 0), (200, 5), (300, 10)):
        m.add(wall, sim)
    m.add(250, 99)  # out of order: ignored
    assert (m.at(99), m.at(100), m.at(199), m.at(200), m.at(10**9)) == (None, 0, 0, 5, 10)
    for k in range(4, 10):
        m.add(k * 100, k * 5)
    assert len(m.wall) <= 6 and m.at(10**9) == 45 and m.latest() == 45


def test_port_problem_names_a_taken_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        why = port_problem("127.0.0.1", s.getsockname()[1])
    assert why is not None and "cannot listen" in why
    assert port_problem("127.0.0.1", free_port()) is None
    assert "0..65535" in port_problem("127.0.0.1", 70000)


def _launch_with_live_view(tmp_path: Path, duration: float):
    """``udv launch steady-turn --foxglove`` at 200 Hz on a free port: (port, process, log file)."""
    port = free_port()
    log = open(tmp_path / "launch.log", "w")
    proc = subprocess.Popen([executable("udv"), "launch", "steady-turn", "--no-record", "--rate", "200",
                             "--duration", f"{duration:g}", "--foxglove", "--foxglove-port", str(port)],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    return port, proc, log


def _interrupt(proc) -> None:
    """Ctrl-C on a run that must still be going (the test stops it, not its duration)."""
    assert proc.poll() is None, "the run ended before the test stopped it"
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)


def test_launch_serves_every_topic_live(tmp_path: Path):
    # The run must still be going when the second client has every topic. A run of fixed sim
    # time ended first on a fast hour: 8 s of sim time took 1.5 s of wall time, and the live
    # view, started before the graph, got the sim bridge's messages only 2-3 s after the
    # lockstep start (found at its next announcement, every 3 s then; now launcher.ANNOUNCE_S),
    # so no sensor message reached the first client. The run is long and the test stops it
    # (SIGINT, as Ctrl-C does) once both clients are done: a client connects when it does.
    port, proc, log = _launch_with_live_view(tmp_path, 600.0)
    try:
        # First client: all channels advertised with their ROS 2 schema.
        c1 = WsClient(port, timeout=30.0)
        assert c1.subprotocol in SUBPROTOCOLS
        chans = handshake(c1, 30.0)
        by_topic = {ch["topic"]: ch for ch in chans.values()}
        for t in TOPICS:
            ch = by_topic[t.name]
            assert (ch["encoding"], ch["schemaEncoding"], ch["schemaName"]) == ("cdr", "ros2msg", t.type_name)
            assert ch["schema"].strip(), t.name
        assert "MSG: std_msgs/Header" in by_topic["/udv/imu"]["schema"]
        subs = subscribe_all(c1, chans)
        imu = topic("imu").name
        got1 = collect(c1, subs, lambda g: count(g, imu) >= 20, 40.0)
        assert count(got1, imu) >= 20, f"only {len(got1)} messages on the first client"
        c1.close_abruptly()  # mid-run, no close frame

        # Second client after the first one vanished: the latched mode is sent at subscription.
        # It reads the mode alone until Q1 (the steering controller's topics exist only from then
        # on), then the rest. Subscribed to everything from the start, a client that reads slower
        # than the graph publishes falls behind by what the sockets hold: under load this Python
        # client got the first steering state 10-29 s after subscribing, 620 steps of every other
        # topic later, and once not within 40 s.
        c2 = WsClient(port, timeout=10.0)
        chans2 = handshake(c2, 10.0)
        mode_name = topic("mode").name
        mode_id = next(cid for cid, ch in chans2.items() if ch["topic"] == mode_name)
        c2.send_json({"op": "subscribe", "subscriptions": [{"id": mode_id, "channelId": mode_id}]})
        modes = collect(c2, {mode_id: mode_name}, lambda g: len(g) >= 1, 10.0)
        assert modes, "the latched mode was not sent at subscription"
        modes += collect(c2, {mode_id: mode_name}, lambda g: any(_mode(raw) == 1 for _, _, raw in modes + g), 120.0)
        assert any(_mode(raw) == 1 for _, _, raw in modes), [_mode(raw) for _, _, raw in modes]
        want = [topic(k).name for k in ("clock", "imu", "slider", "steering", "wheels", "diagnostics",
                                        "steering_state", "voltage_cmd")]
        rest = [{"id": cid, "channelId": cid} for cid, ch in chans2.items() if cid != mode_id]
        c2.send_json({"op": "subscribe", "subscriptions": rest})
        subs2 = {cid: ch["topic"] for cid, ch in chans2.items()}
        got2 = modes + collect(c2, subs2, lambda g: all(count(g, n) for n in want), 40.0)
        missing = [n for n in want if not count(got2, n)]
        assert not missing, f"no message on {missing} (got {sorted({n for n, _, _ in got2})})"
        check_decodes(got1 + got2)
        # Lockstep stamps: sim time (within the run's 600 s, not the wall clock's 1.7e18 ns), in
        # order on a sensor topic (equal for a step the sim bridge re-published because it went
        # unanswered on a loaded machine).
        stamps = [lt for n, lt, _ in got1 + got2 if n == imu]
        assert stamps[0] < 600 * 10**9 and all(b >= a for a, b in zip(stamps, stamps[1:])), stamps[:5]
        c2.close_abruptly()
        _interrupt(proc)
    finally:
        stop_group(proc, grace=40.0)
        log.close()
    out = (tmp_path / "launch.log").read_text()
    # Every node, the live view included, stopped cleanly on the launcher's SIGINT.
    codes = dict(kv.split("=") for kv in out.split("exit codes: ")[1].split("\n")[0].split(", "))
    assert "interrupted" in out and set(codes) >= {"udv_foxglove", "udv_sim_bridge"}, out
    assert all(c == "0" for c in codes.values()), out


def test_latched_mode_reaches_a_client_that_joins_later(tmp_path: Path, probe):
    """Real time (wall clock): the current mode is sent to every client at subscription, not only live."""
    from std_msgs.msg import UInt8

    port = free_port()
    mode = topic("mode")
    with node_process("udv_foxglove", {"port": str(port)}, tmp_path / "fg.log") as proc:
        assert _wait_port(port), "the live view never listened"
        raw = socket.create_connection(("127.0.0.1", port), timeout=10.0)
        raw.sendall(b"hello\r\n\r\n")  # not a WebSocket handshake at all
        raw.close()
        pub = probe.node.create_publisher(mode.msg_class, mode.name, mode.pub_qos)
        pub.publish(UInt8(data=3))
        t_pub = time.time_ns()
        got = []
        for _ in range(2):  # the second client connects after the first one has the mode: only the resend gives it
            probe.spin_for(0.2)
            c = WsClient(port, timeout=30.0)
            chans = handshake(c, 30.0)
            # Nonsense from a client: an unknown channel, text that is no JSON, an unknown op.
            c.send_json({"op": "subscribe", "subscriptions": [{"id": 10**6, "channelId": 10**6}]})
            c._send(0x1, b"not json")
            c.send_json({"op": "no-such-op"})
            subs = subscribe_all(c, chans)
            g = collect(c, subs, lambda g: count(g, mode.name) >= 1, 30.0)
            c.close_abruptly()
            assert count(g, mode.name) >= 1, f"no {mode.name} on client {len(got) + 1}"
            got.append(g)
        for g in got:
            check_decodes(g)
            n, log_time, raw = next(m for m in g if m[0] == mode.name)
            assert deserialize_message(raw, UInt8).data == 3
            assert abs(log_time - t_pub) < 60 * 10**9  # wall time (no header: the node's clock)
        assert proc.poll() is None, "the live view died when a client went away"


def test_max_rate_thins_each_topic_evenly_on_log_time_and_never_the_latched_ones(tmp_path: Path, probe):
    """``max_rate_hz`` 100: of an IMU stamped every millisecond a client gets messages at least
    10 ms of log time apart (the header stamps), the latched mode all the same, and the node
    counts what it held back."""
    from rosutil import diag_values
    from std_msgs.msg import UInt8

    from udv_model.signals import ImuReading
    from udv_msgs_py import convert

    port = free_port()
    imu, mode = topic("imu"), topic("mode")
    diags = probe.collect(topic("diagnostics"))
    with node_process("udv_foxglove", {"port": str(port), "max_rate_hz": "100.0"}, tmp_path / "fg.log"):
        assert _wait_port(port), "the live view never listened"
        pub = probe.pub(imu)
        assert probe.spin_until(lambda: probe.node.count_subscribers(imu.name) >= 1, 30)
        c = WsClient(port, timeout=30.0)
        subs = subscribe_all(c, handshake(c, 30.0))
        probe.spin_for(0.5)  # the subscription is the server's before anything is published
        base = time.time_ns()
        for k in range(200):
            pub.publish(convert.imu_to_msg(base + k * MS, ImuReading((base + k * MS) * 1e-9, 0.2, 0.0, 2.9)))
            if k % 10 == 9:
                probe.spin_for(0.005)  # within the reader's 100-deep history between two polls
        probe.pub(mode).publish(UInt8(data=3))
        got = collect(c, subs, lambda g: count(g, mode.name) >= 1 and count(g, imu.name) >= 5, 20.0)
        probe.spin_for(1.5)
        got += collect(c, subs, lambda g: False, 1.0)
        c.close_abruptly()
        assert probe.spin_until(lambda: int(diag_values(diags, "udv_foxglove").get("thinned", "0")) > 0, 5)
        thinned = int(diag_values(diags, "udv_foxglove")["thinned"])
    check_decodes(got)
    stamps = [lt for n, lt, _ in got if n == imu.name]
    assert count(got, mode.name) >= 1, "the latched mode was thinned"
    assert 5 <= len(stamps) <= 20, stamps
    assert all(b - a >= 10 * MS for a, b in zip(stamps, stamps[1:])), [(b - a) / MS for a, b in zip(stamps, stamps[1:])]
    assert thinned >= 200 - 20 - 100  # held back: all but one in ten, less what DDS may have dropped


def test_a_dead_live_view_does_not_stop_the_run(tmp_path: Path):
    """The live view only watches: killed mid-run, the launcher says so and the run finishes."""
    from rosutil import launcher_children

    port, proc, log = _launch_with_live_view(tmp_path, 3.0)
    try:
        c = WsClient(port, timeout=30.0)  # serving: the graph is up
        handshake(c, 30.0)
        c.close_abruptly()
        t0 = time.monotonic()
        while "udv_sim_bridge" not in (kids := launcher_children(proc.pid)):  # the rest of the graph started
            assert time.monotonic() - t0 < 60 and proc.poll() is None, "the graph did not start"
            time.sleep(0.1)
        os.kill(kids["udv_foxglove"], signal.SIGKILL)
        rc = proc.wait(timeout=120)
    finally:
        stop_group(proc, grace=40.0)
        log.close()
    out = (tmp_path / "launch.log").read_text()
    assert "udv_foxglove exited with -9; the run goes on without it" in out, out
    assert rc == 0 and "run finished" in out, out
    # ... and it really ran: the live view's readers, gone with it, are not waited for (they
    # were, until the sim bridge gave up after start_timeout_s and exited 0 having run nothing).
    logs = Path(re.search(r"node logs: (\S+)\)", out).group(1))
    bridge = (logs / "udv_sim_bridge.log").read_text()
    assert "finished 600 steps" in bridge and "giving up" not in bridge, bridge



def _param_reply(c: WsClient, req_id: str, timeout: float) -> tuple[dict, list[dict]]:
    """The ``parameterValues`` answer to request ``req_id`` and the status messages before it."""
    statuses = []
    deadline = time.monotonic() + timeout
    c.sock.settimeout(1.0)
    while time.monotonic() < deadline:
        try:
            op, data = c.recv()
        except socket.timeout:
            continue
        if op != 1:
            continue
        msg = json.loads(data)
        if msg["op"] == "status":
            statuses.append(msg)
        elif msg["op"] == "parameterValues" and msg.get("id") == req_id:
            return {p["name"]: p.get("value") for p in msg["parameters"]}, statuses
    raise AssertionError(f"no parameterValues for {req_id} within {timeout} s (statuses {statuses})")


def test_the_live_view_serves_the_parameters_and_sets_the_tunable_ones(tmp_path: Path):
    """Foxglove's Parameters panel: every parameter of the stack's nodes is read, a controller's
    gain is set on the running node, a read-only one is refused with the node's reason, as a
    status message, and the value the node keeps is what the panel gets back."""
    port, proc, log = _launch_with_live_view(tmp_path, 600.0)
    try:
        c = WsClient(port, timeout=30.0)
        c.sock.settimeout(30.0)
        op, data = c.recv()
        info = json.loads(data)
        assert info["op"] == "serverInfo" and "parameters" in info["capabilities"], info
        # Every parameter of every node that is up (the panel's first request: no names).
        deadline = time.monotonic() + 60.0
        while True:
            c.send_json({"op": "getParameters", "parameterNames": [], "id": "all"})
            values, _ = _param_reply(c, "all", 30.0)
            # Until every node asked about below is up (a node whose services do not answer yet
            # is left out: CI once got the controllers' and not yet the supervisor's).
            if {"/udv_steering_ctrl.gains.kp0", "/udv_walking_ctrl.controller", "/udv_supervisor.use_sim_time"} \
                    <= set(values) or time.monotonic() > deadline:
                break
            time.sleep(1.0)
        assert values["/udv_steering_ctrl.gains.kp0"] == 15.0 and values["/udv_supervisor.use_sim_time"] is True
        assert values["/udv_walking_ctrl.controller"] == "vufc-adrc-kmeans"
        c.send_json({"op": "setParameters", "id": "set1",
                     "parameters": [{"name": "/udv_steering_ctrl.gains.kp0", "value": 22}]})  # a whole number
        values, statuses = _param_reply(c, "set1", 30.0)
        assert values == {"/udv_steering_ctrl.gains.kp0": 22.0} and not statuses, (values, statuses)
        c.send_json({"op": "setParameters", "id": "set2",
                     "parameters": [{"name": "/udv_steering_ctrl.controller", "value": "pid"}]})
        values, statuses = _param_reply(c, "set2", 30.0)
        assert values == {"/udv_steering_ctrl.controller": "fuzzy-pid"}, values
        assert any("refused" in s["message"] and "read-only" in s["message"] for s in statuses), statuses
        c.send_json({"op": "setParameters", "id": "set3", "parameters": [{"name": "/udv_steering_ctrl.nope", "value": 1}]})
        values, statuses = _param_reply(c, "set3", 30.0)
        assert values == {} and any("no such parameter" in s["message"] for s in statuses), (values, statuses)
        c.send_json({"op": "getParameters", "parameterNames": ["/udv_steering_ctrl.gains.kp0", "no_node_here"],
                     "id": "bad"})
        values, statuses = _param_reply(c, "bad", 30.0)  # a bad name: said, and the server goes on
        assert any("NODE.PARAMETER" in s["message"] for s in statuses), statuses
        c.send_json({"op": "getParameters", "parameterNames": ["/udv_steering_ctrl.gains.kp0"], "id": "again"})
        values, _ = _param_reply(c, "again", 30.0)
        assert values == {"/udv_steering_ctrl.gains.kp0": 22.0}
        # A change made elsewhere reaches a client subscribed to the parameter.
        c.send_json({"op": "subscribeParameterUpdates", "parameterNames": ["/udv_steering_ctrl.gains.kp0"]})
        time.sleep(0.5)
        r = subprocess.run([executable("udv"), "param", "set", "udv_steering_ctrl", "gains.kp0", "31.5"],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        values, _ = _param_reply(c, None, 30.0)  # an update carries no request id
        assert values == {"/udv_steering_ctrl.gains.kp0": 31.5}, values
        c.close_abruptly()
        _interrupt(proc)
    finally:
        stop_group(proc, grace=40.0)
        log.close()
