"""Retuning the Q2 controller while it runs (``ros2 param set`` of ``pid.*``, ``vufc_*.*``,
``adrc_*.*``): the new gains act from the next step, the state stays."""

from __future__ import annotations

import dataclasses
import math

import pytest

from udv_model.config import build, tunable_names, values_of
from udv_walking_ctrl.adrc import Adrc, AdrcParams
from udv_walking_ctrl.controller import WalkingController, WalkingParams

DT = 1e-3


def _drive(adrc: Adrc, n: int, k0: int = 0) -> list:
    """A slider at a slowly moving position, asked to follow a step."""
    return [adrc.step(0.05, 0.02 * math.sin(0.01 * (k0 + k))) for k in range(n)]


def _state(a: Adrc) -> tuple:
    return (a.td.rd1, a.td.rd2, *a.z, a.u_applied)


@pytest.mark.parametrize("change", [{"omega_o": 600.0}, {"omega_c": 40.0}, {"td_r": 0.2, "td_h0": 0.01},
                                    {"b0": 0.1}])
def test_a_retuned_adrc_keeps_its_state_and_steps_as_a_new_one_in_that_state(change):
    p1 = AdrcParams()
    p2 = dataclasses.replace(p1, **change)
    a = Adrc(p1, DT)
    _drive(a, 200)
    z1, z2, z3 = a.z
    u = a.u_applied
    a.retune(p2)
    # Kept: the reference, the estimated position and velocity, and the estimated acceleration
    # z3 + b0 u (Eq. 20), which a new b0 must not read as a change of the disturbance.
    assert a.z[:2] == (z1, z2)
    assert a.z[2] + p2.b0 * u == pytest.approx(z3 + p1.b0 * u, rel=1e-12, abs=1e-12)
    # From here on it is an ADRC built with the new gains, set to that state.
    b = Adrc(p2, DT)
    b.td.rd1, b.td.rd2 = a.td.rd1, a.td.rd2
    b._z1, b._z2, b._z3 = a.z
    b.notify_applied(a.u_applied)
    assert _state(a) == _state(b)
    assert [o.u for o in _drive(a, 100, 200)] == [o.u for o in _drive(b, 100, 200)]


def test_an_adrc_retune_with_a_td_h0_below_the_period_is_refused_and_changes_nothing():
    a = Adrc(AdrcParams(), DT)
    _drive(a, 50)
    before = (_state(a), a.kp, a.kd)
    with pytest.raises(ValueError, match="td_h0"):
        a.retune(dataclasses.replace(AdrcParams(), td_h0=DT / 2))
    assert (_state(a), a.kp, a.kd) == before


def _steps(c: WalkingController, n: int, k0: int = 0, plant: list | None = None) -> list[tuple[float, float]]:
    """``n`` steps in closed loop with a crude slider (y'' = b0 u - 5 y', both axes) and a ZMP
    error that swings by 2 cm; ``plant`` (positions, velocities) carries on between calls."""
    pos, vel = plant if plant is not None else ([0.0, 0.0], [0.0, 0.0])
    out = []
    for k in range(k0, k0 + n):
        t = k * DT
        zmp = (0.02 * math.sin(3 * t) - 0.15 * pos[0], 0.01 - 0.15 * pos[1])
        ux, uy, _tel = c.step(t, (0.0, 0.0), zmp, tuple(pos), tuple(vel))
        for i, u in enumerate((ux, uy)):
            vel[i] += DT * (0.08 * u - 5.0 * vel[i])
            pos[i] += DT * vel[i]
        out.append((ux, uy))
    return out


@pytest.mark.parametrize("controller,change", [
    ("pid", {"pid.kp": 40.0, "pid.kd": 1.0}),
    ("vufc-adrc-kmeans", {"vufc_x.k_y": 0.15, "vufc_y.k_e": 20.0}),
    ("vufc-adrc-kmeans", {"adrc_x.omega_c": 30.0, "adrc_y.omega_o": 900.0}),
])
def test_a_retuned_walking_controller_acts_on_its_new_gains_from_the_next_step(controller, change):
    # A faster tracking differentiator (td_r 0.5 m/s^2, within what 24 V gives the slider): at the
    # default 0.05 m/s^2 it is still in its bang-bang phase when the gains change, whatever the VUFC asks.
    p1 = build(WalkingParams, {"controller": controller, "adrc_x.td_r": 0.5, "adrc_y.td_r": 0.5})
    p2 = build(WalkingParams, {**values_of(p1), **change})
    a, b = WalkingController(p1), WalkingController(p1)
    plant_a, plant_b = ([0.0, 0.0], [0.0, 0.0]), ([0.0, 0.0], [0.0, 0.0])
    assert _steps(a, 1500, 0, plant_a) == _steps(b, 1500, 0, plant_b)
    a.retune(p2)
    assert a.p is p2
    at_retune = ([*plant_a[0]], [*plant_a[1]])
    after, unchanged = _steps(a, 200, 1500, plant_a), _steps(b, 200, 1500, plant_b)
    assert after[0] != unchanged[0]  # from the next step
    # The state went on: not a controller started afresh with the new gains at step 1500.
    fresh = WalkingController(p2)
    assert after != _steps(fresh, 200, 1500, at_retune)


def test_only_the_gain_groups_are_tunable_and_the_rest_is_refused():
    names = set(tunable_names(WalkingParams))
    assert names and all(n.split(".")[0] in {"pid", "vufc_x", "vufc_y", "adrc_x", "adrc_y"} for n in names)
    assert {"pid.kp", "vufc_x.k_y", "adrc_y.omega_c", "adrc_x.b0"} <= names
    c = WalkingController(WalkingParams())
    for name, v in (("controller", "pid"), ("voltage_limit", 12.0), ("target_margin", 0.02)):
        with pytest.raises(ValueError, match="only the pid"):
            c.check_retune(build(WalkingParams, {**values_of(c.p), name: v}))
