"""``udv launch``: start every node as its own process, run, shut down cleanly.

There is no ``ros2 launch`` in a pip-installed ROS 2, so this is the
project's launcher. Each node is started through its console-script entry
point (the same executable colcon would install), with ``--ros-args``
parameters; ``--params FILE`` passes a ROS 2 parameter YAML to every node.

Lockstep (default): the sim bridge owns ``/clock``, the other nodes run on
sim time, and the run ends when the sim bridge has stepped through the
scenario. The launcher then stops the nodes with SIGINT (SIGKILL after a
grace period), so the bag is closed with every message (the recorder stops first and drains what is still queued).
Whatever happens (a node dying, Ctrl-C, an exception), every
child process is stopped before ``launch`` returns.

Real time (``realtime``) and the split between the two computers:

* ``sim=False`` (``udv launch S --realtime --no-sim``) starts only the
  onboard nodes (recorder, live view, supervisor, both controllers); they
  run for ``duration_s`` of wall time (0: until Ctrl-C / SIGTERM). Any lower
  computer that follows the topic contract supplies the sensors.
* ``onboard=False`` (``udv sim-bridge --realtime``) starts only the sim
  bridge and the scenario driver: the lower computer (and its operator).
* ``compose`` (``--compose``): each side's nodes in one process
  (``udv_compose``, :data:`COMPOSED`): the onboard nodes in ``udv_onboard``,
  the driver and the sim bridge in ``udv_lower``, one log each. Fewer
  processes on few cores, and a lockstep step crosses two process
  boundaries instead of three (README, "Composed processes").
* ``single_process`` (``--single-process``): every node but the recorder and the
  live view in one process (:data:`SINGLE_PROCESS`), as one component
  container would run them: no step crosses a process boundary. The fastest
  lockstep simulation; not the two-computer split (README, "Composed processes").
* ``respawn``: a node that exits before the run is over is started again
  (same arguments, its log appended) after ``respawn_delay_s``; not the
  recorder (a new process cannot append to its bag) nor the sim bridge
  (its end is the run's end).

Discovery (:func:`dds_env`): localhost only unless ``discovery`` is
``subnet`` or ``peers`` names other hosts; ``domain_id`` sets
``ROS_DOMAIN_ID`` (default: the environment's, else 0). In real time (or
with ``respawn``) every node's Fast DDS profile (:func:`fastdds_profile`) has a short participant lease
(``lease_s``, 2 s; Fast DDS's default is 20 s), so that the endpoints of a
node that died without a goodbye (SIGKILL, power, a cut cable) vanish from
the graph in seconds: the supervisor sees a killed controller gone, and its
respawned successor as the only instance, that soon. With ``respawn`` the
processes talk over UDP alone (``transport``, :data:`TRANSPORTS`), not Fast
DDS's shared memory, which can lose a respawned process's traffic for good.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import contextlib
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from udv_model.config import PARAMETER_ERROR_EXIT, SEED_MAX, ParameterError
from udv_supervisor import dds_shm

#: Start order: the recorder first (it must see everything), the clock owner last.
NODE_ORDER = ("udv_recorder", "udv_foxglove", "udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl", "udv_driver",
              "udv_sim_bridge")
#: The lower computer's side (the sim bridge, with the scenario driver); the rest is onboard.
LOWER_NODES = ("udv_driver", "udv_sim_bridge")
#: Never respawned: the recorder (its bag cannot be reopened) and the sim bridge (its end ends the run).
NO_RESPAWN = ("udv_recorder", "udv_sim_bridge")
#: Nodes that only watch: the run goes on without them (a lost live view must not stop a robot).
OBSERVERS = ("udv_foxglove",)
#: ``--compose``: the process that runs each side's nodes together (``udv_compose``).
COMPOSED = {"udv_onboard": ("udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl"),
            "udv_lower": ("udv_driver", "udv_sim_bridge")}
#: ``--single-process``: the process that runs all of :data:`COMPOSED`'s nodes together.
SINGLE_PROCESS = "udv_graph"
DISCOVERY = ("localhost", "subnet")
#: ``udv launch``'s default control rates. Lockstep: the paper's 1 kHz (the rate does not bound
#: the speed, the graph just runs slower than real time). Real time: 200 Hz, measured: at 1 kHz
#: on two cores 12-26 % of the periods go without a command (README, real time).
LOCKSTEP_RATE_HZ = 1000.0
REALTIME_RATE_HZ = 200.0
#: Real time: the scenario driver's command rate, at most the control rate (``--driver-rate``).
#: The driver stands for an operator, whose radio link or joystick sends 50-100 commands a
#: second; the scenarios' speed and steering change over 0.8-4 s, 10 ms at most between two
#: commands. At the control rate (1 kHz) it was a callback, a publish and a take more in every
#: period: in one process at 1 kHz the latency's p50 went from 0.85 to 0.78 ms and the periods
#: over 1 ms from 25 to 13-14 % at 100 Hz (two pairs of 12 s runs). In lockstep the driver
#: answers every step, whatever this says.
DRIVER_RATE_HZ = 100.0


#: The topics the recorder's readers must have matched before it says it is ready (lockstep).
#: DDS matches the two sides of a link separately: the sim bridge sees its own writers matched,
#: not the recorder's readers, so its topics are here too (a CI run lost step 0's slider
#: message to a reader that had not matched the bridge yet).
RECORDER_READY_TOPICS = ("/udv/cmd_drive", "/udv/slider/voltage_cmd", "/udv/mode", "/udv/mode_transitions",
                         "/udv/steering_ctrl/slider_cmd", "/udv/steering_ctrl/state",
                         "/udv/walking_ctrl/slider_cmd", "/udv/walking_ctrl/state",
                         "/udv/walking_ctrl/zmp_desired", "/udv/walking_ctrl/zmp_measured",
                         # the sim bridge: /clock, the step's sensor topics (STEP_KEYS), the truth
                         "/clock", "/udv/imu", "/udv/wheels/joint_states", "/udv/steering/joint_states",
                         "/udv/slider/joint_states", "/udv/slider/drive_status", "/udv/legs/joint_states",
                         "/udv/feet/load_cells", "/udv/gait/clock", "/udv/sim/ground_truth", "/udv/sim/zmp")


def repo_root() -> Path:
    """The repository this module runs from (the first parent with a Makefile and ``src/``), else the cwd."""
    here = Path(__file__).resolve()
    for p in here.parents:
        if (p / "Makefile").exists() and (p / "src").is_dir():
            return p
    return Path.cwd()


def default_bag_dir(scenario: str) -> Path:
    """``bags/<time>_<scenario>`` in the repository: where ``udv launch`` records by default."""
    stamp = _dt.datetime.now().strftime("%Y%m%d_%H%M%S")
    return repo_root() / "bags" / f"{stamp}_{scenario}"


def executable(name: str) -> str:
    """The node's console script, next to this interpreter first."""
    cand = Path(sys.executable).parent / name
    if cand.exists():
        return str(cand)
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f"entry script '{name}' not found (is the workspace installed? run 'make venv')")
    return found


@dataclass
class LaunchConfig:
    """What ``udv launch`` starts: the scenario, its run (clock, rate, length, recording), the
    nodes and processes, and the DDS settings (:func:`check` says what cannot run)."""

    scenario: str
    params_file: Path | None = None
    seed: int = 0
    realtime: bool = False
    record: Path | None = None  # None: do not record
    control_rate_hz: float = 1000.0
    duration_s: float = 0.0
    driver_rate_hz: float = DRIVER_RATE_HZ  # real time: the driver's command rate (at most the control rate)
    timeout_s: float = 3600.0
    extra: dict[str, list[str]] = field(default_factory=dict)  # node -> extra -p overrides
    quiet: bool = True
    foxglove_port: int | None = None  # serve the live view (udv_foxglove) on this port; None: no live view
    foxglove_max_rate_hz: float | None = None  # the live view's max_rate_hz; None: its own (0, or a file's)
    sim: bool = True  # start the sim bridge and the driver (False: onboard nodes only, real time)
    onboard: bool = True  # start the onboard nodes (False: the lower computer only, real time)
    respawn: bool = False  # restart a node that exits early
    respawn_delay_s: float = 0.5
    domain_id: int | None = None  # None: ROS_DOMAIN_ID of the environment (else 0)
    discovery: str = "localhost"  # or "subnet"
    peers: tuple[str, ...] = ()  # ROS_STATIC_PEERS: hosts contacted by unicast, whatever the range
    lease_s: float = 2.0  # DDS participant lease: a dead node's endpoints vanish after this (Fast DDS: 20 s)
    transport: str | None = None  # "shm" or "udp" (TRANSPORTS); None: udp with respawn, else shm
    compose: bool = False  # each side's nodes in one process (COMPOSED) instead of one process per node
    single_process: bool = False  # every composable node in one process (SINGLE_PROCESS)

    def __post_init__(self) -> None:
        # The nodes declare these as doubles: an int (rate 200) would stop them with a type error.
        for name in ("control_rate_hz", "duration_s", "driver_rate_hz", "timeout_s", "respawn_delay_s", "lease_s"):
            v = getattr(self, name)
            if isinstance(v, int) and not isinstance(v, bool):
                setattr(self, name, float(v))


@dataclass
class LaunchResult:
    """How a :func:`launch` ended: the bag, every process's exit code, wall time, log directory,
    whether it went well, restarts."""

    bag: Path | None
    returncodes: dict[str, int]
    wall_s: float
    log_dir: Path
    ok: bool
    restarts: dict[str, int] = field(default_factory=dict)
    #: Ended by Ctrl-C / SIGTERM (the nodes were stopped cleanly); a caller running several
    #: launches (``udv soak``) stops there instead of going on with the next.
    interrupted: bool = False


#: The line a node process writes when it stops on an error (``node_tools.run_nodes``):
#: ``[udv_sim_bridge] failed: ...`` or ``[udv_supervisor] parameter error: ...``.
_REASON_LINE = re.compile(r"^\[[^\]\s]+\] (?:failed|parameter error): (.*)$")


def failure_reasons(res: LaunchResult, max_chars: int = 800) -> dict[str, str]:
    """Why each process of ``res`` that exited with an error stopped, from its log: the node's
    own ``failed:`` or ``parameter error:`` line (the last one), else the log's last line; so a
    failed run says why without the logs being opened."""
    out = {}
    for name, code in res.returncodes.items():
        if code == 0 or code is None:
            continue
        try:
            lines = (res.log_dir / f"{name}.log").read_text(errors="replace").splitlines()
        except OSError:
            out[name] = "(no log)"
            continue
        said = [m.group(0) for m in map(_REASON_LINE.match, lines) if m]
        why = said[-1] if said else next((ln.strip() for ln in reversed(lines) if ln.strip()), "(empty log)")
        out[name] = why if len(why) <= max_chars else why[:max_chars] + " ..."
    return out


def failure_lines(res: LaunchResult) -> list[str]:
    """What ``udv launch`` and ``udv sim-bridge`` print under a failed run: every process's exit
    code, then :func:`failure_reasons`."""
    return (["exit codes: " + ", ".join(f"{n}={c}" for n, c in res.returncodes.items())]
            + [f"  {n}: {why}" for n, why in failure_reasons(res).items()])


class LaunchError(ValueError):
    """A launch configuration that cannot run (a clear message, no traceback)."""


def unresolved(host: str) -> str | None:
    """Why ``host`` (a name or an address) has no address here; None when it has one."""
    import socket

    try:
        socket.getaddrinfo(host, None)
    except (socket.gaierror, UnicodeError) as exc:
        return str(exc)
    return None


def check(cfg: LaunchConfig) -> list[str]:
    """Reject a configuration that cannot work, saying why; what is worth saying about one that
    can (a parameter file's sections for nodes the stack does not have:
    ``param_files.check_file``, which also checks every name and value in the file)."""
    if not (cfg.sim or cfg.onboard):
        raise LaunchError("nothing to start: neither the onboard nodes nor the sim bridge")
    if not (cfg.sim and cfg.onboard) and not cfg.realtime:
        raise LaunchError("the onboard / lower-computer split runs in real time only (add --realtime): "
                          "lockstep needs the sim bridge's /clock and the whole graph's handshake")
    if cfg.discovery not in DISCOVERY:
        raise LaunchError(f"discovery must be one of {', '.join(DISCOVERY)}, got {cfg.discovery!r}")
    if cfg.domain_id is not None and not 0 <= cfg.domain_id <= 232:
        raise LaunchError(f"domain ID must be in 0..232 (Fast DDS's UDP port mapping), got {cfg.domain_id}")
    for peer in cfg.peers:
        if not peer or any(c in peer for c in "; \t"):
            raise LaunchError(f"bad peer {peer!r}: give host names or IP addresses, comma-separated")
        if (why := unresolved(peer)) is not None:
            # Fast DDS cannot create a participant with it: every node died at start-up, the
            # reason in each log as an rmw error.
            raise LaunchError(f"peer {peer!r} does not resolve to an address ({why}): every node would fail "
                              f"to create its DDS participant")
    if not 0 < cfg.control_rate_hz <= 10000:
        raise LaunchError(f"control rate must be in (0, 10000] Hz, got {cfg.control_rate_hz:g}")
    if not 1 <= cfg.driver_rate_hz <= 10000:
        raise LaunchError(f"driver rate must be in [1, 10000] Hz, got {cfg.driver_rate_hz:g}")
    if cfg.transport is not None and cfg.transport not in TRANSPORTS:
        raise LaunchError(f"transport must be one of {', '.join(TRANSPORTS)}, got {cfg.transport!r}")
    if not 0.2 <= cfg.lease_s <= 3600:
        raise LaunchError(f"DDS lease must be in [0.2, 3600] s, got {cfg.lease_s:g}")
    if not (cfg.duration_s >= 0 and math.isfinite(cfg.duration_s)):
        raise LaunchError(f"duration must be finite and not negative, got {cfg.duration_s:g}")
    if not 0 <= cfg.seed <= SEED_MAX:
        raise LaunchError(f"seed must be in 0..{SEED_MAX}, got {cfg.seed}")
    if cfg.foxglove_max_rate_hz is not None:  # checked against the node's own declaration
        from udv_model.config import build
        from udv_supervisor.foxglove_node import FoxgloveParams

        try:
            build(FoxgloveParams, {"max_rate_hz": float(cfg.foxglove_max_rate_hz)})
        except ParameterError as exc:
            raise LaunchError(f"the live view's max rate (udv_foxglove): {exc}") from None
    if cfg.compose and cfg.single_process:
        raise LaunchError("--compose and --single-process are two process layouts: give one")
    if (cfg.compose or cfg.single_process) and cfg.respawn:
        flag = "--compose" if cfg.compose else "--single-process"
        raise LaunchError(f"{flag} and --respawn do not go together: a composed process that dies takes "
                          "all its nodes along, and restarting it would restart the supervisor too")
    if cfg.params_file is None:
        return []
    from udv_supervisor import param_files

    try:
        return param_files.check_file(cfg.params_file)
    except ParameterError as exc:
        raise LaunchError(str(exc)) from None


#: The reliable writers' heartbeat period [s] (Fast DDS's default: 3 s). A reader acknowledges
#: what it has only when the writer's heartbeat asks, so with the default an idle, healthy reader
#: acknowledged a run's last samples 2-3 s late, and every run's end (the sim bridge's drain,
#: ``drain_timeout_s``) waited that long; at 0.1 s it waited 0.09 s. Each writer with unacknowledged
#: samples then sends 10 heartbeats a second, against 1000 data samples at the control rate.
WRITER_HEARTBEAT_S = 0.1


#: How the processes of a run reach each other (``udv launch --transport``). ``shm``: what
#: rmw_fastrtps sets up, Fast DDS's shared memory between the processes of this machine (UDP for
#: other hosts). ``udp``: UDP alone. Fast DDS 2.14's shared memory can lose for good the traffic
#: to a process that took the place of one killed with SIGKILL (a new process reopens the dead
#: one's port, finds it a zombie and re-creates it, while the others keep writing into the old
#: one: eProsima/Fast-DDS#4728, #5469), so a run that respawns nodes uses UDP (README, *Faults*).
TRANSPORTS = ("shm", "udp")


def transport_of(cfg: LaunchConfig) -> str:
    """The run's transport: ``cfg.transport``, else ``udp`` with respawn and ``shm`` without."""
    return cfg.transport or ("udp" if cfg.respawn else "shm")


#: How often every participant announces itself (Fast DDS: every 3 s), at most; a quarter lease where
#: that is shorter. A participant learns of one created before it only from that one's announcements:
#: a reader started before the graph (the live view, the recorder, a probe) was found by the sim
#: bridge up to 3 s later: its first message came 1.5-1.8 s after a lockstep start in 5 runs of 6;
#: with 0.5 s it got the first step in 3 of 3 (README, *Live view*).
ANNOUNCE_S = 0.5
#: UDP to these participant ports of this machine (and of each peer) with localhost discovery: at
#: most this many processes of one domain find each other (rmw_fastrtps's localhost range: 32 too).
MAX_INITIAL_PEERS = 32
#: :func:`fastdds_profile`'s UDP layouts.
UDP_LAYOUTS = ("loopback", "unicast", "multicast")


def udp_layout(cfg: LaunchConfig) -> str | None:
    """The UDP layout of :func:`fastdds_profile` for ``cfg`` (None: the shared memory)."""
    if transport_of(cfg) == "shm":
        return None
    if cfg.discovery == "subnet":
        return "multicast"
    return "unicast" if cfg.peers else "loopback"


def fastdds_profile(lease_s: float | None, udp: str | None = None) -> str:
    """A Fast DDS XML profile: the default data writer with a :data:`WRITER_HEARTBEAT_S`
    heartbeat, and the default participant announced every :data:`ANNOUNCE_S` (a quarter
    ``lease_s`` where that is shorter) with, where ``lease_s`` is given, that lease (else Fast
    DDS's 20 s).

    ``udp``: None leaves the transports to rmw_fastrtps. Else UDP alone (the built-in
    transports, shared memory among them, off), laid out as :data:`UDP_LAYOUTS` says:
    ``"loopback"``, on 127.0.0.1 only, discovery by unicast to this machine's participant ports
    and no multicast (the loopback has none): what ROS's localhost range does, less the shared
    memory. The environment must then say ``SUBNET``, since rmw_fastrtps's ``LOCALHOST`` adds
    shared memory itself. ``"unicast"``: the same on every interface, for localhost discovery
    with static peers (rmw adds ``ROS_STATIC_PEERS`` to the initial peers). ``"multicast"``:
    every interface, Fast DDS's multicast discovery (the subnet range).

    rmw_fastrtps builds every participant and writer from the default profiles and then
    applies ROS's own settings (domain, range, static peers; the topic's QoS), so this
    changes the liveliness, announcement and acknowledgement timing and, with ``udp``, the
    transport.
    """
    def dur(x: float) -> str:
        sec = int(x)
        return f"<sec>{sec}</sec><nanosec>{int(round((x - sec) * 1e9))}</nanosec>"

    if udp is not None and udp not in UDP_LAYOUTS:
        raise ValueError(f"udp must be None or one of {', '.join(UDP_LAYOUTS)}, got {udp!r}")
    descriptors = rtps = builtin = ""
    if udp is not None:
        white = "\n      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>" \
            if udp == "loopback" else ""
        descriptors = f"""
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udv_udp</transport_id>
      <type>UDPv4</type>{white}
      <maxInitialPeersRange>{MAX_INITIAL_PEERS}</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>"""
        rtps = """
      <userTransports><transport_id>udv_udp</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>"""
    if udp in ("loopback", "unicast"):
        # A unicast locator of its own keeps Fast DDS from adding its multicast one; the initial
        # peer is every participant port of this machine (rmw adds the static peers).
        here = "127.0.0.1" if udp == "loopback" else "0.0.0.0"
        builtin += f"""
        <initialPeersList><locator><udpv4><address>127.0.0.1</address></udpv4></locator></initialPeersList>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>{here}</address></udpv4></locator>
        </metatrafficUnicastLocatorList>"""
    announce = ANNOUNCE_S if lease_s is None else min(ANNOUNCE_S, lease_s / 4)
    lease = "" if lease_s is None else f"""
          <leaseDuration>{dur(lease_s)}</leaseDuration>"""
    builtin = f"""
        <discovery_config>{lease}
          <leaseAnnouncement>{dur(announce)}</leaseAnnouncement>
        </discovery_config>""" + builtin
    participant = f"""
  <participant profile_name="udv_default_participant" is_default_profile="true">
    <rtps>{rtps}
      <builtin>{builtin}
      </builtin>
    </rtps>
  </participant>"""
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">{descriptors}{participant}
  <data_writer profile_name="udv_default_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>{dur(WRITER_HEARTBEAT_S)}</heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""


PROFILE_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def dds_env(cfg: LaunchConfig, base: dict[str, str] | None = None, profile_dir: Path | None = None,
            lease: bool = True) -> dict[str, str]:
    """The children's environment: domain ID and discovery, set explicitly; with
    ``profile_dir``, the Fast DDS profile (:func:`fastdds_profile`, with ``cfg.lease_s``
    when ``lease`` and UDP alone when :func:`transport_of` says ``udp``) written there,
    unless the environment names the user's own (which then decides the transport too).

    ``localhost`` (default): DDS discovery on this machine only, whatever the
    caller's environment says. ``subnet``: multicast discovery on every
    attached network. ``peers``: these hosts are also contacted by unicast
    (``ROS_STATIC_PEERS``), which works with ``localhost`` too.
    """
    env = dict(os.environ if base is None else base)
    if cfg.domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(cfg.domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = cfg.discovery.upper()
    if cfg.peers:
        env["ROS_STATIC_PEERS"] = ";".join(cfg.peers)
    else:
        env.pop("ROS_STATIC_PEERS", None)
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above rules
    if profile_dir is not None and not any(env.get(v) for v in PROFILE_VARS):  # the user's own profile wins
        udp = udp_layout(cfg)
        path = Path(profile_dir) / "fastdds_profile.xml"
        path.write_text(fastdds_profile(cfg.lease_s if lease else None, udp))
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)
        if udp is not None:
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"  # the profile confines it (see fastdds_profile)
    return env


def use_run_profile_here() -> bool:
    """Give this process's own participants a lockstep run's default Fast DDS profile
    (:func:`fastdds_profile`: announced every :data:`ANNOUNCE_S`), as the launched nodes have:
    for a process that reads a graph it did not start and starts before it (the tests' probes,
    the benchmark's real-time probe). A participant is found by the ones created after it only
    at its own announcements, Fast DDS's every 3 s otherwise, so such a reader missed the
    first seconds of a run, or all of a short one.

    Fast DDS reads the default profile file once, when the process creates its first
    participant: this creates one now with the file named in the environment, then takes the
    name out again, so that the processes this one starts get the launcher's own (a profile in
    their environment would replace it). Call it before anything else in the process makes a
    participant; later it changes nothing. False, and nothing done, where the environment names
    a profile of the user's own, which then rules here as in :func:`dds_env`."""
    if any(os.environ.get(v) for v in PROFILE_VARS):
        return False
    import tempfile

    import rclpy

    with tempfile.TemporaryDirectory(prefix="udv-dds-") as work:
        path = Path(work) / "fastdds_profile.xml"
        path.write_text(fastdds_profile(None))
        os.environ[PROFILE_VARS[0]] = str(path)
        try:
            ctx = rclpy.Context()
            rclpy.init(context=ctx)
            try:
                rclpy.create_node("udv_profile_loader", context=ctx).destroy_node()
            finally:
                rclpy.try_shutdown(context=ctx)
        finally:
            del os.environ[PROFILE_VARS[0]]
    return True


def driver_rate(cfg: LaunchConfig) -> float:
    """The scenario driver's command rate in real time: ``cfg.driver_rate_hz``, at most the
    control rate (:data:`DRIVER_RATE_HZ`)."""
    return min(cfg.driver_rate_hz, cfg.control_rate_hz)


def node_names(cfg: LaunchConfig) -> list[str]:
    """The nodes this configuration starts, in start order."""
    names = []
    for n in NODE_ORDER:
        if n == "udv_recorder" and cfg.record is None or n == "udv_foxglove" and cfg.foxglove_port is None:
            continue
        if (n in LOWER_NODES and not cfg.sim) or (n not in LOWER_NODES and not cfg.onboard):
            continue
        names.append(n)
    return names


def processes(cfg: LaunchConfig) -> dict[str, tuple[str, ...]]:
    """Process name -> the nodes it runs, in start order: one process per node,
    with ``cfg.compose`` each side's nodes in one (:data:`COMPOSED`), with
    ``cfg.single_process`` all of those in one (:data:`SINGLE_PROCESS`). The recorder and
    the live view always run on their own."""
    out: dict[str, tuple[str, ...]] = {}
    for n in node_names(cfg):
        group = next((g for g, members in COMPOSED.items() if n in members), None)
        if cfg.single_process and group is not None:
            group = SINGLE_PROCESS
        elif not cfg.compose:
            group = None
        if group is None:
            out[n] = (n,)
        else:
            out[group] = out.get(group, ()) + (n,)
    return out


def process_of(procs: dict[str, tuple[str, ...]], node: str) -> str | None:
    """The process that runs ``node``, or None."""
    return next((p for p, members in procs.items() if node in members), None)


#: Who reads what, for the sim bridge's lockstep start rule: the DDS readers each node has of
#: the vehicular sensor topics, of the leg encoders, of the load cells and gait clock, and of
#: /clock (a use_sim_time node's time source has one; the driver and the recorder one more).
READERS = {"vehicular": {"udv_supervisor": 1, "udv_steering_ctrl": 1, "udv_recorder": 1},
           "legs": {"udv_supervisor": 1, "udv_recorder": 1},
           "feet": {"udv_walking_ctrl": 1, "udv_recorder": 1},
           "clock": {"udv_supervisor": 1, "udv_steering_ctrl": 1, "udv_walking_ctrl": 1, "udv_driver": 2,
                     "udv_recorder": 2}}


def expected_readers(cfg: LaunchConfig, what: str) -> int:
    """The DDS readers the graph of ``cfg`` has of the topics ``what`` (a key of :data:`READERS`).

    A node in its own process has its own readers; the nodes of a composed process share one
    reader per topic (``udv_msgs_py.shared_readers``), so such a process counts once. The live
    view is not counted (the sim bridge adds the observers' readers it finds)."""
    per_node = READERS[what]
    n = 0
    for members in processes(cfg).values():
        own = sum(per_node.get(m, 0) for m in members)
        n += min(own, 1) if len(members) > 1 else own
    return n


def _overrides(name: str, cfg: LaunchConfig) -> list[str]:
    """The ``key:=value`` parameter overrides the launcher gives node ``name``."""
    p: list[str] = []
    sim_time = "false" if cfg.realtime else "true"
    if name == "udv_sim_bridge":
        n_sub = expected_readers(cfg, "vehicular")
        n_hum = min(expected_readers(cfg, "legs"), expected_readers(cfg, "feet"))
        n_clock = expected_readers(cfg, "clock")
        p += [f"scenario:={cfg.scenario}", f"realtime:={str(cfg.realtime).lower()}",
              f"observer_nodes:={','.join(OBSERVERS)}", f"expect_subscribers:={n_sub}", f"expect_humanoid_subscribers:={n_hum}", f"expect_clock_subscribers:={0 if cfg.realtime else n_clock}",
              f"wait_for_recorder:={str(cfg.record is not None and not cfg.realtime).lower()}", f"plant.seed:={cfg.seed}",
              f"plant.control_rate_hz:={cfg.control_rate_hz}", f"duration_s:={cfg.duration_s}"]
        if not cfg.realtime:  # it makes the simulated time: a use_sim_time in the user's file would stall it
            p += ["use_sim_time:=false"]
    else:
        p += [f"use_sim_time:={sim_time}"]
    if name == "udv_driver":
        p += [f"scenario:={cfg.scenario}", f"realtime:={str(cfg.realtime).lower()}",
              f"rate_hz:={driver_rate(cfg)}"]
    if name in ("udv_steering_ctrl", "udv_walking_ctrl"):
        p += [f"control_rate_hz:={cfg.control_rate_hz}"]
    if name == "udv_supervisor":
        p += ["leg_encoders:=true"]
    if name == "udv_supervisor":
        p += [f"control_rate_hz:={cfg.control_rate_hz}"]
    if name == "udv_supervisor" and cfg.realtime:
        p += [f"command_wait_s:={2.0 / cfg.control_rate_hz}"]
    if name == "udv_supervisor" and (cfg.realtime or cfg.respawn):
        # The nodes' DDS lease is lease_s (run_env): a killed controller's endpoints are gone within
        # it, so a replaced instance's still listed after twice that is a second instance.
        p += [f"replaced_expiry_s:={2.0 * cfg.lease_s + 1.0}"]
    if name in ("udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl") and cfg.realtime:
        # A step missing a sensor topic completes without it after a few periods, not lockstep's 0.25 s.
        p += [f"sensor.grace_s:={max(3.0 / cfg.control_rate_hz, 0.001)}"]
    if name in ("udv_driver", "udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl") and \
            cfg.record is not None and not cfg.realtime:
        p += ["await_readers:=udv_recorder"]  # each first message waits until the recorder is matched
    if name == "udv_recorder":
        # Topics whose publishers the sim bridge cannot see matched to the recorder.
        p += [f"output:={cfg.record}", f"ready_topics:={','.join(RECORDER_READY_TOPICS)}"]
    if name == "udv_foxglove":
        p += [f"port:={cfg.foxglove_port}"]
        if cfg.foxglove_max_rate_hz is not None:
            p += [f"max_rate_hz:={float(cfg.foxglove_max_rate_hz)!r}"]
    p += cfg.extra.get(name, [])
    # rcl refuses "-p key:=" (no value); "''" is YAML for the empty string.
    return [item if item.partition(":=")[2] != "" else f"{item.partition(':=')[0]}:=''" for item in p]


def _nest(flat: dict[str, object]) -> dict:
    """``{"plant.seed": 3}`` -> ``{"plant": {"seed": 3}}`` (the parameter YAML's nesting)."""
    out: dict = {}
    for key, value in flat.items():
        d = out
        *path, last = key.split(".")
        for part in path:
            d = d.setdefault(part, {})
        d[last] = value
    return out


def overrides_yaml(nodes: tuple[str, ...], cfg: LaunchConfig) -> str:
    """The launcher's overrides of a composed process as a ROS 2 parameter file, one
    section per node: a ``-p`` on its command line would reach every node in it. The values
    are parsed as YAML, as rcl parses a ``-p`` value."""
    import yaml

    doc = {}
    for n in nodes:
        flat = {}
        for item in _overrides(n, cfg):
            key, _, value = item.partition(":=")
            flat[key] = yaml.safe_load(value)
        doc[n] = {"ros__parameters": _nest(flat)}
    return yaml.safe_dump(doc, sort_keys=False)


def _node_args(name: str, cfg: LaunchConfig) -> list[str]:
    """The command line of node ``name`` run on its own."""
    args = [executable(name), "--ros-args"]
    if cfg.params_file is not None:
        args += ["--params-file", str(cfg.params_file)]
    for item in _overrides(name, cfg):
        args += ["-p", item]
    return args


def _process_args(proc: str, nodes: tuple[str, ...], cfg: LaunchConfig, work: Path) -> list[str]:
    """The command line of process ``proc``: a node on its own, or ``udv_compose`` with its nodes
    (the launcher's overrides in ``work/<proc>.params.yaml``, after the user's params file)."""
    if nodes == (proc,):
        return _node_args(proc, cfg)
    path = work / f"{proc}.params.yaml"
    path.write_text(overrides_yaml(nodes, cfg))
    args = [executable("udv_compose"), "--hub", proc, *nodes, "--ros-args"]
    if cfg.params_file is not None:
        args += ["--params-file", str(cfg.params_file)]
    return args + ["--params-file", str(path)]


def run_env(cfg: LaunchConfig, log_dir: Path, base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of every process of a run: the DDS settings (:func:`dds_env`), unbuffered
    output, and the executor (``UDV_EXECUTOR``, unless ``base`` names one): the EventsExecutor for
    every run, respawn included since a 12-minute soak under it (README, *Executors*;
    ``udv_msgs_py.node_tools.make_executor``). With ``--compose``, ``UDV_LOCAL_DELIVERY=0``
    (unless ``base`` sets it): a composed process's messages are all published, as before
    session 21 (``udv_msgs_py.shared_readers``; in the two processes only the controllers'
    requests and the driver's command could stay inside, no lockstep gain was measured, and
    real time at 1 kHz had more overruns with it in four of five alternating pairs:
    docs/performance-history.md, *What session 21 changed*). In one process it stays on."""
    # Lockstep without respawn keeps Fast DDS's 20 s lease: nothing there waits on liveliness, and a
    # process starved for 2 s on a loaded machine must not drop out of the graph for a moment.
    env = dds_env(cfg, base, profile_dir=log_dir, lease=cfg.realtime or cfg.respawn)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("UDV_EXECUTOR", "events")
    if cfg.compose:
        env.setdefault("UDV_LOCAL_DELIVERY", "0")
    return env


def _stop(procs: dict[str, subprocess.Popen], order: list[str], grace: float = 35.0) -> None:
    """SIGINT each node in ``order`` and wait up to ``grace`` for it (then SIGKILL).

    A second Ctrl-C / SIGTERM while this waits (``timeout`` escalating, an
    impatient user) ends the grace: every node still running is killed at
    once, so none is left behind driving the graph.
    """
    try:
        for name in order:
            proc = procs.get(name)
            if proc is None or proc.poll() is not None:
                continue
            try:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=grace)
            except ProcessLookupError:
                pass
    except KeyboardInterrupt:
        print("udv launch: interrupted again while stopping; killing the remaining nodes", file=sys.stderr)
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
        for proc in procs.values():
            proc.wait(timeout=10)


def _load_libc():
    try:
        import ctypes

        return ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:  # not Linux: the graceful stop is all there is
        return None


#: Loaded in the parent: the child between fork and exec only makes one call (no import there,
#: which could deadlock on the import lock when the parent has threads).
_LIBC = _load_libc()


def _die_with_parent() -> None:
    """In the child before exec: SIGKILL when the launcher dies (Linux ``PR_SET_PDEATHSIG``).

    The nodes run in sessions of their own (a Ctrl-C on the terminal reaches only the
    launcher, which stops them in order), so nothing else would stop them if the
    launcher itself were killed: they would go on publishing into the next run's domain.
    """
    if _LIBC is not None:
        _LIBC.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG = 1


#: Lockstep with a recorder: the other processes' niceness, so that the recorder wins the
#: CPU when the machine is short of it. The graph does not wait for the recorder; a recorder
#: that falls behind holds the backlog in its queues, and a SIGKILL loses it. On 2 cores with
#: one kept busy, the recorder fell up to 0.5 s of sim time behind the lockstep graph, once the
#: graph got faster (README, *Recording and crash safety*). Real time keeps every process at
#: the same priority: there the controllers' latency comes first.
LOCKSTEP_NODE_NICE = 5


def _lower_priority() -> None:
    """In the child before exec: :func:`_die_with_parent`, and a lower priority."""
    _die_with_parent()
    os.nice(LOCKSTEP_NODE_NICE)


def children(parent: int) -> list[tuple[int, tuple[str, ...]]]:
    """``parent``'s child processes (Linux ``/proc``): pid, and the file names of the first two
    words of its command line (a node's entry script is the first, or the second after the
    interpreter). A process gone while being read, or a zombie (no command line), is left out."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (d / "cmdline").read_bytes().split(b"\0")
        except (OSError, IndexError, ValueError):
            continue
        if ppid == parent and cmd[0]:
            out.append((int(d.name), tuple(Path(c.decode(errors="replace")).name for c in cmd[:2])))
    return out


def child_pid(parent: int, name: str) -> int | None:
    """The pid of ``parent``'s child process running the entry script ``name``, or None."""
    return next((pid for pid, names in children(parent) if name in names), None)


def stop_group(proc: subprocess.Popen, grace: float = 10.0, sig: int = signal.SIGINT) -> None:
    """Stop a process started with ``start_new_session=True`` and its whole group:
    ``sig`` (SIGINT: ``udv launch`` then stops its nodes), SIGKILL to the group if
    it is still there after ``grace`` seconds."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, sig)
        proc.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    except ProcessLookupError:
        proc.wait(timeout=10)


def launch(cfg: LaunchConfig) -> LaunchResult:
    """Run ``cfg``: :func:`check` it, start its processes and wait for the sim bridge to end
    (onboard only: for the duration), the timeout or Ctrl-C / SIGTERM; a node that exits early
    stops the run unless it is respawned (``respawn``). Then stop them all."""
    check(cfg)
    groups = processes(cfg)
    if cfg.record is not None:
        cfg.record = Path(cfg.record)
        if cfg.record.exists():
            raise FileExistsError(f"bag directory {cfg.record} already exists")
        log_dir = cfg.record.parent / (cfg.record.name + ".logs")
    else:
        import tempfile

        log_dir = Path(tempfile.mkdtemp(prefix=f"udv_{cfg.scenario}_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    env = run_env(cfg, log_dir)
    procs: dict[str, subprocess.Popen] = {}
    restarts: dict[str, int] = {}
    logs = []
    t0 = time.monotonic()
    ok = False
    interrupted = False
    restore = None
    if threading.current_thread() is threading.main_thread():
        # SIGTERM (e.g. from `timeout` or CI) must stop the children too.
        restore = signal.signal(signal.SIGTERM, _terminate)

    def start(name: str, mode: str = "w") -> None:
        log = open(log_dir / f"{name}.log", mode)
        logs.append(log)
        behind = not cfg.realtime and cfg.record is not None and name != "udv_recorder"
        procs[name] = subprocess.Popen(_process_args(name, groups[name], cfg, log_dir), stdout=log,
                                       stderr=subprocess.STDOUT, env=env, start_new_session=True,
                                       preexec_fn=_lower_priority if behind else _die_with_parent)

    sim: subprocess.Popen | None = None
    try:
        for name in groups:
            start(name)
            if name in ("udv_recorder", "udv_foxglove"):
                _wait_for_line(log_dir / f"{name}.log", "recording" if name == "udv_recorder" else "serving",
                               procs[name], 30.0)
        bridge = process_of(groups, "udv_sim_bridge")
        sim = procs.get(bridge) if bridge is not None else None
        dead_since: dict[str, float] = {}
        gone_observers: set[str] = set()
        while True:
            if sim is not None:
                rc = sim.poll()
                if rc is not None:
                    ok = rc == 0
                    break
            elif cfg.duration_s > 0 and time.monotonic() - t0 >= cfg.duration_s:
                ok = True  # onboard only: the wall-clock run length is over
                break
            for n in OBSERVERS:
                if n in procs and n not in gone_observers and procs[n].poll() is not None:
                    gone_observers.add(n)
                    print(f"udv launch: {n} exited with {procs[n].returncode}; the run goes on without it "
                          f"(logs in {log_dir})", file=sys.stderr, flush=True)
            dead = [n for n, p in procs.items()
                    if n != bridge and n not in OBSERVERS and p.poll() is not None]
            if dead and not cfg.respawn:
                print(f"udv launch: node(s) {', '.join(dead)} exited early; stopping the run "
                      f"(logs in {log_dir})", file=sys.stderr)
                break
            lost = [n for n in dead if set(groups[n]) & set(NO_RESPAWN)]
            if lost:
                print(f"udv launch: {', '.join(lost)} exited early and is not respawned; stopping the run "
                      f"(logs in {log_dir})", file=sys.stderr)
                break
            refused = [n for n in dead if procs[n].returncode == PARAMETER_ERROR_EXIT]
            if refused:
                # A restart reads the same parameters again: it would fail the same way, for ever.
                print(f"udv launch: {', '.join(refused)} stopped on a parameter error (exit {PARAMETER_ERROR_EXIT}) "
                      f"and is not respawned; stopping the run (see its log in {log_dir})", file=sys.stderr)
                break
            now = time.monotonic()
            for n in dead:
                since = dead_since.setdefault(n, now)
                if now - since >= cfg.respawn_delay_s:
                    del dead_since[n]
                    restarts[n] = restarts.get(n, 0) + 1
                    print(f"udv launch: {n} exited with {procs[n].returncode}; respawning it "
                          f"(restart {restarts[n]})", file=sys.stderr, flush=True)
                    start(n, "a")
            if time.monotonic() - t0 > cfg.timeout_s:
                print(f"udv launch: timeout after {cfg.timeout_s} s; stopping", file=sys.stderr)
                break
            time.sleep(0.05)
        time.sleep(0.3)  # let the last messages reach the recorder
    except KeyboardInterrupt:
        # Onboard only with no duration: Ctrl-C / SIGTERM is how the run ends.
        ok = not cfg.sim and cfg.duration_s == 0
        interrupted = True
        print("udv launch: interrupted; stopping the nodes", file=sys.stderr)
    finally:
        # The recorder first: once the sim bridge has stopped nothing new is
        # published, and the recorder drains its queues while every publisher
        # is still alive (a publisher that exits takes its unsent samples along).
        order = []
        for n in ("udv_sim_bridge", "udv_recorder", "udv_foxglove", "udv_driver", "udv_steering_ctrl",
                  "udv_walking_ctrl", "udv_supervisor"):
            pname = process_of(groups, n)
            if pname in procs and pname not in order:
                order.append(pname)
        _stop(procs, order)
        # A child that had to be killed (or crashed) left its Fast DDS segment in /dev/shm.
        if (cleaned := dds_shm.after_run()) is not None:
            print(cleaned, file=sys.stderr)
        for log in logs:
            log.close()
        if restore is not None:
            signal.signal(signal.SIGTERM, restore)
    codes = {n: p.returncode for n, p in procs.items()}
    ok = ok and all(c == 0 for n, c in codes.items() if n not in OBSERVERS)
    return LaunchResult(cfg.record, codes, time.monotonic() - t0, log_dir, ok, restarts, interrupted)


def _terminate(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def _wait_for_line(path: Path, needle: str, proc: subprocess.Popen, timeout: float) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise RuntimeError(f"{path.stem} exited at start:\n{path.read_text()}")
        if path.exists() and needle in path.read_text():
            return
        time.sleep(0.05)
    raise RuntimeError(f"{path.stem} did not start within {timeout} s")


# -- command line (registered in cli.py) -------------------------------------------------

def add_dds_args(p: argparse.ArgumentParser) -> None:
    """Options shared by ``udv launch`` and ``udv sim-bridge``: domain and discovery."""
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID of every node (default: the environment's, else 0)")
    p.add_argument("--discovery", choices=DISCOVERY, default="localhost",
                   help="DDS discovery range: localhost (default; nothing leaves this machine) or subnet "
                        "(multicast on every attached network)")
    p.add_argument("--peers", default="",
                   help="comma-separated hosts (IP or name) to discover by unicast, e.g. the other computer "
                        "of the split (ROS_STATIC_PEERS); works with --discovery localhost")
    p.add_argument("--transport", choices=TRANSPORTS, default=None,
                   help="between this machine's processes: shm (Fast DDS's shared memory; UDP to other hosts) "
                        "or udp (UDP alone; on the loopback with --discovery localhost and no --peers). "
                        "Default: udp with --respawn (shared memory can lose a respawned process's traffic for "
                        "good), else shm")


def apply_dds_args(a: argparse.Namespace, cfg: LaunchConfig) -> None:
    """Set ``cfg``'s domain, discovery, peers and transport from :func:`add_dds_args`'s options."""
    cfg.domain_id = a.domain_id
    cfg.discovery = a.discovery
    cfg.peers = tuple(x.strip() for x in a.peers.split(",") if x.strip())
    cfg.transport = a.transport


def add_split_args(la: argparse.ArgumentParser) -> None:
    """``udv launch``'s options for the split and for respawning."""
    la.add_argument("--no-sim", action="store_true",
                    help="real time: start only the onboard nodes (supervisor, controllers, recorder); a lower "
                         "computer or `udv sim-bridge --realtime` supplies the sensors; --duration is wall time, "
                         "0 = until Ctrl-C")
    la.add_argument("--respawn", action="store_true",
                    help="restart a node that exits early (not the recorder nor the sim bridge)")
    la.add_argument("--compose", action="store_true",
                    help="run each side's nodes in one process (udv_compose): the onboard nodes together, the "
                         "driver and the sim bridge together; fewer processes, faster on few cores")
    la.add_argument("--single-process", action="store_true",
                    help="run every node but the recorder and the live view in one process (udv_compose): no "
                         "message crosses a process boundary; the fastest lockstep simulation, not the "
                         "two-computer split")
    add_driver_rate_arg(la)
    add_dds_args(la)


def add_driver_rate_arg(parser: argparse.ArgumentParser) -> None:
    """The ``--driver-rate`` option (:data:`DRIVER_RATE_HZ`)."""
    parser.add_argument("--driver-rate", type=float, default=DRIVER_RATE_HZ,
                        help=f"real time: the scenario driver's command rate [Hz], at most the control rate "
                             f"(default {DRIVER_RATE_HZ:g}, an operator's link); lockstep answers every step")


def cmd_sim_bridge(a: argparse.Namespace) -> int:
    """``udv sim-bridge --realtime``: the lower computer alone (sim bridge and scenario driver)."""
    from udv_sim_bridge.scenarios import SCENARIOS

    if not a.realtime:
        print("udv sim-bridge: alone, the sim bridge runs in real time only (add --realtime); "
              "lockstep needs the whole graph: udv launch", file=sys.stderr)
        return 2
    if a.scenario not in SCENARIOS:
        print(f"udv sim-bridge: unknown scenario {a.scenario!r}; choose one of {', '.join(SCENARIOS)}",
              file=sys.stderr)
        return 2
    if a.params and not Path(a.params).is_file():
        print(f"udv sim-bridge: parameter file {a.params} does not exist", file=sys.stderr)
        return 2
    cfg = LaunchConfig(a.scenario, Path(a.params) if a.params else None, a.seed, True, None, a.rate, a.duration,
                       onboard=False, driver_rate_hz=a.driver_rate)
    apply_dds_args(a, cfg)
    try:
        notes = check(cfg)
    except LaunchError as exc:
        print(f"udv sim-bridge: {exc}", file=sys.stderr)
        return 2
    for note in notes:
        print(f"udv sim-bridge: {note}", file=sys.stderr)
    print(f"udv sim-bridge {a.scenario}: the lower computer in real time, {a.rate:g} Hz, discovery "
          f"{cfg.discovery}" + (f", peers {', '.join(cfg.peers)}" if cfg.peers else ""), flush=True)
    res = launch(cfg)
    print(f"sim bridge {'finished' if res.ok else 'FAILED'} in {res.wall_s:.1f} s wall (logs: {res.log_dir})")
    if not res.ok:
        print("\n".join(failure_lines(res)))
    return 0 if res.ok else 1


def add_sim_bridge_parser(sub: "argparse._SubParsersAction") -> None:
    """Register ``udv sim-bridge`` on the CLI's subparsers."""
    sb = sub.add_parser("sim-bridge", help="the lower computer alone: sim bridge and driver, real time")
    sb.add_argument("--realtime", action="store_true", help="required: the sim bridge alone steps on the wall clock")
    sb.add_argument("--scenario", default="mission")
    sb.add_argument("--params", help="ROS 2 parameter YAML passed to both nodes")
    sb.add_argument("--seed", type=int, default=0)
    sb.add_argument("--rate", type=float, default=REALTIME_RATE_HZ,
                    help=f"step rate [Hz] (default {REALTIME_RATE_HZ:g}; the onboard side must use the same)")
    sb.add_argument("--duration", type=float, default=0.0, help="run length [s]; 0 = the scenario's")
    add_driver_rate_arg(sb)
    add_dds_args(sb)
    sb.set_defaults(func=cmd_sim_bridge)
