"""udv_compose: the composable nodes resolve to the factories each node's own main uses."""

from __future__ import annotations

import pytest

from udv_steering_ctrl import node as steering_node
from udv_supervisor import compose
from udv_supervisor.launcher import COMPOSED


def test_every_composed_node_has_its_own_factory():
    members = {n for group in COMPOSED.values() for n in group}
    assert members == set(compose.FACTORIES)
    assert compose.factory("udv_steering_ctrl") == steering_node.SteeringCtrlNode.configured
    for name in members:
        assert callable(compose.factory(name))


@pytest.mark.parametrize("argv, why", [
    ([], "name the nodes"),
    (["udv_supervisor", "udv_supervisor"], "named twice"),
    (["udv_recorder", "--ros-args"], "cannot compose 'udv_recorder'"),
])
def test_bad_command_lines_are_clear_errors(argv, why, capsys):
    with pytest.raises(SystemExit) as exc:
        compose.main(argv)
    assert exc.value.code == 2 and why in capsys.readouterr().err
