"""``udv replay``: republish a recorded bag with its timing, QoS and a clock.

What it does:

* Opens a rosbag2 directory (``metadata.yaml`` + MCAP) with rosbags and
  publishes each message's raw CDR bytes (no re-encoding) at its bag time:
  message ``i`` leaves at ``wall_0 + (t_i - t_0) / rate``. The schedule is
  absolute, so lateness never accumulates into drift.
* QoS per topic: the contract's publisher QoS (:mod:`udv_msgs_py.topics`)
  for the topics of the contract; otherwise the first offered QoS stored in
  the bag; otherwise reliable, volatile, keep last 10.
* ``/clock``: the player is the clock. The bag's own ``/clock`` is **never
  republished** (two clock sources would make ``use_sim_time`` nodes jump
  back and forth); instead, before each message whose bag time is newer
  than the last published clock, the player publishes ``/clock`` = that bag
  time, so a node on ``use_sim_time`` sees ``now()`` equal to the stamp of
  the message it is handling. In gaps between messages it ticks at
  ``--clock-hz`` so timers keep running. In a lockstep bag the recorded
  ``/clock`` equals the step stamps, so the clock the player publishes is
  the recorded one, tick for tick.
* ``--start S`` / ``--duration D`` select a window relative to the bag's
  start; a latched topic's (``/udv/mode``) last message before the window
  is published first, so a node sees the mode in force; ``--loop`` repeats it (the clock then jumps back to the window's
  start, as with ``ros2 bag play --loop``).
* Start: after ``--wait-subscribers N`` (that many subscriptions matched
  over all played topics and ``/clock``, so nothing is published before a
  known reader listens) and ``--delay`` seconds (discovery of the rest).
* Not onto a live graph: when another node publishes a played topic or
  ``/clock``, the player refuses before its first message and stops if such a
  writer shows up while it plays (:func:`other_writers`, looked at every
  :data:`LIVE_CHECK_S`); ``force`` (``--force``) plays anyway.
* Ctrl-C (or SIGTERM) stops at once and cleanly: publishers destroyed,
  context shut down, a one-line summary, exit code 0.

The bag is opened read-only; nothing in its directory is changed.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

from udv_supervisor.mcap_bag import BagError  # bagtools re-exports it; this spares its imports (scipy)

if TYPE_CHECKING:  # the parser imports this module, and no rosbags with it (test_startup_imports)
    from rclpy.qos import QoSProfile
    from rosbags.interfaces import Connection

CLOCK_TOPIC = "/clock"
#: At the end, the longest wait for the readers' acknowledgements.
ACK_WAIT_S = 3.0


# -- reading bags --------------------------------------------------------------

class BagSource:
    """A rosbag2 directory opened read-only, every reader failure a BagError.

    Only the calls into rosbags are wrapped, so an error of the caller (a
    ROS error while publishing) is never mislabelled "unreadable bag".
    """

    def __init__(self, path: Path) -> None:
        from rosbags.rosbag2 import Reader

        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f"{self.path}: no such directory")
        if not self.path.is_dir():
            raise BagError(f"{self.path}: not a directory (a rosbag2 bag is a directory)")
        meta = self.path / "metadata.yaml"
        if not meta.exists():
            if not any(self.path.iterdir()):
                raise BagError(f"{self.path}: empty directory, not a rosbag2 bag")
            if any(self.path.glob("*.mcap")):
                raise BagError(f"{self.path}: no metadata.yaml; a bag cut short by a crash: "
                               f"run 'udv bag repair {self.path}'")
            raise BagError(f"{self.path}: no metadata.yaml (not a rosbag2 bag)")
        try:
            head = meta.read_text(errors="replace")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot read metadata.yaml: {exc}") from exc
        if "rosbag2_bagfile_information" not in head:
            raise BagError(f"{self.path}: metadata.yaml is not rosbag2 metadata (no rosbag2_bagfile_information)")
        try:
            self.reader = Reader(self.path)
            self.reader.open()
        except Exception as exc:  # rosbags raises several kinds; all mean "unreadable"
            raise BagError(f"{self.path}: unreadable bag, truncated or corrupt ({exc}); if a crash cut it "
                           f"short, 'udv bag repair {self.path}' rebuilds it") from exc
        self.connections = list(self.reader.connections)
        if self.reader.message_count == 0 or not self.connections:
            self.close()
            raise BagError(f"{self.path}: the bag holds no messages")
        #: Log times of the first and the last message (rosbags' end_time is exclusive).
        self.start_ns = int(self.reader.start_time)
        self.end_ns = int(self.reader.end_time) - 1

    def topics(self) -> list[str]:
        """The bag's topic names, sorted."""
        return sorted({c.topic for c in self.connections})

    def messages(self, topics: set[str] | None = None, start_ns: int | None = None,
                 stop_ns: int | None = None) -> Iterator[tuple[object, int, bytes]]:
        """``(connection, log_time_ns, raw_cdr)`` in log-time order; stop is exclusive."""
        conns = [c for c in self.connections if topics is None or c.topic in topics]
        if not conns:
            return
        try:
            it = iter(self.reader.messages(connections=conns, start=start_ns, stop=stop_ns))
        except Exception as exc:
            raise BagError(f"{self.path}: unreadable bag: {exc}") from exc
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except Exception as exc:  # a truncated or corrupt chunk
                raise BagError(f"{self.path}: unreadable bag (truncated or corrupt?): {exc}") from exc
            yield item

    def close(self) -> None:
        """Close the reader; an error closing it is ignored."""
        with contextlib.suppress(Exception):
            self.reader.close()

    def __enter__(self) -> "BagSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def qos_for(conn: Connection) -> QoSProfile:
    """The rclpy QoSProfile a player offers for ``conn``'s topic (see module doc)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from udv_msgs_py.topics import BY_NAME

    if conn.topic in BY_NAME:
        return BY_NAME[conn.topic].pub_qos
    offered = getattr(getattr(conn, "ext", None), "offered_qos_profiles", None) or []
    if offered:
        q = offered[0]
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(int(q.depth), 1),
                          reliability=ReliabilityPolicy(int(q.reliability)),
                          durability=DurabilityPolicy(int(q.durability)))
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def msg_class(type_name: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``; BagError when not installed."""
    import importlib

    try:
        pkg, kind, name = type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise BagError(f"message type {type_name!r} is not available in this ROS installation") from exc


# -- the player ----------------------------------------------------------------

@dataclass
class ReplayOptions:
    """What ``udv replay`` plays and how (its options; module docstring)."""

    bag: Path
    rate: float = 1.0
    loop: bool = False
    topics: list[str] | None = None  # None: every topic but /clock
    start_s: float = 0.0
    duration_s: float | None = None
    delay_s: float = 0.5  # after creating the publishers, for DDS discovery
    wait_subscribers: int = 0  # start once this many subscriptions are matched in all
    wait_timeout_s: float = 60.0
    clock_hz: float = 100.0  # /clock ticks in gaps between messages; 0: only at messages
    quiet: bool = False
    force: bool = False  # play even onto topics that another node publishes (a live graph)


@dataclass
class ReplayStats:
    """What a :func:`replay` did: messages published, loops, wall time, whether interrupted, lateness."""

    published: int = 0
    loops: int = 0
    wall_s: float = 0.0
    interrupted: bool = False
    lateness_s: list[float] = field(default_factory=list)  # publish time minus schedule, per message

    def lateness_text(self) -> str:
        """The publish lateness against the schedule: median, p99 and max [ms] ("no messages" if none)."""
        if not self.lateness_s:
            return "no messages"
        import numpy as np

        a = np.asarray(self.lateness_s) * 1e3
        return f"lateness vs schedule: median {np.median(a):.3f} ms, p99 {np.percentile(a, 99):.3f} ms, max {a.max():.3f} ms"


def validate(opts: ReplayOptions) -> None:
    """ValueError, naming the option, when one of ``opts`` is out of range."""
    if not (opts.rate > 0.0) or opts.rate > 1e6:
        raise ValueError(f"--rate must be > 0, not {opts.rate}")
    if opts.start_s < 0.0:
        raise ValueError(f"--start must be >= 0 s, not {opts.start_s}")
    if opts.duration_s is not None and not opts.duration_s > 0.0:
        raise ValueError(f"--duration must be > 0 s, not {opts.duration_s}")
    if opts.clock_hz < 0.0:
        raise ValueError(f"--clock-hz must be >= 0, not {opts.clock_hz}")
    if opts.wait_subscribers < 0:
        raise ValueError(f"--wait-subscribers must be >= 0, not {opts.wait_subscribers}")


def select(src: BagSource, opts: ReplayOptions) -> tuple[list, int, int]:
    """Connections to play and the window ``[t0, t1)`` in bag nanoseconds."""
    names = src.topics()
    if opts.topics:
        unknown = [t for t in opts.topics if t not in names]
        if unknown:
            raise BagError(f"{src.path}: topic(s) {', '.join(unknown)} not in the bag; it has {', '.join(names)}")
        if CLOCK_TOPIC in opts.topics:
            raise BagError("/clock is published by the player itself (from bag time); do not list it in --topics")
        want = set(opts.topics)
    else:
        want = set(names) - {CLOCK_TOPIC}
    conns = [c for c in src.connections if c.topic in want]
    if not conns:
        raise BagError(f"{src.path}: nothing to replay (the bag has only /clock)")
    t0 = src.start_ns + int(round(opts.start_s * 1e9))
    t1 = src.end_ns + 1 if opts.duration_s is None else t0 + int(round(opts.duration_s * 1e9))
    if t0 > src.end_ns:
        raise BagError(f"{src.path}: --start {opts.start_s} s is past the bag's end "
                       f"({(src.end_ns - src.start_ns) * 1e-9:.3f} s)")
    return conns, t0, min(t1, src.end_ns + 1)


#: The player's node; its own publishers are the one writer of this name on each topic.
PLAYER_NODE = "/udv_replay"
#: How often (wall clock) the player looks again for other writers while it plays.
LIVE_CHECK_S = 1.0
#: How the refusal names a writer whose node the ROS graph has not learned yet.
UNNAMED = "a node not yet named"
#: How long (wall clock) the player waits for the graph to name such a writer before it refuses
#: anyway: the graph learns an endpoint's node a moment after the endpoint (a fresh clone's
#: CI caught the refusal in between, naming ``_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_``).
NAME_WAIT_S = 2.0


def other_writers(infos_by_topic: dict[str, list]) -> dict[str, list[str]]:
    """The writers other than the player on each topic it plays (``infos_by_topic``: a topic's
    ``get_publishers_info_by_topic``, the player's own publisher among them): ``{topic: [node
    names]}`` for the topics that have any. A second ``udv replay`` counts as another; a writer
    the graph has not named yet is :data:`UNNAMED`."""
    from udv_msgs_py.writers import UNKNOWN_NODE, full_name

    out = {}
    for name, infos in infos_by_topic.items():
        names = sorted(UNNAMED if i.node_name == UNKNOWN_NODE else full_name(i) for i in infos)
        if PLAYER_NODE in names:
            names.remove(PLAYER_NODE)
        if names:
            out[name] = names
    return out


def live_graph_error(others: dict[str, list[str]], domain_id: int) -> str:
    """Why the player refuses to play onto ``others`` (:func:`other_writers`, non-empty)."""
    listed = "; ".join(f"{t} ({', '.join(n)})" for t, n in sorted(others.items()))
    return (f"ROS_DOMAIN_ID {domain_id} has a live graph: other nodes publish {listed}. Playing the bag "
            "would give their readers two sources (and two clocks on /clock). Stop that graph, play "
            "into another domain (ROS_DOMAIN_ID=N udv replay ...), leave those topics out (--topics), "
            "or pass --force")


def replay(opts: ReplayOptions) -> ReplayStats:
    """Play the bag; returns when done or interrupted (Ctrl-C, SIGTERM)."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions

    from udv_msgs_py import convert
    from udv_msgs_py.topics import topic

    validate(opts)
    src = BagSource(opts.bag)
    stats = ReplayStats()
    restore = None
    if threading.current_thread() is threading.main_thread():
        def _term(signum, frame):
            raise KeyboardInterrupt(f"signal {signum}")

        restore = signal.signal(signal.SIGTERM, _term)
    node = None
    try:
        conns, t0, t1 = select(src, opts)
        classes = {c.topic: msg_class(c.msgtype) for c in conns}
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        node = rclpy.create_node("udv_replay")
        pubs = {c.topic: node.create_publisher(classes[c.topic], c.topic, qos_for(c)) for c in conns}
        ct = topic("clock")
        clock_pub = node.create_publisher(ct.msg_class, ct.name, ct.pub_qos)
        want = set(pubs)
        # Latched topics (mode, transitions): what was in force when the
        # window starts is published first, as the recording node had it.
        latched = {c.topic for c in conns if qos_for(c).durability == DurabilityPolicy.TRANSIENT_LOCAL}
        initial: dict[str, bytes] = {}
        if latched and t0 > src.start_ns:
            for conn, _ns, raw in src.messages(latched, None, t0):
                initial[conn.topic] = raw
        if not opts.quiet:
            span = (t1 - t0) * 1e-9
            print(f"udv replay {opts.bag}: {len(pubs)} topic(s), {span:.3f} s of bag time at rate {opts.rate:g}"
                  f"{', looping' if opts.loop else ''}; publishing /clock from bag time "
                  f"(the bag's /clock is not republished)", flush=True)
        if opts.wait_subscribers:
            t_wait = time.monotonic()
            every = list(pubs.values()) + [clock_pub]
            while sum(p.get_subscription_count() for p in every) < opts.wait_subscribers:
                if time.monotonic() - t_wait > opts.wait_timeout_s:
                    raise BagError(f"--wait-subscribers {opts.wait_subscribers}: only "
                                   f"{sum(p.get_subscription_count() for p in every)} subscription(s) matched "
                                   f"after {opts.wait_timeout_s:g} s")
                time.sleep(0.01)
        time.sleep(opts.delay_s)
        watched = dict(pubs, **{CLOCK_TOPIC: clock_pub})
        next_check = 0.0

        def check_live() -> None:
            """Refuse (BagError) once another node publishes a played topic or /clock: looked at
            before the first message and every LIVE_CHECK_S while playing (discovery can take a
            few seconds to show a participant)."""
            nonlocal next_check
            if opts.force or time.monotonic() < next_check:
                return
            next_check = time.monotonic() + LIVE_CHECK_S
            crowded = [t for t, p in watched.items() if node.count_publishers(t) > 1]
            if not crowded:
                return
            named_by = time.monotonic() + NAME_WAIT_S
            while True:
                others = other_writers({t: node.get_publishers_info_by_topic(t) for t in crowded})
                unnamed = any(UNNAMED in n for n in others.values())
                if not unnamed or time.monotonic() > named_by:
                    break
                time.sleep(0.05)
            if others:
                raise BagError(live_graph_error(others, node.context.get_domain_id()))

        check_live()
        tick_ns = int(1e9 / opts.clock_hz) if opts.clock_hz > 0 else 0
        wall_start = time.monotonic()
        while True:
            wall0 = time.monotonic()
            last_clock: int | None = None
            if initial:
                clock_pub.publish(convert.clock_msg(t0))
                last_clock = t0
                for name, raw in initial.items():
                    pubs[name].publish(raw)
                    stats.published += 1

            def wait_until(ns: int) -> float:
                target = wall0 + (ns - t0) * 1e-9 / opts.rate
                dt = target - time.monotonic()
                if dt > 0:
                    time.sleep(dt)
                return target

            for conn, ns, raw in src.messages(want, t0, t1):
                check_live()
                if tick_ns and last_clock is not None:
                    while last_clock + tick_ns < ns:
                        last_clock += tick_ns
                        wait_until(last_clock)
                        clock_pub.publish(convert.clock_msg(last_clock))
                target = wait_until(ns)
                if last_clock is None or ns > last_clock:
                    clock_pub.publish(convert.clock_msg(ns))
                    last_clock = ns
                pubs[conn.topic].publish(raw)
                stats.lateness_s.append(time.monotonic() - target)
                stats.published += 1
            stats.loops += 1
            if not opts.loop:
                break
        stats.wall_s = time.monotonic() - wall_start
        # A reliable publisher that is destroyed takes unacknowledged samples
        # along; readers acknowledge on the writer's heartbeat (seconds).
        deadline = time.monotonic() + ACK_WAIT_S
        for p in list(pubs.values()) + [clock_pub]:
            left = deadline - time.monotonic()
            if left > 0 and p.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                p.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
    except KeyboardInterrupt:
        stats.interrupted = True
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        src.close()
        if restore is not None:
            signal.signal(signal.SIGTERM, restore)
    return stats


def cmd_replay(a: argparse.Namespace) -> int:
    """CLI entry (see :func:`udv_supervisor.cli.build_parser`)."""
    opts = ReplayOptions(Path(a.dir), rate=a.rate, loop=a.loop, topics=a.topics or None, start_s=a.start,
                         duration_s=a.duration, delay_s=a.delay, clock_hz=a.clock_hz,
                         wait_subscribers=a.wait_subscribers, force=a.force)
    try:
        stats = replay(opts)
    except (BagError, ValueError) as exc:
        print(f"udv replay: {exc}", file=sys.stderr)
        return 2
    what = "interrupted after" if stats.interrupted else "published"
    print(f"udv replay: {what} {stats.published} messages"
          + (f" in {stats.wall_s:.2f} s wall" if not stats.interrupted else "")
          + (f", {stats.loops} loop(s)" if opts.loop else "") + f"; {stats.lateness_text()}", flush=True)
    return 0


def add_parser(sub: "argparse._SubParsersAction") -> None:
    """Register ``udv replay`` on the CLI's subparsers."""
    p = sub.add_parser("replay", help="republish a bag with its timing and QoS, publishing /clock")
    p.add_argument("dir", help="rosbag2 directory")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--loop", action="store_true", help="repeat until Ctrl-C")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics (default: all but /clock)")
    p.add_argument("--start", type=float, default=0.0, help="start this many seconds into the bag")
    p.add_argument("--duration", type=float, default=None, help="play this many seconds of bag time")
    p.add_argument("--delay", type=float, default=0.5, help="wait before the first message, for discovery [s]")
    p.add_argument("--wait-subscribers", type=int, default=0, metavar="N",
                   help="start once N subscriptions in all are matched to the played topics and /clock "
                        "(then --delay); a subscriber of 3 topics counts 3")
    p.add_argument("--clock-hz", type=float, default=100.0,
                   help="/clock ticks between messages [Hz]; 0 = only at message times")
    p.add_argument("--force", action="store_true",
                   help="play even onto topics (or /clock) that another node publishes: a live graph")
    p.set_defaults(func=cmd_replay)
