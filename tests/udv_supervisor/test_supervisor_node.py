"""The supervisor node's step bookkeeping, in-process (no executor): what releases a step."""

import time

import rclpy


def test_the_next_sensor_step_releases_a_step_whose_command_is_overdue():
    """Real time: a step waiting for the controller in charge longer than ``command_wait_s`` is
    released (held, counted as ``missing_command``) when the next sensor step comes, before
    that step is queued; the watchdog timer (every 10 ms) is for when no step comes."""
    from udv_supervisor.node import SupervisorNode

    rclpy.init(args=["--ros-args", "-p", "command_wait_s:=0.002"])
    try:
        node = SupervisorNode()
        node.active = "steering"
        node.pending.append((1_000_000, None, "steering"))
        node._process()
        assert node.wait_since is not None and node.steps == 0  # waits for the steering request
        node._on_frame(2_000_000, None, ["imu: a bad reading"])
        assert node.steps == 0 and len(node.pending) == 2  # not overdue yet: both wait
        node.wait_since -= 0.01  # 10 ms waited: beyond command_wait_s
        node._on_frame(3_000_000, None, ["imu: a bad reading"])
        assert node.diag.rejected["missing_command"] == 1 and node.steps == 1 and node.held_steps == 1
        assert [p[0] for p in node.pending] == [2_000_000, 3_000_000] and node.wait_since is not None
        assert node.wait_since > time.monotonic() - 0.005  # the next step's wait starts afresh
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
