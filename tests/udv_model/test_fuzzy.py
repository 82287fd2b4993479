"""Fast Mamdani engine (udv_model.fuzzy) and the paper's rule bases
(udv_model.rulebases, section 4.2-2, Tables 2-4) against scikit-fuzzy 0.5.0.

scikit-fuzzy is run in its array-input mode (udv_model.fuzzy_reference.
reference_eval_batch), a few milliseconds a point; the whole file takes
about 10 s of CPU.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from udv_model.fuzzy import DEFAULT_GRID_POINTS, MamdaniController, TriangularPartition
from udv_model.fuzzy_reference import reference_eval, reference_eval_batch
from udv_model.rulebases import (
    RULEBASES,
    table2_fuzzy_pid,
    table3_basis,
    table4_scaling,
    vufc_eval,
)

from udv_model import paper

NAMES = tuple(RULEBASES)
N_RANDOM = 1000
#: Agreement asked of the engine, as a fraction of each output's range.
REL_TOL = 1e-6


@pytest.fixture(scope="module", params=NAMES)
def name(request: pytest.FixtureRequest) -> str:
    return request.param


def _ranges(controller: MamdaniController) -> np.ndarray:
    return np.array([hi - lo for lo, hi in controller.output_ranges])


def _edge_values(p: TriangularPartition) -> list[float]:
    """Peaks, mid-points, the universe edges, just inside/outside them and
    far outside."""
    span = p.hi - p.lo
    peaks = [p.peak(j) for j in range(p.n_terms)]
    mids = [0.5 * (a + b) for a, b in itertools.pairwise(peaks)]
    return peaks + mids + [p.lo - 0.5 * span, p.hi + 0.5 * span, p.lo - 1e-9 * span,
                           p.hi + 1e-9 * span, p.lo + 1e-9 * span, p.hi - 1e-9 * span]


def _test_points(controller: MamdaniController, seed: int, n_random: int,
                 edges: bool = True) -> list[np.ndarray]:
    """Seeded random points over the universes widened by 30 % each side,
    plus (``edges``) every combination of edge values, corners included."""
    rng = np.random.default_rng(seed)
    rand = [rng.uniform(lo - 0.3 * (hi - lo), hi + 0.3 * (hi - lo), n_random)
            for lo, hi in controller.input_ranges]
    if not edges:
        return rand
    grid = list(itertools.product(*(_edge_values(p) for p in controller.inputs)))
    return [np.concatenate([r, np.array([g[i] for g in grid])]) for i, r in enumerate(rand)]


def _assert_close(got: np.ndarray, want: np.ndarray, controller: MamdaniController,
                  what: str) -> None:
    err = np.abs(got - want) / _ranges(controller)
    worst = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() <= REL_TOL, (
        f"{controller.name} {what}: max disagreement {err.max():.3g} of range "
        f"at point {worst[0]}, output {controller.output_names[worst[1]]}: "
        f"{got[worst]!r} vs {want[worst]!r}")


# ---------------------------------------------------------------------------
# agreement with scikit-fuzzy
# ---------------------------------------------------------------------------
def test_matches_skfuzzy_on_random_and_edge_inputs(name: str) -> None:
    controller = RULEBASES[name]()
    pts = _test_points(controller, seed=20240 + NAMES.index(name), n_random=N_RANDOM)
    want = reference_eval_batch(name, *pts)
    scalar = np.array([controller.evaluate(*p) for p in zip(*pts)])
    _assert_close(scalar, want, controller, "evaluate() vs skfuzzy")
    _assert_close(controller.evaluate_batch(*pts), want, controller,
                  "evaluate_batch() vs skfuzzy")


def test_matches_skfuzzy_on_a_coarse_grid(name: str) -> None:
    """With 2-3 grid cells per span the cut crossings often share a cell
    with the meeting point of two edges: the closed form's hardest case."""
    n_points = 13
    controller = RULEBASES[name](n_points)
    pts = _test_points(controller, seed=7, n_random=300, edges=False)
    want = reference_eval_batch(name, *pts, n_points=n_points)
    scalar = np.array([controller.evaluate(*p) for p in zip(*pts)])
    _assert_close(scalar, want, controller, f"evaluate() vs skfuzzy, {n_points} points")
    _assert_close(controller.evaluate_batch(*pts), want, controller,
                  f"evaluate_batch() vs skfuzzy, {n_points} points")
    sampled = np.array([controller.evaluate_sampled(*p) for p in list(zip(*pts))[:100]])
    _assert_close(sampled, want[:100], controller, "evaluate_sampled() vs skfuzzy")


def test_scalar_reference_equals_array_reference(name: str) -> None:
    """The batch reference is scikit-fuzzy's array mode; it gives the very
    numbers of a plain scalar ControlSystemSimulation run."""
    controller = RULEBASES[name]()
    pts = _test_points(controller, seed=99, n_random=3)
    batch = reference_eval_batch(name, *(p[:3] for p in pts))
    for i in range(3):
        assert reference_eval(name, *(p[i] for p in pts)) == pytest.approx(
            tuple(batch[i]), rel=0, abs=1e-12)


def test_closed_form_matches_sampled_spec(name: str) -> None:
    """Many more points against the array transcription of skfuzzy's steps."""
    controller = RULEBASES[name]()
    pts = _test_points(controller, seed=5, n_random=200, edges=False)
    n = 200
    want = np.array([controller.evaluate_sampled(*(p[i] for p in pts)) for i in range(n)])
    got = controller.evaluate_batch(*(p[:n] for p in pts))
    _assert_close(got, want, controller, "evaluate_batch() vs evaluate_sampled()")


# ---------------------------------------------------------------------------
# rule tables as printed in the paper
# ---------------------------------------------------------------------------
@pytest.mark.parametrize(("kec", "ke", "cell"), [
    # (row K_ec, column K_e, dkp/dki/dkd) read off the printed Table 2.
    ("NB", "NB", ("PB", "NB", "PS")),
    ("ZE", "PB", ("NM", "PS", "ZE")),
    ("NB", "PB", ("ZE", "ZE", "PM")),
    ("PB", "NB", ("ZE", "ZE", "PB")),
    ("NM", "ZE", ("PM", "NM", "NM")),
    ("ZE", "NM", ("PM", "NM", "NB")),
    ("PS", "PB", ("NM", "PB", "PM")),
    ("PM", "PM", ("NM", "PB", "PS")),
])
def test_table2_spot_cells(kec: str, ke: str, cell: tuple[str, ...]) -> None:
    assert table2_fuzzy_pid(13).consequent(ke, kec) == cell


@pytest.mark.parametrize(("e", "ec", "yd"), [
    # (row ZMP_e, column ZMP_ec, y_d) read off the printed Table 3 (ZO = ZE).
    ("ZE", "ZE", "ZE"),
    ("NB", "PB", "PS"),
    ("PB", "NB", "NS"),
    ("ZE", "NB", "PM"),
    ("PS", "NS", "NM"),
    ("NS", "NB", "PM"),
    ("PM", "ZE", "NB"),
])
def test_table3_spot_cells(e: str, ec: str, yd: str) -> None:
    assert table3_basis(13).consequent(e, ec) == (yd,)


def test_table4_rules() -> None:
    c = table4_scaling(13)
    for level, term in zip(paper.FIVE_LEVEL_TERMS, paper.FIVE_SCALE_TERMS):
        assert c.consequent(level) == (term, term, term)


def test_names_and_ranges_come_from_the_paper() -> None:
    t2, t3, t4 = table2_fuzzy_pid(), table3_basis(), table4_scaling()
    assert t2.input_names == ("Ke", "Kec")
    assert t2.output_names == ("dkp", "dki", "dkd")
    assert t2.input_ranges == (paper.FPID_KE_UNIVERSE, paper.FPID_KEC_UNIVERSE)
    assert t2.output_ranges == (paper.FPID_DKP_UNIVERSE, paper.FPID_DKI_UNIVERSE,
                                paper.FPID_DKD_UNIVERSE)
    assert t3.input_names == ("ZMPe", "ZMPec") and t3.output_names == ("yd",)
    assert set(t3.input_ranges + t3.output_ranges) == {paper.VUFC_BASIS_UNIVERSE}
    assert t4.input_names == ("level",) and t4.output_names == ("zeta", "xi", "gamma")
    assert t4.input_ranges == (paper.VUFC_LEVEL_UNIVERSE,)
    assert set(t4.output_ranges) == {paper.VUFC_SCALE_UNIVERSE}
    assert t2.n_points == t3.n_points == t4.n_points == DEFAULT_GRID_POINTS
    for c in (t2, t3, t4):
        for p in c.inputs + c.outputs:
            assert (DEFAULT_GRID_POINTS - 1) % (p.n_terms - 1) == 0


def _term_centroid(p: TriangularPartition, k: int) -> float:
    """Centroid of one whole term: the peak, or a third of a step inside the
    universe for the two half triangles."""
    if k == 0:
        return p.lo + p.step / 3
    if k == p.n_terms - 1:
        return p.hi - p.step / 3
    return p.peak(k)


def test_single_rule_at_the_peaks(name: str) -> None:
    """At a lattice of input peaks exactly one rule fires, fully: each output
    is the centroid of the consequent term named by the table."""
    c = RULEBASES[name]()
    for combo in itertools.product(*(range(p.n_terms) for p in c.inputs)):
        x = [p.peak(j) for p, j in zip(c.inputs, combo)]
        terms = c.consequent(*(p.terms[j] for p, j in zip(c.inputs, combo)))
        want = [_term_centroid(p, p.index(t)) for p, t in zip(c.outputs, terms)]
        assert c.evaluate(*x) == pytest.approx(want, rel=0, abs=1e-9), (combo, terms)


# ---------------------------------------------------------------------------
# sanity properties
# ---------------------------------------------------------------------------
def test_outputs_stay_inside_reachable_range(name: str) -> None:
    c = RULEBASES[name]()
    rng = np.random.default_rng(1)
    pts = [rng.uniform(lo - (hi - lo), hi + (hi - lo), 20_000) for lo, hi in c.input_ranges]
    y = c.evaluate_batch(*pts)
    for o, p in enumerate(c.outputs):
        assert y[:, o].min() >= p.lo + p.step / 3 - 1e-12
        assert y[:, o].max() <= p.hi - p.step / 3 + 1e-12


def test_inputs_outside_the_universe_are_clipped(name: str) -> None:
    c = RULEBASES[name]()
    rng = np.random.default_rng(2)
    for _ in range(50):
        x = [rng.uniform(lo - 3 * (hi - lo), hi + 3 * (hi - lo)) for lo, hi in c.input_ranges]
        clipped = [min(max(v, lo), hi) for v, (lo, hi) in zip(x, c.input_ranges)]
        assert c.evaluate(*x) == c.evaluate(*clipped)


def test_table2_and_table3_monotone_on_the_peak_lattice() -> None:
    """Table 2's dkp column and Table 3 fall (weakly) along every row and
    column; the outputs at the peaks do too. (Between peaks a min-max
    centroid controller need not be monotone, and these two are not quite:
    dips of ~1e-3 of the range, in scikit-fuzzy as here.)"""
    t2, t3 = table2_fuzzy_pid(), table3_basis()
    for c, out in ((t2, 0), (t3, 0)):
        (l1, h1), (l2, h2) = c.input_ranges
        a = np.linspace(l1, h1, c.inputs[0].n_terms)
        b = np.linspace(l2, h2, c.inputs[1].n_terms)
        y = c.evaluate_batch(*np.meshgrid(a, b, indexing="ij"))[..., out]
        assert np.all(np.diff(y, axis=0) <= 1e-12)
        assert np.all(np.diff(y, axis=1) <= 1e-12)


def test_table4_monotone_symmetric_and_equal_factors() -> None:
    c = table4_scaling()
    level = np.linspace(0.0, 1.0, 4001)
    y = c.evaluate_batch(level)
    assert np.array_equal(y[:, 0], y[:, 1]) and np.array_equal(y[:, 0], y[:, 2])
    assert np.all(np.diff(y[:, 0]) >= 0.0)
    # L_i <-> L_(6-i) and VS <-> VB mirror each other about level 0.5 / factor 1.
    assert np.allclose(y[::-1, 0], 2.0 - y[:, 0], rtol=0, atol=1e-12)
    assert c.evaluate(0.5) == pytest.approx((1.0, 1.0, 1.0), abs=1e-12)


def test_origin_of_table3_is_zero() -> None:
    assert table3_basis().evaluate(0.0, 0.0) == pytest.approx((0.0,), abs=1e-12)


def test_partition_memberships() -> None:
    p = TriangularPartition("x", -1.0, 1.0, paper.SEVEN_TERMS)
    for x in np.linspace(-1.5, 1.5, 301):
        mu = p.memberships(x)
        assert mu.sum() == pytest.approx(1.0) and (mu >= 0).all()
        assert np.count_nonzero(mu) <= 2
    assert p.memberships(-1.0)[0] == 1.0 and p.memberships(1.0)[-1] == 1.0
    assert p.memberships(-5.0)[0] == 1.0  # clipped
    mfs = p.sampled_memberships(13)
    assert np.allclose(mfs.sum(axis=0), 1.0)
    assert mfs[0, 0] == 1.0 and mfs[0, 2] == 0.0 and mfs[-1, -1] == 1.0


# ---------------------------------------------------------------------------
# the VUFC helper
# ---------------------------------------------------------------------------
def test_vufc_eval_scales_the_universes() -> None:
    basis = table3_basis()
    rng = np.random.default_rng(3)
    for _ in range(100):
        e, ec = rng.uniform(-2, 2, 2)
        zeta, xi, gamma = rng.uniform(0.5, 1.5, 3)
        (yd,) = basis.evaluate(e / zeta, ec / xi)
        assert vufc_eval(e, ec, zeta, xi, gamma) == pytest.approx(gamma * yd, abs=1e-15)
    assert vufc_eval(0.3, -0.2, 1.0, 1.0, 1.0) == basis.evaluate(0.3, -0.2)[0]


# ---------------------------------------------------------------------------
# bad input
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_raise(name: str, bad: float) -> None:
    c = RULEBASES[name]()
    good = [0.5 * (lo + hi) for lo, hi in c.input_ranges]
    for i, p in enumerate(c.inputs):
        x = list(good)
        x[i] = bad
        with pytest.raises(ValueError, match=rf"{p.name} must be finite"):
            c.evaluate(*x)
        with pytest.raises(ValueError, match=rf"{p.name} must be finite"):
            c.evaluate_batch(*[np.array([v, v]) for v in x])
        with pytest.raises(ValueError, match="must be finite"):
            c.evaluate_sampled(*x)


def test_bad_arity_and_bad_configuration() -> None:
    c = table2_fuzzy_pid(13)
    with pytest.raises(TypeError, match="expected 2 inputs"):
        c.evaluate(0.0)
    with pytest.raises(ValueError, match="not divisible"):
        table2_fuzzy_pid(100)
    p = TriangularPartition("x", 0.0, 1.0, ("A", "B"))
    q = TriangularPartition("y", 0.0, 1.0, ("C", "D"))
    with pytest.raises(ValueError, match="incomplete"):
        MamdaniController([p], [q], {("A",): ("C",)}, n_points=3)
    with pytest.raises(ValueError, match="no term"):
        MamdaniController([p], [q], {("A",): ("C",), ("X",): ("D",)}, n_points=3)
    with pytest.raises(ValueError, match="lo < hi"):
        TriangularPartition("z", 1.0, 1.0, ("A", "B"))
    with pytest.raises(ValueError, match="zeta must be positive"):
        vufc_eval(0.1, 0.1, 0.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="must be finite"):
        vufc_eval(math.nan, 0.1, 1.0, 1.0, 1.0)


# ---------------------------------------------------------------------------
# defuzzification from arbitrary cut levels
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("n_points", [13, 25, DEFAULT_GRID_POINTS])
def test_defuzzify_matches_sampled_for_arbitrary_cuts(n_points: int) -> None:
    """Cut vectors no rule base produces too (two neighbours above 1/2,
    exact 0/1/equal levels), so every branch of the closed form is hit."""
    c = table2_fuzzy_pid(n_points)
    rng = np.random.default_rng(11)
    levels = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
    for _ in range(150):
        cuts = []
        for p in c.outputs:
            v = rng.uniform(0.0, 1.0, p.n_terms)
            v = np.where(rng.random(p.n_terms) < 0.3, rng.choice(levels, p.n_terms), v)
            v[rng.random(p.n_terms) < 0.3] = 0.0
            v[rng.integers(p.n_terms)] = rng.uniform(0.05, 1.0)
            cuts.append(v)
        got = np.array(c.defuzzify(cuts))
        want = np.array(c.defuzzify_sampled(cuts))
        _assert_close(got[None], want[None], c, f"defuzzify({cuts})")


def test_defuzzify_rejects_bad_cuts() -> None:
    c = table3_basis(13)
    with pytest.raises(ValueError, match="empty fuzzy output"):
        c.defuzzify([[0.0] * 7])
    with pytest.raises(ValueError, match=r"must lie in \[0, 1\]"):
        c.defuzzify([[0.0] * 6 + [math.nan]])
    with pytest.raises(ValueError, match="7 terms"):
        c.defuzzify([[1.0] * 5])
