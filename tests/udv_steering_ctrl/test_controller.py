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
