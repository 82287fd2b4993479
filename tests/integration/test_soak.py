"""``udv soak``: one short mission with a fault of every sensor kind, rogues and a kill, checked from its bag."""

import random
import subprocess
import sys
from pathlib import Path

import pytest

from udv_sim_bridge import faults as faultlib
from udv_supervisor import soak

pytestmark = pytest.mark.integration


def test_plans_are_seeded_and_cover_the_kinds():
    a = [soak.plan_mission(random.Random(5), i, 28.8, 6) for i in range(3)]
    b = [soak.plan_mission(random.Random(5), i, 28.8, 6) for i in range(3)]
    assert [p.kinds() for p in a] == [p.kinds() for p in b] and all(len(p.kinds()) == 6 for p in a)
    kinds = {k for i in range(40) for k in soak.plan_mission(random.Random(i), 0, 28.8, 6).kinds()}
    assert kinds == set(soak.KINDS)


def test_bad_arguments_are_refused():
    r = subprocess.run([sys.executable, "-m", "udv_supervisor.cli", "soak", "--minutes", "0"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--minutes must be > 0" in r.stderr and "Traceback" not in r.stderr


def test_short_soak_mission(tmp_path):
    """Q4 -> Q3 -> Q1 (9.0 s of the mission, 200 Hz): every sensor fault kind, two rogue writers, and the
    steering controller killed in Q1 (respawned by the launcher)."""
    f = faultlib.parse("silence:imu:7.2:0.3;nan:slider:3.0:0.05;range:legs:3.5:0.05;length:drive_status:4.0:0.05;"
                       "backwards:steering:4.5:0.05;future:wheels:5.0:0.05;silence:load_cells:2.0:0.4")
    # The kill comes last; the mission goes on 1.65 s after it, so the respawned controller must be
    # activated again and drive the slider. (It once was not: its new instance showed as an unknown
    # node just as the old one expired, and the supervisor took it for the one in charge and waited
    # command_wait_s for every step.) With 0.65 s after the kill, a loaded machine once ended the
    # mission before the new process had started: respawned, but never activated.
    # Each rogue writes for its window and at least soak.MIN_WALL_S of wall time (0.15 s of
    # simulation time alone may pass between two of the supervisor's looks): both must be reported.
    rogues = (soak.RogueEvent("second_controller", 6.8, 0.3), soak.RogueEvent("rogue_request", 7.15, 0.15),
              soak.RogueEvent("kill_controller", 7.35, 0.01))
    plan = soak.MissionPlan(0, 7, 9.0, f, rogues, {"walk.push_rate_hz": "1.0"})
    st, bag = soak.run_mission(plan, tmp_path, 200.0)
    text = soak.table([st], st.wall_s)
    print(text)
    assert st.ok, st.notes
    for k in soak.MUST_BE_ZERO:
        assert getattr(st, k) == 0, (k, st.notes)
    assert st.modes.startswith("Q4,Q3,Q1"), st.modes
    assert st.safe_entries >= 1 and st.recoveries == st.safe_entries  # the silent IMU, and back by itself
    assert st.stale_errors >= 1 and st.conflict_reports >= 1
    assert st.rogue_episodes == 2 and st.unreported_rogues == 0  # each rogue named on its topic in time
    assert st.rejected > 0 and "| silence | 2 |" in text
    assert st.injected["kill_controller"] == 1 and st.restarts == 1  # killed once, respawned once, no crash
    assert st.reactivations == 1  # and in charge again


def test_ctrl_c_ends_the_soak_with_the_table(tmp_path):
    """Ctrl-C reaches the launcher of the running mission first, which stops its nodes and
    returns; the soak must end there (it once went on with the next mission), print the table
    of the missions before it, and leave no node behind."""
    import os
    import signal
    import time

    from rosutil import launcher_children

    from udv_supervisor.launcher import stop_group

    proc = subprocess.Popen([sys.executable, "-m", "udv_supervisor.cli", "soak", "--minutes", "30", "--seed", "3",
                             "--mission-s", "6", "--faults", "0", "--keep", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not launcher_children(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert launcher_children(proc.pid), "no mission started"
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        stop_group(proc, grace=20.0, sig=signal.SIGKILL)
    assert "udv soak: interrupted" in out, out
    assert "mission 1:" not in out, out  # no mission after the interrupted one
    assert "Traceback" not in out, out
    assert "udv soak: 0 mission(s)" in out and "| faults injected | count |" in out, out
    left = [d.name for d in Path("/proc").iterdir() if d.name.isdigit()
            and str(tmp_path).encode() in _cmdline(d)]
    assert not left, f"nodes left running: {left}"


def _cmdline(d: Path) -> bytes:
    try:
        return (d / "cmdline").read_bytes()
    except OSError:
        return b""
