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

