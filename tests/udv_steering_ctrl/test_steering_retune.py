"""Retuning the Q1 controller while it runs (``ros2 param set`` of a ``gains.*`` parameter).

The criterion: after a retune the controller goes on as one built with the new gains that had
seen the same errors from the start (closed form: the state is in quantised units, so only
``k_e`` rescales it). A naive swap of the gains would give a derivative kick on a new ``k_e``.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from udv_model.config import ParameterError, build, tunable_names, values_of
from udv_steering_ctrl.controller import GainParams, SteeringController, SteeringParams
from udv_steering_ctrl.fuzzy_pid import FuzzyPid, FuzzyPidGains

DT = 1e-3
# Small errors around K_d, as a steady turn has them: inside the integral band, far from saturation.
ERRORS = [2e-5 * math.sin(0.013 * k) + 4e-6 for k in range(600)]


def _run(pid: FuzzyPid, errors) -> list[float]:
    return [pid.step(e).u for e in errors]


@pytest.mark.parametrize("fuzzy", [True, False], ids=["fuzzy-pid", "pid"])
@pytest.mark.parametrize("change", [{"kp0": 0.9}, {"ki0": 0.4}, {"kd0": 0.05}, {"k_u": 35.0}, {"k_e": 90.0},
                                    {"k_e": 25.0, "k_u": 70.0, "derivative_tau": 0.07}])
def test_a_retuned_pid_goes_on_as_one_built_with_the_new_gains(fuzzy, change):
    g1 = FuzzyPidGains(k_e=40.0, k_ec=3.4, k_u=50.0, i_max=1.0, integral_band=1.0, derivative_tau=0.07,
                       fuzzy=fuzzy)
    g2 = dataclasses.replace(g1, **change)
    a = FuzzyPid(g1, DT)
    before = _run(a, ERRORS[:300])
    a.retune(g2)
    after = _run(a, ERRORS[300:])
    b = _run(FuzzyPid(g2, DT), ERRORS)
    assert max(map(abs, b)) < 0.5 * g1.u_max  # no saturation: the integral runs alike in both
    assert max(abs(x - y) for x, y in zip(after, b[300:])) < 1e-9 * max(map(abs, b))
    assert before != b[:300]  # the change did change the output


def test_a_new_k_e_gives_no_derivative_kick():
    """The rescaled state is what makes a new k_e bumpless: swapping the gains alone would
    read the jump of k_e * e as a rate."""
    g1 = FuzzyPidGains(k_e=40.0, fuzzy=False, integral_band=1.0)
    g2 = dataclasses.replace(g1, k_e=80.0)
    a, naive, b = FuzzyPid(g1, DT), FuzzyPid(g1, DT), FuzzyPid(g2, DT)
    for pid in (a, naive, b):
        _run(pid, ERRORS[:300])
    a.retune(g2)
    naive.g = g2
    e = ERRORS[300]
    ub = b.step(e).u
    assert abs(a.step(e).u - ub) < 1e-9
    assert abs(naive.step(e).u - ub) > 1.0  # volts


def test_the_control_law_does_not_change_by_retune():
    pid = FuzzyPid(FuzzyPidGains(fuzzy=True), DT)
    with pytest.raises(ValueError, match="control law"):
        pid.retune(FuzzyPidGains(fuzzy=False))


def test_only_the_gains_are_tunable_and_the_controller_refuses_the_rest():
    assert set(tunable_names(SteeringParams)) == {f"gains.{f.name}" for f in dataclasses.fields(GainParams)}
    c = SteeringController(SteeringParams())
    for name, v in (("controller", "pid"), ("k_desired", 0.003), ("voltage_limit", 12.0)):
        with pytest.raises(ValueError, match="only the gains"):
            c.check_retune(build(SteeringParams, {**values_of(c.p), name: v}))
    new = build(SteeringParams, {**values_of(c.p), "gains.k_u": 45.0})
    c.check_retune(new)
    assert c.pid.g.k_u == 50.0  # checking changes nothing
    c.retune(new)
    assert c.p is new and c.pid.g.k_u == 45.0 and c.pid.g.u_max == new.voltage_limit


def test_values_of_is_builds_inverse():
    p = SteeringParams(gains=GainParams(k_u=12.5), controller="pid")
    assert build(SteeringParams, values_of(p)) == p
    with pytest.raises(ParameterError, match="gains.k_u"):
        build(SteeringParams, {**values_of(p), "gains.k_u": -1.0})
