"""The suite's DDS isolation under its two workers (tests/conftest.py, pytest.ini): every
worker runs on a ROS_DOMAIN_ID of its own, claimed or pinned, with discovery on localhost.

Each case runs a small pytest session with this repository's own pytest.ini and conftest
(loaded as a plugin) over two test files, one per worker, that write down what they see."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent

PROBE = '''
import json, os, pathlib
def test_env():
    with pathlib.Path(os.environ["ISO_OUT"]).open("a") as fh:
        fh.write(json.dumps([os.environ.get("PYTEST_XDIST_WORKER"), os.environ["ROS_DOMAIN_ID"],
                             os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]]) + "\\n")
'''


def _run(tmp_path: Path, **env: str) -> tuple[subprocess.CompletedProcess, list[list[str]]]:
    files = []
    for name in ("a", "b"):
        f = tmp_path / f"test_{name}.py"
        f.write_text(PROBE)
        files.append(str(f))
    out = tmp_path / "seen.jsonl"
    environ = {k: v for k, v in os.environ.items() if k != "UDV_TEST_DOMAIN_ID"}
    environ.update(ISO_OUT=str(out), PYTHONPATH=str(TESTS), **env)
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "-c", str(REPO / "pytest.ini"), "--rootdir", str(tmp_path),
                           "-p", "conftest", *files],
                          cwd=tmp_path, env=environ, capture_output=True, text=True, timeout=120)
    seen = [json.loads(line) for line in out.read_text().splitlines()] if out.exists() else []
    return proc, seen


def test_each_worker_claims_a_domain_of_its_own(tmp_path):
    proc, seen = _run(tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert sorted(w for w, _, _ in seen) == ["gw0", "gw1"]  # pytest.ini's two workers
    domains = {d for _, d, _ in seen}
    assert len(domains) == 2 and all(1 <= int(d) <= 100 for d in domains)
    assert all(r == "LOCALHOST" for _, _, r in seen)
    assert os.environ["ROS_DOMAIN_ID"] not in domains  # nor this session's


def test_a_pinned_domain_gives_each_worker_the_next(tmp_path):
    proc, seen = _run(tmp_path, UDV_TEST_DOMAIN_ID="150")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert sorted((w, d) for w, d, _ in seen) == [("gw0", "150"), ("gw1", "151")]


def test_a_pinned_domain_past_the_port_range_fails_the_session(tmp_path):
    """gw1 would take 233: its conftest raises, and the session fails naming why (xdist reports
    the failed start itself or, having replaced the worker, leaves it to the guard below)."""
    proc, seen = _run(tmp_path, UDV_TEST_DOMAIN_ID="232")
    assert proc.returncode != 0 and not any(w == "gw1" for w, _, _ in seen)
    assert "UDV_TEST_DOMAIN_ID=232 gives worker gw1 ROS_DOMAIN_ID 233, outside 0..232" in proc.stdout + proc.stderr


def test_a_crashed_worker_fails_a_session_that_passed(request, monkeypatch, capsys):
    """The guard against xdist#814 (a session whose workers crashed at start-up ending "no tests
    ran" with status 0): the controller's record of a worker down with an error turns a passing
    status into a failure, naming the worker and the error; a clean stop changes nothing."""
    mod = next(p for p in request.config.pluginmanager.get_plugins()
               if getattr(p, "__file__", None) == str(TESTS / "conftest.py"))
    monkeypatch.setattr(mod, "_crashed", [])  # this worker's own session keeps its list
    node = SimpleNamespace(gateway=SimpleNamespace(id="gw7"))
    session = SimpleNamespace(exitstatus=pytest.ExitCode.OK)
    mod.pytest_testnodedown(node, None)  # a worker that finished
    mod.pytest_sessionfinish(session, session.exitstatus)
    assert session.exitstatus == pytest.ExitCode.OK
    error = ('Traceback (most recent call last):\n  File "x.py", line 1\nRuntimeError: no ID\n\n'
             "The above exception was the direct cause of the following exception:\n\n"
             "_pytest.config.PluginImportFailure: conftest\n")
    mod.pytest_testnodedown(node, error)
    mod.pytest_sessionfinish(session, session.exitstatus)
    assert session.exitstatus == pytest.ExitCode.INTERNAL_ERROR
    assert "1 test worker(s) crashed, the session fails:\n  gw7: RuntimeError: no ID" in capsys.readouterr().out
    session.exitstatus = pytest.ExitCode.TESTS_FAILED  # a failing status stays what it is
    mod.pytest_sessionfinish(session, session.exitstatus)
    assert session.exitstatus == pytest.ExitCode.TESTS_FAILED
