"""udv_steering_ctrl: the Q1 controller as a ROS 2 lifecycle node.

A thin adapter around :class:`udv_steering_ctrl.controller.SteeringController`:
sensor messages -> ``SensorFrame`` -> ``step`` -> ``/udv/steering_ctrl/slider_cmd``.
It configures itself at start and stays *inactive*; the supervisor activates
it on entering Q1 and deactivates it on leaving. Inactive, it computes and
publishes nothing. Active, it answers every sensor step with exactly one
command (a hold, 0 V, when that step's input was bad), so a lockstep graph
never waits on it.

A sensor topic stale for longer than its ``sensor.timeout.<topic>``
(:mod:`udv_msgs_py.health`): the node holds (0 V), ``/diagnostics`` says
ERROR with the topic's name, and the controller restarts from a reset
state (no integrator wound up on old data) once every topic is fresh.
"""

from __future__ import annotations


from diagnostic_msgs.msg import DiagnosticStatus

from rclpy.lifecycle import State, TransitionCallbackReturn

from udv_model.signals import HOLD, SensorFrame
from udv_msgs_py import convert, shared_readers
from udv_msgs_py.controller_node import ControllerNode
from udv_msgs_py.frames import FrameAssembler
from udv_msgs_py.node_tools import Diagnostics, Retuning, declare_and_load, hold_first_publish, exit_process, run_node
from udv_msgs_py.patched_bytes import SliderCmdBytes, TelemetryBytes
from udv_msgs_py.topics import topic
from udv_steering_ctrl.controller import STATE_LABELS, SteeringController, SteeringParams
from udv_steering_ctrl.node_params import SteeringNodeParams


class SteeringCtrlNode(ControllerNode):
    """The Q1 controller node ``udv_steering_ctrl`` (module docstring)."""

    ACTIVATED = "activated (Q1): driving the X slider"
    HOLDING = "the slider"

    def __init__(self) -> None:
        super().__init__("udv_steering_ctrl")
        self.params: SteeringParams = declare_and_load(self, SteeringParams)
        self.np: SteeringNodeParams = declare_and_load(self, SteeringNodeParams)
        self.ctrl = SteeringController(self.params)
        self.diag = Diagnostics(self, "udv_steering_ctrl")
        self.timing = self.diag.timing(1.0 / self.params.control_rate_hz,
                                       not self.get_parameter("use_sim_time").value)
        # The gains.* take ros2 param set while the node runs.
        self.retuning = Retuning(self, SteeringParams, lambda: self.params, self.ctrl.check_retune, self._retune,
                                 self.diag)

    def _retune(self, params: SteeringParams) -> None:
        self.ctrl.retune(params)
        self.params = params

    # -- lifecycle (udv_msgs_py.controller_node) ------------------------------
    def on_configure(self, state: State) -> TransitionCallbackReturn:
        tc, ts = topic("steering_cmd"), topic("steering_state")
        # Plain publishers (not lifecycle-managed): the node gates them itself.
        self.cmd_pub = shared_readers.publisher(self, tc)
        self.cmd_bytes = SliderCmdBytes()  # the request, published serialized
        self.state_pub = shared_readers.publisher(self, ts)
        self.state_bytes = TelemetryBytes(STATE_LABELS)
        if self.get_parameter("use_sim_time").value:  # lockstep: the recorder gets the first step too
            for pub in (self.cmd_pub, self.state_pub):
                hold_first_publish(self, pub, readers=self.np.await_readers)
        # raw: while inactive, most messages are not decoded (frames.PartsAssembler)
        self.frames = FrameAssembler(self, self.diag, self._on_frame, (), self.np.sensor, raw=True)
        self.attach_inputs(self.frames)
        self.diag_timer = self.create_timer(1.0, self._publish_diag)
        return TransitionCallbackReturn.SUCCESS

    def reset_controller(self) -> None:
        """Reset the :class:`SteeringController` (its PID and K estimator)."""
        self.ctrl.reset()

    # -- control step ----------------------------------------------------
    def _on_frame(self, stamp_ns: int, frame: SensorFrame | None, errors: list[str]) -> None:
        if not self.answers(stamp_ns):
            return
        self.steps += 1
        t = convert.ns_to_s(stamp_ns)
        stale = self.check_stale(self.frames.stale, frame is not None)
        if frame is None or stale:
            cmd = HOLD
        else:
            try:
                cmd = self.ctrl.step(frame)
            except ValueError as exc:  # non-finite internals: hold, report
                self.diag.reject("control_step", str(exc))
                self.ctrl.reset()
                cmd = HOLD
        self.cmd_pub.publish(self.cmd_bytes(cmd))
        self.timing.step(stamp_ns)
        self.state_pub.publish(self.state_bytes(self.ctrl.state_vector(t, cmd.voltage[0])))

    def _publish_diag(self) -> None:
        self.diag.values.update({"active": str(self.active), "steps": str(self.steps),
                                 "lifecycle_refused": str(self.lifecycle_refused),
                                 "controller": self.params.controller, "k_source": self.params.k_source,
                                 "stale_topics": ",".join(topic(k).name for k in sorted(self.frames.stale)) or "-"})
        if self.stale_reason and self.active:
            self.diag.publish(DiagnosticStatus.ERROR, self.stale_reason)
        else:
            self.diag.publish()


def main(args: list[str] | None = None) -> None:
    """The ``udv_steering_ctrl`` process: the node configured (inactive) and spun until shutdown;
    exits with :func:`run_node`'s code."""
    exit_process(run_node(SteeringCtrlNode.configured, args))


if __name__ == "__main__":
    main()
