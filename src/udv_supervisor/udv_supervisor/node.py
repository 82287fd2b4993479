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
"""

from __future__ import annotations

import sys
import time
from collections import deque
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticStatus
from lifecycle_msgs.msg import Transition as LcTransition
from lifecycle_msgs.srv import ChangeState
from rclpy.node import Node

from udv_model.config import param
from udv_model.signals import HOLD, SensorFrame, SliderCommand
from udv_msgs_py import convert
from udv_msgs_py.convert import BadMessage
from udv_msgs_py.frames import FrameAssembler
from udv_msgs_py.node_tools import Diagnostics, declare_and_load, run_node
from udv_msgs_py.topics import topic
from udv_supervisor.automaton import controller_for
from udv_supervisor.core import Decision, SupervisorCore, SupervisorParams

#: controller name -> (lifecycle node name, command topic key)
CONTROLLERS = {"steering": ("udv_steering_ctrl", "steering_cmd"),
               "walking": ("udv_walking_ctrl", "walking_cmd")}


@dataclass(frozen=True)
class SupervisorNodeParams:
    core: SupervisorParams = field(default_factory=SupervisorParams)
    command_wait_s: float = param(2.0, "longest wait for the active controller's command of a step; then hold",
                                  lo=0.0001, hi=600.0, unit="s")
    leg_encoders: bool = param(False, "take STthetadot from /udv/legs/joint_states (part of every step); "
                               "false: a vehicular-only graph, STthetadot = 0, Q2 unreachable")
    control_rate_hz: float = param(1000.0, "the lower computer's step rate: nominal loop period of the "
                                   "/diagnostics loop statistics", lo=1.0, hi=10000.0, unit="Hz")
    lifecycle_timeout_s: float = param(5.0, "longest wait for a controller's lifecycle transition",
                                       lo=0.01, hi=600.0, unit="s")


class SupervisorNode(Node):
    def __init__(self) -> None:
        super().__init__("udv_supervisor")
        self.p: SupervisorNodeParams = declare_and_load(self, SupervisorNodeParams)
        self.core = SupervisorCore(self.p.core)
        self.diag = Diagnostics(self, "udv_supervisor")
        self.timing = self.diag.timing(1.0 / self.p.control_rate_hz, not self.get_parameter("use_sim_time").value)
        self.frames = FrameAssembler(self, self.diag, self._on_frame,
                                     ("legs",) if self.p.leg_encoders else ())
        self.cmd_pub = self._pub("voltage_cmd")
        self.mode_pub = self._pub("mode")
        self.tr_pub = self._pub("transitions")
        self.queues: dict[str, deque] = {}
        self.lc_clients: dict[str, object] = {}
        for name, (node_name, key) in CONTROLLERS.items():
            t = topic(key)
            self.queues[name] = deque()
            self.create_subscription(t.msg_class, t.name, lambda m, n=name: self._on_cmd(n, m), t.qos_profile)
            self.lc_clients[name] = self.create_client(ChangeState, f"/{node_name}/change_state")
        self.pending: deque = deque()
        self.active: str | None = None  # the controller actually activated
        self.busy = False
        self.wait_since: float | None = None
        self.steps = 0
        self.held_steps = 0
        self.mode_pub.publish(convert.mode_msg(int(self.core.mode)))
        # Wall clock: in lockstep, sim time stands still while a step waits.
        from rclpy.clock import Clock, ClockType

        self.create_timer(0.001 if self.p.command_wait_s < 0.05 else 0.05, self._watchdog,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_timer(1.0, self._diag_tick)

    def _pub(self, key: str):
        t = topic(key)
        return self.create_publisher(t.msg_class, t.name, t.pub_qos)

    # -- inputs ------------------------------------------------------------
    def _on_frame(self, stamp_ns: int, frame: SensorFrame | None, errors: list[str]) -> None:
        decision: Decision | None = None
        if frame is not None:
            legs = self.frames.extra.get("legs")
            try:
                decision = self.core.decide(frame, legs.velocity if legs is not None else 0.0)
            except ValueError as exc:  # e.g. a stamp going backwards
                self.diag.reject("decision", str(exc))
        self.pending.append((stamp_ns, decision, self.active))
        self._process()

    def _on_cmd(self, name: str, msg) -> None:
        try:
            cmd = convert.slider_cmd_from_msg(msg, self.p.core.voltage_limit)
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
            if expected is not None:
                if not self.queues[expected]:
                    if self.wait_since is None:
                        self.wait_since = time.monotonic()
                    return
                cmds[expected] = self.queues[expected].popleft()
            self.wait_since = None
            self.pending.popleft()
            self._release(stamp_ns, decision, cmds)

    def _release(self, stamp_ns: int, decision: Decision | None, cmds: dict[str, SliderCommand]) -> None:
        self.steps += 1
        self.timing.step(stamp_ns)  # just before the step's command goes out
        if decision is None:
            self.held_steps += 1
            self.cmd_pub.publish(convert.slider_cmd_to_msg(HOLD))
            return
        u = self.core.arbitrate(decision, cmds)
        if decision.transition is None:
            self.cmd_pub.publish(convert.slider_cmd_to_msg(u))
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
            self.cmd_pub.publish(convert.slider_cmd_to_msg(u))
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
        fut.add_done_callback(lambda f: self._lifecycle_done(f, name, transition, steps[1:], target, u))

    def _lifecycle_done(self, fut, name: str, transition: int, rest: list, target, u) -> None:
        ok = False
        try:
            ok = bool(fut.result().success)
        except Exception as exc:  # service died mid-call
            self.diag.reject("lifecycle", f"{name}: {exc}")
        if transition == LcTransition.TRANSITION_DEACTIVATE:
            self.active = None
        elif ok:
            self.active = name
        else:
            self.diag.reject("lifecycle", f"activating {CONTROLLERS[name][0]} failed: sliders hold")
        self.queues[name].clear()
        self._lifecycle(rest, target, u)

    # -- timers -------------------------------------------------------------
    def _watchdog(self) -> None:
        if self.wait_since is not None and time.monotonic() - self.wait_since > self.p.command_wait_s:
            stamp_ns, decision, expected = self.pending.popleft()
            self.wait_since = None
            self.diag.reject("missing_command", f"no command from '{expected}' for step t={stamp_ns * 1e-9:.3f} s")
            self._release(stamp_ns, decision, {})
            self._process()

    def _diag_tick(self) -> None:
        f = self.core.automaton.flags
        self.diag.values.update({
            "mode": f"Q{int(self.core.mode)}", "active_controller": str(self.active),
            "flags": str(f) if f is not None else "-", "steps": str(self.steps),
            "held_steps": str(self.held_steps), "conflicts": str(self.core.conflicts),
            "expected_controller": str(controller_for(self.core.mode))})
        level = DiagnosticStatus.OK if not self.core.automaton.conflict else DiagnosticStatus.WARN
        self.diag.publish(level, f"mode Q{int(self.core.mode)}")


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(SupervisorNode, args))


if __name__ == "__main__":
    main()
