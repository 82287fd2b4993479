"""Load cells: forces from a known COP give that COP back; flight is refused."""

import numpy as np
import pytest

from udv_model.load_cells import Sole, cell_coordinates, cell_forces, cell_positions, centre_of_pressure

L, R = (0.1, 0.12), (-0.1, -0.12)


@pytest.mark.parametrize("p, left, right", [
    ((0.12, 0.15), L, None), ((-0.05, -0.1), None, R), ((0.0, 0.0), L, R), ((0.05, 0.02), L, R)])
def test_round_trip_inside_the_support_polygon(p, left, right):
    f = cell_forces(1962.0, p, left, right)
    assert f.sum() == pytest.approx(1962.0) and np.all(f >= 0)
    assert centre_of_pressure(f, cell_positions(L, R)) == pytest.approx(p, abs=1e-12)


def test_a_zmp_off_the_sole_is_measured_at_its_edge():
    s = Sole()
    f = cell_forces(1000.0, (L[0] + 1.0, L[1]), L, None, s)
    cop = centre_of_pressure(f, cell_positions(L, R, s))
    assert cop[0] == pytest.approx(L[0] + s.length / 2)


def test_flight_and_bad_readings_are_refused():
    pos = cell_positions(L, R)
    with pytest.raises(ValueError, match="no ground contact"):
        centre_of_pressure(np.zeros(8), pos)
    with pytest.raises(ValueError, match="non-finite"):
        centre_of_pressure([np.nan] + [100.0] * 7, pos)
    with pytest.raises(ValueError, match="expected 8"):
        centre_of_pressure([100.0] * 7, pos[:7])


def test_plain_float_cop_matches_the_matrix_form_on_random_readings():
    """The float loop is the textbook COP, sum(f r) / sum(f), as a matrix product."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        left, right = tuple(rng.uniform(-0.5, 0.5, 2)), tuple(rng.uniform(-0.5, 0.5, 2))
        f = rng.uniform(0.0, 500.0, 8) * (rng.random(8) > 0.3)
        if f.sum() < 20.0:
            continue
        r = cell_positions(left, right)
        expect = f @ r / f.sum()
        assert centre_of_pressure(f, r) == pytest.approx(tuple(expect), abs=1e-12)
        # pairs give the same floats as the array
        assert centre_of_pressure(tuple(f), cell_coordinates(left, right)) == centre_of_pressure(f, r)


def test_random_zmps_inside_the_soles_come_back_and_loads_are_shared_by_position():
    rng = np.random.default_rng(4)
    s = Sole()
    for _ in range(200):
        left = (rng.uniform(-0.2, 0.2), rng.uniform(0.08, 0.2))
        right = (left[0] + rng.uniform(-0.3, 0.3), rng.uniform(-0.2, -0.08))
        w = rng.uniform(0, 1)
        # a point on the segment between the sole centres, within half a sole of it sideways in x
        p = (w * left[0] + (1 - w) * right[0], w * left[1] + (1 - w) * right[1])
        F = rng.uniform(100.0, 3000.0)
        f = cell_forces(F, p, left, right, s)
        assert f.sum() == pytest.approx(F, rel=1e-12) and np.all(f >= 0)
        assert f[:4].sum() == pytest.approx(w * F, rel=1e-9, abs=1e-9)  # the left sole's share
        assert centre_of_pressure(f, cell_positions(left, right, s)) == pytest.approx(p, abs=1e-12)


def test_cells_sit_at_the_sole_corners_outer_edge_away_from_the_centre_line():
    s = Sole(0.2, 0.1)
    pos = cell_positions((0.3, 0.2), (0.1, -0.2), s)
    names = ("left_toe_out", "left_toe_in", "left_heel_out", "left_heel_in",
             "right_toe_out", "right_toe_in", "right_heel_out", "right_heel_in")
    want = {"left_toe_out": (0.4, 0.25), "left_toe_in": (0.4, 0.15), "left_heel_out": (0.2, 0.25),
            "left_heel_in": (0.2, 0.15), "right_toe_out": (0.2, -0.25), "right_toe_in": (0.2, -0.15),
            "right_heel_out": (0.0, -0.25), "right_heel_in": (0.0, -0.15)}
    for name, xy in zip(names, pos):
        assert tuple(xy) == pytest.approx(want[name], abs=1e-15), name
    assert pos.shape == (8, 2)


def test_a_non_finite_position_is_refused_even_under_an_unloaded_cell():
    pos = [list(p) for p in cell_coordinates(L, R)]
    pos[7][1] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        centre_of_pressure([100.0] * 7 + [0.0], pos)


def test_the_default_sole_is_the_humanoid_models_and_its_cells_are_its_load_cell_positions():
    """``Sole()`` is ``Sole.of(DEFAULT_HUMANOID)``; a sole centred on the foot frame's sole centre
    has its cells where ``HumanoidParams.load_cell_positions`` puts them (that property lists them
    toe-left, toe-right, heel-right, heel-left; CELL_NAMES orders them toe, toe, heel, heel with
    the outer one first)."""
    from udv_model.humanoid import DEFAULT_HUMANOID as H, HumanoidParams

    assert Sole() == Sole.of(H)
    assert Sole().length == pytest.approx(0.25) and Sole().width == pytest.approx(0.13)
    wide = HumanoidParams(foot_width=0.2)
    assert Sole.of(wide).width == pytest.approx(0.2 - 2 * wide.load_cell_inset)
    left = np.array(Sole().corners(H.sole_offset_x, 0.0, +1))
    expect = H.load_cell_positions  # TL, TR, HR, HL
    np.testing.assert_allclose(left, expect[[0, 1, 3, 2]], atol=1e-15)
