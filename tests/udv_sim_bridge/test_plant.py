"""The simulated plant behind the sim bridge: determinism, limits, physics."""

import math

import numpy as np
import pytest

from udv_model.params import DEFAULT_SLIDER, DEFAULT_VEHICLE
from udv_model.signals import DriveCommand, SliderCommand
from udv_model.vehicle import yaw_rate_gain, stability_factor
from udv_sim_bridge.plant import PlantBackend, PlantParams, SimulatedPlant
from udv_sim_bridge.scenarios import circular_plan, mission, steady_state_angle, steady_turn


def _run(plant, n, cmd, drive):
    frames = []
    for _ in range(n):
        frames.append(plant.observe())
        plant.step(cmd, drive)
    return frames


def test_same_seed_same_sensors_other_seed_other_noise():
    a, b, c = (SimulatedPlant(PlantParams(seed=s)) for s in (7, 7, 8))
    drive = DriveCommand(5.0, 0.02, True)
    fa, fb, fc = (_run(p, 200, SliderCommand((2.0, 0.0)), drive) for p in (a, b, c))
    assert fa == fb
    assert fa[-1].imu.yaw_rate != fc[-1].imu.yaw_rate


def test_the_two_slider_encoders_have_independent_noise():
    """X and Y are two encoders: their errors are independent (they were once one sample)."""
    plant = SimulatedPlant(PlantParams(seed=3))
    frames = _run(plant, 2000, SliderCommand((0.0, 0.0)), DriveCommand(0.0, 0.0, False))
    pos = np.array([f.slider.position for f in frames])  # the sliders rest at 0: pure noise
    vel = np.array([f.slider.velocity for f in frames])
    sigma = plant.p.noise
    for err, s in ((pos, sigma.slider_position), (vel, sigma.slider_velocity)):
        assert np.std(err, axis=0) == pytest.approx([s, s], rel=0.1)
        assert abs(np.corrcoef(err.T)[0, 1]) < 0.1


def test_is_a_backend():
    assert isinstance(SimulatedPlant(), PlantBackend)


def test_steady_turn_yaw_rate_matches_eq7():
    p = SimulatedPlant(PlantParams(control_rate_hz=200.0, noise=PlantParams().noise.__class__(*([0.0] * 6))))
    u = 10.0
    delta = steady_state_angle(u, 1.0, stability_factor(0.0), DEFAULT_VEHICLE.L)
    p.reset(0, u)
    _run(p, 1600, SliderCommand(), DriveCommand(u, delta, False))
    f = p.observe()
    expect = yaw_rate_gain(u, stability_factor(0.0), DEFAULT_VEHICLE.L) * delta
    assert f.imu.yaw_rate == pytest.approx(expect, rel=0.01)
    assert f.wheels.speed(DEFAULT_VEHICLE.wheel_radius) == pytest.approx(u, rel=1e-3)


def test_lower_computer_limits():
    p = SimulatedPlant()
    drive = DriveCommand(0.0, 0.0, True)
    p.step(SliderCommand((math.nan, 100.0)), drive)
    assert p.applied == (0.0, DEFAULT_SLIDER.y.u_max)
    assert p.interventions["non_finite_voltage"] == 1 and p.interventions["voltage_clamped"] == 1
    # Disabled drive: nothing moves whatever is commanded.
    p.reset()
    _run(p, 500, SliderCommand((24.0, 24.0)), DriveCommand(0.0, 0.0, False))
    assert p.truth().slider_position == (0.0, 0.0)


def test_slider_never_passes_the_soft_limit_under_full_voltage():
    p = SimulatedPlant()
    xs = [f.slider.position[0] for f in _run(p, 3000, SliderCommand((-24.0, 24.0)), DriveCommand(0.0, 0.0, True))]
    ax = DEFAULT_SLIDER.x
    assert min(xs) > -ax.hard_stop
    assert p.truth().slider_position[0] <= -ax.soft_limit + 0.02  # reached the limit, stopped near it
    assert p.interventions["soft_limit"] > 0


def test_scenarios_are_consistent():
    L = DEFAULT_VEHICLE.L
    st = steady_turn(L)
    assert st.drive(0.0).front_wheel_angle == 0.0 and not st.drive(st.control_on - 0.01).slider_enable
    assert st.drive(st.control_on).slider_enable
    ay = st.meta["speed"] * yaw_rate_gain(st.meta["speed"], 0.00097, L) * st.meta["front_wheel_angle"]
    assert ay == pytest.approx(0.3 * 9.81, rel=1e-9)  # the section 5.1 turn at 0.3 g
    m = mission(L)
    assert m.drive(0.5).speed == 0.0 and m.drive(m.duration - 0.1).speed == 0.0
    plan = circular_plan(L, 0.00097, +1)
    ays = [u * u * plan.delta / (L * (1 + 0.00097 * u * u)) for u in plan.speeds]
    assert np.all(np.diff(ays) <= 0.5 + 1e-9) and ays[-1] == pytest.approx(5.0)
