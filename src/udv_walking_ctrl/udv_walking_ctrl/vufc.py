"""Variable-universe fuzzy controller (VUFC) of one axis (paper section 4.2-2, Fig. 8).

Two Mamdani controllers from :mod:`udv_model.rulebases`:

* the scaling-factor controller (Table 4, :func:`~udv_model.rulebases.table4_scaling`):
  the stability level L1..L5 mapped onto its universe [0, 1] as
  ``(L - 1)/(n - 1)`` (L1..L5 -> 0, 0.25, 0.5, 0.75, 1, the term peaks) gives
  the factors ``zeta`` (ZMP_e), ``xi`` (ZMP_ec), ``gamma`` (y_d) on [0.5, 1.5].
  The level is discrete, so the five outputs are computed once at
  construction: (0.583, 0.75, 1, 1.25, 1.417) for all three factors
  (centroids of the edge half-triangles VS, VB are not 0.5 and 1.5);
* the basis controller (Table 3, :func:`~udv_model.rulebases.table3_basis`)
  on the initial universe [-1, 1], evaluated on the stretched universes with
  :func:`~udv_model.rulebases.vufc_eval`:
  ``y_n = gamma * basis(k_e e / zeta, k_ec ec / xi)``.

Quantisation and output (the paper gives only the universes):

    E  = k_e  * e      (e  = ZMP - ZMP_d, m)     clipped to [-zeta, zeta]
    EC = k_ec * ec     (ec = de/dt, m/s)         clipped to [-xi, xi]
    y_d = k_y * y_n    (m of slider displacement, in ZMP-axis direction)

The chosen ``k_e`` put the initial universe's edge just beyond Table 1's L5
("destabilised") centre, so that with fixed universes the whole graded range
of the error is resolved and only errors worse than L5 saturate:
X: ``k_e = 8 1/m`` (full scale 0.125 m; L5 |ZMP_ex| = 0.1149 m), Y:
``k_e = 16 1/m`` (0.0625 m; L5 0.0607). ``k_ec`` is not derived that way:
X ``16 s/m`` (full scale 0.0625 m/s), Y ``18 s/m`` (0.0556 m/s). These
were once argued as "beyond L5 0.0586 / 0.0506", but Table 1's ZMP_ec is a
change per 0.06 s (:mod:`udv_walking_ctrl.levels`), so L5 is about 0.98 and
0.84 m/s; at 16 and 18 s/m the rate input is beyond even the widest
universe (xi = 1.5) in 43 % (X) and 50 % (Y) of the steps of the default 6 s
walk (seed 0, K-means variant; the script in docs/parameters.md), and the
basis works mostly on the sign of ``ec``. Full scales just beyond L5 in m/s
(a parameter file with ``vufc_x.k_ec: 1.0`` and ``vufc_y.k_ec: 1.1``) tracked
the X ZMP worse in ``udv sim walking --compare --params FILE`` (RMS: VUFC-ADRC
0.0171 against 0.0156 m, with K-means 0.0174 against 0.0165; Y within 0.0001;
seeds 0-2), so the values stay as tuned choices (``udv sim walking --tune``
scales ``k_e`` and ``k_ec`` together).
``k_y = 0.2 m`` keeps ``k_y * 1.5`` (largest gamma of the universe times the
largest basis output) inside the 0.33 m soft limit; the controller clips
``y_d`` as well.

Sign convention
---------------
``e = ZMP - ZMP_d`` (measured minus desired) and ``ec = de/dt``. Table 3
maps ``e = NB`` to ``y_d = PB`` and ``e = PB`` to ``NB`` (row ZO: ``ec = NB``
-> PM, ``ec = PB`` -> NM): ``y_d`` has the opposite sign of the error. Moving
the slider mass toward +x moves the COM, hence the (quasi-static) ZMP,
toward +x, so a ZMP ahead of its target (``e > 0``) gets ``y_d < 0``, which
pulls it back: negative feedback. ``y_d`` here is along the ZMP axis; the
controller multiplies by the slider-to-ZMP sign of the axis (+1 by default)
to get the slider command. (The slider's acceleration also shifts the ZMP
the other way for a moment, ``-z_c/g * m_s/m * y''``; the quasi-static sign
is the one the rule base encodes.)

Level dependence: with ``zeta = xi = gamma = s`` the output is
``s * basis(E/s, EC/s)``. Its slope at zero does not depend on s (the fine
universe at L1 resolves small errors, the paper's "control accuracy"), but the
largest output grows with s: ``|y_d| <= gamma * 0.889 k_y``, and for errors at
or beyond the full scale ``|y_d|`` strictly increases with the level (L1
0.104 m ... L5 0.251 m for X at ``e = 0.125 m``). For mid-range errors Table 3
is not linear enough for pointwise monotonicity in s: e.g. ``E = 0.3``
gives 0.416 / 0.505 / 0.559 / 0.547 / 0.560 (L1..L5, in units of k_y).

Mode ``fixed``: ``zeta = xi = gamma = 1`` ("VUFC-ADRC with fixed universes,
no K-means grading", section 5.2); mode ``kmeans``: the factors from the
level.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from udv_model import paper
from udv_model.config import param
from udv_model.rulebases import table3_basis, table4_scaling, vufc_eval

__all__ = [
    "MODES",
    "Vufc",
    "VufcOutput",
    "VufcParams",
    "VufcParamsY",
    "level_to_universe",
    "scaling_factors",
]

MODES = ("fixed", "kmeans")
_BIG = 1e6


@dataclass(frozen=True)
class VufcParams:
    """Quantisation and output factors of one axis; defaults are the X axis."""

    k_e: float = param(8.0, "quantisation factor of ZMP_e = ZMP - ZMP_d (full scale 1/k_e = 0.125 m, "
                       "just beyond Table 1's L5 |ZMP_ex| = 0.1149 m)", lo=1e-3, hi=1e6, unit="1/m", tunable=True)
    k_ec: float = param(16.0, "quantisation factor of the ZMP_e rate (full scale 0.0625 m/s; a tuned "
                        "choice, module docstring)",
                        lo=1e-3, hi=1e6, unit="s/m", tunable=True)
    k_y: float = param(0.2, "output factor: slider displacement per unit of y_d (k_y * 1.5 within the "
                       "soft limit)", lo=0.0, hi=1.0, unit="m", tunable=True)

    def validate(self) -> None:
        """Raise ``ValueError`` unless ``k_e`` and ``k_ec`` are positive and ``k_y`` non-negative, all finite."""
        for name in ("k_e", "k_ec", "k_y"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0) or (name != "k_y" and v == 0.0):
                need = "non-negative" if name == "k_y" else "positive"
                raise ValueError(f"{type(self).__name__}.{name} must be {need} and finite, got {v!r}")


@dataclass(frozen=True)
class VufcParamsY(VufcParams):
    """Quantisation and output factors of the Y axis."""

    k_e: float = param(16.0, "quantisation factor of ZMP_e (full scale 0.0625 m, just beyond Table 1's "
                       "L5 |ZMP_ey| = 0.0607 m)", lo=1e-3, hi=1e6, unit="1/m", tunable=True)
    k_ec: float = param(18.0, "quantisation factor of the ZMP_e rate (full scale 0.0556 m/s; a tuned "
                        "choice, module docstring)",
                        lo=1e-3, hi=1e6, unit="s/m", tunable=True)


class VufcOutput(NamedTuple):
    """One VUFC evaluation."""

    yd: float  #: desired displacement along the ZMP axis [m]
    e_q: float  #: quantised error k_e * e (before the universe clip)
    ec_q: float  #: quantised rate k_ec * ec
    zeta: float
    xi: float
    gamma: float


def level_to_universe(level: int, n_levels: int = paper.KMEANS_LEVELS) -> float:
    """Level 1..n onto Table 4's input universe [0, 1] (the term peaks)."""
    if isinstance(level, bool) or int(level) != level or not 1 <= level <= n_levels:
        raise ValueError(f"level must be an integer in 1..{n_levels}, got {level!r}")
    lo, hi = paper.VUFC_LEVEL_UNIVERSE
    return lo + (hi - lo) * (int(level) - 1) / (n_levels - 1)


def scaling_factors(level: int, n_levels: int = paper.KMEANS_LEVELS) -> tuple[float, float, float]:
    """``(zeta, xi, gamma)`` of Table 4 for a level (1..n)."""
    return table4_scaling().evaluate(level_to_universe(level, n_levels))


class Vufc:
    """One axis of the variable-universe fuzzy controller."""

    def __init__(self, params: VufcParams = VufcParams(), mode: str = "kmeans") -> None:
        if mode not in MODES:
            raise ValueError(f"VUFC mode must be one of {MODES}, got {mode!r}")
        params.validate()
        self.params = params
        self.mode = mode
        self._k_e = params.k_e
        self._k_ec = params.k_ec
        self._k_y = params.k_y
        n = paper.KMEANS_LEVELS
        self._table = tuple(scaling_factors(level, n) for level in range(1, n + 1))
        table3_basis()  # build (and fail) here, not on the first step

    def scaling(self, level: int | None) -> tuple[float, float, float]:
        """``(zeta, xi, gamma)``: ``(1, 1, 1)`` in mode fixed, Table 4 in kmeans."""
        if self.mode == "fixed":
            return (1.0, 1.0, 1.0)
        if level is None or isinstance(level, bool) or not 1 <= level <= len(self._table) \
                or int(level) != level:
            raise ValueError(f"mode kmeans needs a level in 1..{len(self._table)}, got {level!r}")
        return self._table[int(level) - 1]

    def step(self, e: float, ec: float, level: int | None = None) -> VufcOutput:
        """``y_d`` along the ZMP axis for error ``e = ZMP - ZMP_d`` [m] and its
        rate ``ec`` [m/s]; ``level`` (1..5) is needed in mode kmeans."""
        zeta, xi, gamma = self.scaling(level)
        e = float(e)
        ec = float(ec)
        if not (math.isfinite(e) and math.isfinite(ec)):
            raise ValueError(f"VUFC inputs must be finite, got e={e!r}, ec={ec!r}")
        e_q = self._k_e * e
        ec_q = self._k_ec * ec
        # The basis clips to its universe anyway; bounding first keeps a huge
        # finite input from overflowing to inf.
        e_c = e_q if -_BIG < e_q < _BIG else math.copysign(_BIG, e_q)
        ec_c = ec_q if -_BIG < ec_q < _BIG else math.copysign(_BIG, ec_q)
        yn = vufc_eval(e_c, ec_c, zeta, xi, gamma)
        return VufcOutput(self._k_y * yn, e_q, ec_q, zeta, xi, gamma)
