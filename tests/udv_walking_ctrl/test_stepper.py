"""The walking node's step without ROS: gait reference, holds, reset at gait start."""

import math

import numpy as np
import pytest

from udv_sim_bridge.humanoid_plant import HumanoidPlant
from udv_supervisor.walk_loop import run_walking
from udv_walking_ctrl.controller import WalkingParams
from udv_walking_ctrl.stepper import STATE_LABELS, GaitReference, WalkingStepper

RATE = 200.0
DT = 1.0 / RATE


@pytest.fixture(scope="module")
def ref():
    return GaitReference(4.0, DT)


def test_reference_is_the_plants_plan(ref):
    """Same desired ZMP and load-cell positions as the humanoid plant at the same plan sample."""
    plant = HumanoidPlant(2.0, DT, seed=3)
    for _ in range(150):
        f = plant.observe()
        zd, cells = ref.at(plant.k * DT)
        assert zd == f.zmp_desired
        np.testing.assert_array_equal(cells, f.cell_positions)
        plant.step((0.0, 0.0))


def test_reference_rejects_times_outside_the_plan(ref):
    for bad in (-0.1, 4.1, math.nan, math.inf):
        with pytest.raises(ValueError, match="plan time"):
            ref.at(bad)


def test_stepper_reproduces_the_library_loop(ref):
    """Stepped like the walking node (plan time from the gait clock), it gives run_walking's voltages."""
    lib = run_walking("vufc-adrc-kmeans", duration=1.0, seed=2, dt=DT)
    st = WalkingStepper(WalkingParams(control_rate_hz=RATE), ref)
    plant = HumanoidPlant(1.0, DT, seed=2)
    us = []
    for _ in range(len(lib.t)):
        f = plant.observe()
        r = st.step(True, plant.k * DT, f.load_cells, f.slider_position)
        assert r.ok and r.error is None
        us.append(r.u)
        plant.step(r.u)
    np.testing.assert_array_equal(np.array(us), lib.u)


def test_idle_holds_and_a_new_gait_restarts_the_controller(ref):
    p = WalkingParams(control_rate_hz=RATE)
    st = WalkingStepper(p, ref)
    plant = HumanoidPlant(1.0, DT, seed=1)
    f = plant.observe()
    r = st.step(False, 0.0, f.load_cells, f.slider_position)
    assert r.u == (0.0, 0.0) and r.ok and not r.walking and r.zmp is None
    first = st.step(True, plant.k * DT, f.load_cells, f.slider_position)
    for _ in range(20):  # the controller builds up state
        st.step(True, plant.k * DT, f.load_cells, f.slider_position)
    st.step(False, 0.0, f.load_cells, f.slider_position)
    again = st.step(True, plant.k * DT, f.load_cells, f.slider_position)
    assert again.u == first.u  # reset at the gait's (re)start


@pytest.mark.parametrize("forces, slider, plan_time, why", [
    ([0.0] * 8, (0.0, 0.0), 0.1, "no ground contact"),  # all cells unloaded in flight
    ([100.0] * 7, (0.0, 0.0), 0.1, "8 forces"),
    ([math.nan] + [100.0] * 7, (0.0, 0.0), 0.1, "non-finite"),
    ([100.0] * 8, (math.nan, 0.0), 0.1, "finite"),
    ([100.0] * 8, (0.0,), 0.1, "pair"),
    ([100.0] * 8, (0.0, 0.0), 99.0, "outside the gait plan"),
])
def test_bad_input_holds_with_a_reason(ref, forces, slider, plan_time, why):
    st = WalkingStepper(WalkingParams(control_rate_hz=RATE), ref)
    r = st.step(True, plan_time, forces, slider)
    assert r.u == (0.0, 0.0) and not r.ok and r.walking
    assert why in r.error
    v = r.state_vector()
    assert len(v) == len(STATE_LABELS) and v[STATE_LABELS.index("ok")] == 0.0


def test_outputs_stay_within_the_limit_on_absurd_but_finite_input(ref):
    p = WalkingParams(control_rate_hz=RATE)
    st = WalkingStepper(p, ref)
    rng = np.random.default_rng(0)
    for _ in range(500):
        forces = rng.uniform(0, 3000, 8)
        r = st.step(True, rng.uniform(0, 3.9), forces, rng.uniform(-0.4, 0.4, 2))
        assert all(math.isfinite(u) and abs(u) <= p.voltage_limit for u in r.u)
