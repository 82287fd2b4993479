"""A subscriber process for the replay tests: arrival time of every message.

    python replay_listener.py OUT.json TOPIC=TYPE [TOPIC=TYPE ...]

Subscribes (raw, the player's QoS) to each topic, and for every message
stores its DDS reception timestamp (``received_timestamp`` of the message
info, taken when the sample arrives, before the executor's own latency)
and its ``source_timestamp`` (the player's clock when it published).
For ``/clock`` it also keeps the clock values. Prints ``listening`` once
subscribed; on SIGINT writes ``OUT.json`` ``{"arrivals": {topic:
[received_ns, ...]}, "sent": {topic: [source_ns, ...]}, "clock_values": [ns, ...]}`` and exits.
"""

from __future__ import annotations

import json
import signal
import struct
import sys
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions


def main(argv: list[str]) -> int:
    from udv_supervisor.replay import msg_class
    from udv_msgs_py.topics import BY_NAME

    out = argv[0]
    specs = [a.split("=", 1) for a in argv[1:]]
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("udv_replay_listener")
    got: dict[str, list[int]] = {t: [] for t, _ in specs}
    sent: dict[str, list[int]] = {t: [] for t, _ in specs}
    stop: list[int] = []
    signal.signal(signal.SIGINT, lambda s, f: stop.append(s))
    signal.signal(signal.SIGTERM, lambda s, f: stop.append(s))

    clock_values: list[int] = []

    def on_msg(name: str, raw: bytes, info: dict) -> None:
        ns = int(info.get("received_timestamp") or 0) or time.time_ns()
        got[name].append(ns)
        sent[name].append(int(info.get("source_timestamp") or 0))
        if name == "/clock":  # CDR: 4-byte header, then int32 sec, uint32 nanosec
            sec, nsec = struct.unpack_from("<iI" if raw[1] == 1 else ">iI", raw, 4)
            clock_values.append(sec * 1_000_000_000 + nsec)

    for name, type_name in specs:
        from copy import copy

        qos = copy(BY_NAME[name].qos_profile) if name in BY_NAME else 10
        if name in BY_NAME:
            qos.depth = 20000  # never drop while this process is descheduled
        node.create_subscription(msg_class(type_name), name, lambda raw, info, n=name: on_msg(n, raw, info),
                                 qos, raw=True)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    print("listening", flush=True)
    try:
        while not stop:
            ex.spin_once(timeout_sec=0.05)
    finally:
        with open(out, "w") as f:
            json.dump({"arrivals": got, "sent": sent, "clock_values": clock_values}, f)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
