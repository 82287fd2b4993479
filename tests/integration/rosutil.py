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
def node_process(name: str, params: dict[str, str] | None = None, log: Path | None = None):
    args = [executable(name), "--ros-args"]
    for k, v in (params or {}).items():
        args += ["-p", f"{k}:={v}"]
    out = open(log, "w") if log else subprocess.DEVNULL
    proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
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
