"""The live view's parameter names (foxglove_bridge's ``/node.parameter``) and its switch."""

from __future__ import annotations

import pytest
import rclpy

from udv_supervisor.param_client import group, join_name, split_name


@pytest.mark.parametrize("full,node,name", [
    ("/udv_steering_ctrl.gains.kp0", "/udv_steering_ctrl", "gains.kp0"),
    ("udv_walking_ctrl.adrc_x.omega_c", "/udv_walking_ctrl", "adrc_x.omega_c"),
    ("/robot2/udv_supervisor.use_sim_time", "/robot2/udv_supervisor", "use_sim_time"),
])
def test_a_name_splits_at_its_first_dot_and_joins_back(full, node, name):
    assert split_name(full) == (node, name)
    assert join_name(*split_name(full)) == (full if full.startswith("/") else "/" + full)


@pytest.mark.parametrize("bad", ["gains", "/udv_steering_ctrl.", ".gains.kp0", "/.x", ""])
def test_a_name_without_a_node_and_a_parameter_is_refused(bad):
    with pytest.raises(ValueError, match="NODE.PARAMETER"):
        split_name(bad)


def test_names_group_by_node_in_order():
    assert group(["/a.x", "/b.y", "/a.z.w"]) == {"/a": ["x", "z.w"], "/b": ["y"]}


@pytest.mark.parametrize("serve", [True, False])
def test_the_live_view_serves_parameters_unless_told_not_to(serve):
    from udv_supervisor.foxglove_node import FoxgloveNode

    rclpy.init(args=["--ros-args", "-p", "port:=0", "-p", f"parameters:={str(serve).lower()}"])
    node = None
    try:
        node = FoxgloveNode()
        assert (node.listener.params is not None) == serve
        node.tick_diag()
        assert ("parameters.gets" in node.diag.values) == serve
    finally:
        if node is not None:
            node.close()
            assert node.listener.params is None
            node.destroy_node()
        rclpy.try_shutdown()
