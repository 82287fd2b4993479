"""Load cells: forces from a known COP give that COP back; flight is refused."""

import numpy as np
import pytest

from udv_model.load_cells import Sole, cell_forces, cell_positions, centre_of_pressure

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
