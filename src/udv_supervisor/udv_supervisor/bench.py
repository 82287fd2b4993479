"""``make bench``: step costs, measured side by side in one run.

So far: fuzzy inference per call (the project's engine against scikit-fuzzy's
``ControlSystemSimulation`` on the same rule bases and inputs, with their
largest disagreement), and whole control steps of the library loop. Each
figure is the median of several repetitions, with the spread; the machine's
core count is printed. Results go to ``bench/results.json``.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from pathlib import Path

import numpy as np


def _time_per_call(fn, args_list, repeats: int = 5, setup=None) -> tuple[float, float]:
    """(median, spread) of the seconds per call over ``repeats`` passes.

    ``setup()`` runs before each pass, untimed (a controller reset: stamps
    must not go backwards between passes).
    """
    per = []
    for _ in range(repeats):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        for a in args_list:
            fn(*a)
        per.append((time.perf_counter() - t0) / len(args_list))
    return statistics.median(per), max(per) - min(per)


def bench_fuzzy(n: int = 2000, n_ref: int = 60) -> list[dict]:
    from udv_model import fuzzy_reference, rulebases

    rng = np.random.default_rng(0)
    rows = []
    for name, build in (("table2", rulebases.table2_fuzzy_pid), ("table3", rulebases.table3_basis),
                        ("table4", rulebases.table4_scaling)):
        eng = build()
        lo = [r[0] for r in eng.input_ranges]
        hi = [r[1] for r in eng.input_ranges]
        xs = [tuple(float(v) for v in rng.uniform(lo, hi)) for _ in range(n)]
        ours, ours_sp = _time_per_call(eng.evaluate, xs)
        ref_x = xs[:n_ref]
        ref, ref_sp = _time_per_call(lambda *x: fuzzy_reference.reference_eval(name, *x), ref_x, repeats=3)
        worst = 0.0
        for x in ref_x:
            a, b = eng.evaluate(*x), fuzzy_reference.reference_eval(name, *x)
            for va, vb, (olo, ohi) in zip(a, b, eng.output_ranges):
                worst = max(worst, abs(va - vb) / (ohi - olo))
        rows.append({"rule_base": name, "engine_us": ours * 1e6, "engine_spread_us": ours_sp * 1e6,
                     "skfuzzy_us": ref * 1e6, "skfuzzy_spread_us": ref_sp * 1e6, "speedup": ref / ours,
                     "max_diff_of_range": worst})
    return rows


def bench_steps() -> list[dict]:
    from udv_model.signals import (DriveStatus, ImuReading, SensorFrame, SliderReading, SteeringReading,
                                   WheelReading)
    from udv_steering_ctrl.controller import SteeringController, SteeringParams
    from udv_walking_ctrl.controller import WalkingController, WalkingParams

    rows = []
    for ctrl in ("pid", "fuzzy-pid"):
        c = SteeringController(SteeringParams(controller=ctrl))
        frames = [SensorFrame(k * 1e-3, ImuReading(k * 1e-3, 0.2, 0.0, 2.9), WheelReading(k * 1e-3, (0.0,) * 4, (60.0,) * 4),
                              SteeringReading(k * 1e-3, 0.02), SliderReading(k * 1e-3, (-0.1 * k / 2000, 0.0), (0.0, 0.0)),
                              DriveStatus(k * 1e-3, True)) for k in range(2000)]
        med, sp = _time_per_call(c.step, [(f,) for f in frames], setup=c.reset)
        rows.append({"step": f"steering {ctrl}", "us": med * 1e6, "spread_us": sp * 1e6})
    rng = np.random.default_rng(1)
    for ctrl in ("pid", "vufc-adrc", "vufc-adrc-kmeans"):
        w = WalkingController(WalkingParams(controller=ctrl))
        args = [(k * 1e-3, (0.0, 0.0), tuple(rng.normal(0, 0.02, 2)), (0.0, 0.0)) for k in range(2000)]
        med, sp = _time_per_call(w.step, args, setup=w.reset)
        rows.append({"step": f"walking {ctrl}", "us": med * 1e6, "spread_us": sp * 1e6})
    return rows


def main() -> int:
    print(f"udv bench on {os.cpu_count()} cores (medians of repeated passes; spread = max - min)")
    fz = bench_fuzzy()
    print(f"\n{'rule base':10s} {'engine us':>10s} {'skfuzzy us':>11s} {'speed-up':>9s} {'max |diff|/range':>17s}")
    for r in fz:
        print(f"{r['rule_base']:10s} {r['engine_us']:10.1f} {r['skfuzzy_us']:11.0f} {r['speedup']:9.0f} "
              f"{r['max_diff_of_range']:17.1e}")
    st = bench_steps()
    print(f"\n{'control step':28s} {'us':>8s} {'spread':>8s}")
    for r in st:
        print(f"{r['step']:28s} {r['us']:8.1f} {r['spread_us']:8.1f}")
    out = Path("bench")
    out.mkdir(exist_ok=True)
    (out / "results.json").write_text(json.dumps({"cores": os.cpu_count(), "fuzzy": fz, "steps": st}, indent=2))
    print(f"\nwritten to {out / 'results.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
