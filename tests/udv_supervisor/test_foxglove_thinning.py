"""The live view's thinning (``udv_foxglove``'s ``max_rate_hz``): evenly spaced on log time."""

from __future__ import annotations

import pytest

from udv_supervisor.foxglove_node import FoxgloveParams, Thinning

MS = 1_000_000


def test_off_by_default_every_message_passes():
    assert FoxgloveParams().max_rate_hz == 0.0
    th = Thinning(0.0)
    assert all(th.admit("/udv/imu", k * MS) for k in range(1000)) and th.skipped == 0


@pytest.mark.parametrize("rate, step_ms, expect_every", [(100.0, 1, 10), (50.0, 5, 4), (250.0, 1, 4), (10.0, 100, 1)])
def test_one_message_per_period_of_log_time_per_topic(rate, step_ms, expect_every):
    """A 1 kHz topic at 100 Hz keeps every tenth message; a topic slower than the rate keeps all;
    each topic is thinned on its own."""
    th = Thinning(rate)
    kept = [k for k in range(400) if th.admit("/udv/imu", k * step_ms * MS)]
    assert kept == list(range(0, 400, expect_every))
    other = [k for k in range(400) if th.admit("/udv/wheels/joint_states", k * step_ms * MS)]
    assert other == kept  # not held back by the other topic's admissions
    assert th.skipped == 2 * (400 - len(kept))


def test_uneven_stamps_keep_at_least_the_period_apart_and_time_going_back_starts_afresh():
    th = Thinning(100.0)  # 10 ms
    stamps = [0, 3, 9, 10, 12, 25, 31, 34, 35, 47, 200]
    kept = [s for s in stamps if th.admit("t", s * MS)]
    assert kept == [0, 10, 25, 35, 47, 200]
    assert all(b - a >= 10 for a, b in zip(kept, kept[1:]))
    # A new run (sim time from 0 again) is not held back until it passes the old run's time.
    assert th.admit("t", 1 * MS) and not th.admit("t", 5 * MS) and th.admit("t", 11 * MS)
