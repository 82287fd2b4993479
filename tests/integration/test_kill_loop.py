"""``udv kill-loop``: the steering controller killed over and over in a lockstep run comes back each time."""

import subprocess
import sys

import pytest

from udv_supervisor import kill_loop

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("minutes", ["0", "51", "nan"])
def test_bad_budgets_are_refused(minutes):
    r = subprocess.run([sys.executable, "-m", "udv_supervisor.cli", "kill-loop", "--minutes", minutes],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--minutes must be in (0, 50]" in r.stderr and "Traceback" not in r.stderr


def test_a_kill_loop_over_udp(tmp_path):
    """The shortest loop, one kill of the steering controller (SIGKILL, respawned by the launcher):
    the new process is activated again by the supervisor, the lockstep never stops, and the run
    talked over UDP alone (the launcher's own line). (The 30-minute loop of the README is the
    figure; this holds the tool to what it counts.)"""
    res = kill_loop.kill_loop(0.01, "udp", work=tmp_path, out=lambda s: None)
    launch_log = (tmp_path / "launch.log").read_text()
    assert res.stalled is None, (res.summary(), launch_log[-2000:])
    assert res.kills == 1 and res.reactivated == 1 and res.failures == [], res.summary()
    assert len(res.back_s) == res.kills and all(0 < b < 20 for b in res.back_s)
    assert res.sim_s > 4.0 and "respawn, UDP alone" in launch_log
    sup = (res.log_dir / "udv_supervisor.log").read_text()
    assert sup.count(kill_loop.REACTIVATED) == res.kills
    # Lost once per kill, for one of the two reasons; the respawned instance beside the old one's
    # lingering endpoints (the 2 s DDS lease) is no second publisher (it was, at every respawn).
    assert res.silent + res.replaced == res.kills and res.conflicts == 0, sup[-3000:]
    assert "second publishers reported: 0" in res.summary()
    assert f"{res.kills} kills" in res.summary() and "never matched 0" in res.summary()
