"""No integrator or observer windup at saturation and at the rail's soft limit (issue 5).

Each controller is held against a limit far longer than any manoeuvre (10 s
of a large error: voltage saturated, or the slider pinned at the soft limit
where the command is zeroed); when the error reverses, the output follows
within a few periods instead of unwinding a stored integral or observer state.
"""

import math

import pytest

from udv_model.params import DEFAULT_SLIDER
from udv_steering_ctrl.fuzzy_pid import FuzzyPid, FuzzyPidGains
from udv_walking_ctrl.controller import WalkingController, WalkingParams

DT = 1e-3


def _reversal_steps(step, n_hold: int, sign_after: float, limit: int = 200) -> int:
    for _ in range(n_hold):
        step(+1.0)
    for k in range(limit):
        u = step(-1.0)
        if u * sign_after > 0:
            return k + 1
    return limit + 1


def test_fuzzy_pid_saturated_for_10_s_reverses_at_once():
    for fuzzy in (True, False):
        g = FuzzyPidGains(fuzzy=fuzzy)
        pid = FuzzyPid(g, DT)
        first = pid.step(0.5).u
        pid.reset()
        n = _reversal_steps(lambda s: pid.step(0.5 * s).u, 10_000, -math.copysign(1.0, first))
        assert n <= 5, f"fuzzy={fuzzy}: {n} periods to reverse after saturation"
        assert abs(pid.integral) <= g.i_max


@pytest.mark.parametrize("controller", ["vufc-adrc-kmeans", "vufc-adrc", "pid"])
def test_walking_controller_pinned_at_the_soft_limit_no_windup(controller):
    """Slider held at +soft limit while the ZMP error asks for more: zero command, observer on the measurement."""
    c = WalkingController(WalkingParams(controller=controller))
    soft = DEFAULT_SLIDER.x.soft_limit
    pos = (soft, soft)
    # Find the ZMP error direction that pushes both sliders outward (+).
    push = None
    for s in (1.0, -1.0):
        c.reset()
        ux = uy = 0.0
        for k in range(50):
            ux, uy, _ = c.step(k * DT, (0.0, 0.0), (0.05 * s, 0.05 * s), (0.0, 0.0))
        if ux > 0:
            push = s
    assert push is not None, controller
    c.reset()
    for k in range(10_000):  # 10 s against the limit
        ux, uy, tel = c.step(k * DT, (0.0, 0.0), (0.05 * push, 0.05 * push), pos)
        assert ux <= 0.0  # never pushes further out at the soft limit
    if controller != "pid":
        assert abs(tel["z1_x"] - soft) < 1e-3, tel["z1_x"]  # the observer stays on the measured position
    else:
        assert abs(tel["pid_i_x"]) <= c.p.pid.i_max
    # The error reverses: the command goes inward within a few periods.
    for j in range(1, 301):
        ux, uy, tel = c.step((10_000 + j) * DT, (0.0, 0.0), (-0.05 * push, -0.05 * push), pos)
        if ux < 0:
            break
    assert ux < 0 and j <= 100, f"{controller}: {j} periods to command inward"
