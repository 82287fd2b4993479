"""The soles' load cells (section 6.1) and the centre of pressure they measure.

Each sole carries four load cells at its corners. The paper approximates the
ZMP by the centre of pressure (COP) of the cells (ref. [28]); the walking
controller does the same. This module is both sides of that sensor:

* :func:`cell_forces` (the plant): the normal forces the eight cells carry
  when the ground reaction of total force ``F`` acts at the true ZMP ``p``;
* :func:`centre_of_pressure` (the controller): the COP of measured forces.

Within one sole the four forces are the bilinear split of the sole's COP
over its corners, so their COP is that point exactly. In double support the
load is shared by the two soles in proportion to where ``p`` lies between
them; each sole's COP is its centre shifted by the same offset, so that the
force-weighted mean of the two COPs is ``p``. A COP can only lie on the
sole: a true ZMP outside the support polygon (the robot starts to tip) is
measured at the polygon's edge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Cell order on each sole: (front, outer), (front, inner), (rear, outer), (rear, inner)
#: as names; positions are given in the sole frame.
CELL_NAMES = ("left_toe_out", "left_toe_in", "left_heel_out", "left_heel_in",
              "right_toe_out", "right_toe_in", "right_heel_out", "right_heel_in")


@dataclass(frozen=True)
class Sole:
    length: float = 0.24  # m, heel to toe cell spacing
    width: float = 0.12  # m, inner to outer cell spacing

    def corners(self, cx: float, cy: float, side: int) -> np.ndarray:
        """Cell positions (4, 2) of a sole centred at (cx, cy); side +1 left, -1 right."""
        hx, hy = 0.5 * self.length, 0.5 * self.width
        out = side * hy  # outer edge is away from the body's centre line
        return np.array([[cx + hx, cy + out], [cx + hx, cy - out], [cx - hx, cy + out], [cx - hx, cy - out]])


def _split(F: float, cop: tuple[float, float], centre: tuple[float, float], sole: Sole, side: int) -> np.ndarray:
    hx, hy = 0.5 * sole.length, 0.5 * sole.width
    u = min(max((cop[0] - (centre[0] - hx)) / sole.length, 0.0), 1.0)  # 0 heel .. 1 toe
    v = min(max((side * (cop[1] - centre[1]) + hy) / sole.width, 0.0), 1.0)  # 0 inner .. 1 outer
    return F * np.array([u * v, u * (1 - v), (1 - u) * v, (1 - u) * (1 - v)])


def cell_forces(F: float, p: tuple[float, float], left: tuple[float, float] | None,
                right: tuple[float, float] | None, sole: Sole = Sole()) -> np.ndarray:
    """Forces [N] of the eight cells (CELL_NAMES order); a lifted sole carries 0."""
    out = np.zeros(8)
    if F <= 0 or (left is None and right is None):
        return out
    if left is not None and right is not None:
        d = np.subtract(left, right)
        w_left = float(np.clip(np.dot(np.subtract(p, right), d) / float(np.dot(d, d)), 0.0, 1.0))
        mean = np.add(np.multiply(w_left, left), np.multiply(1 - w_left, right))
        off = np.subtract(p, mean)
        out[:4] = _split(F * w_left, tuple(np.add(left, off)), left, sole, +1)
        out[4:] = _split(F * (1 - w_left), tuple(np.add(right, off)), right, sole, -1)
    elif left is not None:
        out[:4] = _split(F, p, left, sole, +1)
    else:
        out[4:] = _split(F, p, right, sole, -1)
    return out


def cell_positions(left: tuple[float, float], right: tuple[float, float], sole: Sole = Sole()) -> np.ndarray:
    """(8, 2) positions of the cells for the given sole centres."""
    return np.vstack([sole.corners(*left, +1), sole.corners(*right, -1)])


def centre_of_pressure(forces, positions, min_total: float = 20.0) -> tuple[float, float]:
    """COP of the cell forces; ValueError when the robot is not on the ground.

    ``min_total`` [N]: below it (both feet lifted, or all cells reading zero,
    as in flight) there is no COP to speak of, and no ZMP to control.
    """
    f = np.asarray(forces, float)
    r = np.asarray(positions, float)
    if f.shape != (8,) or r.shape != (8, 2):
        raise ValueError(f"load cells: expected 8 forces and 8 positions, got {f.shape} and {r.shape}")
    if not np.all(np.isfinite(f)) or not np.all(np.isfinite(r)):
        raise ValueError("load cells: non-finite force or position")
    total = float(f.sum())
    if not total >= min_total:
        raise ValueError(f"load cells: total normal force {total:.1f} N below {min_total} N (no ground contact)")
    c = f @ r / total
    if not all(math.isfinite(v) for v in c):
        raise ValueError("load cells: COP not finite")
    return float(c[0]), float(c[1])
