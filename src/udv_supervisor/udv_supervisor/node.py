"""udv_supervisor: the hybrid automaton as a node, and the slider arbiter.

A thin adapter around :class:`udv_supervisor.core.SupervisorCore`. For every
sensor step it decides the mode (flags, guards), waits for the active
controller's command for that step, and publishes the one command the lower
computer obeys on ``/udv/slider/voltage_cmd``. On a transition it publishes
the mode (latched) and the transition, holds the sliders for that step, and
deactivates / activates the controllers' lifecycle nodes *before* releasing
the step, so the next step already runs with the new controller. That
ordering is what keeps the lockstep graph deterministic.

One command path for both controlled modes: the steering controller (Q1)
and the walking controller (Q2) each publish their request on their own
topic; only the request of the controller in charge of the step reaches
``/udv/slider/voltage_cmd`` (``SupervisorCore.arbitrate``). STthetadot, the
guard of Q4 -> Q2 and Q2 -> Q4, comes from the leg encoders
(``/udv/legs/joint_states``, part of every step when ``leg_encoders`` is
true; the launcher sets it).

Faults (issue 5):

* a sensor topic stale for longer than its ``sensor.timeout.<topic>``:
  the safe state of :class:`udv_supervisor.core.SafeHold` (0 V on both
  sliders, automaton paused, ``/diagnostics`` ERROR naming the topic), left
  by itself when the data is back; in real time a graph with no sensor step
  at all gets a hold on the steady clock too;
* the controller in charge has no publisher on its request topic any more
  (killed): its steps are released at once with 0 V, it counts as
  deactivated, and once it is back (respawned) it is activated again;
* a request topic with a publisher other than its controller (a rogue, a
  second instance): reported with node names and GIDs; while the topic of
  the controller in charge has one, its requests cannot be attributed and
  the sliders hold; a controller publishing while not in charge is a
  conflict (ignored, counted).
"""

from __future__ import annotations

import time
from collections import deque
from typing import Callable

from diagnostic_msgs.msg import DiagnosticStatus
from lifecycle_msgs.msg import Transition as LcTransition
from lifecycle_msgs.srv import ChangeState
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from udv_model.signals import HOLD, SensorFrame, SliderCommand
from udv_msgs_py import convert, shared_readers, writers
from udv_msgs_py.convert import BadMessage
from udv_msgs_py.frames import FrameAssembler, command_decoder
from udv_msgs_py.node_tools import (Diagnostics, Failed, PublisherWatch, declare_and_load,
                                   exit_process, hold_first_publish, run_node)
from udv_msgs_py.patched_bytes import SliderCmdBytes
from udv_msgs_py.topics import topic
from udv_supervisor.automaton import controller_for
from udv_supervisor.core import Decision, SafeHold, SupervisorCore
from udv_supervisor.node_params import SupervisorNodeParams

#: controller name -> (lifecycle node name, command topic key)
CONTROLLERS = {"steering": ("udv_steering_ctrl", "steering_cmd"),
               "walking": ("udv_walking_ctrl", "walking_cmd")}


class SupervisorNode(Node):
    """The supervisor node ``udv_supervisor``: the automaton and the slider arbiter (module
    docstring)."""

    def __init__(self) -> None:
        super().__init__("udv_supervisor")
        self.p: SupervisorNodeParams = declare_and_load(self, SupervisorNodeParams)
        self.core = SupervisorCore(self.p.core)
        self.diag = Diagnostics(self, "udv_supervisor")
        self.timing = self.diag.timing(1.0 / self.p.control_rate_hz, not self.get_parameter("use_sim_time").value)
        self.frames = FrameAssembler(self, self.diag, self._on_frame,
                                     ("legs",) if self.p.leg_encoders else (), self.p.sensor, raw=True)
        self.safe = SafeHold()
        #: The newest sensor step's stamp when its drive status announced the lower computer's
        #: stop (``DriveStatus.stopping``), else None: the silence after it is the planned end.
        #: (A step voids it, and its hold with it: SafeHold.update, so a planned hold always has it.)
        self.stop_announced_ns: int | None = None
        self.frames.on_late = self._on_late_part
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.last_frame_wall = time.monotonic()
        #: Per controller: its node publishes its request topic; unexpected writers there.
        self.alive = {name: False for name in CONTROLLERS}
        self.seen_alive = {name: False for name in CONTROLLERS}
        self.extra_writers: dict[str, list[str]] = {name: [] for name in CONTROLLERS}
        #: Per controller: every publisher GID of its node seen; those of replaced instances, with
        #: the steady time they were replaced; the replaced endpoints still listed.
        self.seen_gids: dict[str, frozenset[bytes]] = {name: frozenset() for name in CONTROLLERS}
        self.expiring: dict[str, dict[bytes, float]] = {name: {} for name in CONTROLLERS}
        #: Per controller: the endpoints listed with no node known, with the steady time first seen so.
        self.unknown_since: dict[str, dict[bytes, float]] = {name: {} for name in CONTROLLERS}
        self.lingering: dict[str, tuple[str, ...]] = {name: () for name in CONTROLLERS}
        #: Per controller: the last look's list, state and verdict (:meth:`_classify`).
        self.classified: dict[str, tuple] = {}
        self.resync: set[str] = set()
        self.lost: set[str] = set()
        self.lost_events = 0
        self.silent_steps = 0
        self.untrusted_steps = 0
        self.last_activation_try = 0.0
        self.cmd_pub = self._pub("voltage_cmd")
        self.cmd_bytes = SliderCmdBytes()  # the arbitrated command, published serialized
        self.mode_pub = self._pub("mode")
        self.tr_pub = self._pub("transitions")
        if self.sim_time:  # lockstep: the recorder gets the first step too (mode, transitions: latched)
            hold_first_publish(self, self.cmd_pub, readers=self.p.await_readers)
        self.queues: dict[str, deque] = {}
        self.lc_clients: dict[str, object] = {}
        self.request_subs: dict[str, object] = {}
        for name, (node_name, key) in CONTROLLERS.items():
            t = topic(key)
            self.queues[name] = deque()
            # Raw, read with udv_msgs_py.cdr: in Q1 and Q2 the request is on the step's critical path.
            # Its matched event marks the topic's publisher list as changed (PublisherWatch), also
            # when a writer replaced another between two looks and their number stayed the same.
            self.request_subs[name] = shared_readers.subscribe(
                self, t, lambda d, n=name, r=command_decoder(t): self._on_cmd(n, r, d),
                on_matched=lambda info, n=name: self.writer_watch[n].changed(info))
            self.lc_clients[name] = self.create_client(ChangeState, f"/{node_name}/change_state")
        self.pending: deque = deque()
        self.active: str | None = None  # the controller actually activated
        self.busy = False
        self.lc_call: tuple | None = None  # (future, sent at, controller, transition, rest, target, u)
        self.wait_since: float | None = None
        self.steps = 0
        self.held_steps = 0
        self.mode_pub.publish(convert.mode_msg(int(self.core.mode)))
        # Wall clock: in lockstep, sim time stands still while a step waits. In real time the next
        # sensor step runs the watchdog too (_on_frame): the timer is for when none comes.
        self.create_timer(0.01 if self.p.command_wait_s < 0.05 else 0.05, self._watchdog,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(1.0, self._diag_tick)
        # Each request topic's publishers, listed again only when they may have changed (its
        # reader matched or unmatched a writer, the number it has matched changed, or every second).
        self.writer_watch = {name: PublisherWatch(self, topic(key).name, count=self.request_subs[name].get_publisher_count)
                             for name, (_n, key) in CONTROLLERS.items()}
        self.create_timer(self.p.writer_check_s, self._check_writers,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _pub(self, key: str):
        return shared_readers.publisher(self, topic(key))

    # -- inputs ------------------------------------------------------------
    def _on_frame(self, stamp_ns: int, frame: SensorFrame | None, errors: list[str]) -> None:
        if self.wait_since is not None or self.lc_call is not None:
            self._watchdog()  # a step still waiting past command_wait_s is released first
        decision: Decision | None = None
        self.last_frame_wall = time.monotonic()
        self._note_stop(stamp_ns)
        ev = self._safe_update(self.frames.stale)
        if frame is not None and not self.safe.active:
            legs = self.frames.extra.get("legs")
            try:
                decision = self.core.decide(frame, legs.velocity if legs is not None else 0.0)
            except ValueError as exc:  # e.g. a stamp going backwards
                self.diag.reject("decision", str(exc))
        self.pending.append((stamp_ns, decision, self.active))
        self._process()
        self._announce_safe(ev)  # after the step's command (0 V in the safe state), unless it waits

    def _safe_update(self, stale: dict[str, float]) -> str | None:
        """Feed the safe state this step's stale topics; its event (``"enter"``, ``"exit"``, None),
        which :meth:`_announce_safe` reports once the step's command is out: the sliders are held
        before anyone is told they are."""
        ev = self.safe.update(stale, {k: topic(k).name for k in stale}, self.stop_announced_ns is not None)
        if ev is not None:
            self._refresh_values()
        return ev

    def _note_stop(self, stamp_ns: int) -> None:
        """Whether this newest step announced the lower computer's stop (logged once): its drive
        status says so, whether or not the rest of the step came and was good."""
        drive = self.frames.good_part("drive_status")
        if drive is not None and drive.stopping:
            self._stop_announced(stamp_ns)
        else:
            self.stop_announced_ns = None

    def _stop_announced(self, stamp_ns: int) -> None:
        if self.stop_announced_ns is None:
            self.get_logger().info(f"the lower computer stops after step t={stamp_ns * 1e-9:.3f} s "
                                   f"(its drive status says so): the silence after it is the planned end")
        self.stop_announced_ns = stamp_ns
        self.frames.ages.planned_stop(stamp_ns)  # a next step begins a new run

    def _on_late_part(self, key: str, stamp_ns: int, reading: object) -> None:
        """A good part of the newest step that came after the step had completed without it (it
        waited ``sensor.grace_s``): a drive status announcing the stop still announces it. The
        sim bridge publishes it after the other vehicular parts, so a step split by a stall (seen
        in CI, at the 5 ms grace) loses it first of them; the silence after it would otherwise be
        taken for a fault."""
        if key == "drive_status" and reading.stopping:
            self._stop_announced(stamp_ns)

    def _announce_safe(self, ev: str | None) -> None:
        if ev == "enter":
            self.get_logger().error(f"safe state: {self.safe.reason}; sliders held at 0 V")
            self.diag.publish(DiagnosticStatus.ERROR, f"safe state: {self.safe.reason}")
        elif ev == "exit":
            self.get_logger().info(f"sensor data back: leaving the safe state in Q{int(self.core.mode)}")
            self.diag.publish(DiagnosticStatus.OK, f"recovered in Q{int(self.core.mode)}")
        elif ev == "stopped":
            self.get_logger().info(f"{self._stopped()}; sliders held at 0 V")
            self.diag.publish(DiagnosticStatus.OK, self._stopped())
        elif ev == "resumed":
            self.get_logger().info(f"sensor data back after the lower computer's stop: Q{int(self.core.mode)}")
            self.diag.publish(DiagnosticStatus.OK, f"lower computer back in Q{int(self.core.mode)}")

    def _stopped(self) -> str:
        return f"lower computer stopped as announced (its last step t={self.stop_announced_ns * 1e-9:.3f} s)"

    def _on_cmd(self, name: str, read: Callable[[bytes], object], data: bytes) -> None:
        try:
            cmd = convert.slider_cmd_from_msg(read(data), self.p.core.voltage_limit)
        except BadMessage as exc:
            self.diag.reject(f"{name}_cmd", str(exc))
            cmd = HOLD
        if name != self.active and not self._expects(name):
            self.core.conflicts += 1
            self.diag.reject("conflict", f"command from '{name}' while '{self.active}' is in charge")
            return
        self.queues[name].append(cmd)
        self._process()

    def _expects(self, name: str) -> bool:
        return any(exp == name for _s, _d, exp in self.pending)

    # -- the step ------------------------------------------------------------
    def _process(self) -> None:
        while self.pending and not self.busy:
            stamp_ns, decision, expected = self.pending[0]
            cmds: dict[str, SliderCommand] = {}
            if expected is not None and expected != self.active:
                expected = None  # lost meanwhile: nothing will come
            if expected is not None:
                q = self.queues[expected]
                if not q:
                    if self.seen_alive[expected] and not self.alive[expected]:  # killed: do not wait
                        self._lose(expected)
                        self.wait_since = None
                        self.pending.popleft()
                        self._release(stamp_ns, decision, {})
                        continue
                    if self.wait_since is None:
                        self.wait_since = time.monotonic()
                    return
                if expected in self.resync:  # a rogue has left: keep only the newest request
                    self.resync.discard(expected)
                    while len(q) > 1:
                        q.popleft()
                cmd = q.popleft()
                if self.extra_writers[expected] or self.lingering[expected]:  # cannot tell whose request this is
                    self.untrusted_steps += 1
                else:
                    cmds[expected] = cmd
            self.wait_since = None
            self.pending.popleft()
            self._release(stamp_ns, decision, cmds)

    def _release(self, stamp_ns: int, decision: Decision | None, cmds: dict[str, SliderCommand]) -> None:
        self.steps += 1
        self.timing.step(stamp_ns)  # just before the step's command goes out
        if decision is None:
            self.held_steps += 1
            self.cmd_pub.publish(self.cmd_bytes(HOLD))
            return
        u = self.core.arbitrate(decision, cmds)
        if decision.transition is None:
            want = decision.active
            if (want is not None and self.active is None and self.alive[want]
                    and time.monotonic() - self.last_activation_try > self.p.reactivate_after_s):
                # The mode's controller is back (respawned) or its activation had failed: activate it,
                # holding this step, as a transition does.
                self.last_activation_try = time.monotonic()
                self.get_logger().warning(f"activating {CONTROLLERS[want][0]} again (Q{int(decision.mode)})")
                self.busy = True
                self._lifecycle([(want, LcTransition.TRANSITION_ACTIVATE)], want, HOLD)
                return
            self.cmd_pub.publish(self.cmd_bytes(u))
            return
        tr = decision.transition
        self.mode_pub.publish(convert.mode_msg(int(decision.mode)))
        self.tr_pub.publish(convert.transition_msg(tr.name, int(tr.source), int(tr.target), decision.t))
        self.get_logger().info(f"{tr.name}: Q{int(tr.source)} -> Q{int(tr.target)} at t={decision.t:.3f} s")
        steps = []
        if self.active is not None and self.active != decision.active:
            steps.append((self.active, LcTransition.TRANSITION_DEACTIVATE))
        if decision.active is not None and decision.active != self.active:
            steps.append((decision.active, LcTransition.TRANSITION_ACTIVATE))
        self.busy = True
        self._lifecycle(steps, decision.active, u)

    def _lifecycle(self, steps: list, target: str | None, u: SliderCommand) -> None:
        if not steps:
            self.busy = False
            self.cmd_pub.publish(self.cmd_bytes(u))
            self._process()
            return
        name, transition = steps[0]
        client = self.lc_clients[name]
        if not (client.service_is_ready() or client.wait_for_service(timeout_sec=self.p.lifecycle_timeout_s)):
            self.diag.reject("lifecycle", f"{CONTROLLERS[name][0]} has no change_state service")
            if transition == LcTransition.TRANSITION_DEACTIVATE:
                self.active = None
            self._lifecycle(steps[1:], target, u)
            return
        req = ChangeState.Request()
        req.transition.id = transition
        fut = client.call_async(req)
        self.lc_call = (fut, time.monotonic(), name, transition, steps[1:], target, u)
        fut.add_done_callback(self._lifecycle_done)

    def _lifecycle_done(self, fut) -> None:
        if self.lc_call is None or self.lc_call[0] is not fut:
            return  # abandoned by the watchdog: its outcome no longer counts
        _f, _t0, name, transition, rest, target, u = self.lc_call
        self.lc_call = None
        ok = False
        try:
            ok = bool(fut.result().success)
        except Exception as exc:  # service died mid-call
            self.diag.reject("lifecycle", f"{name}: {exc}")
        self._lifecycle_result(name, transition, ok, rest, target, u)

    def _lifecycle_result(self, name: str, transition: int, ok: bool, rest: list, target, u) -> None:
        if transition == LcTransition.TRANSITION_DEACTIVATE:
            self.active = None
        elif ok:
            self.active = name
        else:
            self.diag.reject("lifecycle", f"activating {CONTROLLERS[name][0]} failed: sliders hold")
        self.queues[name].clear()
        self._lifecycle(rest, target, u)

    def _lifecycle_overdue(self) -> None:
        """A lifecycle call unanswered for ``lifecycle_timeout_s`` (its node died mid-call: the
        future never completes) counts as failed, so the supervisor goes on with 0 V instead of
        waiting for ever."""
        _f, t0, _name, transition, _rest, _target, _u = self.lc_call
        if time.monotonic() - t0 > self.p.lifecycle_timeout_s:
            self._lifecycle_abandon(f"did not answer transition {transition} within {self.p.lifecycle_timeout_s:g} s")

    def _lifecycle_abandon(self, why: str) -> None:
        """The lifecycle call in flight counts as failed (its outcome, if one ever comes, no longer
        counts): unanswered for too long, or its node seen gone or replaced meanwhile."""
        _f, _t0, name, transition, rest, target, u = self.lc_call
        self.lc_call = None
        self.diag.reject("lifecycle", f"{CONTROLLERS[name][0]} {why}")
        self._lifecycle_result(name, transition, False, rest, target, u)

    def _lose(self, name: str, new_gids: frozenset[bytes] = frozenset()) -> None:
        """The controller in charge is gone: its steps hold, it counts as inactive.

        ``new_gids``: it was replaced by a new instance (publisher GIDs never seen before), which
        starts inactive; else it went silent (its request topic has no publisher)."""
        self.silent_steps += 1
        if self.active == name:
            self.active = None
            self.lost.add(name)
            self.lost_events += 1
            self.queues[name].clear()
            self._refresh_values()
            node_name, key = CONTROLLERS[name]
            if new_gids:
                gids = ", ".join(sorted(g.hex() for g in new_gids))
                self.get_logger().error(f"{node_name} was replaced by a new instance (publisher gid {gids} on "
                                        f"{topic(key).name}), which starts inactive: sliders held")
                self.diag.publish(DiagnosticStatus.ERROR, f"{node_name} replaced: sliders held")
            else:
                self.get_logger().error(f"{node_name} went silent (no publisher on {topic(key).name}): "
                                        f"sliders held")
                self.diag.publish(DiagnosticStatus.ERROR, f"{node_name} silent: sliders held")

    def _classify(self, name: str, node_name: str, infos: list, expiring: frozenset[bytes],
                  now: float) -> writers.Writers:
        """``writers.classify`` of ``name``'s request topic, kept for the next look: between two
        lists the watch returns the same list, and a look with the same list and state gives the
        same verdict (``classify`` is pure). It reads every endpoint's properties, 40 µs a look
        per controller in the one-process graph, at ten looks a second. An endpoint listed
        without a node for longer than ``unknown_writer_s`` is passed as overdue (the watch lists
        again at every look while one is unknown)."""
        last = self.classified.get(name)
        same = last is not None and last[0] is infos
        listed = last[3] if same else writers.unknown_gids(infos)
        since = self.unknown_since[name]
        for g in [g for g in since if g not in listed]:
            del since[g]
        for g in listed:
            since.setdefault(g, now)
        overdue = frozenset(g for g, t in since.items() if now - t > self.p.unknown_writer_s)
        args = (self.seen_gids[name], self.alive[name], expiring, overdue)
        if same and last[1] == args:
            return last[2]
        w = writers.classify(infos, node_name, *args)
        self.classified[name] = (infos, args, w, listed)
        return w

    def _check_writers(self) -> None:
        """Who publishes each request topic (``udv_msgs_py.writers.classify``): the controller itself,
        nobody (killed), a new instance of it (respawned), or more (rogue)."""
        now = time.monotonic()
        for name, (node_name, key) in CONTROLLERS.items():
            expiring = self.expiring[name]
            for g in [g for g, t in expiring.items() if now - t > self.p.replaced_expiry_s]:
                del expiring[g]  # still listed from here on: a second instance
            w = self._classify(name, node_name, self.writer_watch[name].get(now), frozenset(expiring), now)
            expiring.update({g: now for g in w.replaced_now})
            if w.lingering != self.lingering[name]:
                if w.lingering:
                    self.get_logger().warning(
                        f"{node_name}: the replaced instance's endpoints are still listed on {topic(key).name} "
                        f"({'; '.join(w.lingering)}): requests held until they expire (its DDS lease; at most "
                        f"replaced_expiry_s {self.p.replaced_expiry_s:g} s)")
                else:
                    self.get_logger().info(f"{node_name}: the replaced instance's endpoints expired")
                self.lingering[name] = w.lingering
                self._refresh_values()
            extra = list(w.extra)
            if extra and extra != self.extra_writers[name]:
                self.core.conflicts += 1
                self.extra_writers[name] = extra
                self._refresh_values()
                self.get_logger().error(f"unexpected publisher(s) on {topic(key).name}: {'; '.join(extra)}")
                self.diag.publish(DiagnosticStatus.ERROR, f"unexpected publisher on {topic(key).name}")
            if not extra and self.extra_writers[name]:
                self.resync.add(name)
            self.extra_writers[name] = extra
            if w.new and self.active == name:
                # A new instance of the controller in charge: it starts inactive, so it counts as
                # lost and is activated again.
                self._lose(name, new_gids=w.new)
            self.seen_gids[name] = w.seen
            alive = w.alive
            if alive and name in self.lost:
                self.lost.discard(name)
                self.get_logger().info(f"{node_name} is back")
            was_alive, self.alive[name] = self.alive[name], alive
            self.seen_alive[name] = self.seen_alive[name] or alive
            if self.lc_call is not None and self.lc_call[2] == name and (w.new or (was_alive and not alive)):
                # Its node died mid-call (the future would never complete): no need to wait for
                # lifecycle_timeout_s, the step is held meanwhile.
                self._lifecycle_abandon(f"{'was replaced' if w.new else 'is gone'} while transition "
                                        f"{self.lc_call[3]} was in flight")
        if (self.sim_time and self.steps > 0 and self.stop_announced_ns is None
                and time.monotonic() - self.last_frame_wall > self.p.lockstep_lost_s):
            # Seen once in a soak: the DDS match with the sim bridge lost both ways after a controller's
            # respawn, never found again (Fast DDS's shared memory; respawning runs use UDP since:
            # README, "A defect found by a soak"). Waiting longer cannot help; a new process (a new DDS
            # participant) can.
            msg = (f"lockstep lost: no sensor step for {time.monotonic() - self.last_frame_wall:.0f} s "
                   f"(lockstep_lost_s {self.p.lockstep_lost_s:g} s) since step {self.steps}; the sim bridge is "
                   f"gone or no longer matched")
            self.get_logger().error(msg + "; exiting")
            raise Failed(msg)
        if not self.sim_time and not self.busy and self.steps > 0:
            silent = self.frames.silent()
            # No step completed for longer than the shortest timeout of the silent topics (their
            # ages cannot serve: a clean cut leaves every topic's last message before the last step).
            if silent and time.monotonic() - self.last_frame_wall > min(self.p.sensor.timeout.of(k) for k in silent):
                # Real time, no sensor step at all (e.g. the link is down): hold on the steady clock.
                ev = self._safe_update(silent)
                self.held_steps += 1
                self.cmd_pub.publish(self.cmd_bytes(HOLD))
                self._announce_safe(ev)
        self._process()

    # -- timers -------------------------------------------------------------
    def _watchdog(self) -> None:
        if self.lc_call is not None:
            self._lifecycle_overdue()
        if self.wait_since is not None and time.monotonic() - self.wait_since > self.p.command_wait_s:
            stamp_ns, decision, expected = self.pending.popleft()
            self.wait_since = None
            self.diag.reject("missing_command", f"no command from '{expected}' for step t={stamp_ns * 1e-9:.3f} s")
            self._release(stamp_ns, decision, {})
            self._process()

    def _diag_tick(self) -> None:
        self._refresh_values()
        level = DiagnosticStatus.OK if not self.core.automaton.conflict else DiagnosticStatus.WARN
        msg = f"mode Q{int(self.core.mode)}"
        problems = []
        if self.safe.active and self.safe.planned:
            msg += f": {self._stopped()}"
        elif self.safe.active:
            problems.append(f"safe state: {self.safe.reason}")
        problems += [f"{CONTROLLERS[n][0]} silent" for n in sorted(self.lost)]
        problems += [f"unexpected publisher on {topic(CONTROLLERS[n][1]).name}"
                     for n in CONTROLLERS if self.extra_writers[n]]
        lingering = [f"replaced {CONTROLLERS[n][0]} still listed" for n in CONTROLLERS if self.lingering[n]]
        if problems:
            level, msg = DiagnosticStatus.ERROR, f"{msg}: " + "; ".join(problems + lingering)
        elif lingering:
            level, msg = DiagnosticStatus.WARN, f"{msg}: " + "; ".join(lingering)
        self.diag.publish(level, msg)

    def _refresh_values(self) -> None:
        f = self.core.automaton.flags
        self.diag.values.update({
            "mode": f"Q{int(self.core.mode)}", "active_controller": str(self.active),
            "flags": str(f) if f is not None else "-", "steps": str(self.steps),
            "held_steps": str(self.held_steps), "conflicts": str(self.core.conflicts),
            "expected_controller": str(controller_for(self.core.mode)),
            "safe_state": str(self.safe.active).lower(), "safe_entries": str(self.safe.entries),
            "stopped_as_announced": str(self.safe.planned).lower(),
            "recoveries": str(self.safe.recoveries), "stale_topics": ",".join(
                topic(k).name for k in sorted(self.frames.stale)) or "-",
            "controller_lost": str(self.lost_events), "silent_controller_steps": str(self.silent_steps),
            "untrusted_steps": str(self.untrusted_steps)})
        for name, (_n, key) in CONTROLLERS.items():
            self.diag.values[f"unexpected_writers.{topic(key).name}"] = "; ".join(self.extra_writers[name]) or "-"
            self.diag.values[f"replaced_writers.{topic(key).name}"] = "; ".join(self.lingering[name]) or "-"


def main(args: list[str] | None = None) -> None:
    """Run the supervisor node until it stops; exits the process with its code."""
    exit_process(run_node(SupervisorNode, args))


if __name__ == "__main__":
    main()
