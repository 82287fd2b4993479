"""Test helpers: real node processes and an in-test rclpy node.

Processes are always stopped (SIGINT, then SIGKILL) by the context manager,
even when the test fails. The in-test node lives in its own rclpy Context.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import time
from pathlib import Path
from typing import Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from udv_supervisor.launcher import executable


@contextlib.contextmanager
def node_process(name: str, params: dict[str, str] | None = None, log: Path | None = None, *,
                 preexec_fn: Callable[[], None] | None = None):
    args = [executable(name), "--ros-args"]
    for k, v in (params or {}).items():
        args += ["-p", f"{k}:={v}"]
    out = open(log, "w") if log else subprocess.DEVNULL
    proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, start_new_session=True,
                            preexec_fn=preexec_fn)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
        if log:
            out.close()


class Probe:
    """An rclpy node in a private context, stepped explicitly."""

    def __init__(self, name: str = "udv_test_probe") -> None:
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.received: dict[str, list] = {}

    def pub(self, topic):
        return self.node.create_publisher(topic.msg_class, topic.name, topic.qos_profile)

    def collect(self, topic) -> list:
        box = self.received.setdefault(topic.name, [])
        self.node.create_subscription(topic.msg_class, topic.name, box.append, topic.qos_profile)
        return box

    def spin_until(self, cond: Callable[[], bool], timeout: float = 20.0) -> bool:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if cond():
                return True
            self.ex.spin_once(timeout_sec=0.01)
        return cond()

    def spin_for(self, seconds: float) -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            self.ex.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


def diag_values(arrays: list, name: str) -> dict[str, str]:
    """Latest key-values of the status ``name`` in collected DiagnosticArrays."""
    vals: dict[str, str] = {}
    for arr in arrays:
        for st in arr.status:
            if st.name == name:
                vals = {kv.key: kv.value for kv in st.values}
    return vals


def assert_sliders_on_rail(positions, where: str = "") -> float:
    """Every slider position (rows [x, y]) inside the soft limits, never at a hard stop; returns max |y|.

    The tolerance on the soft limit is the lower computer's rail guard's braking overshoot in discrete
    time (< 0.3 mm at 200 Hz): 1 mm.
    """
    import numpy as np

    from udv_model.params import DEFAULT_SLIDER

    p = np.abs(np.asarray(positions, float).reshape(-1, 2))
    top = float(p.max()) if p.size else 0.0
    assert top < DEFAULT_SLIDER.x.hard_stop, f"{where}: slider at the hard stop ({top:.4f} m)"
    assert top <= DEFAULT_SLIDER.x.soft_limit + 1e-3, f"{where}: slider beyond the soft limit ({top:.4f} m)"
    return top


def launcher_children(ppid: int) -> dict[str, int]:
    """Node name -> pid of the processes ``udv launch`` (pid ``ppid``) started."""
    from udv_supervisor.launcher import children

    return {name: pid for pid, names in children(ppid) for name in names if name.startswith("udv_")}


def activate(probe: Probe, node: str, timeout: float = 30.0) -> None:
    """Activate lifecycle node ``node`` through its ``change_state`` service, as the supervisor
    does, until ``get_state`` says it is active.

    A service response can be lost at start-up: the server's response writer has not yet
    matched the client's reader when the request is answered, and rmw_fastrtps drops it
    ("failed to send response (timeout): client will not receive response"; seen once in CI,
    the node active and the client waiting). An unanswered call is therefore followed by a
    state query, and the call made again only while the node is not active."""
    from lifecycle_msgs.msg import State, Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    change = probe.node.create_client(ChangeState, f"/{node}/change_state")
    get = probe.node.create_client(GetState, f"/{node}/get_state")
    t0 = time.monotonic()
    assert probe.spin_until(lambda: change.service_is_ready() and get.service_is_ready(), timeout), \
        f"no lifecycle services of {node}"
    while time.monotonic() - t0 < timeout:
        req = ChangeState.Request()
        req.transition.id = Transition.TRANSITION_ACTIVATE
        fut = change.call_async(req)
        if probe.spin_until(lambda: fut.done(), 3.0):
            assert fut.result().success, f"{node} refused to activate"
            return
        state = get.call_async(GetState.Request())
        if probe.spin_until(lambda: state.done(), 3.0) and \
                state.result().current_state.id == State.PRIMARY_STATE_ACTIVE:
            return  # activated; only the answer was lost
    raise AssertionError(f"{node} not active within {timeout} s")
