"""Fast Mamdani fuzzy inference that reproduces scikit-fuzzy's discrete result.

The paper's controllers (section 4.2-2: the Fuzzy-PID of Table 2, the basis
fuzzy controller of Table 3 and the scaling-factor controller of Table 4) are
Mamdani systems on uniform triangular partitions: AND = min, rules of one
consequent term aggregated with max, implication = min (clip), aggregation =
max, centroid defuzzification. The rule bases themselves live in
:mod:`udv_model.rulebases`; this module is the engine and knows nothing of
the paper's numbers.

What scikit-fuzzy 0.5.0 computes (read off ``skfuzzy/control/controlsystem.py``
and ``skfuzzy/defuzzify/defuzz.py``), and so what this engine computes:

1. Crisp inputs are clipped to the universe (``clip_to_bounds=True``) and
   fuzzified with ``np.interp`` on the sampled membership function. With every
   triangle vertex on a grid point that interpolation *is* the triangle.
2. Rule firing = min over the antecedent memberships; each consequent term's
   cut = max over the rules naming it (all rules are evaluated, so a term that
   appears in the table gets a cut, possibly 0).
3. The output universe grid is *upsampled*: for every term with a cut, the
   points where its sampled membership function crosses the cut level are
   added (``_interp_universe_fast`` + ``np.union1d``).
4. On that sample set the aggregate ``max_k min(cut_k, mf_k(x))`` is
   evaluated, and the centroid of the piecewise-linear curve through those
   samples is taken (``centroid``: exact trapezoid moments).

Between consecutive samples the aggregate is linear except at (at most) one point
per span between two neighbouring peaks: where the falling edge of the left
term meets the rising edge of the right one (``t*`` below). Those meeting
points are *not* added by scikit-fuzzy, so its answer is the exact centroid of
the continuous aggregate minus, in the grid cell holding ``t*``, the little
triangle between the true curve and the chord. :meth:`MamdaniController.evaluate`
computes exactly that in closed form, span by span, in plain Python: the
result equals scikit-fuzzy's to rounding (about 1e-15 of the output range),
at a cost that does not depend on the grid size.

Grid size. :data:`DEFAULT_GRID_POINTS` = 601 points per universe: ``600``
is divisible by 6 and by 4, so the vertices of both the 7-term (NB..PB) and
the 5-term (L1..L5, VS..VB) partitions fall on grid points (m = 100 and 150
grid cells per span), as step 1 needs. The grid only matters through the
chord triangle of step 4 (area at most ``1/(4 m^2)`` of a span): on 20 000
random inputs the 601-point controllers differ from their continuous-universe
limit by at most 8.4e-6 (Table 2), 5.1e-6 (Table 3) and 1.8e-6 (Table 4) of
the output range, far below anything a plant notices. A finer grid costs this
engine nothing but slows the scikit-fuzzy reference (its centroid is a Python
loop over the samples) that the tests run; 1201 points would bring the gap
to about 2e-6 at twice the reference cost. Any ``n_points`` with
``(n_points - 1) % (n_terms - 1) == 0`` is accepted (the tests also use 13).

:meth:`MamdaniController.evaluate_sampled` is a direct, slow transcription of
steps 1-4 on arrays, kept as an executable specification that the tests hold
both against scikit-fuzzy and against the closed form.
"""

# Hot paths compare with conditional expressions on purpose: a builtin
# min()/max() call costs several times as much per use.
# ruff: noqa: FURB136, PLR1730

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DEFAULT_GRID_POINTS",
    "MamdaniController",
    "TriangularPartition",
]

#: Points per universe grid; 600 = lcm(6, 4) * 50, so the peaks of 7- and
#: 5-term uniform partitions are grid points (see the module docstring).
DEFAULT_GRID_POINTS = 601

_INF = math.inf
_THIRD = 1.0 / 3.0
_SIXTH = 1.0 / 6.0


@dataclass(frozen=True)
class TriangularPartition:
    """Uniform triangular partition of the universe ``[lo, hi]``.

    Term ``j`` (0-based) peaks at ``lo + j * step`` with
    ``step = (hi - lo) / (n - 1)`` and reaches zero at the neighbouring peaks,
    so the memberships of every point add up to one. The two edge terms are
    half triangles with no shoulder: ``trimf [lo, lo, lo + step]`` and
    ``trimf [hi - step, hi, hi]``. Values outside the universe are clipped to
    it, as scikit-fuzzy's ``ControlSystemSimulation(clip_to_bounds=True)``
    does. This is the layout of every fuzzy set in the paper (section 4.2-2:
    "triangular affiliation functions" on the universes of Tables 2-4).
    """

    name: str
    lo: float
    hi: float
    terms: tuple[str, ...]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.lo < self.hi):
            raise ValueError(
                f"universe of {self.name!r} must be finite with lo < hi, "
                f"got [{self.lo!r}, {self.hi!r}]")
        if len(self.terms) < 2:
            raise ValueError(f"{self.name!r} needs at least 2 terms, got {self.terms!r}")
        if len(set(self.terms)) != len(self.terms):
            raise ValueError(f"{self.name!r} has duplicate term names: {self.terms!r}")

    @property
    def n_terms(self) -> int:
        """Number of linguistic terms."""
        return len(self.terms)

    @property
    def step(self) -> float:
        """Distance between neighbouring peaks."""
        return (self.hi - self.lo) / (len(self.terms) - 1)

    @property
    def range(self) -> tuple[float, float]:
        """The universe ``(lo, hi)``."""
        return (self.lo, self.hi)

    def index(self, term: str) -> int:
        """Position of ``term`` in :attr:`terms` (``ValueError`` if unknown)."""
        try:
            return self.terms.index(term)
        except ValueError:
            raise ValueError(
                f"{self.name!r} has no term {term!r}; terms are {self.terms!r}") from None

    def peak(self, term: str | int) -> float:
        """Peak (membership 1) of a term, given by name or index."""
        j = self.index(term) if isinstance(term, str) else int(term)
        if not 0 <= j < self.n_terms:
            raise IndexError(f"term index {j} out of range for {self.name!r}")
        return self.hi if j == self.n_terms - 1 else self.lo + j * self.step

    def memberships(self, x: float) -> NDArray[np.float64]:
        """Membership of ``x`` (clipped to the universe) in every term."""
        x = _checked(float(x), self.name)
        mu = np.zeros(self.n_terms)
        j, frac = self._locate(x)
        mu[j] = 1.0 - frac
        mu[j + 1] += frac
        return mu

    def _locate(self, x: float) -> tuple[int, float]:
        """Left term index ``j`` of the span holding clipped ``x`` and the
        fraction of the way to term ``j + 1``."""
        s = (min(max(x, self.lo), self.hi) - self.lo) / self.step
        j = min(int(s), self.n_terms - 2)
        return j, s - j

    def grid(self, n_points: int = DEFAULT_GRID_POINTS) -> NDArray[np.float64]:
        """The sampled universe scikit-fuzzy works on: ``linspace(lo, hi, n)``."""
        _check_grid(n_points, self)
        return np.linspace(self.lo, self.hi, n_points)

    def sampled_memberships(self, n_points: int = DEFAULT_GRID_POINTS) -> NDArray[np.float64]:
        """``(n_terms, n_points)`` membership functions on :meth:`grid`, built
        like ``skfuzzy.trimf`` with the vertices taken from the grid itself."""
        x = self.grid(n_points)
        m = (n_points - 1) // (self.n_terms - 1)
        mfs = np.zeros((self.n_terms, n_points))
        for j in range(self.n_terms):
            a = x[max(j - 1, 0) * m]
            b = x[j * m]
            c = x[min(j + 1, self.n_terms - 1) * m]
            mfs[j] = _trimf(x, a, b, c)
        return mfs


class MamdaniController:
    """Mamdani controller with 1 or 2 inputs and any number of outputs.

    Parameters
    ----------
    inputs:
        One or two :class:`TriangularPartition`; their order is the argument
        order of :meth:`evaluate`.
    outputs:
        The output partitions; every rule names one term of each.
    rules:
        Complete rule table: maps a tuple of antecedent terms (one per input,
        in input order) to a tuple of consequent terms (one per output, in
        output order). Every combination of input terms must be present, so
        that some rule always fires (the memberships of an input add up to
        one) and the aggregate is never empty.
    n_points:
        Points of each universe grid (see the module docstring);
        ``n_points - 1`` must be divisible by ``n_terms - 1`` of every
        partition so the triangle vertices lie on grid points.
    name:
        Label used in error messages.

    Inference follows scikit-fuzzy 0.5.0's ``ControlSystemSimulation``
    exactly (module docstring): min AND, max accumulation, min implication,
    max aggregation, centroid of the upsampled piecewise-linear aggregate.
    """

    def __init__(
        self,
        inputs: Sequence[TriangularPartition],
        outputs: Sequence[TriangularPartition],
        rules: Mapping[tuple[str, ...], tuple[str, ...]],
        n_points: int = DEFAULT_GRID_POINTS,
        name: str = "fuzzy",
    ) -> None:
        self.name = name
        self.inputs: tuple[TriangularPartition, ...] = tuple(inputs)
        self.outputs: tuple[TriangularPartition, ...] = tuple(outputs)
        if len(self.inputs) not in (1, 2):
            raise ValueError(f"{name}: 1 or 2 inputs supported, got {len(self.inputs)}")
        if not self.outputs:
            raise ValueError(f"{name}: at least one output needed")
        names = [p.name for p in self.inputs + self.outputs]
        if len(set(names)) != len(names):
            raise ValueError(f"{name}: variable names must be unique, got {names}")
        for p in self.inputs + self.outputs:
            _check_grid(n_points, p)
        self.n_points = int(n_points)

        # Dense rule table: cons[i1, (i2,)] -> consequent term index per output.
        shape = tuple(p.n_terms for p in self.inputs)
        cons = np.full(shape + (len(self.outputs),), -1, dtype=np.int64)
        for ante, conseq in rules.items():
            ante, conseq = tuple(ante), tuple(conseq)
            if len(ante) != len(self.inputs) or len(conseq) != len(self.outputs):
                raise ValueError(
                    f"{name}: rule {ante} -> {conseq} needs {len(self.inputs)} antecedent "
                    f"and {len(self.outputs)} consequent terms")
            idx = tuple(p.index(t) for p, t in zip(self.inputs, ante))
            cons[idx] = [p.index(t) for p, t in zip(self.outputs, conseq)]
        missing = [combo for combo in itertools.product(*(p.terms for p in self.inputs))
                   if cons[tuple(p.index(t) for p, t in zip(self.inputs, combo))][0] < 0]
        if missing:
            raise ValueError(f"{name}: rule table incomplete, no rule for {missing}")
        self._cons = cons
        self._cons.setflags(write=False)

        # --- precomputation for the scalar path --------------------------
        self._in_lo = tuple(p.lo for p in self.inputs)
        self._in_hi = tuple(p.hi for p in self.inputs)
        self._in_inv = tuple(1.0 / p.step for p in self.inputs)
        self._in_last = tuple(p.n_terms - 2 for p in self.inputs)
        # Flat cut-vector layout: output o's terms at offsets[o] + k.
        offsets = np.cumsum([0] + [p.n_terms for p in self.outputs])
        self._n_cuts = int(offsets[-1])
        flat = cons + offsets[:-1]
        self._flat = flat.tolist()  # nested lists of per-output flat indices
        # Per output: (offset, n_spans, m, 1/m, lo, step).
        self._out = tuple(
            (int(offsets[o]), p.n_terms - 1, (n_points - 1) // (p.n_terms - 1),
             (p.n_terms - 1) / (n_points - 1), p.lo, p.step)
            for o, p in enumerate(self.outputs))

    # ------------------------------------------------------------------ info
    @property
    def input_names(self) -> tuple[str, ...]:
        """Input variable names, in :meth:`evaluate` argument order."""
        return tuple(p.name for p in self.inputs)

    @property
    def output_names(self) -> tuple[str, ...]:
        """Output variable names, in result order."""
        return tuple(p.name for p in self.outputs)

    @property
    def input_ranges(self) -> tuple[tuple[float, float], ...]:
        """Input universes ``(lo, hi)``; inputs are clipped to them."""
        return tuple(p.range for p in self.inputs)

    @property
    def output_ranges(self) -> tuple[tuple[float, float], ...]:
        """Output universes ``(lo, hi)``."""
        return tuple(p.range for p in self.outputs)

    def consequent(self, *antecedent_terms: str) -> tuple[str, ...]:
        """The rule table cell: output terms for the given input terms."""
        if len(antecedent_terms) != len(self.inputs):
            raise TypeError(f"{self.name}: expected {len(self.inputs)} terms, "
                            f"got {len(antecedent_terms)}")
        idx = tuple(p.index(t) for p, t in zip(self.inputs, antecedent_terms))
        return tuple(p.terms[k] for p, k in zip(self.outputs, self._cons[idx]))

    def __repr__(self) -> str:
        ins = ", ".join(f"{p.name}{list(p.range)}" for p in self.inputs)
        outs = ", ".join(f"{p.name}{list(p.range)}" for p in self.outputs)
        return f"MamdaniController({self.name}: {ins} -> {outs}, n_points={self.n_points})"

    # -------------------------------------------------------------- scalar
    def evaluate(self, *inputs: float) -> tuple[float, ...]:
        """Crisp outputs for one crisp value per input (in input order).

        Inputs outside the universe are clipped; NaN or infinite inputs raise
        ``ValueError``. Pure Python closed form, no numpy: about 9 us for the
        Table 2 controller (2 inputs, 3 outputs) on the development machine.
        """
        n_in = len(self.inputs)
        if len(inputs) != n_in:
            raise TypeError(f"{self.name}: expected {n_in} inputs "
                            f"{self.input_names}, got {len(inputs)}")
        cuts = [0.0] * self._n_cuts
        # Fuzzification: two neighbouring terms per input (j, j + 1).
        x = float(inputs[0])
        if not -_INF < x < _INF:
            raise ValueError(f"{self.name}: input {self.inputs[0].name} must be "
                             f"finite, got {x!r}")
        lo = self._in_lo[0]
        hi = self._in_hi[0]
        s = ((x if x < hi else hi) - lo) * self._in_inv[0] if x > lo else 0.0
        j1 = int(s)
        if j1 > self._in_last[0]:
            j1 = self._in_last[0]
        f1 = s - j1
        flat = self._flat
        if n_in == 1:
            for j, w in ((j1, 1.0 - f1), (j1 + 1, f1)):
                if w > 0.0:
                    for i in flat[j]:
                        if w > cuts[i]:
                            cuts[i] = w
        else:
            x = float(inputs[1])
            if not -_INF < x < _INF:
                raise ValueError(f"{self.name}: input {self.inputs[1].name} must be "
                                 f"finite, got {x!r}")
            lo = self._in_lo[1]
            hi = self._in_hi[1]
            s = ((x if x < hi else hi) - lo) * self._in_inv[1] if x > lo else 0.0
            j2 = int(s)
            if j2 > self._in_last[1]:
                j2 = self._in_last[1]
            f2 = s - j2
            g1 = 1.0 - f1
            g2 = 1.0 - f2
            row0 = flat[j1]
            row1 = flat[j1 + 1]
            # AND = min; accumulation per consequent term = max.
            for row, wa in ((row0, g1), (row1, f1)):
                if wa <= 0.0:
                    continue
                for col, wb in ((j2, g2), (j2 + 1, f2)):
                    w = wa if wa < wb else wb
                    if w > 0.0:
                        for i in row[col]:
                            if w > cuts[i]:
                                cuts[i] = w
        return tuple(_defuzz_closed_form(cuts, *spec) for spec in self._out)

    # --------------------------------------------------------------- batch
    def evaluate_batch(self, *inputs: ArrayLike) -> NDArray[np.float64]:
        """Vectorised :meth:`evaluate`: one array per input (broadcast
        together); returns shape ``broadcast_shape + (n_outputs,)``."""
        if len(inputs) != len(self.inputs):
            raise TypeError(f"{self.name}: expected {len(self.inputs)} input arrays, "
                            f"got {len(inputs)}")
        arrays = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in inputs))
        shape = arrays[0].shape
        flat_in = [a.ravel() for a in arrays]
        n = flat_in[0].size
        corners = []  # per input: [(term index array, membership array)] x 2
        for p, v in zip(self.inputs, flat_in):
            bad = ~np.isfinite(v)
            if bad.any():
                raise ValueError(f"{self.name}: input {p.name} must be finite, "
                                 f"got {v[bad][0]!r} (at flat index {np.flatnonzero(bad)[0]})")
            s = (np.clip(v, p.lo, p.hi) - p.lo) / p.step
            j = np.minimum(s.astype(np.int64), p.n_terms - 2)
            f = s - j
            corners.append(((j, 1.0 - f), (j + 1, f)))
        out = np.empty((n, len(self.outputs)))
        rows = np.arange(n)
        for o, p in enumerate(self.outputs):
            cuts = np.zeros((n, p.n_terms))
            for combo in itertools.product(*corners):
                idx = tuple(c[0] for c in combo)
                w = combo[0][1] if len(combo) == 1 else np.minimum(combo[0][1], combo[1][1])
                k = self._cons[idx + (o,)]
                cuts[rows, k] = np.maximum(cuts[rows, k], w)
            _, _, m, _, lo, step = self._out[o]
            out[:, o] = lo + step * _centroid_closed_form_batch(cuts, m)
        return out.reshape(shape + (len(self.outputs),))

    # ------------------------------------------------- executable spec
    def evaluate_sampled(self, *inputs: float) -> tuple[float, ...]:
        """Slow reference: scikit-fuzzy's algorithm transcribed on arrays.

        Grid sampling, ``np.interp`` fuzzification, crossing-point upsampling
        (same formula as ``skfuzzy``'s ``_interp_universe_fast``),
        ``np.union1d``, max of clipped terms and the trapezoid centroid. Used
        by the tests to check :meth:`evaluate` on many inputs cheaply.
        """
        if len(inputs) != len(self.inputs):
            raise TypeError(f"{self.name}: expected {len(self.inputs)} inputs")
        mus = []
        for p, v in zip(self.inputs, inputs):
            v = _checked(float(v), p.name)
            v = min(max(v, p.lo), p.hi)
            x = p.grid(self.n_points)
            mus.append([float(np.interp(v, x, mf, left=0.0, right=0.0))
                        for mf in p.sampled_memberships(self.n_points)])
        cuts = []
        for o, p in enumerate(self.outputs):
            cut = np.zeros(p.n_terms)
            for idx in itertools.product(*(range(q.n_terms) for q in self.inputs)):
                w = min(mu[i] for mu, i in zip(mus, idx))
                k = self._cons[idx + (o,)]
                cut[k] = max(cut[k], w)
            cuts.append(cut)
        return self.defuzzify_sampled(cuts)

    # ------------------------------------------------ defuzzification only
    def defuzzify(self, cuts: Sequence[Sequence[float]]) -> tuple[float, ...]:
        """Crisp outputs from term activations, by the closed form of
        :meth:`evaluate`.

        ``cuts[o][k]`` is the clip level (in [0, 1]) of term ``k`` of output
        ``o``, i.e. the max firing strength of the rules naming it; every
        output needs at least one positive level.
        """
        flat = self._check_cuts(cuts)
        return tuple(_defuzz_closed_form(flat, *spec) for spec in self._out)

    def defuzzify_sampled(self, cuts: Sequence[Sequence[float]]) -> tuple[float, ...]:
        """:meth:`defuzzify` the slow way: scikit-fuzzy's upsampling of the
        output grid and trapezoid centroid, transcribed on arrays."""
        self._check_cuts(cuts)
        return tuple(_sampled_centroid(p, self.n_points, np.asarray(c, dtype=np.float64))
                     for p, c in zip(self.outputs, cuts))

    def _check_cuts(self, cuts: Sequence[Sequence[float]]) -> list[float]:
        if len(cuts) != len(self.outputs):
            raise ValueError(f"{self.name}: need cut levels for {len(self.outputs)} outputs, "
                             f"got {len(cuts)}")
        flat: list[float] = []
        for p, c in zip(self.outputs, cuts):
            c = [float(v) for v in c]
            if len(c) != p.n_terms:
                raise ValueError(f"{self.name}: {p.name} has {p.n_terms} terms, "
                                 f"got {len(c)} cut levels")
            if not all(0.0 <= v <= 1.0 for v in c):
                raise ValueError(f"{self.name}: cut levels of {p.name} must lie in [0, 1], "
                                 f"got {c}")
            if not any(c):
                raise ValueError(f"{self.name}: empty fuzzy output {p.name} (all cuts 0)")
            flat.extend(c)
        return flat


# ---------------------------------------------------------------------------
# closed form (scalar)
# ---------------------------------------------------------------------------
def _defuzz_closed_form(cuts: list[float], off: int, n_spans: int, m: int,
                        inv_m: float, lo: float, step: float) -> float:
    """Centroid of one output from its term cuts, in closed form.

    Span ``k`` runs from the peak of term ``k`` to that of ``k + 1``; in its
    local coordinate ``t`` in [0, 1] the aggregate is
    ``f(t) = max(min(a, 1 - t), min(b, t))`` with ``a, b`` the two cuts.
    Exact area and first moment of ``f`` are polynomials in ``a, b`` and
    ``c = min(a, b, 1/2)`` (inclusion-exclusion of the two clipped edges).
    scikit-fuzzy samples ``f`` on the grid (``m`` cells per span) plus the
    cut crossings ``t = b`` and ``t = 1 - a``; its only deviation from the
    exact integral is the chord across the meeting point ``t*`` of the two
    edges, where ``f(t*) = c``. That triangle is subtracted.
    """
    area = 0.0
    moment = 0.0
    for k in range(n_spans):
        a = cuts[off + k]
        b = cuts[off + k + 1]
        if a == 0.0 and b == 0.0:
            continue
        c = a if a < b else b
        if c > 0.5:
            c = 0.5
        ua = 1.0 - a
        sa = a - 0.5 * a * a + b - 0.5 * b * b - c + c * c
        sm = (1.0 - ua * ua * ua) * _SIXTH + 0.5 * b - b * b * b * _SIXTH - 0.5 * (c - c * c)
        if a > 0.0 and b > 0.0:
            if a >= b:
                ts = 1.0 - b if b < 0.5 else 0.5
            else:
                ts = a if a < 0.5 else 0.5
            g = ts * m
            i = int(g)
            if g != i:
                # Neighbouring samples of t*: grid points and the crossings.
                sl = i * inv_m
                sr = (i + 1) * inv_m
                if b <= ts:
                    if b > sl:
                        sl = b
                elif b < sr:
                    sr = b
                if ua <= ts:
                    if ua > sl:
                        sl = ua
                elif ua < sr:
                    sr = ua
                # f at the two samples.
                p = 1.0 - sl
                q = a if a < p else p
                p = b if b < sl else sl
                fl = q if q > p else p
                p = 1.0 - sr
                q = a if a < p else p
                p = b if b < sr else sr
                fr = q if q > p else p
                d = 0.5 * ((sr - sl) * c - (sr - ts) * fl - (ts - sl) * fr)
                sa -= d
                sm -= d * (sl + ts + sr) * _THIRD
        area += sa
        moment += k * sa + sm
    if area <= 0.0:  # unreachable with a complete rule table
        raise ValueError("empty fuzzy output: no rule fired")
    return lo + step * (moment / area)


# ---------------------------------------------------------------------------
# closed form (batch)
# ---------------------------------------------------------------------------
def _centroid_closed_form_batch(cuts: NDArray[np.float64], m: int) -> NDArray[np.float64]:
    """Vectorised :func:`_defuzz_closed_form` over rows of ``cuts`` (n, T);
    returns the centroid in peak-step units (0 .. T - 1)."""
    a = cuts[:, :-1]
    b = cuts[:, 1:]
    c = np.minimum(np.minimum(a, b), 0.5)
    ua = 1.0 - a
    sa = a - 0.5 * a * a + b - 0.5 * b * b - c + c * c
    sm = (1.0 - ua ** 3) * _SIXTH + 0.5 * b - b ** 3 * _SIXTH - 0.5 * (c - c * c)
    ts = np.where(a >= b, np.where(b < 0.5, 1.0 - b, 0.5), np.where(a < 0.5, a, 0.5))
    g = ts * m
    i = np.floor(g)
    sl = i / m
    sr = (i + 1.0) / m
    for p in (b, ua):
        below = p <= ts
        sl = np.where(below & (p > sl), p, sl)
        sr = np.where(~below & (p < sr), p, sr)

    def f(t: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.maximum(np.minimum(a, 1.0 - t), np.minimum(b, t))

    d = 0.5 * ((sr - sl) * c - (sr - ts) * f(sl) - (ts - sl) * f(sr))
    d = np.where((a > 0.0) & (b > 0.0) & (g != i), d, 0.0)
    sa = sa - d
    sm = sm - d * (sl + ts + sr) * _THIRD
    k = np.arange(a.shape[1])
    area = sa.sum(axis=1)
    return (sa @ k + sm.sum(axis=1)) / area


# ---------------------------------------------------------------------------
# helpers of the sampled specification
# ---------------------------------------------------------------------------
def _sampled_centroid(p: TriangularPartition, n_points: int,
                      cut: NDArray[np.float64]) -> float:
    """scikit-fuzzy's ``find_memberships`` + ``defuzz(..., 'centroid')`` for
    one output with term cut levels ``cut``."""
    x = p.grid(n_points)
    mfs = p.sampled_memberships(n_points)
    extra = [_crossings(x, mf, c) for mf, c in zip(mfs, cut)]
    xs = np.union1d(x, np.concatenate(extra))
    agg = np.zeros_like(xs)
    for mf, c in zip(mfs, cut):
        np.maximum(agg, np.minimum(c, np.interp(xs, x, mf, left=0.0, right=0.0)), out=agg)
    return _trapezoid_centroid(xs, agg)


def _trimf(x: NDArray[np.float64], a: float, b: float, c: float) -> NDArray[np.float64]:
    """Triangle on ``x`` as ``skfuzzy.membership.trimf`` builds it."""
    y = np.zeros(len(x))
    if a != b:
        inside = (a < x) & (x < b)
        y[inside] = (x[inside] - a) / (b - a)
    if b != c:
        inside = (b < x) & (x < c)
        y[inside] = (c - x[inside]) / (c - b)
    y[x == b] = 1.0
    return y


def _crossings(x: NDArray[np.float64], mf: NDArray[np.float64], y: float) -> NDArray[np.float64]:
    """Universe points where ``mf`` crosses level ``y`` (skfuzzy 0.5.0's
    ``_interp_universe_fast``, including its special case for ``y == 0``)."""
    idx = np.where(np.diff(mf > y if y == 0.0 else mf >= y))[0]
    return x[idx] + (y - mf[idx]) * (x[idx + 1] - x[idx]) / (mf[idx + 1] - mf[idx])


def _trapezoid_centroid(x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    """skfuzzy's ``centroid``: exact centroid of the piecewise-linear curve
    through ``(x, y)`` (its rectangle/triangle branches are special cases of
    the trapezoid moment used here)."""
    h = np.diff(x)
    y1, y2 = y[:-1], y[1:]
    area = 0.5 * h * (y1 + y2)
    moment = x[:-1] * area + h * h * (0.5 * y1 + y2) * _THIRD
    return float(moment.sum() / max(area.sum(), np.finfo(float).eps))


def _check_grid(n_points: int, p: TriangularPartition) -> None:
    if int(n_points) != n_points or n_points < p.n_terms:
        raise ValueError(f"n_points must be an integer >= {p.n_terms}, got {n_points!r}")
    if (int(n_points) - 1) % (p.n_terms - 1):
        raise ValueError(
            f"n_points - 1 = {int(n_points) - 1} is not divisible by n_terms - 1 = "
            f"{p.n_terms - 1} of {p.name!r}: triangle vertices would miss the grid")


def _checked(x: float, name: str) -> float:
    if not math.isfinite(x):
        raise ValueError(f"input {name} must be finite, got {x!r}")
    return x
