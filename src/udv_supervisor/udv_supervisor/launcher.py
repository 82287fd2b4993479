"""``udv launch``: start every node as its own process, run, shut down cleanly.

There is no ``ros2 launch`` in a pip-installed ROS 2, so this is the
project's launcher. Each node is started through its console-script entry
point (the same executable colcon would install), with ``--ros-args``
parameters; ``--params FILE`` passes a ROS 2 parameter YAML to every node.

Lockstep (default): the sim bridge owns ``/clock``, the other nodes run on
sim time, and the run ends when the sim bridge has stepped through the
scenario. The launcher then stops the nodes with SIGINT (SIGKILL after a
grace period), so the bag is closed with every message (the recorder stops first and drains what is still queued).
Whatever happens (a node dying, Ctrl-C, an exception), every
child process is stopped before ``launch`` returns.
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

#: Start order: the recorder first (it must see everything), the clock owner last.
NODE_ORDER = ("udv_recorder", "udv_foxglove", "udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl", "udv_driver",
              "udv_sim_bridge")


RECORDER_READY_TOPICS = ("/udv/cmd_drive", "/udv/slider/voltage_cmd", "/udv/mode", "/udv/mode_transitions",
                         "/udv/steering_ctrl/slider_cmd", "/udv/steering_ctrl/state",
                         "/udv/walking_ctrl/slider_cmd", "/udv/walking_ctrl/state",
                         "/udv/walking_ctrl/zmp_desired", "/udv/walking_ctrl/zmp_measured")


def repo_root() -> Path:
    here = Path(__file__).resolve()
    for p in here.parents:
        if (p / "Makefile").exists() and (p / "src").is_dir():
            return p
    return Path.cwd()


def default_bag_dir(scenario: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d_%H%M%S")
    return repo_root() / "bags" / f"{stamp}_{scenario}"


def executable(name: str) -> str:
    """The node's console script, next to this interpreter first."""
    cand = Path(sys.executable).parent / name
    if cand.exists():
        return str(cand)
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f"entry script '{name}' not found (is the workspace installed? run 'make venv')")
    return found


@dataclass
class LaunchConfig:
    scenario: str
    params_file: Path | None = None
    seed: int = 0
    realtime: bool = False
    record: Path | None = None  # None: do not record
    control_rate_hz: float = 1000.0
    duration_s: float = 0.0
    timeout_s: float = 3600.0
    extra: dict[str, list[str]] = field(default_factory=dict)  # node -> extra -p overrides
    quiet: bool = True
    foxglove_port: int | None = None  # serve the live view (udv_foxglove) on this port; None: no live view


@dataclass
class LaunchResult:
    bag: Path | None
    returncodes: dict[str, int]
    wall_s: float
    log_dir: Path
    ok: bool


def _node_args(name: str, cfg: LaunchConfig) -> list[str]:
    p: list[str] = []
    sim_time = "false" if cfg.realtime else "true"
    if name == "udv_sim_bridge":
        n_sub = 3 if cfg.record is not None else 2
        # Legs: supervisor; load cells and gait clock: walking node; each + recorder.
        n_hum = 2 if cfg.record is not None else 1
        # /clock readers: the time source of every use_sim_time node (supervisor,
        # steering, walking, driver), plus the driver's and the recorder's own subscriptions.
        n_clock = 7 if cfg.record is not None else 5
        if cfg.foxglove_port is not None:
            # The live view reads every topic (and /clock twice, like the recorder): counted, so
            # that its readers never stand in for a node the lockstep waits for.
            n_sub, n_hum, n_clock = n_sub + 1, n_hum + 1, n_clock + 2
        p += [f"scenario:={cfg.scenario}", f"realtime:={str(cfg.realtime).lower()}",
              f"expect_subscribers:={n_sub}", f"expect_humanoid_subscribers:={n_hum}", f"expect_clock_subscribers:={0 if cfg.realtime else n_clock}",
              f"wait_for_recorder:={str(cfg.record is not None and not cfg.realtime).lower()}", f"plant.seed:={cfg.seed}",
              f"plant.control_rate_hz:={cfg.control_rate_hz}", f"duration_s:={cfg.duration_s}"]
    else:
        p += [f"use_sim_time:={sim_time}"]
    if name == "udv_driver":
        p += [f"scenario:={cfg.scenario}", f"realtime:={str(cfg.realtime).lower()}",
              f"rate_hz:={cfg.control_rate_hz}"]
    if name in ("udv_steering_ctrl", "udv_walking_ctrl"):
        p += [f"control_rate_hz:={cfg.control_rate_hz}"]
    if name == "udv_supervisor":
        p += ["leg_encoders:=true"]
    if name == "udv_supervisor" and cfg.realtime:
        p += [f"command_wait_s:={2.0 / cfg.control_rate_hz}"]
    if name == "udv_recorder":
        # Topics whose publishers the sim bridge cannot see matched to the recorder.
        p += [f"output:={cfg.record}", f"ready_topics:={','.join(RECORDER_READY_TOPICS)}"]
    if name == "udv_foxglove":
        p += [f"port:={cfg.foxglove_port}"]
    p += cfg.extra.get(name, [])
    args = [executable(name), "--ros-args"]
    if cfg.params_file is not None:
        args += ["--params-file", str(cfg.params_file)]
    for item in p:
        args += ["-p", item]
    return args


def _stop(procs: dict[str, subprocess.Popen], order: list[str], grace: float = 35.0) -> None:
    for name in order:
        proc = procs.get(name)
        if proc is None or proc.poll() is not None:
            continue
        try:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=grace)
        except ProcessLookupError:
            pass


def launch(cfg: LaunchConfig) -> LaunchResult:
    nodes = [n for n in NODE_ORDER if (n != "udv_recorder" or cfg.record is not None)
             and (n != "udv_foxglove" or cfg.foxglove_port is not None)]
    if cfg.record is not None:
        cfg.record = Path(cfg.record)
        if cfg.record.exists():
            raise FileExistsError(f"bag directory {cfg.record} already exists")
        log_dir = cfg.record.parent / (cfg.record.name + ".logs")
    else:
        import tempfile

        log_dir = Path(tempfile.mkdtemp(prefix=f"udv_{cfg.scenario}_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    procs: dict[str, subprocess.Popen] = {}
    logs = []
    t0 = time.monotonic()
    ok = False
    restore = None
    if threading.current_thread() is threading.main_thread():
        # SIGTERM (e.g. from `timeout` or CI) must stop the children too.
        restore = signal.signal(signal.SIGTERM, _terminate)
    try:
        for name in nodes:
            log = open(log_dir / f"{name}.log", "w")
            logs.append(log)
            procs[name] = subprocess.Popen(_node_args(name, cfg), stdout=log, stderr=subprocess.STDOUT,
                                           env=env, start_new_session=True)
            if name in ("udv_recorder", "udv_foxglove"):
                _wait_for_line(log_dir / f"{name}.log", "recording" if name == "udv_recorder" else "serving",
                               procs[name], 30.0)
        sim = procs["udv_sim_bridge"]
        while True:
            rc = sim.poll()
            if rc is not None:
                ok = rc == 0
                break
            dead = [n for n, p in procs.items() if n != "udv_sim_bridge" and p.poll() is not None]
            if dead:
                print(f"udv launch: node(s) {', '.join(dead)} exited early; stopping the run "
                      f"(logs in {log_dir})", file=sys.stderr)
                break
            if time.monotonic() - t0 > cfg.timeout_s:
                print(f"udv launch: timeout after {cfg.timeout_s} s; stopping", file=sys.stderr)
                break
            time.sleep(0.05)
        time.sleep(0.3)  # let the last messages reach the recorder
    except KeyboardInterrupt:
        print("udv launch: interrupted; stopping the nodes", file=sys.stderr)
    finally:
        # The recorder first: once the sim bridge has stopped nothing new is
        # published, and the recorder drains its queues while every publisher
        # is still alive (a publisher that exits takes its unsent samples along).
        order = [n for n in ("udv_sim_bridge", "udv_recorder", "udv_foxglove", "udv_driver", "udv_steering_ctrl",
                             "udv_walking_ctrl", "udv_supervisor") if n in procs]
        _stop(procs, order)
        for log in logs:
            log.close()
        if restore is not None:
            signal.signal(signal.SIGTERM, restore)
    codes = {n: p.returncode for n, p in procs.items()}
    ok = ok and all(c == 0 for c in codes.values())
    return LaunchResult(cfg.record, codes, time.monotonic() - t0, log_dir, ok)


def _terminate(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def _wait_for_line(path: Path, needle: str, proc: subprocess.Popen, timeout: float) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise RuntimeError(f"{path.stem} exited at start:\n{path.read_text()}")
        if path.exists() and needle in path.read_text():
            return
        time.sleep(0.05)
    raise RuntimeError(f"{path.stem} did not start within {timeout} s")
