"""Variable-universe fuzzy controller of section 4.2-2: Tables 3 and 4, signs, scaling."""

import itertools
import math

import numpy as np
import pytest

from udv_model import paper
from udv_model.rulebases import table3_basis
from udv_walking_ctrl.vufc import (
    Vufc,
    VufcParams,
    VufcParamsY,
    level_to_universe,
    scaling_factors,
)


def test_levels_map_onto_the_table4_term_peaks():
    assert [level_to_universe(level) for level in range(1, 6)] == [0.0, 0.25, 0.5, 0.75, 1.0]
    for bad in (0, 6, 2.5, True):
        with pytest.raises(ValueError):
            level_to_universe(bad)


def test_scaling_factors_follow_table4_and_grow_with_level():
    f = [scaling_factors(level) for level in range(1, 6)]
    lo, hi = paper.VUFC_SCALE_UNIVERSE
    for zeta, xi, gamma in f:
        assert zeta == xi == gamma  # Table 4: the same term for all three
        assert lo <= zeta <= hi
    s = [z for z, _, _ in f]
    assert all(b > a for a, b in itertools.pairwise(s))
    assert s[2] == pytest.approx(1.0)  # L3 -> M, the middle of [0.5, 1.5]
    assert s[0] < 0.6 and s[4] > 1.4  # VS, VB: centroids of the edge half-triangles


def test_fixed_mode_has_unit_universes():
    v = Vufc(mode="fixed")
    for level in (None, 1, 5):
        assert v.scaling(level) == (1.0, 1.0, 1.0)
    out = v.step(0.03, 0.01)
    p = VufcParams()
    (yn,) = table3_basis().evaluate(p.k_e * 0.03, p.k_ec * 0.01)
    assert out.yd == pytest.approx(p.k_y * yn, abs=1e-15)


def test_kmeans_mode_needs_a_level():
    with pytest.raises(ValueError, match="level"):
        Vufc(mode="kmeans").step(0.01, 0.0)
    with pytest.raises(ValueError):
        Vufc(mode="bogus")


@pytest.mark.parametrize("mode", ["fixed", "kmeans"])
@pytest.mark.parametrize("params", [VufcParams(), VufcParamsY()], ids=["X", "Y"])
def test_sign_positive_error_asks_for_negative_displacement(mode, params):
    """e = ZMP - ZMP_d > 0 (ZMP ahead of its target) -> y_d < 0 (slider back,
    which pulls the ZMP back): negative feedback with Table 3."""
    v = Vufc(params, mode)
    for level in range(1, 6):
        for e in (0.002, 0.01, 0.05, 0.2):
            assert v.step(e, 0.0, level).yd < 0.0
            assert v.step(-e, 0.0, level).yd > 0.0
        # A ZMP moving away from its target (ec of the same sign) asks for more.
        assert v.step(0.0, 0.02, level).yd < 0.0
        assert v.step(0.0, -0.02, level).yd > 0.0
        assert v.step(0.0, 0.0, level).yd == 0.0


def test_table3_structure_behind_the_sign():
    basis = table3_basis()
    assert basis.consequent("NB", "ZE") == ("PM",) and basis.consequent("PB", "ZE") == ("NB",)
    assert basis.consequent("NB", "NB") == ("PB",) and basis.consequent("PB", "PB") == ("NB",)


def test_larger_level_gives_larger_output_at_and_beyond_full_scale():
    v = Vufc(VufcParams(), "kmeans")
    full_e = 1.0 / VufcParams().k_e
    for e in (full_e, 1.5 * full_e, -full_e, -2 * full_e):
        y = [abs(v.step(e, 0.0, level).yd) for level in range(1, 6)]
        assert all(b > a for a, b in itertools.pairwise(y)), (e, y)
    # The largest output grows with the level: |y_d| <= gamma * max(basis) * k_y.
    errors = np.linspace(-2 * full_e, 2 * full_e, 81)
    rates = np.linspace(-0.1, 0.1, 11)
    peak = [max(abs(v.step(e, ec, level).yd) for e in errors for ec in rates) for level in range(1, 6)]
    assert all(b > a for a, b in itertools.pairwise(peak))
    for level, pk in zip(range(1, 6), peak):
        assert pk <= v.scaling(level)[2] * VufcParams().k_y + 1e-12


def test_small_signal_gain_is_nearly_level_independent():
    """zeta = gamma: s * basis(E/s) has (almost) the same slope at 0 for every
    level, so the finer universe costs no loop gain near zero error."""
    v = Vufc(VufcParams(), "kmeans")
    slopes = [v.step(1e-4, 0.0, level).yd / 1e-4 for level in range(1, 6)]
    assert max(slopes) / min(slopes) < 1.3
    assert all(s < 0 for s in slopes)


def test_output_bounded_and_non_finite_raises():
    v = Vufc(VufcParams(), "kmeans")
    rng = np.random.default_rng(0)
    for _ in range(500):
        e, ec = rng.normal(0, 1.0, 2)
        out = v.step(e, ec, int(rng.integers(1, 6)))
        assert math.isfinite(out.yd) and abs(out.yd) <= 1.5 * VufcParams().k_y
    assert math.isfinite(v.step(1e300, -1e300, 5).yd)
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError):
            v.step(bad, 0.0, 1)
        with pytest.raises(ValueError):
            v.step(0.0, bad, 1)


def test_quantisation_full_scale_just_covers_table1_level5():
    for params, col in ((VufcParams(), 0), (VufcParamsY(), 2)):
        e5, ec5 = paper.TABLE1[4][col], paper.TABLE1[4][col + 1]
        assert 1.0 <= 1.0 / (params.k_e * e5) <= 1.15
        assert 1.0 <= 1.0 / (params.k_ec * ec5) <= 1.15
