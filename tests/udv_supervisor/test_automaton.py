"""Hybrid automaton H = (X, Q, U, Y, Init, Inv, S, G) of paper section 4.1."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from udv_supervisor.automaton import (
    PRIORITY,
    Automaton,
    Transition,
    check_transition,
    controller_for,
    enabled_transitions,
    invariant_holds,
    invariant_violations,
    is_conflict,
)
from udv_supervisor.flags import FlagDetector, Flags, FlagThresholds, Signals
from udv_supervisor.modes import INIT, Mode

Q1, Q2, Q3, Q4 = Mode.Q1, Mode.Q2, Mode.Q3, Mode.Q4
ALL_FLAGS = [Flags(*bits) for bits in itertools.product((False, True), repeat=4)]

# The paper's S (section 4.1 (7)), written out independently of the module.
PAPER_S = {
    "S13": (Q1, Q3),
    "S31": (Q3, Q1),
    "S24": (Q2, Q4),
    "S42": (Q4, Q2),
    "S34": (Q3, Q4),
    "S43": (Q4, Q3),
    "S41": (Q4, Q1),
    "S14": (Q1, Q4),
}


# The paper's G (section 4.1 (8)), as printed, on (delta, ux, thetadot, ydot).
def paper_guard(name: str, d: bool, u: bool, th: bool, y: bool) -> bool:
    return {
        "S13": not d,
        "S31": d and y,
        "S24": not th,
        "S42": th and y,
        "S34": not u,
        "S43": u,
        "S14": not u,
        "S41": u and d and y,
    }[name]


def expected_transition(mode: Mode, f: Flags):
    """The documented resolution, written independently of the module."""
    d, u, th, y = f.as_tuple()
    if mode == Q1:
        if not u:
            return "S14"  # stopping dominates
        if not d:
            return "S13"
        return None
    if mode == Q2:
        return "S24" if not th else None
    if mode == Q3:
        if not u:
            return "S34"  # stopping dominates
        if d and y:
            return "S31"
        return None
    # Q4
    if u and th and y:
        return None  # conflict: drive and walk at once -> stay parked
    if u and d and y:
        return "S41"  # more specific than S43
    if u:
        return "S43"
    if th and y:
        return "S42"
    return None


# --------------------------------------------------------------------------
# Structure: Q, Init, S, G, Inv
# --------------------------------------------------------------------------
def test_modes_and_init():
    assert [m.value for m in Mode] == [1, 2, 3, 4]
    assert INIT is Q4
    assert Automaton().mode is Q4
    assert Q1.controlled and Q2.controlled and not Q3.controlled and not Q4.controlled
    assert all(m.description for m in Mode)


def test_exactly_the_eight_transitions_of_the_paper():
    assert {tr.name: (tr.source, tr.target) for tr in Transition} == PAPER_S
    assert len(list(Transition)) == 8
    # PRIORITY lists exactly the outgoing transitions of each mode.
    for mode in Mode:
        out = {n for n, (s, _) in PAPER_S.items() if s == mode}
        assert {tr.name for tr in PRIORITY[mode]} == out


@pytest.mark.parametrize("tr", list(Transition), ids=lambda t: t.name)
def test_each_guard_is_the_papers(tr):
    for f in ALL_FLAGS:
        assert tr.guard(f) == paper_guard(tr.name, *f.as_tuple()), (tr.name, str(f))


@pytest.mark.parametrize("mode", list(Mode), ids=lambda m: m.name)
def test_exhaustive_16_flags_per_mode(mode):
    for f in ALL_FLAGS:
        tr = check_transition(mode, f)
        exp = expected_transition(mode, f)
        assert (tr.name if tr else None) == exp, (mode.name, str(f))
        if tr is not None:
            assert tr in Transition and tr.source == mode
            assert paper_guard(tr.name, *f.as_tuple()), "fired without its guard"
        # Every enabled guard is reported, in priority order.
        enabled = enabled_transitions(mode, f)
        assert {t.name for t in enabled} == {
            n for n, (s, _) in PAPER_S.items() if s == mode and paper_guard(n, *f.as_tuple())
        }
        # Where exactly one guard holds, it fires (Q4 conflict aside).
        if len(enabled) == 1 and not is_conflict(mode, f):
            assert tr == enabled[0]
        if not enabled:
            assert tr is None


def test_automaton_only_ever_takes_the_eight_transitions():
    rng = np.random.default_rng(7)
    aut = Automaton()
    seen = set()
    for k in range(5000):
        f = ALL_FLAGS[int(rng.integers(16))]
        before = aut.mode
        tr = aut.step(k * 0.01, f)
        if tr is None:
            assert aut.mode == before
        else:
            assert (tr.source, tr.target) == PAPER_S[tr.name]
            assert tr.source == before and aut.mode == tr.target
            seen.add(tr.name)
    assert seen == set(PAPER_S), "random walk should exercise every transition"


def test_priorities():
    # From Q1: stopped and straight at once -> Q4 directly.
    assert check_transition(Q1, Flags(False, False, False, True)) is Transition.S14
    # From Q3: stopped with the wheel turned and control available -> park.
    assert check_transition(Q3, Flags(True, False, False, True)) is Transition.S34
    # From Q4: S41 is more specific than S43.
    assert check_transition(Q4, Flags(True, True, False, True)) is Transition.S41
    assert check_transition(Q4, Flags(True, True, False, False)) is Transition.S43
    # From Q4: drive and walk at once is a conflict -> stay.
    for d in (False, True):
        f = Flags(d, True, True, True)
        assert set(enabled_transitions(Q4, f)) >= {Transition.S42, Transition.S43}
        assert is_conflict(Q4, f)
        assert check_transition(Q4, f) is None
    # With STydot = 0 only S43 holds: go to Q3 as the paper says.
    f = Flags(False, True, True, False)
    assert not is_conflict(Q4, f)
    assert check_transition(Q4, f) is Transition.S43
    # No conflict outside Q4.
    assert not any(is_conflict(m, f) for m in (Q1, Q2, Q3) for f in ALL_FLAGS)


def test_invariants_exactly_the_papers():
    paper_inv = {
        Q1: (True, True, False, True),
        Q2: (False, False, True, True),
        Q3: (False, True, False, False),
        Q4: (False, False, False, False),
    }
    for mode in Mode:
        holding = [f.as_tuple() for f in ALL_FLAGS if invariant_holds(mode, f)]
        assert holding == [paper_inv[mode]]
    assert invariant_violations(Q3, Flags(True, True, False, False)) == ("st_delta",)
    assert invariant_violations(Q4, Flags(False, False, False, True)) == ("st_ydot",)


def test_q3_turn_with_stability_control_off_stays_uncontrolled():
    f = Flags(st_delta=True, st_ux=True, st_thetadot=False, st_ydot=False)
    assert not invariant_holds(Q3, f)
    assert enabled_transitions(Q3, f) == ()
    aut = Automaton(Q3)
    assert aut.step(0.0, f) is None
    assert aut.mode is Q3 and aut.controller is None
    assert aut.invariant_ok is False
    # Switching stability control on fires S31.
    assert aut.step(0.1, Flags(True, True, False, True)) is Transition.S31
    assert aut.controller == "steering"


def test_controller_for():
    assert controller_for(Q1) == "steering"
    assert controller_for(Q2) == "walking"
    assert controller_for(Q3) is None
    assert controller_for(Q4) is None


# --------------------------------------------------------------------------
# Automaton.step
# --------------------------------------------------------------------------
def test_at_most_one_transition_per_step():
    aut = Automaton(Q3)
    f = Flags(st_delta=False, st_ux=False, st_thetadot=True, st_ydot=True)
    assert aut.step(0.0, f) is Transition.S34
    assert aut.mode is Q4  # not chained on to Q2 in the same step
    assert aut.step(0.1, f) is Transition.S42
    assert aut.mode is Q2
    assert aut.history == ((0.0, Transition.S34), (0.1, Transition.S42))


def test_step_rejects_backwards_time_and_non_flags():
    aut = Automaton()
    aut.step(1.0, Flags())
    with pytest.raises(ValueError, match="backwards"):
        aut.step(0.5, Flags())
    with pytest.raises(ValueError):
        aut.step(math.nan, Flags())
    with pytest.raises(TypeError):
        aut.step(2.0, (0, 1, 0, 0))  # type: ignore[arg-type]
    assert aut.mode is Q4 and aut.history == ()


def test_conflict_stays_in_q4_then_resolves():
    aut = Automaton()
    assert aut.step(0.0, Flags(False, True, True, True)) is None
    assert aut.mode is Q4 and aut.conflict
    assert aut.step(0.1, Flags(False, False, True, True)) is Transition.S42
    assert not aut.conflict


# --------------------------------------------------------------------------
# From signal traces, through the FlagDetector
# --------------------------------------------------------------------------
DT = 0.01
JOINT_PHASES = np.arange(6) * np.pi / 6


def _drive(phases, seed=0, thresholds=FlagThresholds()):
    """Run FlagDetector + Automaton over piecewise phases.

    ``phases``: list of (duration_s, fn(tau) -> Signals) with tau the time in the phase.
    Small seeded sensor noise (well below the OFF thresholds) is added.
    """
    rng = np.random.default_rng(seed)
    det = FlagDetector(thresholds)
    aut = Automaton()
    t = 0.0
    for duration, fn in phases:
        n = int(round(duration / DT))
        for i in range(n):
            s = fn(i * DT)
            theta = np.atleast_1d(np.asarray(s.theta_dot, dtype=float))
            noisy = Signals(
                delta=s.delta + rng.normal(0.0, 2e-4),
                u_x=s.u_x + rng.normal(0.0, 0.01),
                theta_dot=tuple(theta + rng.normal(0.0, 2e-3, theta.shape)),
                slider_enabled=s.slider_enabled,
                slider_healthy=s.slider_healthy,
            )
            aut.step(t, det.update(t, noisy))
            t += DT
    return aut


def _ramp(a, b, duration):
    return lambda tau: a + (b - a) * min(tau / duration, 1.0)


def test_steady_turn_reaches_q1_via_q3():
    speed = _ramp(0.0, 5.0, 1.5)
    steer = _ramp(0.0, 0.05, 0.5)
    aut = _drive(
        [
            (1.0, lambda tau: Signals(slider_enabled=True)),  # parked
            (2.0, lambda tau: Signals(u_x=speed(tau), slider_enabled=True)),  # straight
            (2.0, lambda tau: Signals(u_x=5.0, delta=steer(tau), slider_enabled=True)),  # turn
        ]
    )
    assert aut.modes_visited() == [Q4, Q3, Q1]
    assert [tr for _, tr in aut.history] == [Transition.S43, Transition.S31]
    assert aut.controller == "steering"
    # Each transition comes after the debounce, not before the signal moved.
    (t43, _), (t31, _) = aut.history
    assert 1.2 <= t43 < 1.6 and 3.2 <= t31 < 3.5


def test_turn_with_control_off_stays_in_q3_until_switched_on():
    aut = _drive(
        [
            (1.0, lambda tau: Signals()),
            (2.0, lambda tau: Signals(u_x=5.0)),
            (2.0, lambda tau: Signals(u_x=5.0, delta=0.05)),  # switch off: no S31
        ]
    )
    assert aut.mode is Q3 and aut.invariant_ok is False and aut.controller is None
    aut2 = _drive(
        [
            (1.0, lambda tau: Signals()),
            (2.0, lambda tau: Signals(u_x=5.0)),
            (2.0, lambda tau: Signals(u_x=5.0, delta=0.05)),
            (1.0, lambda tau: Signals(u_x=5.0, delta=0.05, slider_enabled=True)),
        ]
    )
    assert aut2.modes_visited() == [Q4, Q3, Q1]


def test_start_in_a_turn_goes_q4_to_q1_directly():
    # Everything set at once.
    aut = _drive(
        [
            (1.0, lambda tau: Signals()),
            (1.0, lambda tau: Signals(u_x=5.0, delta=0.05, slider_enabled=True)),
        ]
    )
    assert [tr for _, tr in aut.history] == [Transition.S41]
    assert aut.mode is Q1
    # Wheel already turned and control on while parked, then pull away.
    speed = _ramp(0.0, 4.0, 2.0)
    aut = _drive(
        [
            (1.0, lambda tau: Signals(delta=0.05, slider_enabled=True)),
            (3.0, lambda tau: Signals(u_x=speed(tau), delta=0.05, slider_enabled=True)),
        ]
    )
    assert [tr for _, tr in aut.history] == [Transition.S41]


def test_mission_sequence():
    up = _ramp(0.0, 5.0, 1.0)
    down = _ramp(5.0, 0.0, 1.0)
    steer_in = _ramp(0.0, 0.05, 0.5)
    steer_out = _ramp(0.05, 0.0, 0.5)

    def walking(tau):
        return tuple(1.0 * np.sin(2 * np.pi * tau / 1.2 + JOINT_PHASES))

    on = dict(slider_enabled=True)
    aut = _drive(
        [
            (1.0, lambda tau: Signals(**on)),  # Q4 parked
            (2.0, lambda tau: Signals(u_x=up(tau), **on)),  # -> Q3
            (2.0, lambda tau: Signals(u_x=5.0, delta=steer_in(tau), **on)),  # -> Q1
            (2.0, lambda tau: Signals(u_x=5.0, delta=steer_out(tau), **on)),  # -> Q3
            (2.0, lambda tau: Signals(u_x=down(tau), **on)),  # -> Q4
            (1.0, lambda tau: Signals(**on)),  # parked (transform to humanoid)
            (3.6, lambda tau: Signals(theta_dot=walking(tau), **on)),  # -> Q2
            (1.0, lambda tau: Signals(theta_dot=(0.0,) * 6, **on)),  # -> Q4
        ],
        seed=3,
    )
    assert aut.modes_visited() == [Q4, Q3, Q1, Q3, Q4, Q2, Q4]
    assert [tr.name for _, tr in aut.history] == ["S43", "S31", "S13", "S34", "S42", "S24"]
    times = [t for t, _ in aut.history]
    assert times == sorted(times)
    assert aut.mode is INIT and aut.controller is None
