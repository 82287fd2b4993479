"""scikit-fuzzy twins of the paper's rule bases, for tests and benchmarks only.

Each system is built with scikit-fuzzy's own API (``Antecedent``,
``Consequent``, ``trimf``, ``Rule``, ``ControlSystemSimulation``) straight
from the printed tables in :mod:`udv_model.paper` (Tables 2-4, section 4.2-2),
independently of :mod:`udv_model.rulebases`' rule dictionaries, so that a
swapped row/column convention in either would show up as a disagreement.
Only the universe grid size is shared with the fast engine
(:data:`udv_model.fuzzy.DEFAULT_GRID_POINTS`).

scikit-fuzzy is imported inside the functions: the controller stack itself
never needs it. A call costs tens of milliseconds.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from functools import cache
from typing import Any

from udv_model import paper
from udv_model.fuzzy import DEFAULT_GRID_POINTS

__all__ = ["REFERENCE_NAMES", "reference_eval", "reference_eval_batch", "reference_simulation"]

#: Short names accepted by :func:`reference_eval`.
REFERENCE_NAMES = ("table2", "table3", "table4")


def _variable(kind: Any, label: str, universe: tuple[float, float],
              terms: tuple[str, ...], n_points: int) -> Any:
    """Antecedent/Consequent with a uniform triangular partition whose
    vertices are taken from the sampled universe itself."""
    import numpy as np
    import skfuzzy as fuzz

    n = len(terms)
    if (n_points - 1) % (n - 1):
        raise ValueError(f"n_points - 1 = {n_points - 1} not divisible by {n - 1}")
    x = np.linspace(universe[0], universe[1], n_points)
    var = kind(x, label)
    m = (n_points - 1) // (n - 1)
    for j, term in enumerate(terms):
        abc = [x[max(j - 1, 0) * m], x[j * m], x[min(j + 1, n - 1) * m]]
        var[term] = fuzz.trimf(x, abc)
    return var


def _table2(n_points: int) -> tuple[Any, tuple[str, ...], tuple[str, ...]]:
    from skfuzzy import control as ctrl

    t = paper.SEVEN_TERMS
    ke = _variable(ctrl.Antecedent, "Ke", paper.FPID_KE_UNIVERSE, t, n_points)
    kec = _variable(ctrl.Antecedent, "Kec", paper.FPID_KEC_UNIVERSE, t, n_points)
    dkp = _variable(ctrl.Consequent, "dkp", paper.FPID_DKP_UNIVERSE, t, n_points)
    dki = _variable(ctrl.Consequent, "dki", paper.FPID_DKI_UNIVERSE, t, n_points)
    dkd = _variable(ctrl.Consequent, "dkd", paper.FPID_DKD_UNIVERSE, t, n_points)
    rules = []
    # Table 2: row = Kec term, column = Ke term, cell = dkp/dki/dkd.
    for row_term, line in zip(t, paper.TABLE2):
        for col_term, cell in zip(t, line.split()):
            p, i, d = cell.split("/")
            rules.append(ctrl.Rule(ke[col_term] & kec[row_term],
                                   (dkp[p], dki[i], dkd[d])))
    return ctrl.ControlSystem(rules), ("Ke", "Kec"), ("dkp", "dki", "dkd")


def _table3(n_points: int) -> tuple[Any, tuple[str, ...], tuple[str, ...]]:
    from skfuzzy import control as ctrl

    t = paper.SEVEN_TERMS
    u = paper.VUFC_BASIS_UNIVERSE
    e = _variable(ctrl.Antecedent, "ZMPe", u, t, n_points)
    ec = _variable(ctrl.Antecedent, "ZMPec", u, t, n_points)
    yd = _variable(ctrl.Consequent, "yd", u, t, n_points)
    rules = []
    # Table 3: row = ZMPe term, column = ZMPec term, cell = yd.
    for row_term, line in zip(t, paper.TABLE3):
        for col_term, cell in zip(t, line.split()):
            rules.append(ctrl.Rule(e[row_term] & ec[col_term], yd[cell]))
    return ctrl.ControlSystem(rules), ("ZMPe", "ZMPec"), ("yd",)


def _table4(n_points: int) -> tuple[Any, tuple[str, ...], tuple[str, ...]]:
    from skfuzzy import control as ctrl

    level = _variable(ctrl.Antecedent, "level", paper.VUFC_LEVEL_UNIVERSE,
                      paper.FIVE_LEVEL_TERMS, n_points)
    outs = [_variable(ctrl.Consequent, name, paper.VUFC_SCALE_UNIVERSE,
                      paper.FIVE_SCALE_TERMS, n_points) for name in ("zeta", "xi", "gamma")]
    rules = [ctrl.Rule(level[li], tuple(v[term] for v in outs))
             for li, term in paper.TABLE4.items()]
    return ctrl.ControlSystem(rules), ("level",), ("zeta", "xi", "gamma")


@contextmanager
def _quiet() -> Iterator[None]:
    """Silence numpy's DeprecationWarning for skfuzzy 0.5.0's
    ``np.maximum(a, b, out)`` positional-out calls (one per term and element:
    harmless, but recording them costs more than the computation)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning,
                                module=r"skfuzzy\.")
        yield


_BUILDERS = {"table2": _table2, "table3": _table3, "table4": _table4}


@cache
def reference_system(name: str, n_points: int = DEFAULT_GRID_POINTS
                     ) -> tuple[Any, tuple[str, ...], tuple[str, ...]]:
    """``(ControlSystem, input names, output names)`` for a rule base
    (``"table2"``, ``"table3"`` or ``"table4"``), built once per grid."""
    if name not in _BUILDERS:
        raise ValueError(f"unknown rule base {name!r}; choose from {REFERENCE_NAMES}")
    return _BUILDERS[name](n_points)


@cache
def reference_simulation(name: str, n_points: int = DEFAULT_GRID_POINTS
                         ) -> tuple[Any, tuple[str, ...], tuple[str, ...]]:
    """``(ControlSystemSimulation, input names, output names)`` for scalar
    runs, reused across calls."""
    from skfuzzy import control as ctrl

    system, ins, outs = reference_system(name, n_points)
    # cache=False: no result memo keyed on input hashes, every call computes.
    sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=True, cache=False)
    return sim, ins, outs


def reference_eval(name: str, *inputs: float,
                   n_points: int = DEFAULT_GRID_POINTS) -> tuple[float, ...]:
    """Outputs of the scikit-fuzzy twin of rule base ``name`` for crisp
    ``inputs`` (in the order of the fast controller's inputs)."""
    sim, ins, outs = reference_simulation(name, n_points)
    if len(inputs) != len(ins):
        raise TypeError(f"{name}: expected inputs {ins}, got {len(inputs)} values")
    for label, value in zip(ins, inputs):
        sim.input[label] = float(value)
    with _quiet():
        sim.compute()
    return tuple(float(sim.output[label]) for label in outs)


def reference_eval_batch(name: str, *inputs: Any,
                         n_points: int = DEFAULT_GRID_POINTS) -> Any:
    """Array version of :func:`reference_eval`, shape ``(n, n_outputs)``.

    Uses scikit-fuzzy's own array-input mode (a fresh
    ``ControlSystemSimulation`` fed 1-d arrays): fuzzification and rule
    firing run once on the arrays, then every element is defuzzified by the
    same ``find_memberships``/``defuzz`` code as a scalar run. That skips the
    rule-ordering graph work a scalar ``compute()`` repeats (most of its
    ~50 ms), so a thousand points cost seconds, not minutes.
    """
    import numpy as np
    from skfuzzy import control as ctrl

    system, ins, outs = reference_system(name, n_points)
    if len(inputs) != len(ins):
        raise TypeError(f"{name}: expected inputs {ins}, got {len(inputs)} arrays")
    arrays = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64).ravel() for v in inputs))
    sim = ctrl.ControlSystemSimulation(system, clip_to_bounds=True)
    for label, value in zip(ins, arrays):
        sim.input[label] = np.array(value)
    with _quiet():
        sim.compute()
    return np.stack([np.asarray(sim.output[label], dtype=np.float64) for label in outs],
                    axis=-1)
