"""udv_walking_ctrl: the Q2 controller as a ROS 2 lifecycle node.

A thin adapter around :class:`udv_walking_ctrl.stepper.WalkingStepper`:
``/udv/feet/load_cells`` + ``/udv/slider/joint_states`` + ``/udv/gait/clock``
(one step, matched by stamp) -> centre of pressure -> ``WalkingController``
-> ``/udv/walking_ctrl/slider_cmd``, plus the desired and measured ZMP and a
telemetry vector. Like the steering node it configures itself at start and
stays *inactive*; the supervisor activates it on entering Q2 and deactivates
it on leaving. Inactive, it computes and publishes nothing (the supervisor
holds the sliders). Active, it answers every sensor step with exactly one
command: 0 V while the gait clock is idle or when the step's input was bad
(counted, ``/diagnostics`` WARN, ERROR when it persists), so a lockstep graph
never waits on it and no non-finite or out-of-limit voltage leaves it. A
topic stale for longer than its ``sensor.timeout.<topic>`` holds the sliders
with ``/diagnostics`` ERROR naming it; when it is fresh again the controller
restarts from a reset state.

Start-up errors (a bad parameter, a missing or malformed levels file, a
gait plan that cannot be built) name the parameter and stop the node with
exit code 2.
"""

from __future__ import annotations


from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.lifecycle import State, TransitionCallbackReturn

from udv_model.config import ParameterError
from udv_model.signals import SliderCommand
from udv_msgs_py import shared_readers
from udv_msgs_py.controller_node import ControllerNode
from udv_msgs_py.frames import PartsAssembler
from udv_msgs_py.node_tools import Diagnostics, Retuning, declare_and_load, hold_first_publish, exit_process, run_node
from udv_msgs_py.patched_bytes import PointBytes, SliderCmdBytes, TelemetryBytes
from udv_msgs_py.topics import topic
from udv_walking_ctrl.controller import WalkingController, WalkingParams
from udv_walking_ctrl.node_params import WalkingNodeParams
from udv_walking_ctrl.stepper import STATE_LABELS, GaitReference, StepResult, WalkingStepper

INPUT_KEYS = ("load_cells", "slider", "gait_clock")


class WalkingCtrlNode(ControllerNode):
    """The Q2 controller node ``udv_walking_ctrl`` (module docstring)."""

    ACTIVATED = "activated (Q2): driving the X and Y sliders"
    HOLDING = "the sliders"

    def __init__(self) -> None:
        super().__init__("udv_walking_ctrl")
        self.params: WalkingParams = declare_and_load(self, WalkingParams)
        self.np: WalkingNodeParams = declare_and_load(self, WalkingNodeParams)
        try:
            ctrl = WalkingController(self.params)
        except (OSError, ValueError) as exc:
            raise ParameterError(f"parameter 'levels_file' ({self.params.levels_file!r}): {exc}") from exc
        try:
            ref = GaitReference(self.np.gait_horizon_s, self.params.dt)
        except ValueError as exc:
            raise ParameterError(f"parameters 'gait_horizon_s' / 'control_rate_hz': gait plan: {exc}") from exc
        self.stepper = WalkingStepper(self.params, ref, ctrl)
        self.held = 0
        self.held_run = 0
        self.last_error = ""
        self.diag = Diagnostics(self, "udv_walking_ctrl")
        self.timing = self.diag.timing(self.params.dt, not self.get_parameter("use_sim_time").value)
        # The gains (pid.*, vufc_*.*, adrc_*.*) take ros2 param set while the node runs.
        self.retuning = Retuning(self, WalkingParams, lambda: self.params, ctrl.check_retune, self._retune, self.diag)

    def _retune(self, params: WalkingParams) -> None:
        self.stepper.retune(params)
        self.params = params

    # -- lifecycle (udv_msgs_py.controller_node) ---------------------------------------------------------
    def on_configure(self, state: State) -> TransitionCallbackReturn:
        # The request and the telemetry, published serialized (udv_msgs_py.patched_bytes).
        self.cmd_bytes, self.state_bytes, self.zmp_bytes = SliderCmdBytes(), TelemetryBytes(STATE_LABELS), PointBytes()
        self.pubs = {k: shared_readers.publisher(self, topic(k))
                     for k in ("walking_cmd", "walking_state", "zmp_desired", "zmp_measured")}
        if self.get_parameter("use_sim_time").value:  # lockstep: the recorder gets the first step too
            for pub in self.pubs.values():
                hold_first_publish(self, pub, readers=self.np.await_readers)
        # raw: while inactive, most messages are not decoded (frames.PartsAssembler)
        self.inputs = PartsAssembler(self, self.diag, INPUT_KEYS, self._on_step, self.np.sensor, raw=True)
        self.attach_inputs(self.inputs)
        self.diag_timer = self.create_timer(1.0, self._publish_diag)
        return TransitionCallbackReturn.SUCCESS

    def reset_controller(self) -> None:
        """Reset the walking stepper: the next walking step restarts the controller
        from scratch."""
        self.stepper.reset()  # the next walking step starts the controller from scratch

    # -- control step ----------------------------------------------------
    def _on_step(self, stamp_ns: int, parts: dict | None, errors: list[str]) -> None:
        if not self.answers(stamp_ns):
            return
        self.steps += 1
        stale = self.check_stale(self.inputs.stale, parts is not None)
        if parts is None or stale:  # already counted per topic by the assembler
            res = self.stepper.hold("; ".join(errors) or self.stale_reason, walking=self.stepper.walking)
        else:
            clock = parts["gait_clock"]
            res = self.stepper.step(clock.walking, clock.plan_time, parts["load_cells"].forces,
                                    parts["slider"].position, parts["slider"].velocity)
            if res.error is not None:
                self.diag.reject("control_step", res.error)
        self._count(res)
        self.pubs["walking_cmd"].publish(self.cmd_bytes(SliderCommand(res.u)))
        self.timing.step(stamp_ns)
        self.pubs["walking_state"].publish(self.state_bytes(res.state_vector()))
        if res.zmp_desired is not None:
            self.pubs["zmp_desired"].publish(self.zmp_bytes(stamp_ns, res.zmp_desired))
        if res.zmp is not None:
            self.pubs["zmp_measured"].publish(self.zmp_bytes(stamp_ns, res.zmp))

    def _count(self, res: StepResult) -> None:
        if res.ok:
            self.held_run = 0
            return
        self.held += 1
        self.held_run += 1
        self.last_error = res.error or ""
        n = self._error_steps()
        if self.held_run == n or (self.held_run > n and self.held_run % 1000 == 0):
            self.diag.publish(DiagnosticStatus.ERROR,
                              f"sliders held for {self.held_run} steps: {self.last_error}")

    def _error_steps(self) -> int:
        return max(1, int(round(self.np.error_after_s / self.params.dt)))

    def _publish_diag(self) -> None:
        self.diag.values.update({"active": str(self.active), "steps": str(self.steps),
                                 "lifecycle_refused": str(self.lifecycle_refused),
                                 "held_steps": str(self.held), "controller": self.params.controller,
                                 "walking": str(self.stepper.walking),
                                 "stale_topics": ",".join(topic(k).name for k in sorted(self.inputs.stale)) or "-"})
        if self.stale_reason and self.active:
            self.diag.publish(DiagnosticStatus.ERROR, self.stale_reason)
        elif self.held_run >= self._error_steps():
            self.diag.publish(DiagnosticStatus.ERROR, f"sliders held for {self.held_run} steps: {self.last_error}")
        else:
            self.diag.publish()


def main(args: list[str] | None = None) -> None:
    """The ``udv_walking_ctrl`` process: the node configured (inactive) and spun until shutdown;
    exits with :func:`run_node`'s code."""
    exit_process(run_node(WalkingCtrlNode.configured, args))


if __name__ == "__main__":
    main()
