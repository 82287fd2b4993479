"""``python -m udv_supervisor.bench.callbacks FILE [--skip S] [--top N]``: a node process's
callbacks, timed with ``UDV_CALLBACK_TIMES=DIR`` (:class:`udv_msgs_py.node_tools.CallbackTimes`),
summed up per callback: its share of a core, calls per second, duration p50 / p99 / max, and
how often a second it took longer than 300 µs (a third of a 1 kHz period).

    mkdir -p /tmp/cb && UDV_CALLBACK_TIMES=/tmp/cb udv launch mission --single-process \\
        --realtime --rate 1000 --duration 14 --no-record
    python -m udv_supervisor.bench.callbacks /tmp/cb/*.callbacks.json --skip 3
"""

from __future__ import annotations

import argparse
import json
import sys

LONG_S = 300e-6


def summary(records: list, skip_s: float = 0.0) -> tuple[float, list[dict]]:
    """``(span [s], rows)``: one row per callback name, the largest share of a core first;
    records that start within ``skip_s`` of the first are left out (start-up)."""
    if not records:
        return 0.0, []
    t0 = records[0][0]
    kept = [r for r in records if r[0] - t0 >= skip_s]
    if len(kept) < 2:
        return 0.0, []
    span = kept[-1][0] + kept[-1][1] - kept[0][0]
    by: dict[str, list[float]] = {}
    for _t, d, name in kept:
        by.setdefault(name, []).append(d)
    rows = []
    for name, ds in by.items():
        ds.sort()
        rows.append({"callback": name, "core_share": sum(ds) / span, "per_s": len(ds) / span,
                     "p50_s": ds[len(ds) // 2], "p99_s": ds[min(len(ds) - 1, int(len(ds) * 0.99))],
                     "max_s": ds[-1], "long_per_s": sum(d > LONG_S for d in ds) / span})
    rows.sort(key=lambda r: -r["core_share"])
    return span, rows


def main(argv: list[str] | None = None) -> int:
    """The command line; prints the table, exit code 0 (1: no callbacks kept, 2: unreadable file)."""
    ap = argparse.ArgumentParser(prog="python -m udv_supervisor.bench.callbacks", description=__doc__.split("\n\n")[0])
    ap.add_argument("file")
    ap.add_argument("--skip", type=float, default=0.0, help="leave out the first S seconds (start-up)")
    ap.add_argument("--top", type=int, default=25)
    a = ap.parse_args(argv)
    try:
        with open(a.file) as fh:
            records = json.load(fh)
    except (OSError, ValueError) as exc:
        print(f"callbacks: cannot read {a.file}: {exc}", file=sys.stderr)
        return 2
    span, rows = summary(records, a.skip)
    if not rows:
        print(f"callbacks: no callbacks after the first {a.skip:g} s in {a.file}", file=sys.stderr)
        return 1
    print(f"{span:.1f} s, {len(records)} callbacks; "
          f"{sum(r['core_share'] for r in rows) * 100:.1f} % of a core in them")
    print(f"{'core':>6} {'per s':>8} {'p50 us':>7} {'p99 us':>7} {'max us':>7} {'>300us/s':>9}  callback")
    for r in rows[:a.top]:
        print(f"{r['core_share'] * 100:5.1f}% {r['per_s']:8.1f} {r['p50_s'] * 1e6:7.0f} {r['p99_s'] * 1e6:7.0f} "
              f"{r['max_s'] * 1e6:7.0f} {r['long_per_s']:9.1f}  {r['callback']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
