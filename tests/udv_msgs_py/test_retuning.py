"""``ros2 param set`` on a running controller node: its gains change, everything else is refused.

The request goes through the node's real parameter service (``rclpy.parameter_client``, what
``ros2 param set`` calls), in-process: the node and a client in one executor.
"""

from __future__ import annotations

import contextlib
import math

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from udv_steering_ctrl.node import SteeringCtrlNode
from udv_walking_ctrl.node import WalkingCtrlNode


@contextlib.contextmanager
def _node(cls):
    rclpy.init()
    node = cls.configured()
    client_node = rclpy.create_node("udv_test_param_client")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    ex.add_node(client_node)
    client = AsyncParameterClient(client_node, node.get_name())
    try:
        assert client.wait_for_services(timeout_sec=10.0)
        yield node, client, ex
    finally:
        ex.shutdown()
        node.destroy_node()
        client_node.destroy_node()
        rclpy.try_shutdown()


def _set(client, ex, atomically: bool = False, **values) -> list:
    """Set ``values`` (dots as ``__``) through the service (``set_parameters``: one at a time, as
    ``ros2 param set`` does; ``set_parameters_atomically``: all or none); the results."""
    params = [Parameter(k.replace("__", "."), value=v) for k, v in values.items()]
    fut = (client.set_parameters_atomically if atomically else client.set_parameters)(params)
    ex.spin_until_future_complete(fut, timeout_sec=10.0)
    assert fut.done(), "no answer"
    res = fut.result()
    return [res.result] if atomically else list(res.results)


@pytest.fixture
def steering():
    with _node(SteeringCtrlNode) as g:
        yield g


def test_a_steering_gain_set_while_running_reaches_the_controller(steering):
    node, client, ex = steering
    assert node.diag.values["retunes"] == "0"
    (r,) = _set(client, ex, gains__k_u=45.0)
    assert r.successful, r.reason
    assert node.params.gains.k_u == 45.0 and node.ctrl.p.gains.k_u == 45.0 and node.ctrl.pid.g.k_u == 45.0
    assert node.get_parameter("gains.k_u").value == 45.0
    assert node.diag.values["retunes"] == "1" and node.diag.values["retuned.gains.k_u"].startswith("45.0 at t=")
    # Two atomically: one retune; one of them refused: neither.
    (r,) = _set(client, ex, atomically=True, gains__kp0=0.9, gains__k_e=60.0)
    assert r.successful, r.reason
    assert (node.ctrl.pid.g.kp0, node.ctrl.pid.g.k_e) == (0.9, 60.0) and node.diag.values["retunes"] == "2"
    (r,) = _set(client, ex, atomically=True, gains__kp0=1.5, gains__integral_band=0.5)  # band beyond 0.1
    assert not r.successful and "integral_band" in r.reason, r.reason
    assert node.ctrl.pid.g.kp0 == 0.9 and node.get_parameter("gains.kp0").value == 0.9


@pytest.mark.parametrize("values,why", [
    ({"controller": "pid"}, "read-only"),
    ({"k_desired": 0.003}, "read-only"),
    ({"gains__k_u": -1.0}, "range"),            # rclpy's range check (the descriptor)
    ({"gains__k_u": 50}, "type"),               # an integer for a double
    ({"gains__k_u": math.nan}, "range"),
    ({"gains__k_u": math.inf}, "range"),
])
def test_a_steering_request_that_is_refused_changes_nothing(steering, values, why):
    node, client, ex = steering
    before = node.params
    results = _set(client, ex, **values)
    assert not any(r.successful for r in results)
    assert why.lower() in " ".join(r.reason for r in results).lower(), [r.reason for r in results]
    assert node.params is before and node.ctrl.p is before and node.diag.values["retunes"] == "0"


@pytest.fixture
def walking():
    with _node(WalkingCtrlNode) as g:
        yield g


def test_walking_gains_are_tunable_and_a_value_the_controller_cannot_take_is_refused(walking):
    node, client, ex = walking
    ctrl = node.stepper.ctrl
    assert all(r.successful for r in _set(client, ex, pid__kp=40.0, adrc_x__omega_c=30.0))  # two retunes
    assert node.params.pid.kp == 40.0 and ctrl.p.pid.kp == 40.0 and node.stepper.p is node.params
    assert ctrl._axes[0].adrc.params.omega_c == 30.0
    # In its range, but beyond what the slider's travel allows (WalkingParams.validate): named.
    before = node.params
    (r,) = _set(client, ex, vufc_x__k_y=0.5)
    assert not r.successful and "vufc_x.k_y" in r.reason and "soft_limit" in r.reason, r.reason
    # Below the control period: the TD needs h0 >= dt.
    (r,) = _set(client, ex, adrc_y__td_h0=1e-4)
    assert not r.successful and "td_h0" in r.reason, r.reason
    (r,) = _set(client, ex, levels_file="table1")
    assert not r.successful and "read-only" in r.reason.lower(), r.reason
    assert node.params is before and ctrl.p is before and node.diag.values["retunes"] == "2"
