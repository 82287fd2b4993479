"""The lifecycle shared by the two slider controllers (steering Q1, walking Q2).

Each controller node configures itself at start and stays *inactive*; the
supervisor activates it on entering its mode and deactivates it on leaving.
Activation resets the control law and the loop statistics. While a sensor
topic is stale the node holds and says so once (log and ``/diagnostics``
ERROR naming the topics); when every topic is fresh again the control law
restarts from a reset state, so no integrator or observer carries old data.

A lifecycle request that is not a transition of the current state (activate
while active, deactivate while inactive, e.g. from a supervisor that took a
respawned instance for a new one) is answered, never raised: rclpy 7.1.6
raises ``RCLError`` from inside its ``change_state`` service and the node
dies. A request for the state the node is already in succeeds (it is
there); any other fails, with a warning.

Which step a controller answers first (lockstep). The supervisor activates
a controller while it holds the step ``k`` on which the mode was entered,
and pairs the controller's commands with the steps that follow in order
(the commands carry no stamp). Step ``k``'s sensor messages reach the
controller too, before or after the activation request: answered, they
would shift every command of the mode by one step, in some runs and not
in others. So an activated controller answers only steps stamped after the
sim time at its activation and after every sensor message it has received by
then (:meth:`answers`): the clock of step ``k`` is published before its
sensors, and a step whose messages came partly before the request is step
``k`` too, so that is step ``k + 1`` on. In real time (no sim clock) it
answers every step it gets.

While inactive, the node's input assembler is passive
(:meth:`udv_msgs_py.frames.PartsAssembler.set_passive`): it keeps the
newest stamp that the rule above needs and each topic's arrival time, and
still validates and counts bad messages, but builds no steps. An inactive
controller answers nothing, and on two cores the step grouping of the
modes it is not in took CPU time from the step chain.

A subclass sets :attr:`ACTIVATED` (the log line on activation) and
:attr:`HOLDING` (what a stale input holds), implements
:meth:`reset_controller`, and calls :meth:`attach_inputs` with its
assembler when it configures.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.lifecycle import Node as LifecycleNode
from lifecycle_msgs.msg import Transition
from rclpy.lifecycle import State, TransitionCallbackReturn

from rclpy._rclpy_pybind11 import RCLError

if TYPE_CHECKING:
    from udv_msgs_py.frames import PartsAssembler

#: Transition id -> the state it leads to (lifecycle_msgs), for requests that are already done.
GOAL_STATE = {Transition.TRANSITION_ACTIVATE: "active", Transition.TRANSITION_DEACTIVATE: "inactive",
              Transition.TRANSITION_CONFIGURE: "inactive", Transition.TRANSITION_CLEANUP: "unconfigured"}

from udv_msgs_py.topics import topic


class ControllerNode(LifecycleNode):
    """A slider controller's lifecycle node (module docstring): a subclass gives the input
    assembler, the control law and its command topic."""

    ACTIVATED = "activated"
    HOLDING = "the sliders"

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.active = False
        self.steps = 0
        self.stale_reason = ""
        self.lifecycle_refused = 0
        #: Lockstep: the sim time at activation; only later steps are answered (module docstring).
        self.answer_after_ns: int | None = None
        self.assembler = None

    @classmethod
    def configured(cls) -> "ControllerNode":
        """The node, configured (inactive): the entry scripts' factory."""
        node = cls()
        node.trigger_configure()
        return node

    def reset_controller(self) -> None:
        """Restart the control law from a reset state (on activation, and when the inputs are
        fresh again after a stale topic); each subclass implements it."""
        raise NotImplementedError

    def attach_inputs(self, assembler: PartsAssembler) -> None:
        """The node's input assembler (a ``PartsAssembler``): passive while the node is inactive."""
        self.assembler = assembler
        assembler.set_passive(not self.active)

    # -- lifecycle ---------------------------------------------------------
    def _LifecycleNodeMixin__change_state(self, transition_id: int) -> TransitionCallbackReturn:
        """rclpy's private transition step (name-mangled), made total: see the module docstring."""
        try:
            return super()._LifecycleNodeMixin__change_state(transition_id)
        except RCLError:
            current = self._state_machine.current_state[1]
            done = GOAL_STATE.get(transition_id) == current
            self.lifecycle_refused += 0 if done else 1
            self.get_logger().warning(f"lifecycle transition {transition_id} requested in state '{current}': "
                                      + ("already there" if done else "refused"))
            return TransitionCallbackReturn.SUCCESS if done else TransitionCallbackReturn.FAILURE

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        self.reset_controller()
        self.timing.loop.restart()
        self.active = True
        if self.get_parameter("use_sim_time").value:
            seen = self.newest_input_ns()
            self.answer_after_ns = max(self.get_clock().now().nanoseconds, -1 if seen is None else seen)
        else:
            self.answer_after_ns = None
        if self.assembler is not None:
            self.assembler.set_passive(False)
        self.get_logger().info(self.ACTIVATED)
        return super().on_activate(state)

    def newest_input_ns(self) -> int | None:
        """The newest stamp among the sensor messages received so far, complete step or not."""
        return None if self.assembler is None else self.assembler.newest_part_ns

    def answers(self, stamp_ns: int) -> bool:
        """Whether the step stamped ``stamp_ns`` gets a command: active, and (lockstep) a step
        after the one the controller was activated on."""
        return self.active and (self.answer_after_ns is None or stamp_ns > self.answer_after_ns)

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        self.active = False
        if self.assembler is not None:
            self.assembler.set_passive(True)
        self.get_logger().info("deactivated: no slider commands")
        return super().on_deactivate(state)

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self.active = False
        if self.assembler is not None:
            self.assembler.set_passive(True)
        return TransitionCallbackReturn.SUCCESS

    # -- stale inputs --------------------------------------------------------
    def check_stale(self, stale: dict[str, float], have_input: bool) -> bool:
        """Track the stale topics of this step (``{key: age}``); True while any is stale.

        On the first stale step: log and ``/diagnostics`` ERROR. On the first
        step with every topic fresh and a complete input: the controller
        restarts from a reset state.
        """
        if stale and not self.stale_reason:
            self.stale_reason = "stale " + ", ".join(f"{topic(k).name} ({a:.3f} s)" for k, a in sorted(stale.items()))
            self.get_logger().error(f"{self.stale_reason}: holding {self.HOLDING}")
            self.diag.publish(DiagnosticStatus.ERROR, self.stale_reason)
        elif not stale and self.stale_reason and have_input:
            self.get_logger().info("sensor data back: the controller restarts from a reset state")
            self.stale_reason = ""
            self.reset_controller()
        return bool(stale)
