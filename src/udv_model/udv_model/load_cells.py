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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from udv_model.humanoid import DEFAULT_HUMANOID, HumanoidParams

#: Cell order on each sole: (front, outer), (front, inner), (rear, outer), (rear, inner)
#: as names; positions are given in the sole frame.
CELL_NAMES = ("left_toe_out", "left_toe_in", "left_heel_out", "left_heel_in",
              "right_toe_out", "right_toe_in", "right_heel_out", "right_heel_in")


@dataclass(frozen=True)
class Sole:
    """Load-cell layout of one sole: spacing of its four corner cells [m]. The default is the
    humanoid model's (:meth:`of` ``DEFAULT_HUMANOID``: 0.25 m by 0.13 m)."""

    length: float = DEFAULT_HUMANOID.foot_length - 2 * DEFAULT_HUMANOID.load_cell_inset  # m, heel to toe cells
    width: float = DEFAULT_HUMANOID.foot_width - 2 * DEFAULT_HUMANOID.load_cell_inset  # m, inner to outer cells

    @classmethod
    def of(cls, hp: HumanoidParams) -> "Sole":
        """The cells of ``hp``'s soles: at the corners, ``load_cell_inset`` inside each edge (as on
        the prototype, section 6.1)."""
        inset = 2 * hp.load_cell_inset
        return cls(hp.foot_length - inset, hp.foot_width - inset)

    def corners(self, cx: float, cy: float, side: int) -> tuple[tuple[float, float], ...]:
        """Cell positions, four ``(x, y)`` of a sole centred at (cx, cy); side +1 left, -1 right."""
        hx, out = 0.5 * self.length, side * 0.5 * self.width  # the outer edge is away from the centre line
        return ((cx + hx, cy + out), (cx + hx, cy - out), (cx - hx, cy + out), (cx - hx, cy - out))


# Plain floats throughout: these run at every control step on the plant's and the controller's
# side (eight cells; numpy's per-call overhead was 20 µs of the walking node's step).

def _split(F: float, cop: tuple[float, float], centre: tuple[float, float], sole: Sole, side: int) -> list[float]:
    hx, hy = 0.5 * sole.length, 0.5 * sole.width
    u = min(max((cop[0] - (centre[0] - hx)) / sole.length, 0.0), 1.0)  # 0 heel .. 1 toe
    v = min(max((side * (cop[1] - centre[1]) + hy) / sole.width, 0.0), 1.0)  # 0 inner .. 1 outer
    return [F * (u * v), F * (u * (1 - v)), F * ((1 - u) * v), F * ((1 - u) * (1 - v))]


def cell_force_list(F: float, p: tuple[float, float], left: tuple[float, float] | None,
                    right: tuple[float, float] | None, sole: Sole = Sole()) -> list[float]:
    """Forces [N] of the eight cells (CELL_NAMES order) as floats; a lifted sole carries 0."""
    F = float(F)
    if F <= 0 or (left is None and right is None):
        return [0.0] * 8
    px, py = float(p[0]), float(p[1])
    if left is not None and right is not None:
        lx, ly, rx, ry = float(left[0]), float(left[1]), float(right[0]), float(right[1])
        dx, dy = lx - rx, ly - ry
        w_left = min(max(((px - rx) * dx + (py - ry) * dy) / (dx * dx + dy * dy), 0.0), 1.0)
        ox = px - (w_left * lx + (1 - w_left) * rx)  # p minus the soles' weighted mean
        oy = py - (w_left * ly + (1 - w_left) * ry)
        return (_split(F * w_left, (lx + ox, ly + oy), (lx, ly), sole, +1)
                + _split(F * (1 - w_left), (rx + ox, ry + oy), (rx, ry), sole, -1))
    if left is not None:
        return _split(F, (px, py), left, sole, +1) + [0.0] * 4
    return [0.0] * 4 + _split(F, (px, py), right, sole, -1)


def cell_forces(F: float, p: tuple[float, float], left: tuple[float, float] | None,
                right: tuple[float, float] | None, sole: Sole = Sole()) -> np.ndarray:
    """:func:`cell_force_list` as an ``(8,)`` array."""
    return np.array(cell_force_list(F, p, left, right, sole))


def cell_coordinates(left: tuple[float, float], right: tuple[float, float],
                     sole: Sole = Sole()) -> tuple[tuple[float, float], ...]:
    """The eight cells' ``(x, y)`` [m] (CELL_NAMES order) for the given sole centres."""
    return (sole.corners(float(left[0]), float(left[1]), +1)
            + sole.corners(float(right[0]), float(right[1]), -1))


def cell_positions(left: tuple[float, float], right: tuple[float, float], sole: Sole = Sole()) -> np.ndarray:
    """:func:`cell_coordinates` as an ``(8, 2)`` array."""
    return np.array(cell_coordinates(left, right, sole))


def centre_of_pressure(forces: Sequence[float] | np.ndarray,
                       positions: Sequence[Sequence[float]] | np.ndarray,
                       min_total: float = 20.0) -> tuple[float, float]:
    """COP of the cell forces at ``positions`` (eight ``(x, y)``: an ``(8, 2)`` array or pairs);
    ValueError when the robot is not on the ground.

    ``min_total`` [N]: below it (both feet lifted, or all cells reading zero,
    as in flight) there is no COP to speak of, and no ZMP to control.
    """
    if len(forces) != 8 or len(positions) != 8:
        raise ValueError(f"load cells: expected 8 forces and 8 positions, got {len(forces)} and {len(positions)}")
    total = sx = sy = 0.0
    for f, (x, y) in zip(forces, positions):
        f = float(f)
        total += f
        sx += f * float(x)
        sy += f * float(y)
    # A non-finite force makes the total non-finite; a non-finite position, the moment.
    if not (math.isfinite(total) and math.isfinite(sx) and math.isfinite(sy)):
        raise ValueError("load cells: non-finite force or position")
    if not total >= min_total:
        raise ValueError(f"load cells: total normal force {total:.1f} N below {min_total} N (no ground contact)")
    return sx / total, sy / total
