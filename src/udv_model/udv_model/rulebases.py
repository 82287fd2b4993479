"""The paper's three fuzzy rule bases as :class:`~udv_model.fuzzy.MamdaniController`.

Section 4.2-2 of the paper (``shared/paper.md``):

* Table 2, the Fuzzy-PID of steady-state steering: inputs K_e on
  ``FPID_KE_UNIVERSE`` and K_ec on ``FPID_KEC_UNIVERSE``; outputs the gain
  corrections dkp, dki, dkd on their universes; seven terms NB..PB on every
  variable. The printed table has K_ec as rows and K_e as columns.
* Table 3, the basis fuzzy controller of the variable-universe fuzzy
  controller (VUFC): inputs ZMP_e and ZMP_ec, output the desired slider
  displacement y_d, all on the initial universe [-1, 1] with NB..PB. The
  printed table has ZMP_e as rows and ZMP_ec as columns.
* Table 4, the scaling-factor controller: input the stability level on
  [0, 1] with L1..L5; outputs zeta, xi, gamma on [0.5, 1.5] with VS..VB;
  rule L_i -> the i-th term for all three.

Every number and term comes from :mod:`udv_model.paper`; the tables are read
with :func:`udv_model.paper.parse_table`. All sets are uniform triangular
partitions (the paper says "triangular affiliation functions" and gives only
the universes).

Variable universe (Fig. 8): the scaling factors stretch the basis
controller's universes at run time, ``[-1, 1] -> [-zeta, zeta]`` for ZMP_e,
``[-xi, xi]`` for ZMP_ec and ``[-gamma, gamma]`` for y_d. Evaluating the
basis controller on the stretched universes is the same as dividing the
inputs by zeta and xi, evaluating on [-1, 1] and multiplying the output by
gamma: :func:`vufc_eval`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

from udv_model import paper
from udv_model.fuzzy import DEFAULT_GRID_POINTS, MamdaniController, TriangularPartition

__all__ = [
    "RULEBASES",
    "TABLE2_INPUTS",
    "TABLE2_OUTPUTS",
    "TABLE3_INPUTS",
    "TABLE3_OUTPUTS",
    "TABLE4_INPUTS",
    "TABLE4_OUTPUTS",
    "table2_fuzzy_pid",
    "table3_basis",
    "table4_scaling",
    "vufc_eval",
]

#: Variable names, in argument / result order.
TABLE2_INPUTS = ("Ke", "Kec")
TABLE2_OUTPUTS = ("dkp", "dki", "dkd")
TABLE3_INPUTS = ("ZMPe", "ZMPec")
TABLE3_OUTPUTS = ("yd",)
TABLE4_INPUTS = ("level",)
TABLE4_OUTPUTS = ("zeta", "xi", "gamma")


def _seven(name: str, universe: tuple[float, float]) -> TriangularPartition:
    return TriangularPartition(name, universe[0], universe[1], paper.SEVEN_TERMS)


def table2_fuzzy_pid(n_points: int = DEFAULT_GRID_POINTS) -> MamdaniController:
    """Fuzzy-PID gain scheduler of Table 2 (section 4.2-2).

    ``evaluate(Ke, Kec) -> (dkp, dki, dkd)``. Rows of the printed table are
    K_ec and columns K_e; each cell is dkp/dki/dkd.
    """
    table = paper.parse_table(paper.TABLE2, 3)
    terms = paper.SEVEN_TERMS
    rules = {(terms[col], terms[row]): table[row][col]
             for row in range(len(terms)) for col in range(len(terms))}
    ke, kec = TABLE2_INPUTS
    dkp, dki, dkd = TABLE2_OUTPUTS
    return MamdaniController(
        inputs=(_seven(ke, paper.FPID_KE_UNIVERSE), _seven(kec, paper.FPID_KEC_UNIVERSE)),
        outputs=(_seven(dkp, paper.FPID_DKP_UNIVERSE), _seven(dki, paper.FPID_DKI_UNIVERSE),
                 _seven(dkd, paper.FPID_DKD_UNIVERSE)),
        rules=rules, n_points=n_points, name="table2_fuzzy_pid")


def table3_basis(n_points: int = DEFAULT_GRID_POINTS) -> MamdaniController:
    """Basis fuzzy controller of the VUFC, Table 3 (section 4.2-2).

    ``evaluate(ZMPe, ZMPec) -> (yd,)`` on the initial universe [-1, 1].
    Rows of the printed table are ZMP_e and columns ZMP_ec.
    """
    table = paper.parse_table(paper.TABLE3, 1)
    terms = paper.SEVEN_TERMS
    rules = {(terms[row], terms[col]): table[row][col]
             for row in range(len(terms)) for col in range(len(terms))}
    u = paper.VUFC_BASIS_UNIVERSE
    return MamdaniController(
        inputs=tuple(_seven(n, u) for n in TABLE3_INPUTS),
        outputs=tuple(_seven(n, u) for n in TABLE3_OUTPUTS),
        rules=rules, n_points=n_points, name="table3_basis")


def table4_scaling(n_points: int = DEFAULT_GRID_POINTS) -> MamdaniController:
    """Scaling-factor fuzzy controller of the VUFC, Table 4 (section 4.2-2).

    ``evaluate(level) -> (zeta, xi, gamma)``; level on [0, 1] with L1..L5,
    the factors on [0.5, 1.5] with VS..VB, rule L_i -> the same term for all
    three factors.
    """
    lo, hi = paper.VUFC_LEVEL_UNIVERSE
    level = TriangularPartition(TABLE4_INPUTS[0], lo, hi, paper.FIVE_LEVEL_TERMS)
    slo, shi = paper.VUFC_SCALE_UNIVERSE
    outs = tuple(TriangularPartition(n, slo, shi, paper.FIVE_SCALE_TERMS)
                 for n in TABLE4_OUTPUTS)
    rules = {(li,): (term,) * len(outs) for li, term in paper.TABLE4.items()}
    return MamdaniController(inputs=(level,), outputs=outs, rules=rules,
                             n_points=n_points, name="table4_scaling")


#: Builders by short name (the names :mod:`udv_model.fuzzy_reference` uses).
RULEBASES: dict[str, Callable[..., MamdaniController]] = {
    "table2": table2_fuzzy_pid,
    "table3": table3_basis,
    "table4": table4_scaling,
}


@cache
def _basis() -> MamdaniController:
    return table3_basis()


def vufc_eval(e: float, ec: float, zeta: float, xi: float, gamma: float) -> float:
    """Variable-universe basis controller output y_d (Table 3, Fig. 8).

    The universes of ZMP_e, ZMP_ec and y_d are the initial [-1, 1] scaled by
    ``zeta``, ``xi`` and ``gamma`` (Table 4's outputs): the inputs are divided
    by ``zeta`` and ``xi`` before fuzzification (and clipped to [-1, 1] there)
    and the basis output is multiplied by ``gamma``.
    """
    for name, v in (("zeta", zeta), ("xi", xi), ("gamma", gamma)):
        if not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"scaling factor {name} must be positive and finite, got {v!r}")
    for name, v in (("e", e), ("ec", ec)):
        if not math.isfinite(v):
            raise ValueError(f"VUFC input {name} must be finite, got {v!r}")
    (yd,) = _basis().evaluate(e / zeta, ec / xi)
    return gamma * yd
