"""A running node's parameters through its parameter services, as ``ros2 param`` reads and
sets them: for ``udv param get|set`` and for the live view's Parameters panel in Foxglove
(``udv_supervisor.foxglove_node``). Every parameter can be read; the tunable ones (the
controllers' gains, ``udv_msgs_py.node_tools.Retuning``) can be set while the node runs.

A parameter is named as foxglove_bridge names it, the fully qualified node, a dot, the
parameter: ``/udv_steering_ctrl.gains.kp0`` (a node name holds no dot, so the first one splits
them). The node checks a value as it checks any other: a read-only parameter, a value out of
range or one its controller cannot take is refused, and the reply is the value the node keeps
with a line per refusal giving the node's reason (a warning status in the live view, exit
status 1 for ``udv param``). A whole number, or a number YAML reads as text, for a parameter
of type double is sent as that double (:func:`as_type`).

A change made elsewhere (``udv param set``, ``ros2 param set``) reaches the live view's clients
that subscribed to that parameter: the bridge reads ``/parameter_events`` and hands the new
values to ``on_change``.

The callers call from threads of their own (the foxglove-sdk's; the live view's loop polls its
readers without an executor), so the service calls go through a node of the bridge's own whose
executor spins in a thread; a call waits at most ``timeout_s``.
"""

from __future__ import annotations

import threading
from typing import Any, Callable, Iterable

#: Between the node and the parameter in a Foxglove parameter name (foxglove_bridge's PARAM_SEP).
SEP = "."


def split_name(full: str) -> tuple[str, str]:
    """``/node.param.sub`` -> ``("/node", "param.sub")``; ``ValueError`` without both parts."""
    node, sep, name = full.partition(SEP)
    if not sep or not name or not node.strip("/"):
        raise ValueError(f"{full!r} is not NODE{SEP}PARAMETER (e.g. /udv_steering_ctrl{SEP}gains.kp0)")
    return qualified(node), name


def qualified(node: str) -> str:
    """``udv_steering_ctrl`` -> ``/udv_steering_ctrl`` (a node in the root namespace)."""
    return node if node.startswith("/") else "/" + node


def join_name(node: str, name: str) -> str:
    """The Foxglove name of ``node``'s parameter ``name``."""
    return f"{qualified(node)}{SEP}{name}"


def group(names: Iterable[str]) -> dict[str, list[str]]:
    """``{node: [parameter, ...]}`` of Foxglove names, in their order; ``ValueError`` on a bad one."""
    out: dict[str, list[str]] = {}
    for full in names:
        node, name = split_name(full)
        out.setdefault(node, []).append(name)
    return out


def _float_text(value: Any) -> float | None:
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return None
    return None


def as_type(value: Any, ptype: int) -> Any:
    """``value`` for a parameter of rcl type ``ptype``: a whole number where a double (array) is
    declared becomes that double, and so does a number YAML 1.1 reads as a string (``1e-3``:
    its floats need a dot, ``1.0e-3``); anything else is left for the node to judge."""
    from rcl_interfaces.msg import ParameterType as T

    if ptype == T.PARAMETER_DOUBLE:
        if isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        f = _float_text(value)
        return value if f is None else f
    if ptype == T.PARAMETER_DOUBLE_ARRAY and isinstance(value, list):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return value


class ParameterBridge:
    """Get and set the parameters of ``nodes`` (their names; module docstring)."""

    def __init__(self, nodes: Iterable[str], timeout_s: float = 5.0,
                 on_change: Callable[[list[tuple[str, Any]]], None] | None = None,
                 node_name: str = "udv_foxglove_params") -> None:
        import rclpy
        from rcl_interfaces.msg import ParameterEvent
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter_client import AsyncParameterClient
        from rclpy.qos import qos_profile_parameter_events

        self.timeout_s = timeout_s
        self.node = rclpy.create_node(node_name, start_parameter_services=False)
        self.clients = {qualified(n): AsyncParameterClient(self.node, qualified(n)) for n in nodes}
        #: Called (from the bridge's thread) with ``(Foxglove name, value)`` of the parameters a
        #: served node changed, whoever changed them (``udv param set``, ``ros2 param set``, the panel).
        self.on_change = on_change
        if on_change is not None:
            self.node.create_subscription(ParameterEvent, "/parameter_events", self._on_event,
                                          qos_profile_parameter_events)
        self._lock = threading.Lock()  # one request at a time: the SDK may call from several threads
        self._ex = SingleThreadedExecutor()
        self._ex.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=node_name, daemon=True)
        self._stop = threading.Event()
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            try:
                self._ex.spin_once(timeout_sec=0.1)
            except Exception:  # shutting down; never let the thread die loudly
                if self._stop.is_set():
                    return

    def _on_event(self, ev) -> None:
        """A ``/parameter_events`` message: the changed values of a served node to ``on_change``."""
        from rclpy.parameter import parameter_value_to_python

        if ev.node not in self.clients or not ev.changed_parameters:
            return
        try:
            self.on_change([(join_name(ev.node, p.name), parameter_value_to_python(p.value))
                            for p in ev.changed_parameters])
        except Exception:  # a client gone mid-call: the next change is sent again
            pass

    def _wait(self, fut, what: str):
        done = threading.Event()
        fut.add_done_callback(lambda _f: done.set())
        if not done.wait(self.timeout_s):
            raise TimeoutError(f"{what}: no answer within {self.timeout_s:g} s")
        return fut.result()

    def ready(self, node: str, timeout_s: float) -> bool:
        """Whether ``node``'s parameter services answer within ``timeout_s`` (discovery included)."""
        return self._client(qualified(node)).wait_for_services(timeout_sec=timeout_s)

    def _client(self, node: str):
        c = self.clients.get(node)
        if c is None:
            raise KeyError(f"{node} is not a node of this stack (the live view serves {', '.join(self.clients)})")
        return c

    def _values(self, node: str, names: list[str]) -> list[tuple[str, Any]]:
        """``(name, python value)`` of ``node``'s parameters that it has, in order."""
        from rcl_interfaces.msg import ParameterType
        from rclpy.parameter import parameter_value_to_python

        res = self._wait(self._client(node).get_parameters(names), f"{node} get_parameters")
        return [(n, parameter_value_to_python(v)) for n, v in zip(names, res.values)
                if v.type != ParameterType.PARAMETER_NOT_SET]

    def get(self, full_names: list[str]) -> list[tuple[str, Any]]:
        """``(Foxglove name, value)`` of the named parameters, or of every parameter of every node
        that is up when ``full_names`` is empty (the Parameters panel's first request)."""
        with self._lock:
            if full_names:
                wanted = group(full_names)
            else:
                wanted = {}
                for node, c in self.clients.items():
                    if c.services_are_ready():
                        res = self._wait(c.list_parameters(), f"{node} list_parameters")
                        wanted[node] = sorted(res.result.names)
            out = []
            for node, names in wanted.items():
                if node in self.clients and self.clients[node].services_are_ready():
                    out += [(join_name(node, n), v) for n, v in self._values(node, names)]
            return out

    def set(self, values: list[tuple[str, Any]]) -> tuple[list[tuple[str, Any]], list[str]]:
        """Set ``(Foxglove name, value)`` pairs, each on its own (as ``ros2 param set``); returns the
        values the nodes hold afterwards and a line per refusal (``/node.name = v: reason``)."""
        from rcl_interfaces.msg import ParameterType
        from rclpy.parameter import Parameter


        refused: list[str] = []
        with self._lock:
            by_node: dict[str, list[tuple[str, Any]]] = {}
            for full, v in values:
                node, name = split_name(full)
                by_node.setdefault(node, []).append((name, v))
            held = []
            for node, pairs in by_node.items():
                c = self._client(node)
                names = [n for n, _ in pairs]
                # An undeclared name has no descriptor in the answer, or one of type NOT_SET.
                desc = {d.name: d for d in
                        self._wait(c.describe_parameters(names), f"{node} describe_parameters").descriptors}
                params = []
                for n, v in pairs:
                    d = desc.get(n)
                    if d is None or d.type == ParameterType.PARAMETER_NOT_SET:
                        refused.append(f"{join_name(node, n)}: {node} has no such parameter (udv params lists them)")
                    else:
                        params.append(Parameter(n, value=as_type(v, d.type)))
                if params:
                    res = self._wait(c.set_parameters(params), f"{node} set_parameters").results
                    refused += [f"{join_name(node, p.name)} = {p.value!r}: {r.reason}"
                                for p, r in zip(params, res) if not r.successful]
                held += [(join_name(node, n), v) for n, v in self._values(node, names)]
            return held, refused

    def close(self) -> None:
        """Stop the spinning thread and destroy the node."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._ex.shutdown()
        self.node.destroy_node()
