"""The controllers' shared lifecycle: requests that are not transitions of the current state.

rclpy 7.1.6 raises ``RCLError`` from inside the ``change_state`` service for
such a request, and the exception ends the node's executor (a respawned
walking controller died that way in a soak). Here the service is called for
real, in-process: the node must answer every request and keep running.
"""

from __future__ import annotations

import pytest
import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rclpy.executors import SingleThreadedExecutor

from udv_steering_ctrl.node import SteeringCtrlNode


@pytest.fixture
def graph():
    rclpy.init()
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
