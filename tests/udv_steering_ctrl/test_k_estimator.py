"""Steady-state stability factor estimate from omega_r, u_x, delta (Eq. 7, section 6.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from udv_steering_ctrl.k_estimator import (
    GRAVITY,
    KEstimator,
    KEstimatorParams,
    Reason,
    k_from_steady_state,
)

L = 2.6  # wheelbase [m], test value
K_TRUE = 0.0024  # section 5.1 target
DT = 0.01


def yaw_rate(u_x: float, delta: float, k: float = K_TRUE, wheelbase: float = L) -> float:
    """Eq. 7: steady omega_r for the given speed and angle."""
    return delta * (u_x / wheelbase) / (1.0 + k * u_x**2)


def feed(est: KEstimator, samples, t0: float = 0.0):
    """samples: iterable of (omega_r, u_x, delta); returns the list of results."""
    out = []
    for i, (om, u, d) in enumerate(samples):
        out.append(est.update(t0 + i * DT, om, u, d))
    return out


def steady(u_x: float, delta: float, n: int, k: float = K_TRUE):
    om = yaw_rate(u_x, delta, k)
    return [(om, u_x, delta)] * n


# --------------------------------------------------------------------------
# Closed form
# --------------------------------------------------------------------------
@pytest.mark.parametrize("k", [K_TRUE, 0.00097, 0.0, -0.001])
@pytest.mark.parametrize("u_x, delta", [(4.0, 0.05), (6.0, 0.03), (5.0, -0.04)])
def test_closed_form_round_trip(k, u_x, delta):
    om = yaw_rate(u_x, delta, k)
    assert k_from_steady_state(om, u_x, delta, L) == pytest.approx(k, abs=1e-12)
    est = KEstimator(L)
    res = feed(est, steady(u_x, delta, 80, k))[-1]
    assert res.reason == Reason.STEADY and res.reason == "steady"
    assert res.steady
    assert abs(res.k - k) < 1e-9
    assert est.estimate == res.k and est.reason is Reason.STEADY
    assert res.u_x == pytest.approx(u_x) and res.omega_r == pytest.approx(om)
    assert res.lateral_accel == pytest.approx(abs(u_x * om))


def test_noisy_round_trip_within_a_few_percent():
    rng = np.random.default_rng(12345)
    u_x, delta = 6.0, 0.035
    om = yaw_rate(u_x, delta)
    n = 400
    samples = zip(
        om + rng.normal(0.0, 0.002, n),
        u_x + rng.normal(0.0, 0.01, n),
        delta + rng.normal(0.0, 0.0003, n),
    )
    results = feed(KEstimator(L), samples)
    ks = [r.k for r in results if r.k is not None]
    assert len(ks) > 300, [r.reason for r in results[-5:]]
    assert abs(np.mean(ks) - K_TRUE) / K_TRUE < 0.03
    assert abs(ks[-1] - K_TRUE) / K_TRUE < 0.10
    # Without averaging (a single noisy sample) the error is far larger.
    single = [
        k_from_steady_state(o, u, d, L)
        for o, u, d in zip(
            om + rng.normal(0.0, 0.002, 200),
            u_x + rng.normal(0.0, 0.01, 200),
            delta + rng.normal(0.0, 0.0003, 200),
        )
    ]
    assert np.std(single) > 3 * np.std(ks)


# --------------------------------------------------------------------------
# Not steady
# --------------------------------------------------------------------------
def test_filling_window_first():
    est = KEstimator(L, KEstimatorParams(window_s=0.5))
    results = feed(est, steady(5.0, 0.04, 60))
    # Samples at 0.00..0.49 s span less than 0.5 s.
    assert all(r.k is None and r.reason is Reason.FILLING_WINDOW for r in results[:50])
    assert results[50].reason is Reason.STEADY


def test_none_during_delta_ramp_then_steady_again():
    est = KEstimator(L)
    u_x = 5.0
    feed(est, steady(u_x, 0.03, 100))
    assert est.estimate == pytest.approx(K_TRUE, abs=1e-9)
    # Ramp delta 0.03 -> 0.06 rad over 1 s; omega_r follows Eq. 7 (quasi-static).
    ramp = [0.03 + 0.03 * i / 100 for i in range(100)]
    res = feed(est, [(yaw_rate(u_x, d), u_x, d) for d in ramp], t0=1.0)
    # 0.0003 rad per sample: the window's peak-to-peak exceeds delta_tol
    # (0.005 rad) from the 17th ramp sample on.
    assert res[10].k is not None
    assert all(r.k is None for r in res[17:])
    assert {r.reason for r in res[17:]} == {Reason.DELTA_NOT_STEADY}
    assert "peak-to-peak" in res[-1].detail
    # Hold: once the window no longer contains the ramp, steady again.
    res = feed(est, steady(u_x, 0.06, 100), t0=2.0)
    assert res[20].k is None
    assert res[-1].reason is Reason.STEADY
    assert res[-1].k == pytest.approx(K_TRUE, abs=1e-9)


def test_speed_and_yaw_rate_transients():
    est = KEstimator(L)
    res = feed(est, [(yaw_rate(4.0 + 0.01 * i, 0.04), 4.0 + 0.01 * i, 0.04) for i in range(100)])
    assert res[-1].reason is Reason.SPEED_NOT_STEADY
    est = KEstimator(L)
    om = yaw_rate(5.0, 0.04)
    res = feed(est, [(om * (1 + 0.3 * math.sin(i / 5)), 5.0, 0.04) for i in range(100)])
    assert res[-1].reason is Reason.YAW_RATE_NOT_STEADY


def test_none_at_low_speed():
    est = KEstimator(L, KEstimatorParams(min_u_x=3.0))
    res = feed(est, steady(2.0, 0.1, 80))[-1]
    assert res.k is None and res.reason is Reason.SPEED_TOO_LOW
    assert res.reason == "speed below minimum"
    # Same manoeuvre at 4 m/s is accepted.
    assert feed(KEstimator(L), steady(4.0, 0.05, 80))[-1].reason is Reason.STEADY


def test_none_when_going_straight():
    res = feed(KEstimator(L), steady(5.0, 0.001, 80))[-1]
    assert res.k is None and res.reason is Reason.YAW_RATE_TOO_LOW


def test_none_above_linear_range():
    # |a_y| = u_x omega_r above 0.3 g: tyres nonlinear (section 6.2).
    u_x = 8.0
    delta = 0.15
    assert u_x * yaw_rate(u_x, delta) > 0.3 * GRAVITY
    res = feed(KEstimator(L), steady(u_x, delta, 80))[-1]
    assert res.k is None and res.reason is Reason.LATERAL_ACCEL_TOO_HIGH
    # Just below the limit it is accepted.
    delta_ok = 0.95 * 0.3 * GRAVITY / (u_x * yaw_rate(u_x, 1.0))
    assert feed(KEstimator(L), steady(u_x, delta_ok, 80))[-1].reason is Reason.STEADY


def test_sign_mismatch_rejected():
    om = yaw_rate(5.0, 0.04)
    res = feed(KEstimator(L), [(-om, 5.0, 0.04)] * 80)[-1]
    assert res.k is None and res.reason is Reason.SIGN_MISMATCH


def test_few_samples_rejected():
    est = KEstimator(L, KEstimatorParams(window_s=0.5, min_samples=5))
    om = yaw_rate(5.0, 0.04)
    for t in (0.0, 0.3, 0.6):
        res = est.update(t, om, 5.0, 0.04)
    assert res.reason is Reason.TOO_FEW_SAMPLES


# --------------------------------------------------------------------------
# Input and parameter checks
# --------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("name", ["t", "omega_r", "u_x", "delta"])
def test_non_finite_inputs_raise(name, bad):
    est = KEstimator(L)
    feed(est, steady(5.0, 0.04, 80))
    before = est.last
    args = dict(t=10.0, omega_r=0.1, u_x=5.0, delta=0.04)
    args[name] = bad
    with pytest.raises(ValueError, match=name):
        est.update(**args)
    assert est.last is before


def test_time_backwards_raises():
    est = KEstimator(L)
    est.update(1.0, 0.1, 5.0, 0.04)
    with pytest.raises(ValueError, match="backwards"):
        est.update(0.9, 0.1, 5.0, 0.04)


@pytest.mark.parametrize("bad", [0.0, -2.6, math.nan, math.inf])
def test_bad_wheelbase(bad):
    with pytest.raises(ValueError, match="wheelbase"):
        KEstimator(bad)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(window_s=0.0), "window_s"),
        (dict(window_s=math.nan), "window_s"),
        (dict(omega_r_tol=-0.01), "omega_r_tol"),
        (dict(u_x_tol=0.0), "u_x_tol"),
        (dict(delta_tol=math.inf), "delta_tol"),
        (dict(min_u_x=-1.0), "min_u_x"),
        (dict(min_omega_r=0.0), "min_omega_r"),
        (dict(max_lateral_accel=-3.0), "max_lateral_accel"),
        (dict(min_samples=1), "min_samples"),
        (dict(min_samples=2.5), "min_samples"),
        (dict(window_s="0.5"), "window_s"),
    ],
)
def test_bad_params_name_the_field(kwargs, field):
    p = KEstimatorParams(**kwargs)
    with pytest.raises(ValueError, match=field):
        p.validate()
    with pytest.raises(ValueError, match=field):
        KEstimator(L, p)


def test_default_params_valid_and_linear_limit():
    p = KEstimatorParams()
    assert p.validate() is p
    assert p.max_lateral_accel == pytest.approx(0.3 * 9.81)
    assert p.window_s == 0.5


def test_reset_forgets_window():
    est = KEstimator(L)
    feed(est, steady(5.0, 0.04, 80))
    assert est.estimate is not None
    est.reset()
    assert est.estimate is None and est.reason is Reason.FILLING_WINDOW
    assert est.update(0.0, 0.1, 5.0, 0.04).reason is Reason.FILLING_WINDOW
