"""``python -m udv_supervisor.bench.late_probe [--timeout S]``: a reader of the slider's sensor
topic in a process of its own, started before a graph as the launcher starts the live view and
the recorder (:func:`udv_supervisor.bench.graph.late_reader_run`). It prints ``ready`` once its
reader exists, then one JSON line: the first message's stamp and reception time (ns, the
middleware's ``received_timestamp``), or nulls after ``--timeout`` seconds without one.
"""

from __future__ import annotations

import argparse
import json
import time


def main(argv: list[str] | None = None) -> int:
    """The command line: ``ready``, then the JSON line of the first message; exit code 0."""
    ap = argparse.ArgumentParser(prog="python -m udv_supervisor.bench.late_probe", description=__doc__.split("\n\n")[0])
    ap.add_argument("--timeout", type=float, default=120.0)
    a = ap.parse_args(argv)
    import rclpy

    from udv_msgs_py.cdr import cdr_stamp_ns
    from udv_msgs_py.topics import topic

    rclpy.init()
    node = rclpy.create_node("udv_bench_late_probe")
    t = topic("slider")
    first: list[tuple[int | None, int]] = []

    def on_msg(data: bytes, info) -> None:
        if not first:
            first.append((cdr_stamp_ns(data), info["received_timestamp"]))

    node.create_subscription(t.msg_class, t.name, on_msg, t.qos_profile, raw=True)
    print("ready", flush=True)
    end = time.monotonic() + a.timeout
    try:
        while not first and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    except KeyboardInterrupt:  # stopped before a message came: the nulls below say so
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    stamp, rx = first[0] if first else (None, None)
    print(json.dumps({"stamp_ns": stamp, "received_ns": rx}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
