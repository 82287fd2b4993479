"""Observer for the two-host test: run inside a network namespace, print JSON lines.

``python netns_observer.py SECONDS`` subscribes to the onboard side's view of
the graph and prints, every 0.1 s, one line: wall time, the number of sensor
messages (``/udv/slider/joint_states``) and supervisor commands
(``/udv/slider/voltage_cmd``) received so far, the last X slider position,
the last commanded voltage, the mode, and the latest ``/diagnostics``
level and message of the supervisor and the sim bridge. The test reads the
file afterwards; this process only watches.
"""

from __future__ import annotations

import json
import sys
import time

import rclpy

from udv_msgs_py.topics import topic


def main() -> None:
    seconds = float(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("udv_netns_observer")
    st = {"sensor": 0, "cmd": 0, "x": None, "u": None, "mode": None, "diag": {}}

    def on_slider(m) -> None:
        st["sensor"] += 1
        st["x"] = float(m.position[0]) if len(m.position) else None

    def on_cmd(m) -> None:
        st["cmd"] += 1
        st["u"] = [float(v) for v in m.data]

    def on_mode(m) -> None:
        st["mode"] = int(m.data)

    def on_diag(arr) -> None:
        for s in arr.status:
            if s.name in ("udv_supervisor", "udv_sim_bridge"):
                st["diag"][s.name] = [int.from_bytes(s.level, "little") if isinstance(s.level, bytes)
                                      else int(s.level), s.message]

    for key, cb in (("slider", on_slider), ("voltage_cmd", on_cmd), ("mode", on_mode), ("diagnostics", on_diag)):
        t = topic(key)
        node.create_subscription(t.msg_class, t.name, cb, t.qos_profile)
    end = time.time() + seconds
    last = 0.0
    try:
        while time.time() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
            now = time.time()
            if now - last >= 0.1:
                last = now
                print(json.dumps({"t": now, **st}), flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
