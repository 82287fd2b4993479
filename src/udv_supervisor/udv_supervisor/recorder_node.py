"""udv_recorder: records every topic of the contract to a rosbag2 MCAP bag.

The bag is a rosbag2 directory (``metadata.yaml`` + ``*.mcap``, storage
``mcap``) written with the rosbags writer (``version=9``, MCAP plugin), with
the full ROS 2 message definitions embedded and each topic's offered QoS, so
that rosbags, the mcap reader and Foxglove open it without our code.

Messages are taken raw (the CDR bytes, no re-encoding). Log time: the
message's header stamp when it has one (so that in lockstep a step's
messages share the step's time), otherwise the node's clock (sim time in
lockstep, as rosbag2 does with ``use_sim_time``). The bag is closed, and
``metadata.yaml`` written, on SIGINT/SIGTERM.
"""

from __future__ import annotations

import signal
import struct
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from rclpy.node import Node

from udv_model.config import param
from udv_msgs_py.node_tools import Diagnostics, declare_and_load
from udv_msgs_py.topics import TOPICS, Topic

#: Types whose first field is a builtin_interfaces/Time (a Header's stamp, or Clock).
_STAMPED_TYPES = {"sensor_msgs/msg/Imu", "sensor_msgs/msg/JointState", "nav_msgs/msg/Odometry",
                  "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock"}


def stamp_from_cdr(raw: bytes) -> int | None:
    """The leading Time of a CDR message without decoding the rest.

    CDR: 4 bytes of encapsulation header (0x00 0x01 = little endian), then
    the Time's int32 sec and uint32 nanosec.
    """
    if len(raw) < 12 or raw[1] not in (0, 1):
        return None
    fmt = "<iI" if raw[1] == 1 else ">iI"
    sec, nsec = struct.unpack_from(fmt, raw, 4)
    return sec * 1_000_000_000 + nsec


def rosbags_qos(t: Topic):
    """The contract's QoS as the rosbags ``Qos`` stored in metadata.yaml."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    p = t.qos_profile
    zero = QosTime(sec=0, nsec=0)
    return Qos(history=QosHistory(int(p.history)), depth=p.depth,
               reliability=QosReliability(int(p.reliability)), durability=QosDurability(int(p.durability)),
               deadline=zero, lifespan=zero, liveliness=QosLiveliness(int(p.liveliness)),
               liveliness_lease_duration=zero, avoid_ros_namespace_conventions=False)


#: Reader history of the recorder: it may fall this many messages behind a
#: publisher without losing one (the contract's depth is for the controllers).
RECORDER_DEPTH = 20000


def recorder_qos(t: Topic):
    """The contract's QoS with a deep reader history."""
    from copy import copy

    q = copy(t.qos_profile)
    q.depth = max(q.depth, RECORDER_DEPTH)
    return q


@dataclass(frozen=True)
class RecorderParams:
    output: str = param("", "bag directory to create (must not exist)")
    ready_topics: str = param("", "comma-separated topics that must have a matched publisher before "
                                  "/udv/recorder/ready is published")


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("udv_recorder")
        self.p: RecorderParams = declare_and_load(self, RecorderParams)
        if not self.p.output:
            from udv_model.config import ParameterError

            raise ParameterError("parameter 'output': a bag directory is required")
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        out = Path(self.p.output)
        if out.exists():
            from udv_model.config import ParameterError

            raise ParameterError(f"parameter 'output': {out} already exists (rosbag2 never overwrites)")
        out.parent.mkdir(parents=True, exist_ok=True)
        self.writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        store = get_typestore(Stores.ROS2_JAZZY)
        self.counts: dict[str, int] = {}
        self.conns = {}
        self.subs = {}
        self.last_ns = 0
        self.last_msg_wall = time.monotonic()
        self.closed = False
        self.diag = Diagnostics(self, "udv_recorder")
        for t in TOPICS:
            self.conns[t.name] = self.writer.add_connection(t.name, t.type_name, typestore=store,
                                                            offered_qos_profiles=[rosbags_qos(t)])
            self.counts[t.name] = 0
            self.subs[t.name] = self.create_subscription(
                t.msg_class, t.name, lambda raw, t=t: self._on_raw(t, raw), recorder_qos(t), raw=True)
        self.create_timer(1.0, self._diag_tick)
        from udv_msgs_py.topics import topic

        rt = topic("recorder_ready")
        self.ready_pub = self.create_publisher(rt.msg_class, rt.name, rt.pub_qos)
        self.ready_wait = [n.strip() for n in self.p.ready_topics.split(",") if n.strip()]
        unknown = [n for n in self.ready_wait if n not in self.subs]
        if unknown:
            from udv_model.config import ParameterError

            raise ParameterError(f"parameter 'ready_topics': not recorded topics: {unknown}")
        self.ready_checks = 0
        # Wall clock: with use_sim_time a ROS timer would wait for /clock,
        # which only starts once this is ready.
        from rclpy.clock import Clock, ClockType

        self.ready_timer = self.create_timer(0.02, self._check_ready, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recording {len(TOPICS)} topics to {out}")

    def _on_raw(self, t: Topic, raw: bytes) -> None:
        if self.closed:
            return
        self.last_msg_wall = time.monotonic()
        ns = stamp_from_cdr(raw) if t.type_name in _STAMPED_TYPES else None
        if ns is None or ns == 0:
            ns = max(self.get_clock().now().nanoseconds, self.last_ns)
        self.last_ns = max(self.last_ns, ns)
        self.writer.write(self.conns[t.name], ns, raw)
        self.counts[t.name] += 1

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

    def _diag_tick(self) -> None:
        self.diag.values.update({f"count{k}": str(v) for k, v in self.counts.items()})
        self.diag.publish()

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self.writer.close()
            total = sum(self.counts.values())
            print(f"[udv_recorder] wrote {total} messages to {self.p.output}", file=sys.stderr)


def main(args: list[str] | None = None) -> None:
    """Spin until SIGINT/SIGTERM, then drain what is still queued, then close.

    rclpy's own signal handler would shut the context down at once and drop
    the messages still in the reader queues; the recorder installs its own
    and keeps taking messages until none arrive for ``DRAIN_QUIET_S``.
    """
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from udv_model.config import ParameterError

    stop = []
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    node = None
    code = 0
    try:
        node = RecorderNode()
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        while not stop:
            ex.spin_once(timeout_sec=0.1)
        t0 = time.monotonic()
        while time.monotonic() - node.last_msg_wall < DRAIN_QUIET_S and time.monotonic() - t0 < DRAIN_MAX_S:
            ex.spin_once(timeout_sec=0.02)
    except ParameterError as exc:
        print(f"[udv_recorder] parameter error: {exc}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


#: Drain on stop: until no message came for this long, at most DRAIN_MAX_S.
DRAIN_QUIET_S = 0.5
DRAIN_MAX_S = 30.0


if __name__ == "__main__":
    main()
