"""A node process for the stop-signal tests (``test_node_tools``): ``python busy_node.py [BUILD_S]``.

Its timer callback busy-waits 20 ms and then publishes, back to back, so a stop signal
almost always lands inside a callback. ``BUILD_S`` > 0: the node's constructor takes that
long (a signal while the nodes are being built). Prints ``spinning`` at the first tick and,
from ``close()``, whether the context was still valid when the node was closed. A second
argument ``hang``: ``close()`` then never returns (a teardown that hangs)."""

import sys
import time

import rclpy
from rclpy.node import Node
from std_msgs.msg import Int32

from udv_msgs_py.node_tools import run_nodes

BUILD_S = float(sys.argv[1]) if len(sys.argv) > 1 else 0.0
HANG = len(sys.argv) > 2 and sys.argv[2] == "hang"


class Busy(Node):
    def __init__(self) -> None:
        super().__init__("udv_test_busy")
        print("building", flush=True)
        time.sleep(BUILD_S)
        self.n = 0
        self.pub = self.create_publisher(Int32, "/udv_test_busy", 10)
        self.create_timer(0.002, self.tick)

    def tick(self) -> None:
        self.n += 1
        if self.n == 1:
            print("spinning", flush=True)
        t = time.monotonic()
        while time.monotonic() - t < 0.02:
            pass
        self.pub.publish(Int32(data=self.n))

    def close(self) -> None:
        print(f"closed after {self.n} ticks, context valid: {rclpy.ok(context=self.context)}", flush=True)
        while HANG:
            time.sleep(1.0)


if __name__ == "__main__":
    sys.exit(run_nodes([Busy]))
