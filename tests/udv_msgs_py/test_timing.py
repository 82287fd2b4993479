"""LoopStats, LatencyStats and RealTimeFactor: window statistics, overruns, bad arguments."""

import math

import numpy as np
import pytest

from udv_msgs_py.timing import LatencyStats, LoopStats, RealTimeFactor, percentile


def test_loop_stats_periods_and_overruns():
    s = LoopStats(0.001, window=100, overrun_factor=1.5)
    t = 0.0
    periods = [0.001] * 97 + [0.0016, 0.0031, 0.0014]  # two beyond 1.5 ms
    s.tick(t)
    for p in periods:
        t += p
        s.tick(t)
    m = s.summary()
    assert m.n == 100 and m.total == 100
    assert m.mean == pytest.approx(np.mean(periods))
    assert m.max == pytest.approx(0.0031)
    assert m.p99 == pytest.approx(np.percentile(periods, 99))
    assert s.overruns == 2
    v = s.as_values()
    assert v["loop_period.overruns"] == "2" and v["loop_period.max_ms"] == "3.100"
    assert v["loop_period.overrun_pct"] == "2.000" and v["loop_period.nominal_ms"] == "1.000"


@pytest.mark.parametrize("n", [1, 2, 3, 10, 101, 1999, 2000])
def test_percentile_is_numpys_linear_percentile(n):
    v = np.random.default_rng(n).exponential(1e-3, n)
    v[n // 2] = v[0]  # ties too
    for q in (0.0, 1.0, 37.5, 50.0, 99.0, 99.9, 100.0):
        assert percentile(v, q) == pytest.approx(np.percentile(v, q), rel=1e-12, abs=1e-18)
    before = v.copy()
    percentile(v, 99.0)
    assert np.array_equal(v, before)  # the window itself is not reordered


def test_percentile_of_no_samples_is_an_error():
    with pytest.raises(ValueError, match="no samples"):
        percentile(np.empty(0), 99.0)


def test_loop_stats_window_keeps_only_recent_periods_but_counts_all_overruns():
    s = LoopStats(0.01, window=10)
    t = 0.0
    s.tick(t)
    t += 0.05  # an overrun that leaves the window later
    s.tick(t)
    for _ in range(20):
        t += 0.01
        s.tick(t)
    m = s.summary()
    assert m.n == 10 and m.total == 21
    assert m.max == pytest.approx(0.01)
    assert s.overruns == 1


def test_loop_stats_restart_skips_the_pause():
    s = LoopStats(0.001)
    s.tick(0.0)
    s.tick(0.001)
    s.restart()
    s.tick(10.0)  # after a deliberate pause: no 10 s period
    s.tick(10.001)
    assert s.summary().max == pytest.approx(0.001) and s.overruns == 0


def test_empty_stats_are_nan_not_an_error():
    m = LoopStats(0.001).summary()
    assert m.n == 0 and math.isnan(m.mean)
    v = LatencyStats().as_values()
    assert v["latency.mean_ms"] == "nan" and v["latency.samples"] == "0"
    assert LoopStats(0.001).as_values()["loop_period.overrun_pct"] == "nan"


def test_latency_stats_ignores_non_finite_and_keeps_negative():
    s = LatencyStats(window=4)
    for x in (0.002, float("nan"), -0.001, float("inf"), 0.004, 0.003, 0.001):
        s.add(x)
    m = s.summary()
    assert m.total == 5 and m.n == 4  # the window holds -0.001 .. 0.001 minus the oldest
    assert m.min == pytest.approx(-0.001) and m.max == pytest.approx(0.004)
    assert s.as_values("lat")["lat.max_ms"] == "4.000"


@pytest.mark.parametrize("period", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_period_is_a_clear_error(period):
    with pytest.raises(ValueError, match="loop period"):
        LoopStats(period)


def test_bad_window_and_factor_are_clear_errors():
    with pytest.raises(ValueError, match="window"):
        LatencyStats(window=0)
    with pytest.raises(ValueError, match="overrun_factor"):
        LoopStats(0.001, overrun_factor=1.0)


def test_real_time_factor_is_sim_time_over_wall_time_between_updates():
    f = RealTimeFactor()
    assert f.update(0.0, 100.0) is None  # nothing to compare with yet
    assert f.update(0.42, 101.0) == pytest.approx(0.42)  # a loop that held 42 % of its rate
    assert f.update(1.42, 102.0) == pytest.approx(1.0)  # since the last update only
    assert f.update(1.42, 102.0) is None  # no wall time passed
