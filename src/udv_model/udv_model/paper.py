"""Every number taken from the paper, in one place, with where it comes from.

Source: J. Liu et al., "COM Adjustment Mechanism Control for Multi-Configuration
Motion Stability of Unmanned Deformable Vehicle" (``shared/paper.md``).

Nothing in this module is derived or chosen: numbers the paper does not give
live in :mod:`udv_model.params` with their derivation (``docs/parameters.md``).
Fuzzy rule tables are stored as text exactly as printed, so that a reader can
hold them against the paper line by line.
"""

from __future__ import annotations

# --------------------------------------------------------------------------
# Section 5.1 / Fig. 9 / section 6.2: steady-state steering
# --------------------------------------------------------------------------
#: Desired stability factor K_d [s^2/m^2] (section 5.1, ref. [27]).
K_DESIRED = 0.0024
#: Stability factor with the X slider at the rail centre [s^2/m^2] (Fig. 9a).
K_UNCONTROLLED = 0.00097
#: X slider displacement that reaches K_d [m] (Fig. 9b: 0.289 m, negative X).
SLIDER_X_AT_K_DESIRED = -0.289
#: Lateral acceleration of the section 5.1 steady turn [g].
STEADY_TURN_LATERAL_G = 0.3
#: Standard gravity [m/s^2] (Eq. 15 uses g).
GRAVITY = 9.81
#: Characteristic speed after control, "about 75 km/h" (section 6.2).
CHARACTERISTIC_SPEED_AFTER_KMH = 75.0
#: Characteristic speed before control "exceeded 105 km/h" (section 6.2).
CHARACTERISTIC_SPEED_BEFORE_MIN_KMH = 105.0
#: Tyres behave linearly below this lateral acceleration [g] (section 6.2).
TYRE_LINEAR_LIMIT_G = 0.3

# Section 6.2: fixed-steering-angle circular test (Eq. 38-41)
#: Circle radius R_0 [m].
CIRCLE_RADIUS_M = 15.0
#: Largest lateral-acceleration increment per step [m/s^2].
CIRCLE_AY_STEP_MAX = 0.5
#: Final lateral acceleration [m/s^2].
CIRCLE_AY_MAX = 5.0
#: Runs per direction (left and right).
CIRCLE_RUNS_PER_DIRECTION = 3
#: Degrees per radian as printed in Eq. 40 (57.3).
DEG_PER_RAD_EQ40 = 57.3

# --------------------------------------------------------------------------
# Section 4.2-2 / Table 2: Fuzzy-PID for steady-state steering
# --------------------------------------------------------------------------
#: Universe of the quantised K error K_e.
FPID_KE_UNIVERSE = (-0.1, 0.1)
#: Universe of the quantised K error rate K_ec.
FPID_KEC_UNIVERSE = (-0.05, 0.05)
#: Universes of the gain corrections.
FPID_DKP_UNIVERSE = (-15.0, 15.0)
FPID_DKI_UNIVERSE = (-1.0, 1.0)
FPID_DKD_UNIVERSE = (-15.0, 15.0)
#: Initial PID gains kp0, ki0, kd0.
FPID_KP0 = 15.0
FPID_KI0 = 0.8
FPID_KD0 = 9.0

#: The seven linguistic terms, NB..PB (the paper writes ZE and ZO for zero).
SEVEN_TERMS = ("NB", "NM", "NS", "ZE", "PS", "PM", "PB")

#: Table 2 as printed: rows are K_ec (NB..PB), columns K_e (NB..PB);
#: each cell is dkp/dki/dkd.
TABLE2 = (
    "PB/NB/PS PB/NB/NS PM/NM/NS PM/NM/NS PS/NS/NM PS/ZE/NM ZE/ZE/PM",  # Kec NB
    "PB/NB/PS PB/NB/NS PM/NM/NS PM/NM/NM PS/NS/NM ZE/ZE/NS ZE/ZE/ZE",  # Kec NM
    "PM/NB/ZE PM/NM/NS PS/NS/NM PS/NS/NM ZE/ZE/NM NS/PM/NS NS/PS/ZE",  # Kec NS
    "PM/NM/ZE PM/NM/NB PS/NS/NS ZE/ZE/NS NS/PS/PS NM/PM/NS NM/PS/ZE",  # Kec ZE
    "PS/NM/ZE PS/NS/ZE ZE/ZE/ZE NS/PS/ZE NS/ZE/PS NM/PM/ZE NM/PB/PM",  # Kec PS
    "PS/ZE/PB ZE/ZE/PS NS/PS/PS NM/PS/PS NM/PM/PS NM/PB/PS NB/PS/PB",  # Kec PM
    "ZE/ZE/PB ZE/ZE/PM NS/PS/PM NM/PM/PM NM/PM/PS NB/PB/PS NB/PS/PB",  # Kec PB
)

#: Table 5: PID and Fuzzy-PID performance (steady-state error %, overshoot %,
#: rise time s, settling time s).
TABLE5 = {
    "pid": {"steady_state_error_pct": 0.11, "overshoot_pct": 14.99,
            "rise_time_s": 1.05, "settling_time_s": 2.37},
    "fuzzy-pid": {"steady_state_error_pct": 0.09, "overshoot_pct": 9.19,
                  "rise_time_s": 0.35, "settling_time_s": 1.52},
}

# --------------------------------------------------------------------------
# Section 2.3 / 5.2: COM slider and ADRC
# --------------------------------------------------------------------------
#: Input coefficient b0 = Ka*Kt*rg/J (Eq. 19), both axes (section 5.2).
SLIDER_B0 = 0.08
#: ADRC bandwidths (section 5.2): observer w0 and controller wc per axis.
ADRC_X_OMEGA_O = 1000.0
ADRC_X_OMEGA_C = 200.0
ADRC_Y_OMEGA_O = 1200.0
ADRC_Y_OMEGA_C = 250.0

# --------------------------------------------------------------------------
# Section 3.2 / 6.3: humanoid walking
# --------------------------------------------------------------------------
#: Whole-body COM height while walking [m].
WALK_COM_HEIGHT = 0.9
#: Stride length [m] and step height [m].
WALK_STRIDE = 0.4
WALK_STEP_HEIGHT = 0.1
#: Gait cycle: two single-support phases and two double-support phases [s].
WALK_SINGLE_SUPPORT_S = 0.5
WALK_DOUBLE_SUPPORT_S = 0.1
WALK_CYCLE_S = 2 * WALK_SINGLE_SUPPORT_S + 2 * WALK_DOUBLE_SUPPORT_S  # 1.2 s
#: Simulated walking window of section 5.2 [s].
WALK_EVAL_WINDOW_S = 6.0
#: Maximum X ZMP tracking error under PID (section 5.2) [m].
WALK_PID_MAX_ZMP_X_ERROR = 0.037
#: Improvements of VUFC-ADRC with K-means over fixed universes (section 5.2):
#: overshoot 14.86 % lower, steady-state error 3.6 % lower, slider overshoot
#: 23 % lower.
WALK_KMEANS_OVERSHOOT_REDUCTION_PCT = 14.86
WALK_KMEANS_SSE_REDUCTION_PCT = 3.6
WALK_KMEANS_SLIDER_OVERSHOOT_REDUCTION_PCT = 23.0

# Section 4.2-1: K-means stability grading (Eq. 17-18)
KMEANS_STEPS = 10_000
KMEANS_SAMPLES_PER_STEP = 10
KMEANS_LEVELS = 5
KMEANS_MAX_ITER = 1000
#: Weights of the distance of Eq. 18 on (ZMP_e, ZMP_ec).
KMEANS_WEIGHTS = (0.7, 0.3)
#: Table 1: cluster centres (|ZMPe_x|, |ZMPec_x|, |ZMPe_y|, |ZMPec_y|), L1..L5.
TABLE1 = (
    (0.0079, 0.0195, 0.0152, 0.00405),
    (0.0315, 0.0293, 0.0213, 0.01313),
    (0.0611, 0.0411, 0.0352, 0.0252),
    (0.0937, 0.0506, 0.0457, 0.0406),
    (0.1149, 0.0586, 0.0607, 0.0506),
)

# Section 4.2-2: variable-universe fuzzy control (Tables 3 and 4)
#: Initial universe of the basis controller's inputs and output.
VUFC_BASIS_UNIVERSE = (-1.0, 1.0)
#: Universe of the level input of the scaling-factor controller.
VUFC_LEVEL_UNIVERSE = (0.0, 1.0)
#: Universe of the scaling factors zeta, xi, gamma.
VUFC_SCALE_UNIVERSE = (0.5, 1.5)
FIVE_LEVEL_TERMS = ("L1", "L2", "L3", "L4", "L5")
FIVE_SCALE_TERMS = ("VS", "S", "M", "B", "VB")
#: Table 3 as printed: rows ZMP_e (NB..PB), columns ZMP_ec (NB..PB); cell y_d.
TABLE3 = (
    "PB PB PB PM PM PS PS",  # ZMPe NB
    "PB PB PM PM PS PS PS",  # ZMPe NM
    "PM PM PS PS PS PS PS",  # ZMPe NS
    "PM PS PS ZE NS NS NM",  # ZMPe ZE
    "NS NS NM NM NM NM NB",  # ZMPe PS
    "NS NM NM NB NB NB NB",  # ZMPe PM
    "NS NM NB NB NB NB NB",  # ZMPe PB
)
#: Table 4: level L1..L5 -> the same term for zeta, xi and gamma.
TABLE4 = {"L1": "VS", "L2": "S", "L3": "M", "L4": "B", "L5": "VB"}


def parse_table(rows: tuple[str, ...], n_outputs: int) -> list[list[tuple[str, ...]]]:
    """Split a printed rule table into ``[row][col] -> (term, ...)`` cells."""
    table = []
    for row in rows:
        cells = row.split()
        if len(cells) != 7:
            raise ValueError(f"rule table row {row!r} has {len(cells)} cells, expected 7")
        parsed = []
        for cell in cells:
            terms = tuple(cell.split("/"))
            if len(terms) != n_outputs or any(t not in SEVEN_TERMS for t in terms):
                raise ValueError(f"bad rule cell {cell!r}")
            parsed.append(terms)
        table.append(parsed)
    return table
