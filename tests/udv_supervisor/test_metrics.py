"""Table 5 figures against a second-order step response with known answers."""

import math

import numpy as np
import pytest

from udv_supervisor.metrics import step_metrics


def test_second_order_step_figures():
    zeta, wn = 0.5, 4.0
    t = np.arange(0.0, 10.0, 1e-4)
    wd = wn * math.sqrt(1 - zeta**2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    m = step_metrics(t, 2.0 + y, 3.0, 0.0)
    assert m.overshoot_pct == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-3)
    assert m.steady_state_error_pct == pytest.approx(0.0, abs=1e-6)
    from scipy.optimize import brentq

    def resp(tt):
        return 1 - math.exp(-zeta * wn * tt) * (math.cos(wd * tt) + zeta / math.sqrt(1 - zeta**2) * math.sin(wd * tt))

    t10 = brentq(lambda tt: resp(tt) - 0.1, 0.0, 0.5)
    t90 = brentq(lambda tt: resp(tt) - 0.9, 0.1, 1.0)
    assert m.rise_time_s == pytest.approx(t90 - t10, abs=2e-4)
    assert m.settling_time_s == pytest.approx(4.0 / (zeta * wn), rel=0.25)


def test_downward_step_and_unsettled_response():
    t = np.linspace(0, 1, 101)
    m = step_metrics(t, 1.0 - t, 0.0, 0.0)  # a ramp that only arrives at the end
    assert math.isnan(m.settling_time_s) or m.settling_time_s > 0.9
    with pytest.raises(ValueError):
        step_metrics(t, np.zeros_like(t), 0.0, 0.0)
