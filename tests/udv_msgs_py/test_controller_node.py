"""The controllers' shared lifecycle: requests that are not transitions of the current state.

rclpy 7.1.6 raises ``RCLError`` from inside the ``change_state`` service for
such a request, and the exception ends the node's executor (a respawned
walking controller died that way in a soak). Here the service is called for
real, in-process: the node must answer every request and keep running.
"""

from __future__ import annotations

import contextlib
import pytest
import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.executors import SingleThreadedExecutor

from udv_steering_ctrl.node import SteeringCtrlNode


@contextlib.contextmanager
def _graph(args: list[str] | None = None):
    """A configured steering controller and a client node in one executor."""
    rclpy.init(args=args)
    node = SteeringCtrlNode.configured()
    client_node = rclpy.create_node("udv_test_lifecycle_client")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(client_node)
    try:
        yield node, client_node, ex
    finally:
        ex.shutdown()
        node.destroy_node()
        client_node.destroy_node()
        rclpy.try_shutdown()


@pytest.fixture
def graph():
    with _graph() as g:
        yield g


def _request(client_node, ex, transition: int) -> bool:
    cli = client_node.create_client(ChangeState, "/udv_steering_ctrl/change_state")
    assert cli.wait_for_service(timeout_sec=10.0)
    req = ChangeState.Request()
    req.transition.id = transition
    fut = cli.call_async(req)
    ex.spin_until_future_complete(fut, timeout_sec=10.0)  # raises if the service callback raised
    assert fut.done(), "no answer"
    client_node.destroy_client(cli)
    return fut.result().success


def test_repeated_and_impossible_transitions_are_answered_not_raised(graph):
    node, client_node, ex = graph
    assert _request(client_node, ex, Transition.TRANSITION_ACTIVATE) and node.active
    # Activate again (a supervisor that took this instance for a new one): it is active, so success.
    assert _request(client_node, ex, Transition.TRANSITION_ACTIVATE) and node.active
    assert node.lifecycle_refused == 0
    # Cleanup is not a transition of the active state: refused, counted, the node stays active.
    assert not _request(client_node, ex, Transition.TRANSITION_CLEANUP)
    assert node.lifecycle_refused == 1 and node.active
    assert _request(client_node, ex, Transition.TRANSITION_DEACTIVATE) and not node.active
    assert _request(client_node, ex, Transition.TRANSITION_DEACTIVATE) and not node.active
    assert _request(client_node, ex, Transition.TRANSITION_ACTIVATE) and node.active  # still in service


def test_lockstep_controller_answers_only_the_steps_after_its_activation_step():
    """The supervisor activates a controller while holding step k (the mode's first step) and
    pairs its commands with steps k+1, k+2, ... in order. Step k's sensors race the activation
    request to the controller; answering them would shift the whole mode by one step. So in
    lockstep the controller answers only steps stamped after the sim clock at activation."""
    from rosgraph_msgs.msg import Clock

    from udv_msgs_py import convert

    with _graph(["--ros-args", "-p", "use_sim_time:=true"]) as (node, client_node, ex):
        k = 6_500_000_000  # step k: its /clock comes before its sensors
        clock_pub = client_node.create_publisher(Clock, "/clock", 10)
        for _ in range(200):
            clock_pub.publish(convert.clock_msg(k))
            ex.spin_once(timeout_sec=0.02)
            if node.get_clock().now().nanoseconds == k:
                break
        assert node.get_clock().now().nanoseconds == k
        node._on_frame(k, None, ["before activation"])  # step k's sensors before the request
        assert node.steps == 0
        assert _request(client_node, ex, Transition.TRANSITION_ACTIVATE) and node.active
        assert node.answer_after_ns == k
        node._on_frame(k, None, ["after activation"])  # ... or after it: still not answered
        assert node.steps == 0 and not node.answers(k)
        node._on_frame(k + 5_000_000, None, ["step k+1"])  # the first step the supervisor pairs
        assert node.steps == 1 and node.answers(k + 5_000_000)


def test_the_inputs_are_passive_exactly_while_the_controller_is_inactive(graph):
    node, client_node, ex = graph
    assert node.assembler is node.frames and node.frames.passive  # configured: inactive
    assert _request(client_node, ex, Transition.TRANSITION_ACTIVATE) and not node.frames.passive
    assert _request(client_node, ex, Transition.TRANSITION_DEACTIVATE) and node.frames.passive
    assert _request(client_node, ex, Transition.TRANSITION_ACTIVATE) and not node.frames.passive


def test_real_time_controller_answers_every_step_once_active(graph):
    node, client_node, ex = graph  # no sim clock: nothing to compare a stamp with
    assert _request(client_node, ex, Transition.TRANSITION_ACTIVATE)
    assert node.answer_after_ns is None and node.answers(0)


def test_a_step_partly_received_before_activation_is_not_answered():
    """Without a /clock (sim time still 0), a step whose first sensor messages came before the
    activation request is the activation step too: it completes after the request, unanswered."""
    from udv_model.signals import ImuReading

    from udv_msgs_py import convert

    with _graph(["--ros-args", "-p", "use_sim_time:=true"]) as (node, client_node, ex):
        k = 30_000_000
        node.frames._on_msg("imu", convert.imu_to_msg(k, ImuReading(k * 1e-9, 0.2, 0.0, 2.9)))
        assert node.frames.newest_part_ns == k and node.get_clock().now().nanoseconds == 0
        assert _request(client_node, ex, Transition.TRANSITION_ACTIVATE)
        assert node.answer_after_ns == k and not node.answers(k) and node.answers(k + 5_000_000)
