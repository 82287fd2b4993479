"""``udv kill-loop``: the controller in charge killed with SIGKILL over and over; does it come back?

One lockstep ``udv launch steady-turn --respawn`` runs for the whole budget. Once
the steering controller drives the X slider (Q1), the loop kills it with SIGKILL;
the launcher starts a new process, and the supervisor must activate it again
(its log line ``activating udv_steering_ctrl again``). Then a random pause (so
that kills land in every phase of a step) and the next kill. A kill after which
no re-activation comes within ``reactivate_s`` is a failure: the new process
runs, but the supervisor never sees it (a DDS match that never forms). The loop
then kills that process too, so the next one is a fresh start, and goes on. A
lockstep that stops (no new ``/clock`` for ``stall_s``) ends the loop.

It exists for the defect of the soak (README, *Faults*): with Fast DDS's shared
memory (``--transport shm``) a respawned process was, once in 12 to 83 kills,
never matched again; with UDP alone (``--transport udp``, the default with
``--respawn``) the loop counts how often that still happens.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from udv_supervisor.launcher import child_pid

TARGET = "udv_steering_ctrl"
#: The supervisor's log line when it activates a respawned controller (udv_supervisor.node).
REACTIVATED = f"activating {TARGET} again"
#: The supervisor's log lines for how it lost the controller in charge: its publisher gone, or a new
#: instance beside the old one's endpoints (which outlive a killed process by the DDS lease).
SILENT = f"{TARGET} went silent"
REPLACED = f"{TARGET} was replaced by a new instance"
#: A second publisher on a controller's request topic: never expected of a respawn.
CONFLICT = "unexpected publisher"


@dataclass
class KillLoopResult:
    """What :func:`kill_loop` counted: kills, re-activations, failures, the supervisor's log lines, a stall."""

    transport: str
    kills: int = 0
    reactivated: int = 0
    failures: list[str] = field(default_factory=list)
    #: Wall seconds from each kill to the supervisor's re-activation of the new process.
    back_s: list[float] = field(default_factory=list)
    #: The supervisor's log lines: the controller lost as gone (``SILENT``) or as replaced
    #: (``REPLACED``); second publishers reported (``CONFLICT``, must be 0).
    silent: int = 0
    replaced: int = 0
    conflicts: int = 0
    stalled: str | None = None
    sim_s: float = 0.0
    wall_s: float = 0.0
    log_dir: Path | None = None

    def summary(self) -> str:
        """The lines ``udv kill-loop`` prints at the end."""
        back = sorted(self.back_s)
        med = back[len(back) // 2] if back else math.nan
        worst = back[-1] if back else math.nan
        lines = [f"udv kill-loop ({self.transport}): {self.kills} kills in {self.wall_s / 60:.1f} min "
                 f"({self.sim_s:.1f} s simulated); re-activated {self.reactivated}, never matched "
                 f"{len(self.failures)}; back in {med:.2f} s median, {worst:.2f} s at most",
                 f"  the supervisor saw the controller go silent {self.silent} times and replaced by a new "
                 f"instance {self.replaced} times; second publishers reported: {self.conflicts}"]
        lines += [f"  {f}" for f in self.failures]
        if self.stalled:
            lines.append(f"  STALL: {self.stalled}")
        if self.log_dir:
            lines.append(f"  node logs: {self.log_dir}")
        return "\n".join(lines)


class _Clock:
    """The latest ``/clock`` and the steady time it last moved (own rclpy context, own thread)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from udv_msgs_py.topics import topic

        self.sim = 0.0
        self.moved = time.monotonic()
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("udv_kill_loop", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        tc = topic("clock")
        self.node.create_subscription(tc.msg_class, tc.name, self._on, tc.qos_profile)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _on(self, m) -> None:
        t = m.clock.sec + m.clock.nanosec * 1e-9
        if t != self.sim:
            self.sim, self.moved = t, time.monotonic()

    def _spin(self) -> None:
        while not self.stop.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        import rclpy

        self.stop.set()
        self.thread.join(timeout=5)
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


#: One launch runs the whole loop, and a launch stops at its timeout (an hour of wall time).
MAX_MINUTES = 50.0


def kill_loop(minutes: float, transport: str = "udp", rate_hz: float = 200.0, seed: int = 0,
              reactivate_s: float = 20.0, stall_s: float = 150.0, work: Path | None = None,
              out: Callable[[str], object] = print) -> KillLoopResult:
    """Kill and respawn the steering controller for ``minutes`` (at most :data:`MAX_MINUTES`)
    from the turn's start, at least once (module docstring). The run's bag and logs go to
    ``work`` (default: a new temporary directory)."""
    import tempfile

    from udv_supervisor.launcher import stop_group

    rng = random.Random(seed)
    work = Path(work or tempfile.mkdtemp(prefix="udv_kill_loop_"))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / "bag"
    res = KillLoopResult(transport, log_dir=work / "bag.logs")  # the launcher's logs beside the bag
    sup_log = res.log_dir / "udv_supervisor.log"
    cmd = [sys.executable, "-m", "udv_supervisor.cli", "launch", "steady-turn", "--respawn", "--transport",
           transport, "--rate", f"{rate_hz:g}",
           # Long enough for the budget (a lockstep steady turn runs about 1 sim s per wall s here).
           "--duration", f"{minutes * 60 * 5 + 60:.0f}", "--record", str(bag)]
    with open(work / "launch.log", "w") as log:  # the child has its own copy of the descriptor
        launcher = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                    start_new_session=True, env=dict(os.environ, PYTHONUNBUFFERED="1"))
    try:
        clock = _Clock()
    except BaseException:
        stop_group(launcher, grace=60.0)
        raise
    t0 = time.monotonic()

    seen = {"offset": 0, "count": 0, "tail": ""}

    def reactivations() -> int:
        """Activations in the supervisor's log so far (and its lines on losses and conflicts, counted
        into ``res``), reading only what it wrote since the last look."""
        try:
            with open(sup_log, "rb") as f:
                f.seek(seen["offset"])
                chunk = f.read()
        except OSError:
            return seen["count"]
        seen["offset"] += len(chunk)
        # Whole lines only: a line still being written is counted at the next look.
        text, _, rest = (seen["tail"] + chunk.decode(errors="replace")).rpartition("\n")
        seen["tail"] = rest
        seen["count"] += text.count(REACTIVATED)
        res.silent += text.count(SILENT)
        res.replaced += text.count(REPLACED)
        res.conflicts += text.count(CONFLICT)
        return seen["count"]

    def alive() -> bool:
        if launcher.poll() is not None:
            res.stalled = f"the launch ended (exit {launcher.returncode}); see {work / 'launch.log'}"
            return False
        if clock.sim > 0 and time.monotonic() - clock.moved > stall_s:
            res.stalled = f"no new /clock for {stall_s:g} s at sim t={clock.sim:.3f} s (after kill {res.kills})"
            return False
        return True

    def wait(cond, timeout: float) -> bool:
        t_end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > t_end or not alive():
                return False
            time.sleep(0.05)
        return True

    try:
        # The turn is under way (Q1 from t = 3.2 s), the first controller active.
        if not wait(lambda: clock.sim > 4.0, 120.0):
            res.stalled = res.stalled or "the run never reached t = 4 s"
            return res
        t0 = time.monotonic()  # the budget is of killing: from the turn's start
        expected = 0
        while time.monotonic() - t0 < minutes * 60.0 and alive():
            pid = child_pid(launcher.pid, TARGET)
            if pid is None:
                time.sleep(0.05)
                continue
            time.sleep(rng.uniform(0.05, 1.5))
            t_sim, t_kill = clock.sim, time.monotonic()
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                continue
            res.kills += 1
            expected += 1
            if wait(lambda: reactivations() >= expected, reactivate_s):
                res.reactivated += 1
                res.back_s.append(time.monotonic() - t_kill)
            elif res.stalled:
                break
            else:
                new = child_pid(launcher.pid, TARGET)
                res.failures.append(f"kill {res.kills} at sim t={t_sim:.3f} s: the new process "
                                    f"({'pid ' + str(new) if new else 'none'}) was not activated within "
                                    f"{reactivate_s:g} s")
                out(f"kill {res.kills}: NOT re-activated ({res.failures[-1]})")
                expected = reactivations()  # the next activation is the next instance's
            if res.kills % 25 == 0:
                out(f"{res.kills} kills, {res.reactivated} re-activated, {len(res.failures)} never matched, "
                    f"sim t={clock.sim:.1f} s")
    finally:
        res.sim_s, res.wall_s = clock.sim, time.monotonic() - t0
        # The log's last lines of the loop, before the run is stopped: its stop ends the controller
        # before the supervisor, which then logs it as silent (no kill of the loop's).
        reactivations()
        clock.close()
        stop_group(launcher, grace=60.0)
    return res


def main_args(minutes: float, transport: str, rate: float, seed: int, keep: str | None) -> int:
    """``udv kill-loop``: the options checked, the loop run, its summary printed; 1 when a new
    process was never re-activated, the run stalled, nothing was killed or a second publisher
    was reported, else 0 (2: bad options)."""
    import shutil
    import tempfile

    if not (0 < minutes <= MAX_MINUTES):
        print(f"udv kill-loop: --minutes must be in (0, {MAX_MINUTES:g}] (one launch, whose timeout is an hour)",
              file=sys.stderr)
        return 2
    from udv_supervisor.launcher import LaunchConfig, LaunchError, check

    try:  # the launch's settings, refused now rather than by the launch in the background
        check(LaunchConfig("steady-turn", control_rate_hz=rate, respawn=True))
    except LaunchError as exc:
        print(f"udv kill-loop: {exc}", file=sys.stderr)
        return 2
    work = Path(keep) if keep else Path(tempfile.mkdtemp(prefix="udv_kill_loop_"))
    res = kill_loop(minutes, transport, rate, seed, work=work, out=lambda s: print(s, flush=True))
    bad = bool(res.failures or res.stalled or res.kills == 0 or res.conflicts)
    if keep is None and not bad:
        shutil.rmtree(work, ignore_errors=True)
        res.log_dir = None
    print(res.summary())
    return 1 if bad else 0


def add_parser(sub: "argparse._SubParsersAction") -> None:
    """Register ``udv kill-loop`` on the CLI's subparsers."""
    from udv_supervisor.launcher import TRANSPORTS

    kp = sub.add_parser("kill-loop", help="kill the steering controller over and over in a lockstep run "
                                          "with --respawn; count the kills it does not come back from")
    kp.add_argument("--minutes", type=float, required=True,
                    help="wall-clock minutes of kills, from the turn's start (at least one kill)")
    kp.add_argument("--transport", choices=TRANSPORTS, default="udp",
                    help="udv launch --transport (default udp, what --respawn uses)")
    kp.add_argument("--rate", type=float, default=200.0, help="control rate [Hz]")
    kp.add_argument("--seed", type=int, default=0, help="seed of the pauses between kills")
    kp.add_argument("--keep", help="directory for the run's bag and logs (default: a temporary one, removed "
                                   "when every kill came back)")
    kp.set_defaults(func=lambda a: main_args(a.minutes, a.transport, a.rate, a.seed, a.keep))
