"""Section 6: offline work, as a user runs it (wall time of the whole command,
interpreter start included).

* ``udv levels train --samples 100000`` (the section 4.2-1 data set and
  K-means levels), target under 10 s;
* ``udv sim walking --controller vufc-adrc-kmeans --duration 6`` (the
  section 5.2 library loop), target under 2 s.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from udv_supervisor.bench import Row, median_spread

#: Targets of issue 6.
LEVELS_S = 10.0
WALKING_S = 2.0


def _timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({out.returncode}): {out.stderr.strip()[-400:]}")
    return wall


def bench_offline(quick: bool = False, repeats: int = 3) -> list[Row]:
    """Two rows; ``quick`` runs smaller problems once (no target verdict)."""
    udv = str(Path(sys.executable).parent / "udv")
    samples = 10_000 if quick else 100_000
    walk_s = 1.0 if quick else 6.0
    reps = 1 if quick else repeats
    with tempfile.TemporaryDirectory(prefix="udv_bench_levels_") as tmp:
        lv = [_timed([udv, "levels", "train", "--samples", str(samples), "--seed", "0",
                      "--out", str(Path(tmp) / f"levels_{i}.json")]) for i in range(reps)]
    wk = [_timed([udv, "sim", "walking", "--controller", "vufc-adrc-kmeans", "--duration", str(walk_s), "--json"])
          for _ in range(reps)]
    lv_m, lv_sp = median_spread(lv)
    wk_m, wk_sp = median_spread(wk)
    return [Row(6, f"udv levels train --samples {samples}", lv_m, "s", lv_sp,
                target=f"< {LEVELS_S:g} s" if not quick else "", met=None if quick else lv_m < LEVELS_S),
            Row(6, f"udv sim walking --duration {walk_s:g} (vufc-adrc-kmeans)", wk_m, "s", wk_sp,
                target=f"< {WALKING_S:g} s" if not quick else "", met=None if quick else wk_m < WALKING_S)]
