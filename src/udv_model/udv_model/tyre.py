"""Saturating lateral axle force for the nonlinear single-track plant.

Sign convention as in Eq. 5: the slip angle of an axle is
``alpha = atan(v_y_axle/u_x) - delta_axle`` and the force along the body +y
axis is ``F = -C alpha`` in the linear range (Yu's ``F = k alpha`` with
``k = -C < 0``).

Magnitude law, with ``F_lin = f_lin*Fz`` (``f_lin`` = tyre linear limit in g,
0.3 from section 6.2) and ``F_max = mu*Fz``::

    |F| = C |alpha|                                         |alpha| <= alpha_lin
    |F| = F_lin + dF (1 - exp(-C (|alpha| - alpha_lin)/dF))  |alpha| >  alpha_lin

with ``alpha_lin = F_lin/C`` and ``dF = F_max - F_lin``. The blend is
continuous with a continuous slope (C1: slope ``C`` on both sides of
``alpha_lin``), strictly increasing, and tends to ``mu*Fz``. Its curvature
starts at ``alpha_lin`` (a tanh blend would be C2 there and stay almost linear
well past 0.3 g: 0.7 % extra slip at 0.45 g against 5 % here), which is the
visible bend of Fig. 12(a) above 0.3 g.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["cornering_stiffness", "lateral_force", "lateral_force_one", "slip_angle_for_force"]


def _limits(C, Fz, mu, linear_fraction):
    C = np.asarray(C, float)
    Fz = np.asarray(Fz, float)
    if np.any(C <= 0) or np.any(Fz <= 0):
        raise ValueError("cornering stiffness C and load Fz must be > 0")
    if not 0 < linear_fraction < mu:
        raise ValueError(f"need 0 < linear_fraction < mu, got {linear_fraction!r}, {mu!r}")
    F_lin = linear_fraction * Fz
    dF = (mu - linear_fraction) * Fz
    return C, F_lin, dF, F_lin / C


def lateral_force(alpha: ArrayLike, C: ArrayLike, Fz: ArrayLike, mu: float,
                  linear_fraction: float) -> np.ndarray | float:
    """Lateral axle force [N] along body +y for slip angle ``alpha`` [rad]."""
    C, F_lin, dF, alpha_lin = _limits(C, Fz, mu, linear_fraction)
    alpha = np.asarray(alpha, float)
    mag = np.abs(alpha)
    excess = np.maximum(mag - alpha_lin, 0.0)
    sat = F_lin - dF * np.expm1(-C * excess / dF)
    F_mag = np.where(mag <= alpha_lin, C * mag, sat)
    return -np.sign(alpha) * F_mag


def lateral_force_one(alpha: float, C: float, Fz: float, mu: float, linear_fraction: float) -> float:
    """:func:`lateral_force` of one axle in plain floats (the plant's per-step path).

    The same arithmetic, without NumPy's per-call cost on scalars (tested
    against :func:`lateral_force`)."""
    if not (C > 0 and Fz > 0):
        raise ValueError("cornering stiffness C and load Fz must be > 0")
    if not 0 < linear_fraction < mu:
        raise ValueError(f"need 0 < linear_fraction < mu, got {linear_fraction!r}, {mu!r}")
    F_lin = linear_fraction * Fz
    mag = abs(alpha)
    if mag <= F_lin / C:
        F_mag = C * mag
    else:
        dF = (mu - linear_fraction) * Fz
        F_mag = F_lin - dF * math.expm1(-C * (mag - F_lin / C) / dF)
    if alpha > 0:
        return -F_mag
    if alpha < 0:
        return F_mag
    return -0.0 if alpha == 0 else math.nan  # -0.0 as -sign(0)*0 in lateral_force


def cornering_stiffness(alpha: ArrayLike, C: ArrayLike, Fz: ArrayLike, mu: float,
                        linear_fraction: float) -> np.ndarray | float:
    """Local slope ``-dF/dalpha`` [N/rad] (``C`` in the linear range)."""
    C, _, dF, alpha_lin = _limits(C, Fz, mu, linear_fraction)
    mag = np.abs(np.asarray(alpha, float))
    excess = np.maximum(mag - alpha_lin, 0.0)
    return np.where(mag <= alpha_lin, C, C * np.exp(-C * excess / dF)) * np.ones_like(mag)


def slip_angle_for_force(F: ArrayLike, C: ArrayLike, Fz: ArrayLike, mu: float,
                         linear_fraction: float) -> np.ndarray | float:
    """Inverse of :func:`lateral_force`: slip angle [rad] producing ``F`` [N].

    ``nan`` where ``|F| >= mu*Fz`` (beyond the friction limit).
    """
    C, F_lin, dF, alpha_lin = _limits(C, Fz, mu, linear_fraction)
    F = np.asarray(F, float)
    mag = np.abs(F)
    frac = np.clip((mag - F_lin) / dF, 0.0, 1.0)
    with np.errstate(divide="ignore"):
        sat = alpha_lin - dF / C * np.log1p(-frac)
    alpha_mag = np.where(mag <= F_lin, mag / C, sat)
    alpha_mag = np.where(mag >= mu * np.asarray(Fz, float), np.nan, alpha_mag)
    return -np.sign(F) * alpha_mag
