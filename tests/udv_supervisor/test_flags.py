"""FlagDetector: hysteresis, debounce, STydot and input checks (paper section 4.1 (3))."""

from __future__ import annotations

import math

import pytest

from udv_supervisor.flags import Flags, FlagDetector, FlagThresholds, Signals

DT = 0.01


def _run(det: FlagDetector, t0: float, t1: float, sig: Signals) -> tuple[float, Flags]:
    """Feed ``sig`` at DT from t0 (inclusive) to t1 (exclusive); return the last t and flags."""
    n = int(round((t1 - t0) / DT))
    flags = det.flags
    t = t0
    for i in range(n):
        t = t0 + i * DT
        flags = det.update(t, sig)
    return t, flags


# --------------------------------------------------------------------------
# Flags
# --------------------------------------------------------------------------
def test_flags_default_all_off_and_16_combinations():
    assert Flags().as_tuple() == (False, False, False, False)
    combos = list(Flags.all_combinations())
    assert len(combos) == 16
    assert len({c.as_tuple() for c in combos}) == 16


def test_flags_frozen_and_boolean():
    f = Flags(st_delta=1, st_ux=0)
    assert f.st_delta is True and f.st_ux is False
    with pytest.raises(Exception):
        f.st_delta = False  # type: ignore[misc]
    with pytest.raises(ValueError, match="st_ux"):
        Flags(st_ux=2)


# --------------------------------------------------------------------------
# Thresholds
# --------------------------------------------------------------------------
def test_default_thresholds():
    th = FlagThresholds()
    assert th.validate() is th
    assert (th.delta_on, th.delta_off) == (0.005, 0.002)
    assert (th.u_x_on, th.u_x_off) == (0.3, 0.1)
    assert (th.theta_dot_on, th.theta_dot_off) == (0.05, 0.02)
    assert th.debounce_s == 0.2


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(delta_off=0.005), "delta_off"),  # off == on
        (dict(delta_off=0.01), "delta_off"),  # off > on
        (dict(u_x_off=0.5), "u_x_off"),
        (dict(theta_dot_off=0.05), "theta_dot_off"),
        (dict(u_x_on=-0.3, u_x_off=-0.4), "u_x_on"),
        (dict(theta_dot_off=-0.01), "theta_dot_off"),
        (dict(delta_on=math.nan), "delta_on"),
        (dict(u_x_on=math.inf), "u_x_on"),
        (dict(debounce_s=-0.1), "debounce_s"),
        (dict(debounce_s=math.nan), "debounce_s"),
        (dict(delta_on="0.1"), "delta_on"),
    ],
)
def test_bad_thresholds_name_the_field(kwargs, field):
    th = FlagThresholds(**kwargs)
    with pytest.raises(ValueError, match=field):
        th.validate()
    with pytest.raises(ValueError, match=field):
        FlagDetector(th)


def test_zero_off_threshold_and_zero_debounce_are_valid():
    FlagThresholds(delta_off=0.0, debounce_s=0.0).validate()


def test_the_supervisor_parameters_are_these_thresholds():
    """``core.flags.*`` are FlagThresholds' own fields (declared once): a file's values reach the
    detector, the range check names the parameter, and so does the cross-field check."""
    from udv_model.config import ParameterError, build
    from udv_supervisor.core import SupervisorCore, SupervisorParams

    params = build(SupervisorParams, {"flags.delta_on": 0.01, "flags.debounce_s": 0.05})
    core = SupervisorCore(params)
    assert core.detector.thresholds == FlagThresholds(delta_on=0.01, debounce_s=0.05)
    with pytest.raises(ParameterError, match=r"'flags.u_x_on': 11.0 is above its maximum 10.0"):
        build(SupervisorParams, {"flags.u_x_on": 11.0})
    with pytest.raises(ParameterError, match=r"flags: delta_off \(0.02\) must be < delta_on \(0.005\)"):
        build(SupervisorParams, {"flags.delta_off": 0.02})


# --------------------------------------------------------------------------
# Hysteresis
# --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "name, attr, on, off",
    [
        ("delta", "st_delta", 0.005, 0.002),
        ("u_x", "st_ux", 0.3, 0.1),
        ("theta_dot", "st_thetadot", 0.05, 0.02),
    ],
)
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_hysteresis(name, attr, on, off, sign):
    det = FlagDetector()
    between = sign * 0.5 * (on + off)
    t, f = _run(det, 0.0, 1.0, Signals(**{name: between}))
    assert getattr(f, attr) is False, "between the thresholds must not switch on"
    t, f = _run(det, 1.0, 2.0, Signals(**{name: sign * 1.01 * on}))
    assert getattr(f, attr) is True, "above ON (absolute value) must switch on"
    t, f = _run(det, 2.0, 3.0, Signals(**{name: between}))
    assert getattr(f, attr) is True, "between the thresholds must not switch off"
    t, f = _run(det, 3.0, 4.0, Signals(**{name: sign * 0.99 * off}))
    assert getattr(f, attr) is False, "below OFF must switch off"
    # The other flags never moved.
    others = [a for a in ("st_delta", "st_ux", "st_thetadot", "st_ydot") if a != attr]
    assert not any(getattr(f, a) for a in others)


def test_theta_dot_uses_max_abs_over_joints():
    det = FlagDetector()
    _, f = _run(det, 0.0, 1.0, Signals(theta_dot=(0.0, 0.01, -0.06, 0.0, 0.0, 0.01)))
    assert f.st_thetadot is True
    det = FlagDetector()
    _, f = _run(det, 0.0, 1.0, Signals(theta_dot=(0.04, -0.04, 0.03)))
    assert f.st_thetadot is False


# --------------------------------------------------------------------------
# Debounce
# --------------------------------------------------------------------------
def test_debounce_short_glitch_ignored_long_change_taken():
    det = FlagDetector(FlagThresholds(debounce_s=0.2))
    _run(det, 0.0, 1.0, Signals(u_x=0.0))
    # Glitch of 0.15 s (< 0.2 s) above ON.
    _, f = _run(det, 1.0, 1.15, Signals(u_x=1.0))
    assert f.st_ux is False
    _, f = _run(det, 1.15, 2.0, Signals(u_x=0.0))
    assert f.st_ux is False
    # A change held for 0.3 s is taken, no earlier than 0.2 s after it started.
    changed_at = None
    for i in range(30):
        t = 2.0 + i * DT
        if det.update(t, Signals(u_x=1.0)).st_ux and changed_at is None:
            changed_at = t
    assert changed_at == pytest.approx(2.2, abs=1e-9)
    # Same on the way down.
    _, f = _run(det, 2.3, 2.45, Signals(u_x=0.0))
    assert f.st_ux is True
    _, f = _run(det, 2.45, 3.0, Signals(u_x=1.0))
    assert f.st_ux is True
    _, f = _run(det, 3.0, 3.3, Signals(u_x=0.0))
    assert f.st_ux is False


def test_debounce_restarts_after_interruption():
    det = FlagDetector(FlagThresholds(debounce_s=0.2))
    # Two 0.15 s pulses separated by one sample below ON: never 0.2 s in a row.
    _, f = _run(det, 0.0, 0.15, Signals(delta=0.1))
    f = det.update(0.15, Signals(delta=0.0))
    _, f = _run(det, 0.16, 0.31, Signals(delta=0.1))
    assert f.st_delta is False


def test_debounce_uses_signal_time_not_sample_count():
    det = FlagDetector(FlagThresholds(debounce_s=0.2))
    # Two samples 0.25 s apart suffice; many samples within 0.1 s do not.
    det.update(0.0, Signals(u_x=1.0))
    assert det.update(0.25, Signals(u_x=1.0)).st_ux is True
    det = FlagDetector(FlagThresholds(debounce_s=0.2))
    for i in range(100):
        f = det.update(i * 0.001, Signals(u_x=1.0))
    assert f.st_ux is False


def test_zero_debounce_is_immediate():
    det = FlagDetector(FlagThresholds(debounce_s=0.0))
    assert det.update(0.0, Signals(delta=0.1)).st_delta is True
    assert det.update(0.01, Signals(delta=0.0)).st_delta is False


# --------------------------------------------------------------------------
# STydot: enabled AND healthy, debounced, not thresholded
# --------------------------------------------------------------------------
def test_ydot_is_enabled_and_healthy_debounced():
    det = FlagDetector()
    _, f = _run(det, 0.0, 1.0, Signals(slider_enabled=False, slider_healthy=True))
    assert f.st_ydot is False
    _, f = _run(det, 1.0, 2.0, Signals(slider_enabled=True, slider_healthy=False))
    assert f.st_ydot is False
    _, f = _run(det, 2.0, 2.1, Signals(slider_enabled=True, slider_healthy=True))
    assert f.st_ydot is False, "debounce applies to STydot"
    _, f = _run(det, 2.1, 3.0, Signals(slider_enabled=True, slider_healthy=True))
    assert f.st_ydot is True
    # One-sample encoder dropout is ignored; a lasting fault drops the flag.
    f = det.update(3.0, Signals(slider_enabled=True, slider_healthy=False))
    _, f = _run(det, 3.01, 3.5, Signals(slider_enabled=True, slider_healthy=True))
    assert f.st_ydot is True
    _, f = _run(det, 3.5, 4.0, Signals(slider_enabled=True, slider_healthy=False))
    assert f.st_ydot is False
    assert not (f.st_delta or f.st_ux or f.st_thetadot)


# --------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------
def test_time_going_backwards_raises_and_leaves_state():
    det = FlagDetector(FlagThresholds(debounce_s=0.0))
    det.update(1.0, Signals(u_x=1.0))
    with pytest.raises(ValueError, match="backwards"):
        det.update(0.5, Signals(u_x=0.0))
    assert det.flags.st_ux is True
    assert det.last_time == 1.0
    det.update(1.0, Signals(u_x=1.0))  # equal timestamps are allowed
    with pytest.raises(ValueError):
        det.update(math.nan, Signals())


@pytest.mark.parametrize(
    "sig, name",
    [
        (Signals(delta=math.nan), "delta"),
        (Signals(u_x=math.nan), "u_x"),
        (Signals(u_x=-math.inf), "u_x"),
        (Signals(theta_dot=math.nan), "theta_dot"),
        (Signals(theta_dot=(0.0, math.nan, 1.0)), "theta_dot"),
        (Signals(theta_dot=()), "theta_dot"),
    ],
)
def test_non_finite_signals_raise(sig, name):
    det = FlagDetector(FlagThresholds(debounce_s=0.0))
    det.update(0.0, Signals(u_x=1.0))
    with pytest.raises(ValueError, match=name):
        det.update(0.1, sig)
    assert det.flags.st_ux is True
    assert det.last_time == 0.0


def test_reset_returns_to_init():
    det = FlagDetector(FlagThresholds(debounce_s=0.0))
    det.update(5.0, Signals(delta=1.0, u_x=1.0, theta_dot=1.0, slider_enabled=True))
    assert det.flags == Flags(True, True, True, True)
    det.reset()
    assert det.flags == Flags()
    det.update(0.0, Signals())  # time may start over after reset
