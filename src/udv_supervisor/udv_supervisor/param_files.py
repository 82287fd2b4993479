"""Every node's declared parameters in one place, and a parameter file checked against them.

Each node declares its parameters from frozen dataclasses (``node_tools.declare_and_load``);
:data:`NODES` names those classes per node, for ``udv params`` and for :func:`check_file`.

rclpy ignores a parameter in a file that its node never declares, so a misspelt name
(``gains.kp`` for ``gains.kp0``) runs the graph on the default without a word, where ``udv
sim`` refuses the same file (``config.build``: unknown names are an error). ``udv launch``
and ``udv sim-bridge`` therefore check the file before they start anything
(``launcher.check``): in a section of one of the stack's nodes, every name must be one of
that node's parameters and every value within its range; in ``/**`` (every node), every
name must be some node's parameter. A section for a node the stack does not have is not an
error (a robot's file may hold other nodes too), only reported.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from udv_model import config
from udv_model.config import ParameterError

#: Node name -> its parameter classes ("module:Class"), in the order the node declares them.
NODES: dict[str, tuple[str, ...]] = {
    "udv_supervisor": ("udv_supervisor.node_params:SupervisorNodeParams",),
    "udv_steering_ctrl": ("udv_steering_ctrl.controller:SteeringParams", "udv_steering_ctrl.node_params:SteeringNodeParams"),
    "udv_walking_ctrl": ("udv_walking_ctrl.controller:WalkingParams",
                         "udv_walking_ctrl.node_params:WalkingNodeParams"),
    "udv_sim_bridge": ("udv_sim_bridge.node_params:SimBridgeParams",),
    "udv_driver": ("udv_sim_bridge.driver_node:DriverParams",),
    "udv_recorder": ("udv_supervisor.recorder_node:RecorderParams",),
    "udv_foxglove": ("udv_supervisor.foxglove_node:FoxgloveParams",),
}

#: Parameters every rclpy node has (rclpy declares them itself; Jazzy).
ROS_PARAMETERS = ("use_sim_time", "start_type_description_service")


def param_classes(node: str) -> tuple[type, ...]:
    """The parameter classes of ``node`` (a key of :data:`NODES`)."""
    out = []
    for ref in NODES[node]:
        module, _, name = ref.partition(":")
        out.append(getattr(importlib.import_module(module), name))
    return tuple(out)


def declared(node: str) -> set[str]:
    """Every parameter name ``node`` declares, rclpy's own included."""
    names = set(ROS_PARAMETERS)
    for cls in param_classes(node):
        names.update(n for n, _tp, _f in config.flat_fields(cls))
    return names


def check_values(node: str, values: dict) -> None:
    """Build ``node``'s parameter classes from flat ``values`` (names it does not declare are
    an error); :class:`ParameterError` naming the parameter."""
    known = declared(node)
    unknown = sorted(set(values) - known)
    if unknown:
        raise ParameterError(f"unknown parameter(s): {', '.join(unknown)}")
    for name in ROS_PARAMETERS:
        if name in values and not isinstance(values[name], bool):
            raise ParameterError(f"parameter '{name}': expected a bool, got {values[name]!r}")
    for cls in param_classes(node):
        names = {n for n, _tp, _f in config.flat_fields(cls)}
        config.build(cls, {k: v for k, v in values.items() if k in names})


def check_file(path: str | Path) -> list[str]:
    """Check a parameter file against the stack's nodes (module docstring). Returns what is
    worth saying but no error (sections for nodes the stack does not have); raises
    :class:`ParameterError` naming the file, the section and the parameter."""
    sections = config.load_sections(path)
    every = sections.get("/**", {})
    anyone = set().union(*(declared(n) for n in NODES))
    stray = sorted(set(every) - anyone)
    if stray:
        raise ParameterError(f"parameter file {path}, section '/**': {', '.join(stray)} is no parameter of "
                             f"any node ({', '.join(NODES)})")
    notes = [f"parameter file {path}: section '{key}' is for no node of this stack ({', '.join(NODES)}); "
             f"not checked" for key in sections if key != "/**" and key.removeprefix("/") not in NODES]
    for node in NODES:
        _checked_view(sections, node, path)
    return notes


def _checked_view(sections: dict, node: str, path) -> dict:
    """``node``'s parameters in a file's ``sections``, as rcl hands them to it: ``/**`` and
    its own section (``NAME`` or ``/NAME``), the own section winning; of ``/**`` only the
    names the node declares (the rest are other nodes'). Checked (:func:`check_values`)."""
    mine = declared(node)
    values = {k: v for k, v in sections.get("/**", {}).items() if k in mine}
    values.update(sections.get(node, {}))
    values.update(sections.get("/" + node, {}))
    try:
        check_values(node, values)
    except ParameterError as exc:
        raise ParameterError(f"parameter file {path}, {node}: {exc}") from None
    return values


def node_values(params_file: str | Path | None, node: str) -> dict:
    """``node``'s flat parameters in a parameter file, as the node reads them: its own section
    over ``/**``, of which only the names it declares apply; checked (:func:`check_values`,
    :class:`ParameterError` naming the file and the parameter). None: no file, no values."""
    return views(params_file, node)[0]


def views(params_file: str | Path | None, *nodes: str) -> tuple[dict, ...]:
    """:func:`node_values` of each of ``nodes``, from one reading of the file (a library loop
    that stands in for several nodes sees one version of it)."""
    if params_file is None:
        return tuple({} for _ in nodes)
    sections = config.load_sections(params_file)
    return tuple(_checked_view(sections, node, params_file) for node in nodes)


def of_class(cls: type, values: dict, prefix: str = "", **overrides: Any) -> object:
    """``cls`` built from the ``values`` under ``prefix`` (``"plant."``: the sim bridge's plant
    group) and ``overrides`` (flat names), names of other classes left out."""
    names = {n for n, _tp, _f in config.flat_fields(cls)}
    picked = {k[len(prefix):]: v for k, v in values.items() if k.startswith(prefix) and k[len(prefix):] in names}
    picked.update(overrides)
    return config.build(cls, picked)
