"""How the sim bridge starts a lockstep run (real process, DDS): the readers it waits for.

* An observer (the live view) reads every topic. The launcher does not count it; the sim
  bridge waits for the readers of the observers the graph lists on top of the counts, and
  only once the graph has stayed matched for ``start_settle_s``, so that an observer's reader
  never stands in for a needed one (a reader can match a moment before the graph lists its
  node), and a dead observer is not waited for.
* A graph that never matches is a failed run: exit 1, with what was missing. (It was a clean
  exit 0, so a launch whose live view died at start-up "finished" having run nothing.)
"""

from __future__ import annotations

import pytest

from rosutil import Probe, node_process
from udv_msgs_py.topics import topic

pytestmark = pytest.mark.integration
SENSORS = ("imu", "wheels", "steering", "slider", "drive_status")


def test_observer_readers_do_not_stand_in_for_a_needed_reader(tmp_path):
    watcher = Probe("udv_test_watcher")  # an observer: listed in observer_nodes
    steps = [watcher.collect(topic(k)) for k in SENSORS][3]
    drive, volt = watcher.pub(topic("cmd_drive")), watcher.pub(topic("voltage_cmd"))
    needed = None
    try:
        with node_process("udv_sim_bridge", {"scenario": "steady-turn", "expect_subscribers": 1,
                                             "observer_nodes": "udv_test_watcher", "start_timeout_s": 60.0,
                                             "command_writer": "/udv_test_watcher",
                                             "drive_writer": "/udv_test_watcher"},
                          tmp_path / "sim.log") as proc:
            watcher.spin_for(3.0)  # matched with the observer; both command topics have a writer
            assert proc.poll() is None
            assert steps == [], "the run started on the observer's readers alone"
            needed = Probe("udv_test_controller")  # the reader the run needs
            for k in SENSORS:
                needed.collect(topic(k))
            assert watcher.spin_until(lambda: (needed.spin_for(0.01), bool(steps))[1], 30), "no start"
            del drive, volt
    finally:
        watcher.close()
        if needed is not None:
            needed.close()


def test_a_dead_observer_is_not_waited_for(tmp_path):
    """A live view killed before it matched the sim bridge (SIGKILL: the graph may list it for
    the 20 s of its lease, or never): the run starts without it."""
    import os
    import signal
    import subprocess
    import sys

    code = ("import rclpy, time\n"
            "from udv_msgs_py.topics import topic\n"
            "rclpy.init(); n = rclpy.create_node('udv_test_watcher')\n"
            "subs = [n.create_subscription(topic(k).msg_class, topic(k).name, lambda m: None, "
            "topic(k).qos_profile) for k in ('imu', 'wheels', 'steering', 'slider', 'drive_status')]\n"
            "print('up', flush=True); time.sleep(120)\n")
    watcher = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                               start_new_session=True)
    needed = Probe("udv_test_controller")
    steps = [needed.collect(topic(k)) for k in SENSORS][3]
    drive, volt = needed.pub(topic("cmd_drive")), needed.pub(topic("voltage_cmd"))
    try:
        assert watcher.stdout.readline().strip() == "up"
        with node_process("udv_sim_bridge", {"scenario": "steady-turn", "expect_subscribers": 1,
                                             "observer_nodes": "udv_test_watcher", "start_timeout_s": 60.0,
                                             "command_writer": "/udv_test_controller",
                                             "drive_writer": "/udv_test_controller"},
                          tmp_path / "sim.log") as proc:
            os.kill(watcher.pid, signal.SIGKILL)  # dies as the sim bridge starts
            watcher.wait(timeout=10)
            assert needed.spin_until(lambda: bool(steps), 45), "still waiting for the dead observer"
            assert proc.poll() is None
            del drive, volt
    finally:
        if watcher.poll() is None:
            watcher.kill()
            watcher.wait(timeout=10)
        needed.close()


def test_a_graph_that_never_matches_fails_the_run_and_says_what_is_missing(tmp_path):
    log = tmp_path / "sim.log"
    with node_process("udv_sim_bridge", {"scenario": "steady-turn", "expect_subscribers": 1,
                                         "start_timeout_s": 1.0}, log) as proc:
        rc = proc.wait(timeout=60)
    text = log.read_text()
    assert rc == 1, text
    assert "graph not matched within start_timeout_s (1 s)" in text, text
    assert "/udv/imu (0 of 1 readers)" in text and "/udv/cmd_drive (no writer)" in text, text


def test_a_reader_started_before_the_graph_gets_the_first_steps():
    """A reader in a process of its own with the run's DDS environment, started before the
    graph as the launcher starts the live view: the sim bridge learns of it at its next
    announcement (``launcher.ANNOUNCE_S``, 0.5 s), before or just after the lockstep starts.
    With Fast DDS's 3 s announcements its first message came 1.5-1.8 s of wall time after the
    start, 4.9-7.6 s of sim time into a 200 Hz run, in five runs of six on a fast hour."""
    from udv_supervisor.bench.graph import late_reader_run

    got = late_reader_run(duration=10.0, rate_hz=200.0)
    assert got["first_stamp_s"] is not None, got
    assert got["first_stamp_s"] < 2.0, got
