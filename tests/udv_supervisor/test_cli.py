"""The ``udv`` command line as a process: what a shell sees."""

import subprocess
import sys
from pathlib import Path

import pytest

from udv_supervisor import cli


def test_a_reader_that_goes_away_is_not_a_traceback():
    """``udv params | head``: the pipe closes before udv has written everything."""
    udv = Path(sys.executable).parent / "udv"
    p = subprocess.Popen([str(udv), "params"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader is gone before the first write
    rc = p.wait(timeout=60)
    err = p.stderr.read().decode()
    p.stderr.close()
    assert rc == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err, err



# A bad argument stops the command before it runs, naming the argument, with no traceback
# (each of these raised one from deep inside the run, or from numpy's seeding, or ran for
# minutes before failing to write its result).
BAD_ARGS = [
    (["sim", "steering", "--seed", "-1"], "--seed"),
    (["sim", "walking", "--seed", "2147483648"], "--seed"),
    (["sim", "walking", "--duration", "-1"], "--duration"),
    (["sim", "walking", "--duration", "nan"], "--duration"),
    (["sim", "steering", "--duration", "inf"], "--duration"),
    (["sim", "walking", "--duration", "1e-9"], "--duration"),
    (["sim", "steering", "--duration", "2"], "--duration 2 s"),
    (["sim", "walking", "--compare", "--seeds", "0,-3"], "--seeds"),
    (["circular-test", "--seed", "-1"], "--seed"),
    (["circular-test", "--plot", "{missing}/fig12.png"], "--plot"),
    (["sim", "walking", "--plot", "{missing}/fig10.png"], "--plot"),
    (["levels", "train", "--samples", "100", "--seed", "-1", "--out", "/tmp/l.json"], "--seed"),
    (["levels", "train", "--samples", "100", "--out", "{missing}/l.json"], "--out"),
    (["gait", "--cycles", "0"], "--cycles"),
    (["launch", "mission", "--seed", "-1"], "--seed"),
    (["launch", "mission", "--duration", "inf"], "duration"),
    (["sim-bridge", "--realtime", "--seed", "99999999999"], "seed"),
    (["soak", "--minutes", "1", "--rate", "0"], "control rate"),
    (["soak", "--minutes", "1", "--json", "{missing}/soak.json"], "--json"),  # written after the whole soak
    (["kill-loop", "--minutes", "1", "--rate", "nan"], "control rate"),
]


@pytest.mark.parametrize("argv, named", BAD_ARGS, ids=[" ".join(a) for a, _n in BAD_ARGS])
def test_a_bad_argument_is_named_before_anything_runs(argv, named, capsys, tmp_path):
    argv = [a.replace("{missing}", str(tmp_path / "no_such_dir")) for a in argv]
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse's refusal
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert named in err and "Traceback" not in err, err


def test_walking_runs_the_duration_asked_for(capsys):
    """``--duration 10`` was taken for 'not given' (the steering default) and ran 6 s of walking."""
    assert cli.main(["sim", "walking", "--controller", "pid", "--duration", "10"]) == 0
    assert "first 10.0 s" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["circular-test"], ["sim", "walking", "--tune", "pid", "--seeds", "0,1"]],
                         ids=["circular-test", "tune-with-workers"])
def test_ctrl_c_on_a_long_run_is_one_line_not_a_traceback(argv):
    """SIGINT to the whole process group, as a terminal's Ctrl-C: the command says it was
    interrupted and exits 130; the tuner's worker processes print nothing either."""
    import os
    import signal
    import time

    udv = Path(sys.executable).parent / "udv"
    p = subprocess.Popen([str(udv), *argv], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         start_new_session=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.default_int_handler))
    try:
        time.sleep(3.0)  # well into the run (the parser and imports take about 1 s)
        os.killpg(p.pid, signal.SIGINT)
        out, _ = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 130, out[-2000:]
    assert "interrupted" in out and "Traceback" not in out and "KeyboardInterrupt" not in out, out[-2000:]


def test_the_launch_summary_checks_the_scenarios_phases():
    from types import SimpleNamespace

    from udv_model.params import DEFAULT_VEHICLE
    from udv_sim_bridge.scenarios import steady_turn

    phases = list(steady_turn(DEFAULT_VEHICLE.L).segments)

    def summary(changes, transitions=(), times=()):
        return SimpleNamespace(mode_sequence=[4] + [m for _t, m in changes], mode_changes=changes,
                               transitions=list(transitions), transition_times_s=list(times), K_before=None, slider_x_min=0.0, slider_x_max=0.0,
                               slider_x_final=0.0, counts={}, duration_s=9.0)
    assert "Phases: each of the 3 ended in its mode" in cli.summary_text(summary([(0.2, 3), (3.21, 1)]), Path("b"),
                                                                        phases)
    text = cli.summary_text(summary([(0.2, 3)]), Path("b"), phases)  # Q1 never came
    assert "Phases NOT as planned: turn, control on" in text
    assert "Phases" not in cli.summary_text(summary([(0.2, 3)]), Path("b"))  # real time: not checked
    # Each transition with its time in the bag: in real time the supervisor's own t= is the epoch.
    text = cli.summary_text(summary([(1798211450.215, 3)], ["S43 Q4->Q3 t=1798211450.215"], [0.215]), Path("b"))
    assert "Mode timeline: Q4 -> Q3\n    0.215 s  S43 Q4->Q3 t=1798211450.215\n" in text, text


def test_udv_params_marks_the_parameters_that_take_a_new_value_while_running(capsys):
    assert cli.main(["params"]) == 0
    rows = {line.split("|")[1].strip(): line for line in capsys.readouterr().out.splitlines()
            if line.startswith("| `")}
    assert "| tunable |" in rows["`gains.k_u`"] and "| tunable |" in rows["`adrc_x.omega_c`"]
    assert "| read-only |" in rows["`controller`"] and "| read-only |" in rows["`control_rate_hz`"]
