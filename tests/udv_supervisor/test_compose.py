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


@pytest.mark.parametrize("name", sorted(compose.FACTORIES))
def test_composed_factory_is_the_one_the_nodes_own_main_runs(name, monkeypatch):
    """``udv_compose`` builds each node as its console script does: what ``main()`` hands to
    ``run_node`` is the factory of ``compose.FACTORIES`` (so the two cannot drift apart)."""
    import importlib

    module = importlib.import_module(compose.FACTORIES[name][0])
    seen = []
    monkeypatch.setattr(module, "run_node", lambda f, args=None: seen.append(f) or 0)
    with pytest.raises(SystemExit):
        module.main([])
    assert seen == [compose.factory(name)]


@pytest.mark.parametrize("argv, why", [
    ([], "name the nodes"),
    (["udv_supervisor", "udv_supervisor"], "named twice"),
    (["udv_recorder", "--ros-args"], "cannot compose 'udv_recorder'"),
    (["--hub"], "--hub needs a node name"),
    (["--hub", "udv_onboard", "--ros-args"], "name the nodes"),
])
def test_bad_command_lines_are_clear_errors(argv, why, capsys):
    with pytest.raises(SystemExit) as exc:
        compose.main(argv)
    assert exc.value.code == 2 and why in capsys.readouterr().err
