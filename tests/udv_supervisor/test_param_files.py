"""Every node's parameters in one registry, and a parameter file checked against it before a launch."""

import importlib
from pathlib import Path

import pytest
import rclpy

from udv_model.config import ParameterError
from udv_supervisor import param_files
from udv_supervisor.launcher import LaunchConfig, LaunchError, check

DOCS = Path(__file__).resolve().parents[2] / "docs" / "params"
NODE_CLASSES = {"udv_supervisor": "udv_supervisor.node:SupervisorNode",
                "udv_steering_ctrl": "udv_steering_ctrl.node:SteeringCtrlNode",
                "udv_walking_ctrl": "udv_walking_ctrl.node:WalkingCtrlNode",
                "udv_sim_bridge": "udv_sim_bridge.node:SimBridgeNode",
                "udv_driver": "udv_sim_bridge.driver_node:DriverNode",
                "udv_recorder": "udv_supervisor.recorder_node:RecorderNode",
                "udv_foxglove": "udv_supervisor.foxglove_node:FoxgloveNode"}


def test_the_registry_names_every_node():
    assert set(NODE_CLASSES) == set(param_files.NODES)


@pytest.mark.parametrize("name", sorted(NODE_CLASSES))
def test_the_registry_is_what_each_node_declares(name, tmp_path):
    """Built in this process, each node declares exactly the registry's parameters: a node
    that gains a parameter class the registry lacks would have its file entries refused."""
    module, _, cls = NODE_CLASSES[name].partition(":")
    rclpy.init(args=["--ros-args", "-p", f"output:={tmp_path / 'bag'}", "-p", "port:=0"]
               if name in ("udv_recorder", "udv_foxglove") else None)
    try:
        node = getattr(importlib.import_module(module), cls)()
        try:
            assert set(node._parameters) == param_files.declared(name)
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def _file(tmp_path, text: str) -> Path:
    f = tmp_path / "p.yaml"
    f.write_text(text)
    return f


def test_the_shipped_parameter_files_pass(tmp_path):
    files = sorted(DOCS.glob("*.yaml"))
    assert files
    for f in files:
        assert param_files.check_file(f) == [], f


@pytest.mark.parametrize("text, named", [
    ("udv_steering_ctrl:\n  ros__parameters:\n    gains:\n      kp: 3.0\n", "udv_steering_ctrl: unknown parameter(s): gains.kp"),
    ("/udv_walking_ctrl:\n  ros__parameters:\n    vufc_x:\n      k_e: -1.0\n", "vufc_x.k_e"),
    ("udv_supervisor:\n  ros__parameters:\n    control_rate_hz: 0.5\n", "control_rate_hz"),
    ("/**:\n  ros__parameters:\n    control_rat_hz: 500.0\n", "'/**': control_rat_hz is no parameter of any node"),
    ("/**:\n  ros__parameters:\n    control_rate_hz: 0.5\n", "control_rate_hz': 0.5 is below"),
    ("udv_driver:\n  ros__parameters:\n    use_sim_time: 1\n", "use_sim_time"),
    ("udv_steering_ctrl:\n  ros__parameters: 5\n", "ros__parameters must be a mapping"),
    ("udv_steering_ctrl: [1, 2\n", "not valid YAML"),
])
def test_a_bad_file_is_refused_naming_the_parameter(tmp_path, text, named):
    with pytest.raises(ParameterError) as exc:
        param_files.check_file(_file(tmp_path, text))
    assert named in str(exc.value)
    with pytest.raises(LaunchError, match="parameter file"):  # udv launch stops before starting anything
        check(LaunchConfig("steady-turn", params_file=_file(tmp_path, text)))


def test_a_file_for_every_node_and_other_nodes_too(tmp_path):
    """``/**`` reaches the nodes that declare the name; a section of a node the stack does
    not have is reported, not refused; a binary file is unreadable, said as such."""
    f = _file(tmp_path, "/**:\n  ros__parameters:\n    control_rate_hz: 500.0\n    use_sim_time: true\n"
                        "other_robot_node:\n  ros__parameters:\n    x: 1\n")
    notes = param_files.check_file(f)
    assert len(notes) == 1 and "'other_robot_node' is for no node of this stack" in notes[0]
    assert check(LaunchConfig("steady-turn", params_file=f)) == notes
    f.write_bytes(b"\x00\xff\xfe")
    with pytest.raises(ParameterError, match="cannot be read"):
        param_files.check_file(f)


def test_the_library_loops_read_a_file_once(tmp_path, monkeypatch):
    """``views`` gives each node's view of one reading (a loop standing in for three nodes
    sees one version of the file), each what ``node_values`` gives that node alone."""
    from udv_model import config
    from udv_supervisor.loop import params_from_file

    f = _file(tmp_path, "/**:\n  ros__parameters:\n    control_rate_hz: 500.0\n"
                        "udv_supervisor:\n  ros__parameters:\n    core:\n      flags:\n        debounce_s: 0.3\n")
    nodes = ("udv_steering_ctrl", "udv_supervisor", "udv_sim_bridge")
    alone = [param_files.node_values(f, n) for n in nodes]
    reads = []
    real = config.load_sections
    monkeypatch.setattr(config, "load_sections", lambda path: reads.append(path) or real(path))
    assert list(param_files.views(f, *nodes)) == alone and len(reads) == 1
    assert alone[0] == {"control_rate_hz": 500.0} and alone[1]["core.flags.debounce_s"] == 0.3
    steering, supervisor, plant = params_from_file(str(f))
    assert len(reads) == 2  # one more reading for the three nodes' parameters
    assert steering.control_rate_hz == plant.control_rate_hz == 500.0 and supervisor.flags.debounce_s == 0.3
    assert param_files.views(None, *nodes) == ({}, {}, {})


def test_a_node_started_by_hand_names_what_it_ignores(tmp_path):
    """Without the launcher's check, a node warns about given parameters it does not declare."""
    from udv_msgs_py.node_tools import undeclared
    from udv_sim_bridge.driver_node import DriverNode

    f = _file(tmp_path, "udv_driver:\n  ros__parameters:\n    rate_hzz: 3.0\n    rate_hz: 50.0\n")
    rclpy.init(args=["--ros-args", "--params-file", str(f), "-p", "scenari:=walk"])
    try:
        node = DriverNode()
        try:
            assert undeclared(node) == ["rate_hzz", "scenari"]
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_the_markdown_tables_keep_their_columns(capsys):
    """A literal bar in a description (``|front-wheel angle|``, ``|u| <= voltage limit``) split
    its row into extra cells: ``udv params`` and ``udv topics`` escape it."""
    import re

    from udv_supervisor import cli

    for cmd, cells in (("params", 7), ("topics", 9)):
        assert cli.main([cmd]) == 0
        rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("| ")]
        assert rows
        for row in rows:
            assert len(re.split(r"(?<!\\)\|", row)) - 2 == cells, (cmd, row)
