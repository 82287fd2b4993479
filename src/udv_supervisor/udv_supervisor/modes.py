"""Discrete modes Q of the upper-level hybrid automaton (paper section 4.1, item (2)).

``Q = {Q1, Q2, Q3, Q4}``: two controlled modes, in which the lower-level
stability controller of section 4.2 drives the COM sliders, and two
uncontrolled ones, in which the sliders hold their position.
``Init`` (item (5)) is ``Q4`` with every continuous variable at zero.
"""

from __future__ import annotations

import enum

__all__ = ["Mode", "INIT"]


class Mode(enum.IntEnum):
    """Operating mode of the unmanned deformable vehicle (section 4.1, Fig. 7)."""

    #: Steady-state steering in the vehicular state; controlled by the
    #: Fuzzy-PID on the stability factor K (sections 3.1, 4.2-2).
    Q1 = 1
    #: Humanoid walking; controlled by the VUFC-ADRC on the ZMP
    #: (sections 3.2, 4.2).
    Q2 = 2
    #: Straight-line driving in the vehicular state; not controlled.
    Q3 = 3
    #: Parked; not controlled.
    Q4 = 4

    @property
    def description(self) -> str:
        """One-line human-readable description of the mode."""
        return _DESCRIPTIONS[self]

    @property
    def controlled(self) -> bool:
        """True for the two modes in which a lower-level controller runs."""
        return self in (Mode.Q1, Mode.Q2)


_DESCRIPTIONS = {
    Mode.Q1: "steady-state steering (vehicular state), stability-controlled",
    Mode.Q2: "walking (humanoid state), stability-controlled",
    Mode.Q3: "straight-line driving (vehicular state), not controlled",
    Mode.Q4: "parked, not controlled",
}

#: Initial mode, ``Init = (Q4, delta = 0, u_x = 0, theta_dot_i = 0, y_dot = 0)``.
INIT: Mode = Mode.Q4
