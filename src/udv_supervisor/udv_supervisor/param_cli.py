"""``udv param get|set NODE NAME [VALUE]``: a running node's parameter, through its parameter
services (``udv_supervisor.param_client``), as ``ros2 param get`` / ``ros2 param set`` do (the
ROS 2 from pip has no ``ros2`` command line). The controllers take their gains while they run
(``udv params`` marks them tunable; ``udv_msgs_py.node_tools.Retuning``); every other
parameter is read-only and the node says so.

VALUE is read as YAML, as ``ros2 param set`` reads it (``60``, ``0.5``, ``true``, ``[1, 2]``);
for a parameter of type double a whole number (``60``) or a number YAML reads as text
(``1e-3``) is taken as that double (``param_client.as_type``), which ``ros2 param set`` refuses
as the wrong type. Exit status: 0 done, 1 the node refused or did not answer, 2 a bad argument.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

#: How long ``udv param`` waits for the node's parameter services [s] (discovery included).
WAIT_S = 10.0


class ParamCliError(RuntimeError):
    """The node is not there, has no such parameter or refused the value: what to print."""


def parse_value(text: str) -> Any:
    """VALUE as ``ros2 param set`` reads it: YAML; a list stays a list (``ValueError`` for a
    mapping or a null, which no parameter holds)."""
    import yaml

    try:
        v = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"VALUE {text!r} is not YAML: {exc}") from exc
    if v is None or isinstance(v, dict):
        raise ValueError(f"VALUE {text!r} is not a parameter value (a number, bool, string or list)")
    return v


def run(action: str, node_name: str, name: str, text: str | None = None, wait_s: float = WAIT_S) -> str:
    """Get or set ``name`` on ``node_name`` (``udv_supervisor.param_client``); the line to print,
    or :class:`ParamCliError`."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from udv_supervisor.param_client import ParameterBridge, join_name, qualified

    value = parse_value(text) if action == "set" else None
    target = qualified(node_name)
    full = join_name(target, name)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    bridge = None
    try:
        bridge = ParameterBridge([target], timeout_s=wait_s, node_name="udv_param")
        if not bridge.ready(target, wait_s):
            raise ParamCliError(f"no node {target} answered on ROS_DOMAIN_ID {bridge.node.context.get_domain_id()} "
                                f"within {wait_s:g} s (is the graph running there? udv param --domain-id N)")
        try:
            if action == "get":
                held = bridge.get([full])
                if not held:
                    raise ParamCliError(f"{target} has no parameter {name!r} (udv params lists them)")
            else:
                held, refused = bridge.set([(full, value)])
                if refused:
                    raise ParamCliError(f"refused {refused[0]}")
                if not held:  # set, then gone: the node stopped in between
                    raise ParamCliError(f"{target} did not say what {name} holds now")
        except TimeoutError as exc:
            raise ParamCliError(str(exc)) from exc
        return f"{target} {name} = {held[0][1]!r}"
    finally:
        if bridge is not None:
            bridge.close()
        rclpy.try_shutdown()


def cmd_param(a: argparse.Namespace) -> int:
    """CLI entry (see :func:`add_parser`)."""
    if a.action == "set" and a.value is None:
        print("udv param set: VALUE is missing (udv param set NODE NAME VALUE)", file=sys.stderr)
        return 2
    if a.action == "get" and a.value is not None:
        print("udv param get: takes no VALUE", file=sys.stderr)
        return 2
    if a.domain_id is not None:
        if not 0 <= a.domain_id <= 232:
            print(f"udv param: --domain-id must be in 0..232, not {a.domain_id}", file=sys.stderr)
            return 2
        os.environ["ROS_DOMAIN_ID"] = str(a.domain_id)
    try:
        print(run(a.action, a.node, a.name, a.value, a.wait))
    except ValueError as exc:
        print(f"udv param {a.action}: {exc}", file=sys.stderr)
        return 2
    except ParamCliError as exc:
        print(f"udv param {a.action}: {exc}", file=sys.stderr)
        return 1
    return 0


def add_parser(sub: "argparse._SubParsersAction") -> None:
    """Register ``udv param`` on the CLI's subparsers."""
    p = sub.add_parser("param", help="get or set a running node's parameter (a controller's gains while it runs)")
    p.add_argument("action", choices=["get", "set"])
    p.add_argument("node", help="node name, e.g. udv_steering_ctrl")
    p.add_argument("name", help="parameter, e.g. gains.kp0")
    p.add_argument("value", nargs="?", help="set: the new value, read as YAML")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the graph (default: the environment's)")
    p.add_argument("--wait", type=float, default=WAIT_S, help=f"seconds to wait for the node (default {WAIT_S:g})")
    p.set_defaults(func=cmd_param)
