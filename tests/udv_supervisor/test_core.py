"""Supervisor step: flags from frames, arbitration of slider commands."""

import math

from udv_model.signals import (HOLD, DriveStatus, ImuReading, SensorFrame, SliderCommand, SliderReading,
                               SteeringReading, WheelReading)
from udv_supervisor.core import SupervisorCore
from udv_supervisor.modes import Mode


def frame(t, speed=0.0, delta=0.0, enabled=False, r=0.25):
    w = speed / r
    return SensorFrame(t, ImuReading(t, 0.0, 0.0, 0.0), WheelReading(t, (0.0,) * 4, (w,) * 4),
                       SteeringReading(t, delta), SliderReading(t, (0.0, 0.0), (0.0, 0.0)),
                       DriveStatus(t, enabled))


def drive_to_q1(core):
    t, d = 0.0, None
    for _ in range(100):
        t += 0.01
        d = core.decide(frame(t, 10.0, 0.02, True))
        if core.mode == Mode.Q1:
            return t, d
    raise AssertionError("never reached Q1")


def test_only_the_active_controller_drives_and_transitions_hold():
    core = SupervisorCore()
    t, d = drive_to_q1(core)
    assert d.transition is not None and d.active == "steering" and d.expected is None
    assert core.arbitrate(d, {"steering": SliderCommand((5.0, 0.0))}) == HOLD  # step of the transition
    assert core.conflicts == 1
    d = core.decide(frame(t + 0.01, 10.0, 0.02, True))
    assert d.expected == "steering"
    assert core.arbitrate(d, {"steering": SliderCommand((5.0, 0.0))}) == SliderCommand((5.0, 0.0))
    assert core.arbitrate(d, {}) == HOLD


def test_out_of_limit_or_non_finite_commands_never_pass():
    core = SupervisorCore()
    t, _ = drive_to_q1(core)
    d = core.decide(frame(t + 0.01, 10.0, 0.02, True))
    for bad in ((math.nan, 0.0), (0.0, math.inf), (30.0, 0.0)):
        assert core.arbitrate(d, {"steering": SliderCommand(bad)}) == HOLD
    assert core.rejected == 3


def test_straight_driving_holds():
    core = SupervisorCore()
    t = 0.0
    for _ in range(50):
        t += 0.01
        d = core.decide(frame(t, 10.0, 0.0, True))
    assert core.mode == Mode.Q3 and d.expected is None
    assert core.arbitrate(d, {"steering": SliderCommand((5.0, 0.0))}) == HOLD
