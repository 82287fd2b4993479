"""Section 1: fuzzy inference per call, the project's engine beside its peers.

On each rule base (Table 2: two inputs, three outputs; Table 3: the VUFC
basis; Table 4: the scaling factors) the same ``n`` random inputs, uniform on
the input universes, go through

* the project's :class:`udv_model.fuzzy.MamdaniController` (timed on all);
* scikit-fuzzy's ``ControlSystemSimulation`` built independently from the
  printed tables (:mod:`udv_model.fuzzy_reference`): timed per scalar
  ``compute()`` on the first ``n_sk_timed`` inputs (tens of ms a call), and
  compared with the project's outputs on all ``n`` inputs through its own
  array mode (same fuzzification, rule firing and defuzzification code);
* pyfuzzylite, an ``Engine`` with the same triangles, rules and operators
  (min AND, min implication, max aggregation, centroid), built from the
  project's partitions and rule table (:func:`pyfuzzylite_engine`).

Agreement is ``max |ours - skfuzzy| / (output range)`` over all inputs and
outputs. pyfuzzylite integrates its centroid numerically (1000 points), so
its own difference from scikit-fuzzy is shown for information only.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from udv_supervisor.bench import Peer, Row, time_per_call

#: Targets of issue 6.
SPEEDUP_SKFUZZY = 1000.0
SPEEDUP_PYFUZZYLITE = 10.0
AGREEMENT = 1e-6
#: The rule bases the issue sets targets for (Table 4 is shown for information).
TARGETED = ("table2", "table3")

_TITLES = {"table2": "Table 2 Fuzzy-PID (2 in, 3 out)", "table3": "Table 3 VUFC basis (2 in, 1 out)",
           "table4": "Table 4 scaling factors (1 in, 3 out)"}


def pyfuzzylite_engine(eng: Any) -> Any:
    """A pyfuzzylite ``Engine`` with ``eng``'s sets and rules (``ImportError``
    if pyfuzzylite is not installed)."""
    import fuzzylite as fl

    def terms(p: Any) -> list:
        n = p.n_terms
        return [fl.Triangle(t, p.peak(max(j - 1, 0)), p.peak(j), p.peak(min(j + 1, n - 1)))
                for j, t in enumerate(p.terms)]

    e = fl.Engine(name=eng.name)
    e.input_variables = [fl.InputVariable(name=p.name, minimum=p.lo, maximum=p.hi, lock_range=True,
                                          terms=terms(p)) for p in eng.inputs]
    e.output_variables = [fl.OutputVariable(name=p.name, minimum=p.lo, maximum=p.hi, lock_range=False,
                                            aggregation=fl.Maximum(), defuzzifier=fl.Centroid(),
                                            default_value=float("nan"), terms=terms(p)) for p in eng.outputs]
    rules = []
    for combo in itertools.product(*(p.terms for p in eng.inputs)):
        cons = eng.consequent(*combo)
        text = ("if " + " and ".join(f"{p.name} is {t}" for p, t in zip(eng.inputs, combo)) + " then "
                + " and ".join(f"{p.name} is {t}" for p, t in zip(eng.outputs, cons)))
        rules.append(fl.Rule.create(text, e))
    e.rule_blocks = [fl.RuleBlock(name="rules", conjunction=fl.Minimum(), disjunction=fl.Maximum(),
                                  implication=fl.Minimum(), activation=fl.General(), rules=rules)]
    if not e.is_ready():
        raise RuntimeError(f"pyfuzzylite engine for {eng.name} is not ready")
    return e


def _pyfuzzylite_eval(engine: Any):
    ins = engine.input_variables
    outs = engine.output_variables

    def ev(*x: float) -> tuple[float, ...]:
        for v, xv in zip(ins, x):
            v.value = xv
        engine.process()
        return tuple(float(np.asarray(o.value).ravel()[0]) for o in outs)

    return ev


def _worst(eng: Any, xs: list[tuple[float, ...]], other: np.ndarray) -> float:
    ours = np.array([eng.evaluate(*x) for x in xs])
    span = np.array([hi - lo for lo, hi in eng.output_ranges])
    return float(np.max(np.abs(ours - other) / span))


def bench_fuzzy(n: int = 1000, n_sk_timed: int = 20, n_fl_timed: int = 100, n_fl_diff: int = 200,
                repeats: int = 5, sk_repeats: int = 3, names: tuple[str, ...] = ("table2", "table3", "table4"),
                seed: int = 0) -> list[Row]:
    """One row per rule base (see the module docstring)."""
    from udv_model import fuzzy_reference, rulebases

    try:
        import fuzzylite
    except ImportError:
        fuzzylite = None
    have_fl = fuzzylite is not None
    rng = np.random.default_rng(seed)
    rows = []
    for name in names:
        eng = rulebases.RULEBASES[name]()
        lo = [r[0] for r in eng.input_ranges]
        hi = [r[1] for r in eng.input_ranges]
        xs = [tuple(float(v) for v in rng.uniform(lo, hi)) for _ in range(n)]
        ours, ours_sp, ours_wall = time_per_call(eng.evaluate, xs, repeats=repeats, chunk=50)
        sk_x = xs[:n_sk_timed]
        fuzzy_reference.reference_eval(name, *xs[0])  # build outside the timing
        sk, sk_sp, sk_wall = time_per_call(lambda *x: fuzzy_reference.reference_eval(name, *x), sk_x,
                                  repeats=sk_repeats, chunk=1)
        sk_all = fuzzy_reference.reference_eval_batch(name, *(np.array(c) for c in zip(*xs)))
        worst = _worst(eng, xs, sk_all)
        peers = [Peer("scikit-fuzzy 0.5.0 ControlSystemSimulation", sk, "s", sk_sp, sk / ours,
                      f"{len(sk_x)} inputs x {sk_repeats}")]
        targeted = name in TARGETED
        met = sk / ours >= SPEEDUP_SKFUZZY and worst <= AGREEMENT
        extra: dict[str, Any] = {"n_inputs": n, "max_diff_of_range_vs_skfuzzy": worst,
                                 "wall_s": {"engine": ours_wall, "skfuzzy": sk_wall}}
        if have_fl:
            ev = _pyfuzzylite_eval(pyfuzzylite_engine(eng))
            fl_x = xs[:n_fl_timed]
            fl_t, fl_sp, fl_wall = time_per_call(ev, fl_x, repeats=sk_repeats, chunk=5)
            fl_out = np.array([ev(*x) for x in xs[:n_fl_diff]])
            span = np.array([b - a for a, b in eng.output_ranges])
            fl_diff = float(np.max(np.abs(fl_out - sk_all[:n_fl_diff]) / span))
            peers.append(Peer("pyfuzzylite 8.0.6", fl_t, "s", fl_sp, fl_t / ours,
                              f"its max |diff|/range vs scikit-fuzzy on {len(fl_out)} inputs {fl_diff:.1e}"))
            extra["pyfuzzylite_max_diff_of_range_vs_skfuzzy"] = fl_diff
            extra["wall_s"]["pyfuzzylite"] = fl_wall
            met = met and fl_t / ours >= SPEEDUP_PYFUZZYLITE
        else:
            peers.append(Peer("pyfuzzylite", None, "s", note="not installed (make bench installs it)"))
            met = None if met else False
        target = (f">= {SPEEDUP_SKFUZZY:g}x scikit-fuzzy, >= {SPEEDUP_PYFUZZYLITE:g}x pyfuzzylite, "
                  f"max |diff|/range <= {AGREEMENT:g}") if targeted else "(no target: not in the issue)"
        rows.append(Row(1, f"{_TITLES[name]}: inference per call", ours, "s", ours_sp, peers,
                        target=target, met=met if targeted else None, note=f"max |diff|/range vs scikit-fuzzy on {n} inputs: {worst:.1e}",
                        extra=extra))
    return rows
