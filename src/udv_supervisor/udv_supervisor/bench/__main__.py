"""``python -m udv_supervisor.bench [--quick] [--sections 1,2,...]`` (``make bench``).

Runs the sections of issue 6 (see :mod:`udv_supervisor.bench`), prints one
markdown table and writes it, with every row and the raw figures, to
``bench/results.json`` (key ``table_markdown``; ``--out DIR`` to change the
folder; ``bench/results.json`` is gitignored).
``--quick``: a smoke run, small sizes and one repetition (no verdicts on
the offline targets).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import sys
from pathlib import Path
from typing import Any

from udv_supervisor.bench import Row, cpu_times, reference_loop_s, steal_share

SECTIONS = {1: "fuzzy inference", 2: "control steps", 3: "lockstep graph", 4: "real time", 5: "recording",
            6: "offline"}


def fmt(value: float | None, unit: str) -> str:
    """A figure with a readable unit."""
    if value is None:
        return "-"
    if unit == "s":
        a = abs(value)
        if a >= 1.0:
            return f"{value:.2f} s"
        if a >= 1e-3:
            return f"{value * 1e3:.2f} ms"
        return f"{value * 1e6:.2f} µs"
    if unit == "share":
        return f"{value:.2%}"
    if unit == "x":
        return f"{value:.3f}"
    if unit == "msg/s":
        return f"{value:.0f} msg/s"
    return f"{value:.1f} {unit}"


def markdown(rows: list[Row], header: str) -> str:
    """The results table."""
    out = [header, "", "| # | measurement | project (median ± spread) | compared with, same run | target | met |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        val = fmt(r.value, r.unit)
        if r.spread:  # None: not measured; exactly 0: a single run
            val += f" ± {fmt(r.spread, r.unit)}"
        peers = []
        for p in r.peers:
            s = f"{p.name}: {fmt(p.value, p.unit)}"
            if p.spread and p.value is not None:
                s += f" ± {fmt(p.spread, p.unit)}"
            if p.ratio is not None:
                s += f" (**{p.ratio:,.0f}×**)" if p.ratio >= 10 else f" (**{p.ratio:.2f}**)"
            if p.note:
                s += f"; {p.note}"
            peers.append(s)
        cell = "<br>".join(peers + ([r.note] if r.note else []))
        met = "" if r.met is None else ("yes" if r.met else "**MISSED**")
        out.append(f"| {r.section} | {r.item} | {val} | {cell} | {r.target} | {met} |")
    missed = [r for r in rows if r.met is False]
    out.append("")
    out.append("Targets missed: " + ("; ".join(r.item for r in missed) if missed else "none") + ".")
    return "\n".join(out)


def _domain() -> None:
    """A domain of its own unless the caller chose one (other graphs on the
    machine must not answer the benchmark's messages), localhost only."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(101 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def run(sections: list[int], quick: bool) -> tuple[list[Row], dict[str, Any]]:
    """Run the chosen sections; (rows, raw figures)."""
    rows: list[Row] = []
    raw: dict[str, Any] = {}
    if 1 in sections:
        from udv_supervisor.bench.fuzzy import bench_fuzzy

        rows += (bench_fuzzy(n=200, n_sk_timed=3, n_fl_timed=10, n_fl_diff=20, repeats=3, sk_repeats=1) if quick else bench_fuzzy())
    if 2 in sections:
        from udv_supervisor.bench.steps import bench_steps

        rows += bench_steps(n=300, repeats=3) if quick else bench_steps()
    if {3, 4, 5} & set(sections):
        from udv_supervisor.bench.graph import bench_graph

        _domain()
        g_rows, raw["graph"] = bench_graph(quick=quick)
        rows += [r for r in g_rows if r.section in sections]
    if 6 in sections:
        from udv_supervisor.bench.offline import bench_offline

        rows += bench_offline(quick=quick)
    return rows, raw


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m udv_supervisor.bench", description="udv benchmarks (issue 6)")
    ap.add_argument("--quick", action="store_true", help="smoke run: small sizes, one repetition")
    ap.add_argument("--sections", default="1,2,3,4,5,6", help="comma-separated subset of 1-6 (default: all)")
    ap.add_argument("--out", default="bench", help="folder for results.json (default: bench)")
    a = ap.parse_args(argv)
    try:
        sections = sorted({int(s) for s in a.sections.split(",") if s.strip()})
    except ValueError:
        print(f"udv bench: --sections must be numbers 1-6, got {a.sections!r}", file=sys.stderr)
        return 2
    if not sections or not set(sections) <= set(SECTIONS):
        print(f"udv bench: --sections must be a subset of 1-6, got {a.sections!r}", file=sys.stderr)
        return 2
    load = os.getloadavg()
    cpu0 = cpu_times()
    ref = reference_loop_s()
    header = (f"udv bench{' --quick' if a.quick else ''} on {os.cpu_count()} cores "
              f"({platform.processor() or platform.machine()}, Python {platform.python_version()}), load average at start {load[0]:.2f}, "
              f"reference loop {ref * 1e3:.0f} ms (2,000,000 integer additions in pure Python, thread CPU time: "
              f"the machine's own speed), "
              f"{_dt.datetime.now().isoformat(timespec='seconds')}. Medians; sections 1-2: thread CPU time per call, "
              f"spread = interquartile range of the timed passes; sections 3-6: wall clock, spread = max - min "
              f"of the runs")
    print(f"udv bench: sections {', '.join(SECTIONS[s] for s in sections)} ...", flush=True)
    rows, raw = run(sections, a.quick)
    end = os.getloadavg()
    steal = steal_share(cpu0, cpu_times())
    stolen = (f" The host took {steal:.0%} of the busy CPU time of the whole run (steal, /proc/stat): the "
              f"time figures of a shared virtual machine are not the software's alone."
              if steal is not None else "")
    table = markdown(rows, header) + (f"\nLoad average at the end: {end[0]:.2f} (on few cores, figures shift "
                                      f"with other work on the machine).{stolen}")
    print("\n" + table)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    doc = {"cores": os.cpu_count(), "load_average_start": load, "load_average_end": end, "cpu_steal": steal,
           "reference_loop_s": ref,
           "quick": a.quick, "sections": sections, "table_markdown": table, "rows": [r.to_dict() for r in rows],
           "raw": raw}
    (out / "results.json").write_text(json.dumps(doc, indent=2, default=str))
    print(f"\nwritten to {out / 'results.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
