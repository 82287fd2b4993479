"""Fast DDS's shared-memory segments left behind by processes that were killed.

Fast DDS's shared-memory transport (on by default between the processes of one machine,
``udv launch --transport shm``) gives each participant a segment in ``/dev/shm``,
``fastrtps_<16 characters>`` (about 0.5 MB each here), and holds an exclusive ``flock`` on
``<segment>_el`` for the segment's life; the lock is taken before the segment is made, and
a process that exits, normally or by an exception, removes both. One that is killed
(SIGKILL: a stop that escalated, a crash, the tests that kill nodes on purpose) leaves them,
and ``/dev/shm`` is memory: Docker gives a container 64 MB of it by default, and a full one
makes Fast DDS fail to create the segments of the processes that follow. On this machine 48
of them (27 MB) had gathered over a day of test runs; with the clean-up below a run of the
whole suite leaves none.

A segment whose lock nobody holds belongs to no live process: :func:`remove_zombie_segments`
removes those, by the test Fast DDS's own ``fastdds shm clean`` uses (not in the ROS 2 that
pip installs). A live segment cannot be taken for a dead one: its owner holds the lock from
before the segment exists until it is gone (were this check to take the lock just as a new
participant opens the file, that participant's lock fails and it picks another name, which is
how Fast DDS handles a name collision). ``udv launch`` calls it after every run
(:func:`after_run`), the test session at its end; ``udv shm-clean`` does it by hand.

Fast DDS removes some of them itself: every process that has mapped another participant's
segment (to read what that participant sent it) checks every 5 s whether the segment's lock
is still held, and removes the segment and its lock when it is not (``SharedMemManager``'s
``WatchTask``, ``ALIVE_CHECK_TIMEOUT_SECS``; seen with ``strace -f``: a node of the run
unlinked a killed recorder's lock and segment before the launcher got to them). What stays
is a segment no live process had mapped, or whose readers exited or were killed within
those 5 s, as at the end of every run; and which of the two removes a segment first is a
race.

No rclpy import: it looks at files only.
"""

from __future__ import annotations

import argparse
import fcntl
import os
import re
from dataclasses import dataclass
from pathlib import Path

#: Where Fast DDS keeps its shared memory on Linux.
SHM_DIR = Path("/dev/shm")

#: A segment's lock file: Fast DDS names a segment ``fastrtps_`` and a 16-character id.
SEGMENT_LOCK = re.compile(r"^fastrtps_[0-9a-z]{16}_el$")


@dataclass(frozen=True)
class Cleaned:
    """What :func:`remove_zombie_segments` found: segments removed, their bytes, segments in use."""

    removed: int
    freed_bytes: int
    in_use: int


def _held(path: Path) -> bool | None:
    """Whether a process holds the lock on ``path``; None when it cannot be told (the file is
    gone, or not ours to open). Opened without ``O_CREAT``: a lock file removed meanwhile is
    not made again."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


def zombie_segments(shm_dir: Path = SHM_DIR) -> tuple[list[Path], int]:
    """The lock files of the segments no process holds, and how many segments are in use."""
    try:
        names = os.listdir(shm_dir)
    except OSError:  # no /dev/shm (another platform): nothing to clean
        return [], 0
    zombies, in_use = [], 0
    for name in sorted(names):
        if not SEGMENT_LOCK.match(name):
            continue
        held = _held(Path(shm_dir) / name)
        if held is False:
            zombies.append(Path(shm_dir) / name)
        elif held:
            in_use += 1
    return zombies, in_use


def segments_of(pid: int, shm_dir: Path = SHM_DIR) -> set[Path]:
    """The lock files of the segments process ``pid`` holds open (its participants'), from
    ``/proc/PID/fd``; empty for a process that is gone or not ours to look at."""
    out = set()
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return out
    for fd in fds:
        try:
            target = Path(os.readlink(fd))
        except OSError:
            continue
        if target.parent == Path(shm_dir) and SEGMENT_LOCK.match(target.name):
            out.add(target)
    return out


def remove_zombie_segments(shm_dir: Path = SHM_DIR) -> Cleaned:
    """Remove every segment no process holds, with its lock file (module docstring)."""
    zombies, in_use = zombie_segments(shm_dir)
    removed = freed = 0
    for lock in zombies:
        segment = lock.with_name(lock.name[:-len("_el")])
        try:
            size = segment.stat().st_size
            segment.unlink()
            freed += size
        except FileNotFoundError:  # a lock without its segment (the owner died in between)
            pass
        except OSError:
            continue  # not ours to remove: leave its lock as well
        try:
            lock.unlink()
        except OSError:
            pass
        removed += 1
    return Cleaned(removed, freed, in_use)


def after_run(shm_dir: Path = SHM_DIR) -> str | None:
    """:func:`remove_zombie_segments`, and the line ``udv launch`` prints when it removed any
    (None when there were none: Fast DDS may have removed them first, module docstring)."""
    c = remove_zombie_segments(shm_dir)
    if not c.removed:
        return None
    return (f"udv launch: removed {c.removed} Fast DDS shared-memory segment(s) of killed processes "
            f"({c.freed_bytes / 2**20:.1f} MiB, udv_supervisor.dds_shm)")


def add_parser(sub: "argparse._SubParsersAction") -> None:
    """``udv shm-clean``."""
    p = sub.add_parser("shm-clean", help="remove the Fast DDS shared-memory segments of killed processes "
                                         "from /dev/shm (what `fastdds shm clean` does)")
    p.add_argument("--dir", type=Path, default=SHM_DIR, help=f"the shared-memory directory (default {SHM_DIR})")
    p.set_defaults(func=_cmd)


def _cmd(a) -> int:
    c = remove_zombie_segments(a.dir)
    print(f"udv shm-clean: removed {c.removed} Fast DDS segment(s) of dead processes "
          f"({c.freed_bytes / 2**20:.1f} MiB); {c.in_use} in use")
    return 0
