"""The walking plant's true ZMP: the per-sample Eq. 15 tables against Eq. 15 itself.

:class:`HumanoidPlant` splits Eq. 15 into sums over the planned motion, computed once, and the
battery's share, added per step (``_eq15_tables``). These tests hold that split to Eq. 15 over
the finite-difference history's link positions (``_true_zmp_general``) at every step, with all
disturbances on, both slider models, and past the plan's end (where the history repeats a
sample and the general form is used); and, without disturbances, to the model's own Eq. 15
(:func:`udv_model.humanoid.zmp`) over :func:`udv_model.humanoid.link_com_positions`.
"""

from dataclasses import replace

import numpy as np
import pytest

from udv_model import humanoid
from udv_sim_bridge.humanoid_plant import HumanoidPlant, WalkDisturbances

DT = 1e-3
QUIET = WalkDisturbances(push_rate_hz=0.0, ground_step_m=0.0, joint_error_rad=0.0, load_cell_noise_n=0.0,
                         com_offset_m=0.0, drift_force_n=0.0)


def _voltages(n: int, seed: int) -> np.ndarray:
    """Slowly varying voltages that move both sliders a few cm either way."""
    t = np.arange(n) * DT
    rng = np.random.default_rng(seed)
    f, ph = rng.uniform(1.0, 4.0, 2), rng.uniform(0, 2 * np.pi, 2)
    return 12.0 * np.sin(2 * np.pi * f * t[:, None] + ph)


@pytest.mark.parametrize("model", ["dynamic", "displacement"])
def test_tables_are_eq15_over_the_history_at_every_step(model, monkeypatch):
    d = replace(WalkDisturbances(push_rate_hz=5.0), slider_zmp=model)  # a few pushes in the run
    p = HumanoidPlant(1.3, DT, 3, d)  # past the first touch-downs (0.5 and 1.1 s: ground impacts)
    general = []
    real = p._true_zmp_general
    monkeypatch.setattr(p, "_true_zmp_general", lambda k: general.append(k) or real(k))
    steps = p.n - p.k + 20  # 20 steps past the plan's last sample
    u = _voltages(steps, 1)
    worst, moved = 0.0, 0.0
    for i in range(steps):
        f = p.observe()
        k = min(p.k, p.n - 1)
        zmp, den = real(k)  # the same history, Eq. 15 over its link positions
        worst = max(worst, abs(f.zmp_true[0] - zmp[0]), abs(f.zmp_true[1] - zmp[1]))
        assert float(np.sum(f.load_cells)) == pytest.approx(den, abs=6 * 8 * d.load_cell_noise_n)
        moved = max(moved, abs(f.slider_position[0]), abs(f.slider_position[1]))
        p.step(tuple(u[i]))
    assert worst < 1e-10  # rounding: the second differences divide by dt^2 = 1e-6
    assert moved > 0.01  # the battery's share was exercised
    assert np.abs(p.push).max() > 1.0 and np.abs(p.impact).max() > 0.1
    # the tables served every step until the plan's end; the general form only after it
    assert general and min(general) == p.n - 1 and len(general) == 20


def test_without_disturbances_the_true_zmp_is_the_model_eq15():
    p = HumanoidPlant(0.3, DT, 0, QUIET)
    hp, m = p.hp, humanoid.link_masses(p.hp)
    j = np.maximum(np.arange(p.n) - p.delay, 0)  # the servos follow the plan servo_delay_s late
    hist = []
    u = _voltages(250, 2)
    for i in range(250):
        k = p.k
        s = (float(p.s[0, 0]), float(p.s[1, 0]))
        f = p.observe()
        hist.append(humanoid.link_com_positions(p.plan.hip[k], p.plan.joints_right[j[k]],
                                                p.plan.joints_left[j[k]], hp, np.array(s)))
        if i >= 2:
            acc = (hist[-1] - 2 * hist[-2] + hist[-3]) / DT**2
            assert f.zmp_true == pytest.approx(tuple(humanoid.zmp(hist[-1], acc, m)), abs=1e-9)
        p.step(tuple(u[i]))
    assert abs(p.s[0, 0]) > 0.003  # the battery moved: its share of the ZMP is 0.3 mm or more
