"""The sim bridge's backend: vehicle, standing, gait initiation, walking, stopped."""

import numpy as np

from udv_model import load_cells
from udv_model.signals import DriveCommand, SliderCommand
from udv_sim_bridge.deformable import DeformablePlant
from udv_sim_bridge.plant import PlantParams, SimulatedPlant
from udv_sim_bridge.scenarios import WalkSchedule, by_name
from udv_supervisor.flags import FlagThresholds
from udv_supervisor.walk_loop import run_walking
from udv_walking_ctrl.controller import WalkingController, WalkingParams

RATE = 200.0
SCHED = WalkSchedule(t_humanoid=0.1, t_init=0.3, init_duration=0.5, walk_duration=1.0)


def _run(sched, seed, steps, controller=None):
    dp = DeformablePlant(PlantParams(control_rate_hz=RATE, seed=seed), sched)
    out = []
    for _ in range(steps):
        f, h = dp.observe()
        u = (0.0, 0.0)
        if h.walking and controller is not None:
            z = load_cells.centre_of_pressure(h.load_cells, h.walk_frame.cell_positions)
            u = controller.step(0.0, h.walk_frame.zmp_desired, z, f.slider.position)[:2]
        out.append((dp.phase(), f, h, u))
        dp.step(SliderCommand(u), DriveCommand(0.0, 0.0, True))
    return dp, out


def test_phases_follow_the_schedule():
    dp, out = _run(SCHED, 0, int(2.2 * RATE))
    phases = [p for p, *_ in out]
    assert phases[0] == "vehicle" and phases[int(0.1 * RATE)] == "standing"
    assert phases[int(0.3 * RATE)] == "initiation" and phases[int(0.8 * RATE)] == "walking"
    assert phases[int(1.8 * RATE)] == "stopped" and phases.count("walking") == int(1.0 * RATE)
    for ph, f, h, u in out:
        if ph == "vehicle":
            assert not h.load_cells.any() and not h.leg_velocity.any()
        if ph == "standing":
            assert h.load_cells.sum() > 1000.0 and not h.leg_velocity.any()
        assert h.walking == (ph == "walking")
    # The gait clock runs at consecutive plan samples from the plant's first one.
    plan = [h.plan_time_ns for ph, f, h, u in out if ph == "walking"]
    step = int(1e9 / RATE)
    assert plan[0] == dp.humanoid.k0 * step and np.all(np.diff(plan) == step)


def test_gait_initiation_raises_the_joint_speed_flag_and_walking_keeps_it():
    th = FlagThresholds()
    _, out = _run(SCHED, 0, int(1.9 * RATE))
    speed = np.array([np.abs(h.leg_velocity).max() for *_, h, _u in out])
    t = np.arange(len(out)) / RATE
    init = (t > 0.31) & (t < 0.79)
    assert speed[init].min() >= th.theta_dot_on  # on for longer than the debounce
    assert (0.5 - 0.02) > th.debounce_s
    walking = (t > 0.81) & (t < 1.79)
    assert np.mean(speed[walking] >= th.theta_dot_off) > 0.99
    assert speed[t > 1.85].max() == 0.0  # the legs stop after the walk


def test_walking_phase_is_the_library_loop():
    """Same humanoid plant, same inputs: the controller's voltages match run_walking exactly."""
    lib = run_walking("vufc-adrc-kmeans", duration=1.0, seed=4, dt=1.0 / RATE)
    ctrl = WalkingController(WalkingParams(control_rate_hz=RATE))
    _, out = _run(SCHED, 4, int(1.8 * RATE), ctrl)
    u = np.array([u for ph, f, h, u in out if ph == "walking"])
    np.testing.assert_array_equal(u, lib.u)
    zmp = np.array([load_cells.centre_of_pressure(h.load_cells, h.walk_frame.cell_positions)
                    for ph, f, h, u in out if ph == "walking"])
    np.testing.assert_array_equal(zmp, lib.zmp)


def test_vehicle_only_scenario_is_the_plain_vehicle_plant():
    sc = by_name("steady-turn", 2.6)
    p = PlantParams(control_rate_hz=RATE, seed=7)
    dp = DeformablePlant(p, sc.walk, initial_speed=sc.initial_speed)
    ref = SimulatedPlant(p)
    ref.reset(7, sc.initial_speed)
    for k in range(200):
        f, h = dp.observe()
        assert f == ref.observe() and h.phase == "vehicle"
        cmd, drive = SliderCommand((1.0, -0.5)), sc.drive(k / RATE)
        dp.step(cmd, drive)
        ref.step(cmd, drive)
    assert dp.truth() == ref.truth()


def test_switch_off_applies_no_voltage_while_walking():
    dp = DeformablePlant(PlantParams(control_rate_hz=RATE, seed=0), SCHED)
    for _ in range(int(1.0 * RATE)):
        dp.observe()
        dp.step(SliderCommand((5.0, 5.0)), DriveCommand(0.0, 0.0, False))
    assert dp.phase() == "walking" and dp.applied == (0.0, 0.0)


def test_walk_scenario():
    sc = by_name("walk", 2.6)
    assert sc.walk is not None and sc.walk.walk_duration == 6.0
    assert sc.duration > sc.walk.t_stop and sc.drive(3.0) == DriveCommand(0.0, 0.0, True)


def test_standing_centres_the_sliders_before_the_gait():
    """The reconfiguration brings a slider left off-centre by a steady turn
    (-0.29 m) back to the rail centre before the gait starts, without
    overshoot and within the voltage limit."""
    sched = WalkSchedule(t_humanoid=0.5, t_init=2.0, init_duration=0.5, walk_duration=0.5)
    dp = DeformablePlant(PlantParams(control_rate_hz=RATE, seed=0), sched)
    dp.vehicle.s[0] = (-0.29, 0.0)  # where the steady turn left it
    xs, us = [], []
    for k in range(int(2.5 * RATE)):
        dp.observe()
        dp.step(SliderCommand((0.0, 0.0)), DriveCommand(0.0, 0.0, True))
        xs.append(dp.vehicle.s[0, 0])
        us.append(dp.applied)
    xs = np.array(xs)
    assert xs[int(0.5 * RATE) - 1] < -0.28         # held (0 V) until the robot reconfigures
    assert abs(xs[-1]) < 2e-3                       # centred when the gait starts
    assert xs.max() < 2e-3                          # no overshoot past the centre
    assert np.abs(np.array(us)).max() <= 24.0


def test_sliders_handed_over_off_centre_move_the_first_zmp_by_the_static_shift_only():
    """The gait starts with the battery where the vehicle left it. Eq. 15's finite differences
    must not see the hand-over as a jump from rest: the first walking ZMP differs from the one
    with centred sliders by the static cart-table shift (m_s / M) x only (G(0) of
    humanoid.slider_zmp_transfer), for a slider at rest and for one moving at constant speed.
    Setting the state alone put 0.44 m of phantom ZMP into the first sample at 200 Hz."""
    from udv_model import humanoid
    from udv_sim_bridge.humanoid_plant import HumanoidPlant

    g0 = float(np.real(humanoid.slider_zmp_transfer(0.0)))
    hp = humanoid.DEFAULT_HUMANOID
    ref = HumanoidPlant(1.0, 1.0 / RATE, 3).observe()
    for x, y, vx, vy in ((0.0006, 0.0, 0.0084, 0.0), (-0.05, 0.02, 0.0, 0.0), (0.1, -0.04, -0.2, 0.1)):
        h = HumanoidPlant(1.0, 1.0 / RATE, 3)
        h.take_sliders(np.array([[x, vx], [y, vy]]))
        f = h.observe()
        assert f.slider_position == (x, y) and f.slider_velocity == (vx, vy)
        shift = np.array(f.zmp_true) - np.array(ref.zmp_true)
        # rtol: G(0) takes the battery's share of the weight as m_s / M; in Eq. 15 it is of the
        # weight the links' vertical accelerations make at this sample (within 2 %).
        np.testing.assert_allclose(shift, g0 * np.array([hp.slider_x_sign * x, hp.slider_y_sign * y]),
                                   rtol=0.02, atol=1e-9)


def test_walk_after_a_steady_turn_starts_like_the_library_loop():
    """The deformable plant's first walking sample, with the slider a little off-centre after
    standing (as in the mission), is the library loop's first sample up to the static shift."""
    from udv_model import humanoid

    dp = DeformablePlant(PlantParams(control_rate_hz=RATE, seed=4), SCHED)
    dp.vehicle.s[0] = (0.0006, 0.0084)
    lib = run_walking("vufc-adrc-kmeans", duration=1.0, seed=4, dt=1.0 / RATE)
    while dp.phase() != "walking":
        dp.observe()
        dp.step(SliderCommand((0.0, 0.0)), DriveCommand(0.0, 0.0, False))  # switch off: no centring
    f, h = dp.observe()
    x = f.slider.position[0]
    assert 0.0005 < abs(x) < 0.01  # it really is off-centre
    g0 = float(np.real(humanoid.slider_zmp_transfer(0.0)))
    assert abs(h.walk_frame.zmp_true[0] - lib.zmp_true[0, 0]) <= 1.02 * g0 * abs(x) + 1e-9
