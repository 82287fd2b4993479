"""udv_supervisor.dds_shm: Fast DDS segments of dead processes removed, live ones kept.

In a directory of its own: lock files held by this process (another open file, as another
process's lock would be) against unheld ones, and the files that are not segments. Then real
Fast DDS: a child process's segment stays while it lives and is removed once it is killed.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from udv_supervisor import cli, dds_shm


def _segment(d: Path, name: str, size: int = 1000, lock: bool = True) -> Path:
    (d / name).write_bytes(b"\0" * size)
    if lock:
        (d / f"{name}_el").touch()
    return d / f"{name}_el"


def _hold(path: Path) -> int:
    fd = os.open(path, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


def test_only_segments_nobody_holds_are_removed(tmp_path):
    dead = _segment(tmp_path, "fastrtps_0123456789abcdef", 4096)
    live = _segment(tmp_path, "fastrtps_fedcba9876543210", 2048)
    lone = tmp_path / "fastrtps_00000000000000aa_el"  # its owner died before making the segment
    lone.touch()
    others = ["fastrtps_port7011", "fastrtps_port7011_el", "sem.fastrtps_port7011_mutex",
              "fastrtps_short_el", "fastrtps_0123456789ABCDEF_el", "other_el", "fastrtps_0123456789abcdefg_el"]
    for n in others:
        (tmp_path / n).touch()
    (tmp_path / "fastrtps_1111111111111111_el").symlink_to(live)  # never followed
    fd = _hold(live)
    try:
        c = dds_shm.remove_zombie_segments(tmp_path)
        assert c == dds_shm.Cleaned(removed=2, freed_bytes=4096, in_use=1)
        assert not dead.exists() and not (tmp_path / "fastrtps_0123456789abcdef").exists() and not lone.exists()
        assert live.exists() and (tmp_path / "fastrtps_fedcba9876543210").exists()
        assert all((tmp_path / n).exists() for n in others)
        assert (tmp_path / "fastrtps_1111111111111111_el").is_symlink()
        # the check itself leaves the live lock held and takes no lock it keeps
        with pytest.raises(OSError):
            probe = os.open(live, os.O_RDONLY)
            try:
                fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)
            finally:
                os.close(probe)
    finally:
        os.close(fd)
    assert dds_shm.remove_zombie_segments(tmp_path) == dds_shm.Cleaned(1, 2048, 0)  # its owner is gone now


def test_a_missing_directory_is_nothing_to_clean(tmp_path):
    assert dds_shm.remove_zombie_segments(tmp_path / "none") == dds_shm.Cleaned(0, 0, 0)


def test_the_command_says_what_it_removed(tmp_path, capsys):
    _segment(tmp_path, "fastrtps_0123456789abcdef", 3 * 2**20)
    assert cli.main(["shm-clean", "--dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "removed 1 Fast DDS segment(s)" in out and "3.0 MiB" in out and "0 in use" in out
    assert os.listdir(tmp_path) == []


def test_after_a_run_the_launcher_says_what_it_removed_and_nothing_when_none(tmp_path):
    _segment(tmp_path, "fastrtps_0123456789abcdef", 2**20)
    live = _hold(_segment(tmp_path, "fastrtps_fedcba9876543210"))
    try:
        line = dds_shm.after_run(tmp_path)
        assert line == ("udv launch: removed 1 Fast DDS shared-memory segment(s) of killed processes "
                        "(1.0 MiB, udv_supervisor.dds_shm)")
        assert dds_shm.after_run(tmp_path) is None  # the live one stays, and is not counted
        assert sorted(os.listdir(tmp_path)) == ["fastrtps_fedcba9876543210", "fastrtps_fedcba9876543210_el"]
    finally:
        os.close(live)


@pytest.mark.skipif(not dds_shm.SHM_DIR.is_dir(), reason="no /dev/shm")
def test_a_killed_participants_segment_is_removed_and_a_live_ones_kept():
    """A child process with an rclpy node and a publisher (Fast DDS's shared-memory transport,
    as every run on this machine): its segment survives a clean-up while it lives, is left
    behind when it is killed, and the clean-up removes it then."""
    code = ("import sys, time, rclpy; from std_msgs.msg import String; rclpy.init(); "
            "n = rclpy.create_node('udv_test_shm'); n.create_publisher(String, '/udv_test_shm', 1); "
            "print('ready', flush=True); time.sleep(60)")
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        t0 = time.monotonic()
        while not (mine := dds_shm.segments_of(child.pid)) and time.monotonic() - t0 < 10:
            time.sleep(0.05)
        assert mine, "the child opened no Fast DDS segment"
        assert dds_shm.segments_of(os.getpid() + 10**7) == set()  # no such process
        dds_shm.remove_zombie_segments()
        assert all(p.exists() and p.with_name(p.name[:-3]).exists() for p in mine)
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
        assert all(p.exists() for p in mine)  # a killed process cleans up nothing
        zombies, _ = dds_shm.zombie_segments()
        assert mine <= set(zombies)
        c = dds_shm.remove_zombie_segments()
        assert c.removed >= len(mine) and c.freed_bytes > 0
        assert not any(p.exists() or p.with_name(p.name[:-3]).exists() for p in mine)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=10)
        child.stdout.close()
