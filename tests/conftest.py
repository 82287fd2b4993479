"""Session-wide test isolation.

Every test session gets its own ROS_DOMAIN_ID and limits DDS discovery to
localhost, so parallel runs (two CI jobs, a developer's demo) never see each
other; concurrent sessions on one machine never share an ID (a lock file per
ID). Each pytest-xdist worker (pytest.ini runs two) is a session of its own here: it
claims its own ID, so the two workers' nodes never meet. Child processes started by
the tests inherit both variables. UDV_TEST_DOMAIN_ID=N pins the ID instead (worker
gwK takes N + K), for a developer who watches a run with ``ros2 topic echo``.
"""

from __future__ import annotations

import fcntl
import os
import re
import tempfile

import matplotlib
import pytest

matplotlib.use("Agg")



def _claim_domain() -> int:
    """A domain ID in 1..100 (inside the range every RMW accepts with default
    ports) that no other test session on this machine holds: each session
    keeps an exclusive lock on a per-ID file for its lifetime (the lock goes
    with the process, however it ends)."""
    start = (os.getpid() * 7919) % 100
    for i in range(100):
        d = 1 + (start + i) % 100
        fd = os.open(os.path.join(tempfile.gettempdir(), f"udv-test-domain-{d}.lock"),
                     os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held.append(fd)  # kept open (and locked) until the session exits
        return d
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..100: 100 test sessions hold one each")


def _pinned_domain(base: int, worker: str) -> int:
    """UDV_TEST_DOMAIN_ID's ID for this process: the base itself in a one-process run,
    base + K on xdist worker gwK (PYTEST_XDIST_WORKER), so two workers never share it."""
    d = base + (int(worker[2:]) if worker.startswith("gw") else 0)
    if not 0 <= d <= 232:  # the IDs whose default ports fit (the RTPS port formula)
        raise RuntimeError(f"UDV_TEST_DOMAIN_ID={base} gives worker {worker or 'main'} "
                           f"ROS_DOMAIN_ID {d}, outside 0..232")
    return d


_held: list[int] = []
if "UDV_TEST_DOMAIN_ID" in os.environ:
    _domain = _pinned_domain(int(os.environ["UDV_TEST_DOMAIN_ID"]),
                             os.environ.get("PYTEST_XDIST_WORKER", ""))
else:
    _domain = _claim_domain()
os.environ["ROS_DOMAIN_ID"] = str(_domain)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)


# The test process's own participants (its probes and in-process nodes) get a run's default
# profile (announced every launcher.ANNOUNCE_S), as the live view and the recorder do; the
# child processes do not inherit it. With Fast DDS's 3 s a probe started before a graph missed
# the first seconds of the run, or all of a short one (udv_supervisor.launcher.use_run_profile_here).
from udv_supervisor.launcher import use_run_profile_here  # noqa: E402

use_run_profile_here()


_crashed: list[str] = []  # workers that went down with an error (the xdist controller's list)


@pytest.hookimpl(optionalhook=True)
def pytest_testnodedown(node, error) -> None:
    """xdist, on the controller: a worker went down, with an error if it crashed."""
    if error is not None:
        lines = str(error).strip().splitlines() or ["(no message)"]
        first = next((ln for ln in lines if re.match(r"[\w.]+(Error|Exception|Failure)\b", ln)), lines[-1])
        _crashed.append(f"{node.gateway.id}: {first}")


def pytest_sessionfinish(session, exitstatus):
    """Fast DDS segments of the processes the tests killed on purpose (or that a failed test
    left to the escalation to SIGKILL) are removed from /dev/shm; the live ones stay
    (udv_supervisor.dds_shm).

    A crashed worker fails the session: xdist replaces a worker whose start-up failed (this
    conftest raising, say) and can end with "no tests ran" and exit status 0
    (pytest-dev/pytest-xdist#814), which CI would take for a pass."""
    from udv_supervisor import dds_shm

    dds_shm.remove_zombie_segments()
    if _crashed:
        print(f"\nudv conftest: {len(_crashed)} test worker(s) crashed, the session fails:\n  "
              + "\n  ".join(_crashed))
        if session.exitstatus == pytest.ExitCode.OK:
            session.exitstatus = pytest.ExitCode.INTERNAL_ERROR
