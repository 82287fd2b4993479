"""The ``udv`` command line as a process: what a shell sees."""

import subprocess
import sys
from pathlib import Path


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


def test_building_the_parser_imports_no_heavy_library():
    """Every ``udv`` command builds the whole parser first; ``udv sim walking`` once paid half
    a second for scipy (through the bag tools' steering-state labels) that only the bag
    commands need. The libraries load in the commands that use them."""
    code = ("import sys\nfrom udv_supervisor.cli import build_parser\nbuild_parser()\n"
            "print(' '.join(m for m in ('scipy', 'rosbags', 'sklearn', 'matplotlib', 'rclpy', 'mcap') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
