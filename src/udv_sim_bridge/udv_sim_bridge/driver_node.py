"""udv_driver: plays a scenario's driver inputs on ``/udv/cmd_drive``.

It stands for the human driver (or a mission planner): speed, front-wheel
angle and the stability-control switch as functions of time. In lockstep it
answers every ``/clock`` tick with the command for that time, so the sim
bridge gets exactly one driver command per step; in real time it publishes
at the control rate on the wall clock.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from rclpy.node import Node

from udv_model.config import param
from udv_model.params import DEFAULT_VEHICLE
from udv_msgs_py import convert, shared_readers
from udv_msgs_py.health import AWAIT_READERS_DESC
from udv_msgs_py.node_tools import Diagnostics, declare_and_load, hold_first_publish, exit_process, run_node
from udv_msgs_py.patched_bytes import DriveCmdBytes
from udv_msgs_py.topics import topic
from udv_sim_bridge.scenarios import SCENARIOS, by_name


@dataclass(frozen=True)
class DriverParams:
    """The driver node's parameters."""

    scenario: str = param("mission", "scenario to drive", choices=SCENARIOS)
    realtime: bool = param(False, "publish on the wall clock instead of answering /clock")
    rate_hz: float = param(100.0, "real time: publish rate (an operator's link sends 50-100 Hz; udv launch gives "
                           "--driver-rate, at most the control rate)", lo=1.0, hi=10000.0, unit="Hz")
    await_readers: str = param("", AWAIT_READERS_DESC)


class DriverNode(Node):
    """The scenario driver node ``udv_driver`` (module docstring)."""

    def __init__(self) -> None:
        super().__init__("udv_driver")
        self.p: DriverParams = declare_and_load(self, DriverParams)
        self.scenario = by_name(self.p.scenario, DEFAULT_VEHICLE.L)
        self.diag = Diagnostics(self, "udv_driver")
        t = topic("cmd_drive")
        self.pub = shared_readers.publisher(self, t)
        self.cmd_bytes = DriveCmdBytes()  # published serialized (udv_msgs_py.patched_bytes)
        if not self.p.realtime:
            hold_first_publish(self, self.pub, readers=self.p.await_readers)  # the recorder gets step 0 too
        self.count = 0
        self.last_clock_ns: int | None = None
        if self.p.realtime:
            # The scenario's time starts with the plant: at the first sensor step.
            self.t0: float | None = None
            # Raw, and in a composed process the reader it shares: only the first message matters,
            # and a typed reader converted every sensor message of the run into a JointState
            # (the driver used 19 % of a core at 1 kHz).
            self.first_step_sub = shared_readers.subscribe(self, topic("slider"), self._on_first_step)
            self.create_timer(1.0 / self.p.rate_hz, self._tick)
        else:
            # Raw: in a composed process, the one /clock reader it shares with the time sources.
            shared_readers.subscribe(self, topic("clock"), self._on_clock)

    def _publish(self, t: float) -> None:
        self.pub.publish(self.cmd_bytes(self.scenario.drive(t)))
        self.count += 1

    def _on_clock(self, data: bytes) -> None:
        try:
            ns = shared_readers.clock_ns(data)
        except Exception as exc:  # no valid serialization of a Clock
            self.diag.reject("clock", f"undecodable message ({len(data)} bytes): {exc}")
            return
        if self.last_clock_ns is not None and ns <= self.last_clock_ns:
            return  # a re-published step: answered already (one command per step)
        self.last_clock_ns = ns
        self._publish(convert.ns_to_s(ns))

    def _on_first_step(self, _data: bytes) -> None:
        if self.t0 is None:
            self.t0 = time.monotonic()

    def _tick(self) -> None:
        self._publish(0.0 if self.t0 is None else time.monotonic() - self.t0)


def main(args: list[str] | None = None) -> None:
    """The ``udv_driver`` process: the node spun until shutdown; exits with :func:`run_node`'s code."""
    exit_process(run_node(DriverNode, args))


if __name__ == "__main__":
    main()
