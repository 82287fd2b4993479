"""The Q1 controller on frames: K feedback, limits, telemetry."""

import math

import numpy as np
import pytest

from udv_model import paper
from udv_model.signals import DriveStatus, ImuReading, SensorFrame, SliderReading, SteeringReading, WheelReading
from udv_steering_ctrl.controller import STATE_LABELS, SteeringController, SteeringParams


def frame(t, x=0.0, r=0.0, speed=15.0, delta=0.0):
    w = speed / 0.25
    return SensorFrame(t, ImuReading(t, r, 0.0, 0.0), WheelReading(t, (0.0,) * 4, (w,) * 4),
                       SteeringReading(t, delta), SliderReading(t, (x, 0.0), (0.0, 0.0)), DriveStatus(t, True))


def test_drives_the_slider_forward_to_raise_K():
    c = SteeringController()
    cmd = c.step(frame(0.0))
    assert cmd.voltage[0] < 0 and cmd.voltage[1] == 0.0
    assert c.last_K == pytest.approx(paper.K_UNCONTROLLED)


def test_never_pushes_beyond_the_soft_limit_and_stays_within_voltage():
    # K_d = 0.003 lies beyond the front soft limit: the law asks for more, gets nothing.
    p = SteeringParams(k_desired=0.003)
    assert SteeringController(p).step(frame(0.0, x=-p.soft_limit + 0.01)).voltage[0] < 0.0
    assert SteeringController(p).step(frame(0.0, x=-p.soft_limit - 0.001)).voltage[0] == 0.0
    c = SteeringController(p)
    rng = np.random.default_rng(3)
    for k in range(2000):
        cmd = c.step(frame(k * 1e-3, x=float(rng.uniform(-0.34, 0.34))))
        assert math.isfinite(cmd.voltage[0]) and abs(cmd.voltage[0]) <= p.voltage_limit


def test_telemetry_is_finite_and_labelled():
    c = SteeringController()
    assert all(math.isfinite(v) for v in c.state_vector(0.0, 0.0))
    c.step(frame(0.0))
    vec = c.state_vector(0.0, -1.0)
    assert len(vec) == len(STATE_LABELS) and all(math.isfinite(v) for v in vec)


def test_measured_K_source_uses_the_steady_estimate():
    from udv_model.params import DEFAULT_VEHICLE
    from udv_model.vehicle import yaw_rate_gain

    K_true, u, delta = 0.0018, 12.0, 0.03
    r = yaw_rate_gain(u, K_true, DEFAULT_VEHICLE.L) * delta
    c = SteeringController(SteeringParams(k_source="measured"))
    for k in range(1500):
        c.step(frame(k * 1e-3, x=0.0, r=r, speed=u, delta=delta))
    assert c.last_K == pytest.approx(K_true, rel=1e-6)
    assert c.state_vector(1.5, 0.0)[STATE_LABELS.index("K_measured_valid")] == 1.0


def test_the_estimator_takes_the_nodes_parameters(tmp_path):
    """``estimator.*`` from a parameter file reach the measured-K estimator: a 1.2 s window
    gives its first estimate after 1.2 s of a steady turn, not after the default 0.5 s."""
    from udv_model import config
    from udv_model.params import DEFAULT_VEHICLE
    from udv_model.vehicle import yaw_rate_gain

    f = tmp_path / "p.yaml"
    f.write_text("udv_steering_ctrl:\n  ros__parameters:\n    k_source: measured\n    estimator:\n"
                 "      window_s: 1.2\n      min_samples: 20\n")
    p = config.build(SteeringParams, config.load_yaml(f, "udv_steering_ctrl"))
    assert (p.estimator.window_s, p.estimator.min_samples) == (1.2, 20)
    r = yaw_rate_gain(12.0, 0.0018, DEFAULT_VEHICLE.L) * 0.03

    def first_estimate(params):
        c = SteeringController(params)
        for k in range(3000):
            c.step(frame(k * 1e-3, r=r, speed=12.0, delta=0.03))
            if c.last_K_measured is not None:
                return k * 1e-3
    assert first_estimate(SteeringParams(k_source="measured")) == pytest.approx(0.5, abs=0.02)
    assert first_estimate(p) == pytest.approx(1.2, abs=0.02)


@pytest.mark.parametrize("values, named", [({"estimator.window_s": 0.0}, "estimator.window_s"),
                                           ({"estimator.min_samples": 1}, "estimator.min_samples"),
                                           ({"estimator.delta_tol": -1.0}, "estimator.delta_tol")])
def test_a_bad_estimator_parameter_is_named(values, named):
    from udv_model import config

    with pytest.raises(config.ParameterError, match=named):
        config.build(SteeringParams, values)


@pytest.mark.parametrize("rate, window", [(1000.0, 0.5), (200.0, 0.5), (1000.0, 0.123)])
def test_min_samples_up_to_what_a_window_holds(rate, window):
    """The largest ``estimator.min_samples`` accepted is the most a window holds: with it the
    estimate still comes; one more is refused, naming the parameter."""
    from udv_model import config
    from udv_model.params import DEFAULT_VEHICLE
    from udv_model.vehicle import yaw_rate_gain
    from udv_steering_ctrl.k_estimator import KEstimatorParams

    def params(n):
        return SteeringParams(control_rate_hz=rate, k_source="measured",
                              estimator=KEstimatorParams(window_s=window, min_samples=n))
    n = 2
    while True:
        try:
            params(n + 1).validate()
        except ValueError:
            break
        n += 1
    r = yaw_rate_gain(12.0, 0.0018, DEFAULT_VEHICLE.L) * 0.03
    c = SteeringController(params(n))
    for k in range(int(3 * rate)):
        c.step(frame(k / rate, r=r, speed=12.0, delta=0.03))
    assert c.last_K_measured == pytest.approx(0.0018, rel=1e-6)
    with pytest.raises(config.ParameterError, match="estimator.min_samples"):
        config.build(SteeringParams, {"control_rate_hz": rate, "estimator.window_s": window,
                                      "estimator.min_samples": n + 1})
    with pytest.raises(ValueError, match="never come"):
        SteeringController(params(n + 1))
