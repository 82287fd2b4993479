"""udv_compose: several of the project's nodes in one process (``udv launch --compose``).

The ROS 2 way of running nodes together is a component container: the
nodes stay separate nodes (own names, parameters, topics, lifecycle), but
share one process and one executor. Here that is the onboard computer's
nodes (supervisor, steering and walking controllers) in one process and
the lower computer's (scenario driver, sim bridge) in another, so a
lockstep step crosses a process boundary twice, as the bare ping-pong of
``make bench`` does, instead of three times and between five processes
on two cores. The topic contract is unchanged.

The nodes of the process share one reader per topic they read and one
``/clock`` reader (:mod:`udv_msgs_py.shared_readers`), on a node named
after the process (``--hub NAME``, default ``udv_compose``): a message
that several nodes read is delivered to the process once, and a message
that only this process reads goes from node to node without the
middleware (``shared_readers.LocalPublisher``; ``UDV_LOCAL_DELIVERY=0``
publishes everything, which ``udv launch --compose`` sets:
``udv_supervisor.launcher.run_env``).

Usage: ``udv_compose [--hub NAME] udv_supervisor udv_steering_ctrl [...]
--ros-args --params-file F``. Per-node parameters come in the params
files (sections named after the nodes), since a ``-p`` on the command
line would reach every node of the process.
"""

from __future__ import annotations

import importlib
import sys
from typing import Callable, NoReturn

from rclpy.node import Node

from udv_model.config import PARAMETER_ERROR_EXIT
from udv_msgs_py.node_tools import exit_process, run_nodes

#: Node name -> (module, factory attribute path): the same factories as each node's own ``main``.
FACTORIES: dict[str, tuple[str, str]] = {
    "udv_supervisor": ("udv_supervisor.node", "SupervisorNode"),
    "udv_steering_ctrl": ("udv_steering_ctrl.node", "SteeringCtrlNode.configured"),
    "udv_walking_ctrl": ("udv_walking_ctrl.node", "WalkingCtrlNode.configured"),
    "udv_driver": ("udv_sim_bridge.driver_node", "DriverNode"),
    "udv_sim_bridge": ("udv_sim_bridge.node", "SimBridgeNode"),
}


def factory(name: str) -> Callable[[], Node]:
    """The factory that builds node ``name``; ValueError for a name that cannot be composed."""
    if name not in FACTORIES:
        raise ValueError(f"cannot compose {name!r}: composable nodes are {', '.join(FACTORIES)}")
    module, path = FACTORIES[name]
    obj = importlib.import_module(module)
    for part in path.split("."):
        obj = getattr(obj, part)
    return obj


def main(argv: list[str] | None = None) -> NoReturn:
    """``udv_compose``: the named nodes in this process (``node_tools.run_nodes``); exits with its
    code, :data:`PARAMETER_ERROR_EXIT` for a bad command line."""
    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    names, ros_args = argv[:cut], argv[cut:]
    hub = "udv_compose"
    if names[:1] == ["--hub"]:
        if len(names) < 2:
            print("udv_compose: --hub needs a node name", file=sys.stderr)
            sys.exit(PARAMETER_ERROR_EXIT)
        hub, names = names[1], names[2:]
    if not names:
        print("udv_compose: name the nodes to run, e.g. udv_compose --hub udv_onboard udv_supervisor "
              "udv_steering_ctrl --ros-args ...", file=sys.stderr)
        sys.exit(PARAMETER_ERROR_EXIT)
    if len(set(names)) != len(names):
        print(f"udv_compose: a node is named twice in {' '.join(names)}", file=sys.stderr)
        sys.exit(PARAMETER_ERROR_EXIT)
    try:
        factories = [factory(n) for n in names]
    except ValueError as exc:
        print(f"udv_compose: {exc}", file=sys.stderr)
        sys.exit(PARAMETER_ERROR_EXIT)
    exit_process(run_nodes(factories, ["udv_compose", *ros_args], hub_name=hub))


if __name__ == "__main__":
    main()
