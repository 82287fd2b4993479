"""Scenario segments: the mode each phase is to end in, checked on mode timelines."""

import pytest

from udv_model.params import DEFAULT_VEHICLE
from udv_sim_bridge.scenarios import SCENARIOS, Segment, by_name, circular_test, segment_faults

SEGS = (Segment("park", 0.0, 1.0, 4), Segment("straight", 1.0, 6.0, 3), Segment("turn", 6.0, 12.0, 1))


def test_a_timeline_that_keeps_every_segment():
    # Entered late (debounce, the speed ramp) and held: kept. A transition at a segment's start
    # time belongs to it as its mode at t0.
    assert segment_faults(SEGS, 4, [(1.7, 3), (6.2, 1)]) == []
    assert segment_faults(SEGS, 4, [(1.0, 3), (6.0, 1)]) == []


@pytest.mark.parametrize("transitions, broken", [
    ([(1.7, 3)], ["turn"]),  # never entered
    ([(1.7, 3), (6.2, 1), (9.0, 3)], ["turn"]),  # left again before the end
    ([(1.7, 3), (2.0, 4), (2.5, 3), (6.2, 1)], ["straight"]),  # chattering: entered twice
    ([(0.5, 3), (6.2, 1)], ["park"]),  # left the first segment too early
    ([(1.7, 1), (6.2, 1)], ["straight"]),  # the wrong mode
])
def test_a_timeline_that_breaks_a_segment_is_named(transitions, broken):
    faults = segment_faults(SEGS, 4, transitions)
    assert [f.split(" (")[0] for f in faults] == broken
    assert all("expected to end in Q" in f for f in faults)


def test_every_scenario_has_ordered_segments_inside_its_duration():
    for name in SCENARIOS:
        sc = by_name(name, DEFAULT_VEHICLE.L)
        assert sc.segments, name
        for a, b in zip(sc.segments, sc.segments[1:]):
            assert a.t1 <= b.t0, (name, a, b)
        assert all(0.0 <= s.t0 < s.t1 <= sc.duration + 1e-9 and s.expected_mode in (1, 2, 3, 4)
                   for s in sc.segments), name


def test_a_shorter_circular_test_has_the_segments_of_its_own_runs():
    full, short = (circular_test(DEFAULT_VEHICLE.L, t_step=2.0, runs_per_direction=n) for n in (3, 1))
    assert len(full.meta["runs"]) == len(full.segments) == 12
    assert len(short.meta["runs"]) == len(short.segments) == 4
    assert short.segments[-1].t1 == pytest.approx(short.duration)
    assert [s.expected_mode for s in short.segments] == [3, 3, 1, 1]
    # The same runs in the same order as the first run of each case of the full test.
    assert [(c, p.direction) for c, p in short.meta["runs"]] == [(False, 1), (False, -1), (True, 1), (True, -1)]
    with pytest.raises(ValueError, match="runs_per_direction"):
        circular_test(DEFAULT_VEHICLE.L, runs_per_direction=0)
