"""udv_sim_bridge: the simulated plant standing in for the lower computer.

A thin adapter around a :class:`udv_sim_bridge.plant.PlantBackend`. Per step
it publishes ``/clock`` (lockstep only) and the sensor topics, all stamped
with the step's time, and takes the slider voltage command
(``/udv/slider/voltage_cmd``) and the driver's command (``/udv/cmd_drive``).

Two clocks:

* **lockstep** (default): the bridge owns the clock and advances a step only
  when both commands for that step have arrived, so a run is deterministic
  whatever the machine's load. It starts once the graph is matched (every
  sensor topic has ``expect_subscribers`` readers and both command topics a
  writer), and stops after the scenario's duration.
* **real time** (``realtime:=true``): a wall-clock timer steps the plant at
  the control rate with the latest commands; a command older than
  ``command_timeout_s`` is replaced by a hold (0 V), as a lower computer does.

Every command is validated (length, finiteness, limits); a bad one is
counted on ``/diagnostics`` and replaced by a hold for that step. The
lower computer obeys one writer only on each command topic, the node
``command_writer`` (``/udv_supervisor``) on ``/udv/slider/voltage_cmd`` and
``drive_writer`` (``/udv_driver``) on ``/udv/cmd_drive``: while a topic has
more than one publisher (a rogue or a second arbiter), or its one publisher
is another node or one whose node the ROS graph does not name yet
(:func:`udv_msgs_py.writers.command_writer_fault`, :class:`CommandWriters`),
every command on it is replaced by a hold (0 V; the last trusted speed and
wheel angle with the stability switch off) and ``/diagnostics`` says ERROR
with the writers' node names and GIDs (a writer whose node is not named yet,
as a new endpoint is for a moment, is held at once but logged only after
``UNNAMED_LOG_AFTER_S``). The writers are looked at every
``writer_check_s`` and at once when a command reader matches a new one,
before its first command is taken. A lockstep run starts only once both
writers are the ones it obeys. In lockstep the first
command after a step is published is that step's; more before the next
step (a flood) are counted and dropped, and once the writers are obeyed
again, commands are dropped for ``2 * writer_check_s`` (the step in flight
is held) so that each command pairs with its own step again. The
plant's rail guard keeps both sliders inside the soft limits whatever is
commanded.

The ``faults`` parameter injects sensor faults on a schedule
(:mod:`udv_sim_bridge.faults`: silence, NaN, out of range, wrong length,
stamps backwards or in the future), for the fault tests and ``udv soak``.

The backend is a :class:`udv_sim_bridge.deformable.DeformablePlant`: the
vehicular plant, and for a scenario with a walk schedule (``walk``) the
humanoid plant and the lower computer's gait sequencer. Every step also
carries the humanoid state's sensors: the leg encoders, the soles' load
cells and the gait clock (``udv_msgs_py.topics.GAIT_CLOCK_CONVENTION``).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from rclpy.node import Node

from udv_model.params import DEFAULT_SLIDER, DEFAULT_VEHICLE
from udv_model.signals import HOLD, DriveCommand, SliderCommand
from udv_msgs_py import convert, shared_readers
from udv_msgs_py.convert import BadMessage
from udv_msgs_py.frames import command_decoder
from udv_msgs_py.node_tools import Diagnostics, Failed, PublisherWatch, declare_and_load, finish, exit_process, run_node
from udv_msgs_py.patched_bytes import OdometryBytes, PointBytes
from udv_msgs_py.timing import RealTimeFactor
from udv_msgs_py.topics import topic
from udv_msgs_py.writers import command_writer_fault, full_name, unnamed_writer
from udv_model.config import ParameterError
from udv_sim_bridge import faults as faultlib
from udv_sim_bridge.deformable import DeformablePlant
from udv_sim_bridge.scenarios import by_name
from udv_sim_bridge.node_params import SimBridgeParams
from udv_sim_bridge.step_messages import StepBytes, StepMessages

SENSOR_KEYS = ("imu", "wheels", "steering", "slider", "drive_status")
HUMANOID_KEYS = ("legs", "load_cells", "gait_clock")
STEP_KEYS = SENSOR_KEYS + HUMANOID_KEYS
#: Real time: below this share of the wall clock's speed (over one diagnostics second) the
#: bridge reports WARN and logs a warning (every 10 s at most): its timer cannot keep the rate.
RTF_WARN = 0.9
#: A command writer whose node the ROS graph has not named for this long [s, steady clock] is
#: logged (it is held from the start): a new endpoint's node comes a moment after it (at most
#: 1.2 ms measured), so every supervisor start and respawn would log an error otherwise.
UNNAMED_LOG_AFTER_S = 1.0
#: While a command topic's writer has no node name yet, a command on it looks at the writers
#: again (at most this often [s, steady clock]), so that a new writer's commands are held only
#: until the graph names it (about a millisecond), not until the next periodic look.
RELOOK_UNNAMED_S = 0.02
#: Stopped by a signal in real time (:meth:`SimBridgeNode.close`): how long the last step's
#: acknowledgements are waited for [s]. About 0.1 s with the launcher's writer heartbeat
#: (``_drain``); a stop is not held longer by a reader that is gone.
STOP_DRAIN_S = 1.0


class CommandWriters:
    """Whom the lower computer obeys on one command topic: the verdict of the last look at its
    writers (:func:`udv_msgs_py.writers.command_writer_fault` for the node ``expected``) and the
    log lines of its changes. The list is taken again only when it may have changed
    (:class:`udv_msgs_py.node_tools.PublisherWatch`, counting the writers ``sub`` matched)."""

    def __init__(self, node: Node, topic_name: str, expected: str, sub) -> None:
        self.node, self.topic_name, self.expected, self.sub = node, topic_name, expected, sub
        self.watch = PublisherWatch(node, topic_name, count=sub.get_publisher_count)
        #: The writers' node names, whether they are obeyed, and why not (None: they are).
        self.names: list[str] = []
        self.ok = True
        self.fault: str | None = None
        #: Since when (steady clock) the reason is a writer not named yet; whether it was logged;
        #: when it looked last.
        self.unnamed_since: float | None = None
        self.logged = False
        self.looked_at = -math.inf

    def relook_due(self, now: float) -> bool:
        """Whether a command should look again before it is judged (:data:`RELOOK_UNNAMED_S`): while
        its writer has been nameless for less than :data:`UNNAMED_LOG_AFTER_S`. A writer nameless
        for longer is no new endpoint but one the graph never names (a plain DDS application):
        the periodic look is enough, instead of about 50 graph queries a second while it writes."""
        return (not self.ok and self.unnamed_since is not None and now - self.unnamed_since < UNNAMED_LOG_AFTER_S
                and now - self.looked_at >= RELOOK_UNNAMED_S)

    def look(self, now: float) -> bool:
        """Look at the writers at steady time ``now``; True when they are obeyed again."""
        self.looked_at = now
        infos, matched = self.watch.get(now), self.sub.get_publisher_count()
        why = command_writer_fault(infos, self.expected, matched)
        names = sorted(full_name(i) for i in infos)
        if why is None or len(infos) > 1 or not unnamed_writer(infos, matched):
            self.unnamed_since = None
        elif self.unnamed_since is None:
            self.unnamed_since = now
        regained = why is None and not self.ok
        if regained and self.logged:
            self.node.get_logger().info(f"{self.topic_name} is obeyed again: writers {names}")
        if why is None:
            self.logged = False
        elif not self.logged and (self.unnamed_since is None or now - self.unnamed_since >= UNNAMED_LOG_AFTER_S):
            self.node.get_logger().error(f"{self.topic_name} not obeyed: {why}: holding")
            self.logged = True
        self.names, self.ok, self.fault = names, why is None, why
        return regained


class SimBridgeNode(Node):
    """The sim bridge node ``udv_sim_bridge``: a plant backend behind the topic contract (module
    docstring)."""

    def __init__(self) -> None:
        super().__init__("udv_sim_bridge")
        self.p: SimBridgeParams = declare_and_load(self, SimBridgeParams)
        if not self.p.realtime and self.get_parameter("use_sim_time").value:
            # Its timers (start, resend, diagnostics) would wait for a /clock that only it publishes.
            raise ParameterError("parameter 'use_sim_time': true, but in lockstep the sim bridge makes the "
                                 "simulated time (/clock) and runs on the wall clock; set it false (in real time "
                                 "it may follow an outside /clock)")
        try:
            self.faults = faultlib.parse(self.p.faults)
        except faultlib.FaultSpecError as exc:
            raise ParameterError(f"parameter 'faults': {exc}") from exc
        for name in ("command_writer", "drive_writer"):
            value = getattr(self.p, name)
            if value and (not value.startswith("/") or value.endswith("/") or " " in value):
                # The graph names a node /NAMESPACE/NAME: any other value would hold for ever.
                raise ParameterError(f"parameter '{name}': {value!r} is no node's full name (e.g. /udv_supervisor, "
                                     "/robot1/udv_supervisor; empty: any single writer)")
        self.injected: dict[str, int] = {}
        self.extra_commands = 0
        self.untrusted_commands = 0
        self.untrusted_drive_commands = 0
        self.quiet_until = 0.0
        self.stall_holds = 0
        self.step_first_wall = time.monotonic()
        self.quiet_dropped = 0
        self.scenario = by_name(self.p.scenario, DEFAULT_VEHICLE.L)
        self.duration = self.p.duration_s or self.scenario.duration
        self.plant = DeformablePlant(self.p.plant, self.scenario.walk, self.p.walk, self.scenario.initial_speed)
        self.n_steps = int(round(self.duration / self.plant.dt))
        # In lockstep the bridge's own clock is the wall clock; its diagnostics
        # carry the simulation time like every other message of the run.
        self.diag = Diagnostics(self, "udv_sim_bridge", "lower_computer_sim",
                                None if self.p.realtime else (lambda: self.plant.time_ns))
        self.pubs = {k: shared_readers.publisher(self, topic(k)) for k in STEP_KEYS + ("ground_truth", "sim_zmp")}
        self.clock_pub = shared_readers.publisher(self, topic("clock"))
        tv, td = topic("voltage_cmd"), topic("cmd_drive")
        # Raw, read with udv_msgs_py.cdr: the voltage command starts each lockstep step.
        self._decode = {"voltage_cmd": command_decoder(tv), "cmd_drive": command_decoder(td)}
        # A writer matched: looked at before its first command is taken (_on_writer_matched).
        self.voltage_sub = shared_readers.subscribe(self, tv, self._on_voltage,
                                                    on_matched=lambda i: self._on_writer_matched("voltage_cmd", i))
        drive_sub = shared_readers.subscribe(self, td, self._on_drive,
                                             on_matched=lambda i: self._on_writer_matched("cmd_drive", i))
        self.recorder_ready = False
        self.observers = {n.strip() for n in self.p.observer_nodes.split(",") if n.strip()}
        self.matched_since: float | None = None
        tr = topic("recorder_ready")
        self.create_subscription(tr.msg_class, tr.name, self._on_recorder_ready, tr.qos_profile)
        # Back-pressure (lockstep with the recorder): the newest step the recorder has written.
        tp = topic("recorder_progress")
        self.progress_sub = self.create_subscription(tp.msg_class, tp.name, self._on_recorder_progress,
                                                     tp.qos_profile)
        self.recorder_progress_ns = 0
        #: Steady time since when the next step waits for the recorder (None: it does not).
        self.recorder_wait_since: float | None = None
        self.recorder_waits = 0
        self.recorder_waited_s = 0.0
        self.recorder_wait_warned = False
        #: A wait lasted recorder_wait_s: the run goes on without waiting for the recorder.
        self.recorder_given_up = False
        self.voltage: SliderCommand | None = None
        self.drive: DriveCommand | None = None
        self.last_drive = DriveCommand()
        self.last_voltage_wall = 0.0
        self.started = False
        self.wall_start = time.monotonic()
        self.rtf = RealTimeFactor()
        #: The run is over (:meth:`_finish`): the spin ends once the current callbacks return.
        self.finished = False
        self.step_wall = time.monotonic()
        self.steps_done = 0
        self.resends = 0
        self.resends_this_step = 0
        self.last_step_msgs: list = []
        self.step_msgs = StepMessages()  # one message per topic, refilled each step (with faults)
        self.step_bytes = StepBytes()  # the same serialized, patched each step (without)
        self.zmp_bytes = PointBytes()  # the humanoid plant's true ZMP, patched each step
        self.odometry_bytes = OdometryBytes()  # the ground truth, patched each time it goes out
        # steps_done when the scenario's last sensor step goes out: lockstep publishes steps 0 ..
        # n - 1 and real time steps 1 .. n (each after stepping the plant). Its drive status says
        # stopping (DriveStatus.stopping).
        self.last_step = self.n_steps if self.p.realtime else self.n_steps - 1
        if self.p.realtime:
            # The step's stamp: ROS time, which without /clock is the system clock. rclpy's
            # Clock.now took 20 µs a tick at 1 kHz (median, timed in the one-process graph).
            use_sim = bool(self.get_parameter("use_sim_time").value)
            self._stamp_ns = (lambda: self.get_clock().now().nanoseconds) if use_sim else time.time_ns
            self.timer = self.create_timer(self.plant.dt, self._realtime_tick)
            self.started = True
        else:
            self.start_timer = self.create_timer(0.05, self._try_start)
            self.resend_timer = self.create_timer(min(0.1, self.p.resend_after_s), self._check_stall)
        self.diag_timer = self.create_timer(1.0, self._diag_tick)
        # The lower computer's own loop: its period (commands carry no stamp to time them by).
        self.timing = self.diag.timing(self.plant.dt, self.p.realtime, latency=False)
        from rclpy.clock import Clock, ClockType

        self._voltage_writers = CommandWriters(self, tv.name, self.p.command_writer, self.voltage_sub)
        self._drive_writers = CommandWriters(self, td.name, self.p.drive_writer, drive_sub)
        self.cmd_writers = {"voltage_cmd": self._voltage_writers, "cmd_drive": self._drive_writers}
        self.writer_timer = self.create_timer(self.p.writer_check_s, self._check_writers,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))

    # -- messages in -----------------------------------------------------
    def _on_writer_matched(self, key: str, info) -> None:
        """A command reader matched or lost a writer: listed again at the next look, and at
        once for a new one. A new writer's data come after its match (DDS matches before it
        delivers), so its first command is judged. A writer gone is left to the periodic look:
        commands taken after its unmatch event may still be from before it (the reader's
        history is the topic's), and are held as untrusted, not dropped as pairing a step
        again (the quiet time that follows a return to one writer)."""
        self.cmd_writers[key].watch.changed()
        if info.current_count_change > 0:
            self._check_writers(key)

    def _check_writers(self, only: str | None = None) -> None:
        """The one expected writer on each command topic (``only``: on that one), or every command
        on it is a hold (:class:`CommandWriters`)."""
        now = time.monotonic()
        for key, w in self.cmd_writers.items():
            if only is None or key == only:
                regained = w.look(now)
                if key == "voltage_cmd" and regained and not self.p.realtime and self.started:
                    # Commands still in flight may answer earlier steps: drop them for a moment.
                    self.quiet_until, self.quiet_dropped, self.voltage = now + 2 * self.p.writer_check_s, 0, None
        if self.quiet_until and now >= self.quiet_until:
            self.quiet_until = 0.0
            if self.quiet_dropped and self.voltage is None:
                # The step's own answer was dropped in the quiet time: hold it, so that the next
                # step's answer is the next command (lockstep pairing restored). If that answer came
                # before the writer change it was discarded with it, and the step waits for
                # voltage_hold_after_s (commands carry no step stamp to tell the cases apart).
                self.voltage = HOLD
                self._maybe_advance()

    def _obeyed_now(self, key: str) -> bool:
        """A command on a topic whose writers were not obeyed at the last look: looked at again
        while its writer is nameless (:meth:`CommandWriters.relook_due`); obeyed now?"""
        w = self.cmd_writers[key]
        if w.relook_due(time.monotonic()):
            self._check_writers(key)
        return w.ok

    def _on_voltage(self, data: bytes) -> None:
        try:
            cmd = convert.slider_cmd_from_msg(self._decode["voltage_cmd"](data), DEFAULT_SLIDER.x.u_max)
        except BadMessage as exc:
            self.diag.reject("voltage_cmd", str(exc))
            cmd = HOLD
        if not self._voltage_writers.ok and not self._obeyed_now("voltage_cmd"):  # obeyed: one check
            self.untrusted_commands += 1
            cmd = HOLD
        if not self.p.realtime and self.quiet_until:
            self.quiet_dropped += 1
            return
        if not self.p.realtime and self.voltage is not None:
            self.extra_commands += 1  # a second command for this step: a flood, dropped
            return
        self.voltage = cmd
        self.last_voltage_wall = time.monotonic()
        self._maybe_advance()

    def _on_drive(self, data: bytes) -> None:
        cmd: DriveCommand | None = None  # None: a hold
        try:
            cmd = convert.drive_cmd_from_msg(self._decode["cmd_drive"](data), self.p.plant.max_speed,
                                             self.p.plant.max_front_wheel_angle)
        except BadMessage as exc:
            self.diag.reject("cmd_drive", str(exc))
        if not self._drive_writers.ok and not self._obeyed_now("cmd_drive"):
            self.untrusted_drive_commands += 1
            cmd = None
        if cmd is None:  # the last trusted speed and wheel angle, the stability switch off
            cmd = DriveCommand(self.last_drive.speed, self.last_drive.front_wheel_angle, False)
        self.drive = cmd
        self.last_drive = cmd
        self._maybe_advance()

    def _on_recorder_ready(self, msg) -> None:
        self.recorder_ready = bool(msg.data)

    def _on_recorder_progress(self, msg) -> None:
        try:
            ns = convert.time_to_ns(msg.clock)
        except Exception as exc:  # noqa: BLE001 - a bad message is counted, never raised
            self.diag.reject("recorder_progress", f"unreadable time: {exc}")
            return
        self.recorder_progress_ns = max(self.recorder_progress_ns, ns)
        if self.recorder_wait_since is not None:
            self._next_step()

    # -- back-pressure ------------------------------------------------------
    def _recorder_behind(self) -> bool:
        """Whether the next step must wait for the recorder: a recorded lockstep run whose
        recorder has written no step within ``recorder_lag_steps`` of it. A recorder that is
        gone (no progress publisher matched) is not waited for."""
        if not self.p.wait_for_recorder or self.recorder_given_up:
            return False
        lag = self.plant.time_ns - self.recorder_progress_ns
        if lag <= self.p.recorder_lag_steps * self.plant.step_ns:
            return False
        return self.progress_sub.get_publisher_count() > 0

    def _next_step(self) -> None:
        """Publish the next lockstep step, or wait for the recorder (:meth:`_recorder_behind`);
        its progress, or the stall timer, calls this again."""
        behind = self._recorder_behind()
        if not behind and self.recorder_wait_since is None:  # the usual step: nothing to time
            self._publish_step()
            return
        now = time.monotonic()
        if behind:
            if self.recorder_wait_since is None:
                self.recorder_wait_since = now
                self.recorder_waits += 1
            waited = now - self.recorder_wait_since
            if waited > self.p.stall_warning_s and not self.recorder_wait_warned:
                self.recorder_wait_warned = True
                self.get_logger().warning(
                    f"step {self.steps_done}: waiting {waited:.1f} s for the recorder (its newest step written: "
                    f"t={self.recorder_progress_ns * 1e-9:.3f} s)")
            if waited < self.p.recorder_wait_s:
                return
            self.recorder_given_up = True
            msg = (f"the recorder wrote nothing for {waited:.1f} s (recorder_wait_s {self.p.recorder_wait_s:g} s): "
                   f"going on without waiting for it; the bag may miss messages (the recorder counts them)")
            self.get_logger().error(msg)
            self.diag.publish(DiagnosticStatus.WARN, msg)
            self.recorder_wait_warned = False  # it did not catch up: no "caught up" line
        if self.recorder_wait_since is not None:
            waited = now - self.recorder_wait_since
            self.recorder_waited_s += waited
            if self.recorder_wait_warned:
                self.get_logger().info(f"step {self.steps_done}: the recorder caught up after {waited:.1f} s")
            self.recorder_wait_since = None
            self.recorder_wait_warned = False
        self._publish_step()

    # -- lockstep --------------------------------------------------------
    def _unmatched(self) -> list[str]:
        """What the lockstep start still waits for; empty once the graph is matched."""
        out = []
        if self.p.wait_for_recorder and not self.recorder_ready:
            out.append(f"{topic('recorder_ready').name} (the recorder is not ready)")

        def need(pub, n: int) -> None:
            if n <= 0:
                return
            # The observers' readers the graph lists come on top of the count.
            want = n + sum(1 for i in self.get_subscriptions_info_by_topic(pub.topic_name)
                           if i.node_name in self.observers)
            have = pub.get_subscription_count()
            if have < want:
                out.append(f"{pub.topic_name} ({have} of {want} readers)")

        need(self.clock_pub, self.p.expect_clock_subscribers)
        for k in SENSOR_KEYS:
            need(self.pubs[k], self.p.expect_subscribers)
        for k in HUMANOID_KEYS:
            need(self.pubs[k], self.p.expect_humanoid_subscribers)
        if self.p.wait_for_recorder:  # the ground truth's one reader is the recorder (step 0's too)
            need(self.pubs["ground_truth"], 1)
        for key in ("voltage_cmd", "cmd_drive"):
            if self.count_publishers(topic(key).name) == 0:
                out.append(f"{topic(key).name} (no writer)")
        self._check_writers()  # the verdicts the first step's commands meet
        for w in self.cmd_writers.values():
            if w.fault is not None:
                out.append(f"{w.topic_name} (not obeyed: {w.fault})")
        return out

    def _try_start(self) -> None:
        if self.started:
            return
        missing = self._unmatched()
        now = time.monotonic()
        if missing:
            self.matched_since = None
        elif self.matched_since is None:
            self.matched_since = now
        if not missing and now - self.matched_since >= self.p.start_settle_s:
            self.started = True
            self.start_timer.cancel()
            self.get_logger().info(f"graph matched: lockstep run of '{self.p.scenario}', {self.n_steps} steps")
            self._publish_step()
        elif missing and now - self.wall_start > self.p.start_timeout_s:
            msg = (f"graph not matched within start_timeout_s ({self.p.start_timeout_s:g} s) on ROS_DOMAIN_ID "
                   f"{self.context.get_domain_id()}: waiting for " + "; ".join(missing))
            self.get_logger().error(msg + "; giving up")
            raise Failed(msg)

    def _maybe_advance(self) -> None:
        if self.p.realtime or not self.started or self.finished or self.voltage is None or self.drive is None:
            return
        self.plant.step(self.voltage, self.drive)
        self.voltage = None
        self.drive = None
        self.steps_done += 1
        if self.steps_done >= self.n_steps:
            self._finish()
            return
        self._next_step()

    def _publish_step(self) -> None:
        ns = self.plant.time_ns
        self.last_step_msgs = []
        if not self.p.realtime:
            self.last_step_msgs.append((self.clock_pub, self.step_bytes.clock_at(ns)))
        self._publish_sensors(ns)
        self.step_wall = self.step_first_wall = time.monotonic()
        self.resends_this_step = 0

    def _publish_sensors(self, ns: int) -> None:
        f, h = self.plant.observe()
        drive = f.drive
        if self.steps_done == self.last_step:  # no step follows: the silence after it is planned
            drive = replace(drive, stopping=True)
        step = (ns, f.imu, f.wheels, f.steering, f.slider, self.plant.applied, drive,
                h.leg_position, h.leg_velocity, h.load_cells, h.walking, h.plan_time_ns)
        # A fault alters messages; a step without an active one goes out as patched bytes
        # (StepBytes), the same content.
        faulty = any(f.active(ns * 1e-9) for f in self.faults)
        built = self.step_msgs.fill(*step) if faulty else self.step_bytes.fill(*step)
        msgs = [(self.pubs[k], m) for k, m in zip(STEP_KEYS, built)]
        if faulty:
            keyed = [(k, m) for k, (_p, m) in zip(STEP_KEYS, msgs)]
            keyed = faultlib.apply(self.faults, ns * 1e-9, ns, keyed, self.injected)
            msgs = [(self.pubs[k], m) for k, m in keyed]
        n_step = len(msgs)
        if self.steps_done % self.p.ground_truth_decimation == 0:
            msgs.append((self.pubs["ground_truth"], self._odometry(ns)))
        if h.walk_frame is not None:
            msgs.append((self.pubs["sim_zmp"], self.zmp_bytes(ns, h.walk_frame.zmp_true)))
        if not self.p.realtime:
            self.last_step_msgs.extend(msgs[:n_step])
            msgs = self.last_step_msgs + msgs[n_step:]
        for pub, msg in msgs:
            pub.publish(msg)

    def _resend(self) -> None:
        """A step nobody answered: publish the very same messages again.

        Every subscriber groups by stamp and ignores a step it has already
        handled, and the driver answers each clock time once, so a resend
        only reaches the nodes that missed the step (a discovery race at
        start-up). It is counted on /diagnostics.
        """
        self.resends += 1
        self.resends_this_step += 1
        self.get_logger().warning(f"step {self.steps_done} unanswered for {self.p.resend_after_s} s: re-publishing it")
        for pub, msg in self.last_step_msgs:
            pub.publish(msg)
        self.step_wall = time.monotonic()

    def _odometry(self, ns: int) -> bytes:
        return self.odometry_bytes(ns, self.plant.truth().state)

    def _check_stall(self) -> None:
        if not (self.started and self.last_step_msgs) or self.finished:
            return
        if self.recorder_wait_since is not None:  # no step is out: nothing to resend or hold
            self._next_step()
            return
        now = time.monotonic()
        if self.voltage is None and now - self.step_first_wall > self.p.voltage_hold_after_s:
            self.stall_holds += 1
            self.diag.values["stall_holds"] = str(self.stall_holds)
            self.get_logger().warning(f"step {self.steps_done}: no slider command for "
                                      f"{self.p.voltage_hold_after_s:g} s: holding it (0 V) and going on")
            self.diag.publish(DiagnosticStatus.WARN, f"step {self.steps_done} held: its slider command never came")
            self.voltage = HOLD
            self.step_first_wall = now
            self._maybe_advance()
        elif now - self.step_wall > self.p.resend_after_s:
            self._resend()

    # -- real time ---------------------------------------------------------
    def _realtime_tick(self) -> None:
        if self.finished:
            return
        self._realtime_step()
        if self.steps_done >= self.n_steps:
            self._finish()

    def _realtime_step(self) -> None:
        """One real-time step: the plant stepped with the newest command, the sensors out."""
        now = time.monotonic()
        self.timing.step()
        cmd = self.voltage if (self.voltage is not None and now - self.last_voltage_wall
                               <= self.p.command_timeout_s) else HOLD
        if self.steps_done > 0 and cmd is HOLD and self.voltage is not None:
            self.diag.values["stale_commands"] = str(int(self.diag.values.get("stale_commands", "0")) + 1)
        self.plant.step(cmd, self.last_drive)
        self.steps_done += 1
        self._publish_sensors(self._stamp_ns())

    def close(self) -> None:
        """Stopped by a signal before the scenario's end (real time: the operator's Ctrl-C, or
        the launcher stopping an interrupted run): one more step, whose drive status says
        ``stopping``, and the readers' acknowledgements, so that the onboard side sees the
        orderly stop it is (:class:`udv_model.signals.DriveStatus`) and not a fault. Called by
        ``run_nodes`` before the node is destroyed. In lockstep the graph's time stops with the
        bridge, and no silence is judged."""
        if not self.p.realtime or not self.started or self.finished:
            return
        self.last_step = self.steps_done + 1
        try:
            self._realtime_step()
        except Exception as exc:  # the stop goes on unannounced: the onboard side sees a silence
            self.get_logger().warning(f"stopped after {self.steps_done} steps without announcing it: "
                                      f"the last step failed: {exc!r}")
            return
        self.get_logger().info(f"stopped after {self.steps_done} steps ({self.steps_done * self.plant.dt:.2f} s "
                               f"of the scenario's {self.duration:.2f} s); the last one said so")
        self._drain(STOP_DRAIN_S)

    # -- health ------------------------------------------------------------
    def _diag_tick(self) -> None:
        level, msg = DiagnosticStatus.OK, "running"
        if not self.started:
            level, msg = DiagnosticStatus.WARN, "waiting for the graph to match"
        elif not self.p.realtime and self.resends_this_step * self.p.resend_after_s > self.p.stall_warning_s:
            missing = [n for n, v in (("voltage_cmd", self.voltage), ("cmd_drive", self.drive)) if v is None]
            level, msg = DiagnosticStatus.ERROR, f"lockstep stalled at step {self.steps_done}: waiting for {missing}"
            self.get_logger().warning(msg)
        rtf = self.rtf.update(self.plant.time_ns * 1e-9, time.monotonic())
        if rtf is not None:
            self.diag.values["real_time_factor"] = f"{rtf:.3f}"
            if self.p.realtime and self.started and rtf < RTF_WARN and level == DiagnosticStatus.OK:
                level, msg = DiagnosticStatus.WARN, (f"real time: the loop ran at {rtf:.0%} of the wall clock's "
                                                     f"speed (it skips the periods it is late for)")
                self.get_logger().warning(f"{msg}; {1.0 / self.plant.dt:g} Hz is more than this machine keeps "
                                          f"up with", throttle_duration_sec=10.0)
        self.diag.values.update({"step": str(self.steps_done), "sim_time_s": f"{self.plant.time_ns * 1e-9:.3f}",
                                 "resent_steps": str(self.resends),
                                 "recorder_waits": str(self.recorder_waits),
                                 "recorder_waited_s": f"{self.recorder_waited_s:.3f}",
                                 "mode": "realtime" if self.p.realtime else "lockstep",
                                 "phase": self.plant.phase()})
        for k, v in self.plant.interventions.items():
            self.diag.values[f"lower_computer.{k}"] = str(v)
        for k, v in self.injected.items():
            self.diag.values[f"injected.{k}"] = str(v)
        self.diag.values.update({"voltage_cmd_writers": ",".join(self._voltage_writers.names) or "-",
                                 "cmd_drive_writers": ",".join(self._drive_writers.names) or "-",
                                 "extra_commands": str(self.extra_commands),
                                 "untrusted_commands": str(self.untrusted_commands),
                                 "untrusted_drive_commands": str(self.untrusted_drive_commands)})
        faults = [f"{w.topic_name} not obeyed: {w.fault}" for w in self.cmd_writers.values() if w.fault is not None]
        if faults:
            held = "; ".join(what for what, w in (("sliders held", self._voltage_writers),
                                                  ("drive held, stability switch off", self._drive_writers))
                             if not w.ok)
            level, msg = DiagnosticStatus.ERROR, "; ".join(faults) + f": {held}"
        self.diag.publish(level, msg)

    def _finish(self) -> None:
        wall = time.monotonic() - self.wall_start
        self.diag.values.update({"step": str(self.steps_done), "finished": "true"})
        self.diag.publish(DiagnosticStatus.OK, "finished")
        rtf = f"; real-time factor {self.duration / wall:.2f}" if self.p.realtime and wall > 0 else ""
        self.get_logger().info(f"finished {self.steps_done} steps ({self.duration:.2f} s sim) in {wall:.2f} s wall{rtf}")
        self._drain(self.p.drain_timeout_s)
        self.finished = True
        finish()

    def _drain(self, timeout_s: float) -> None:
        """Before exiting, wait until every reliable reader (the recorder
        above all) has acknowledged what this node published: a writer that
        exits takes its unsent samples with it, and a recorder lagging under
        load would otherwise miss the run's last steps.

        Measured with Fast DDS 2.14 (shared memory, 2 cores): a reader
        acknowledges when the writer's heartbeat asks, so with Fast DDS's 3 s
        heartbeat every run's end waited 2-3 s; ``udv launch`` sets 0.1 s
        (``udv_supervisor.launcher.WRITER_HEARTBEAT_S``) and the wait is about
        0.1 s. The recorder frozen for 2 s as the run ends
        (``test_recorder_crash.py``) acknowledged its backlog after 4.6 s idle
        and 7.3 s with one core kept busy (3 s heartbeat), past the earlier
        fixed 5 s. A reader killed with SIGKILL holds the wait until its
        participant's lease expires: 2 s under ``udv launch --respawn`` and in
        real time, 19-20 s with Fast DDS's default lease. Hence the limit
        (``drain_timeout_s``, 15 s): twice the frozen recorder's wait under
        load, below the default lease. The time it took is logged."""
        t0 = time.monotonic()
        deadline = t0 + timeout_s
        pending = [pub for pub in list(self.pubs.values()) + [self.clock_pub, self.diag.pub]
                   if pub is not None]
        late = []
        for pub in pending:
            left = deadline - time.monotonic()
            if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                late.append(pub.topic_name)
        took = time.monotonic() - t0
        if late:
            self.get_logger().warning(f"not every reader acknowledged the last messages within {timeout_s:g} s: "
                                      f"{', '.join(late)}")
        else:
            self.get_logger().info(f"every reader acknowledged the last messages after {took:.3f} s")


def main(args: list[str] | None = None) -> None:
    """The ``udv_sim_bridge`` process: the node spun until shutdown; exits with :func:`run_node`'s code."""
    exit_process(run_node(SimBridgeNode, args))


if __name__ == "__main__":
    main()
