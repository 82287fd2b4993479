"""Sensor health logic: steps without a silent topic, ages on step stamps, stamp checks."""

import pytest

from udv_msgs_py.health import SensorTimeouts, StepGrouper, TopicAges, future_reason, silent_topics

MS = 1_000_000


def _grouper(grace=0.25):
    done = []
    g = StepGrouper(("a", "b"), lambda s, parts, missing: done.append((s, sorted(parts), missing)), grace)
    return g, done


def test_complete_step_needs_every_topic():
    g, done = _grouper()
    g.add("a", 1 * MS, 1, now=0.0)
    assert done == []
    g.add("b", 1 * MS, 2, now=0.0)
    assert done == [(1 * MS, ["a", "b"], ())]
    assert g.add("a", 1 * MS, 1, now=0.0) is False  # late / backwards


def test_silent_topic_waits_grace_once_then_not_at_all():
    g, done = _grouper(grace=0.25)
    g.add("a", 1 * MS, 1, now=0.0)
    assert not g.flush_overdue(0.2) and done == []
    assert g.flush_overdue(0.3)
    assert done[-1] == (1 * MS, ["a"], ("b",))
    g.add("a", 2 * MS, 1, now=0.31)  # b known silent: no wait
    assert done[-1] == (2 * MS, ["a"], ("b",))
    g.add("b", 3 * MS, 2, now=0.32)  # b is back: it is waited for again
    assert done[-1][0] == 2 * MS
    g.add("a", 3 * MS, 1, now=0.32)
    assert done[-1] == (3 * MS, ["a", "b"], ())


def test_ages_on_step_stamps_and_recovery():
    ages = TopicAges(("a", "b"), SensorTimeouts(imu=0.1))
    ages.timeouts = type("T", (), {"of": staticmethod(lambda k: 0.005)})()
    assert ages.update(1 * MS, {"a", "b"}) == {}
    for k in range(2, 7):
        assert ages.update(k * MS, {"a"}) == {}  # 5 ms old: not yet beyond 5 ms
    stale = ages.update(7 * MS, {"a"})
    assert list(stale) == ["b"] and abs(stale["b"] - 0.006) < 1e-12
    assert ages.update(8 * MS, {"a"}) and ages.stale_events == {"b": 1}
    assert ages.update(9 * MS, {"a", "b"}) == {}


def test_ages_restart_after_a_planned_stop_for_the_topics_fresh_at_it():
    """A new run after an announced stop: a part late in its first step is not stale by the
    length of the planned silence (it counts from that step, as at start-up); a topic that was
    already stale at the stop stays stale; without the announcement the silence counts."""
    def make():
        ages = TopicAges(("a", "b", "c"), SensorTimeouts(imu=0.1))
        ages.timeouts = type("T", (), {"of": staticmethod(lambda k: 0.005)})()
        for k in range(1, 11):
            ages.update(k * MS, {"a", "b"})  # c dead from the start: stale from 6 ms on
        return ages
    ages = make()
    ages.planned_stop(10 * MS)
    back = 5_000 * MS  # five seconds of planned silence
    assert ages.update(back, {"a"}) == {"c": pytest.approx(4.999)}  # b late: not stale; c still
    assert ages.update(back + 5 * MS, {"a"}).keys() == {"c"}  # b within its timeout of the new run
    assert ages.update(back + 6 * MS, {"a"}).keys() == {"b", "c"}  # ... and beyond it
    unplanned = make()
    assert unplanned.update(back, {"a"}).keys() == {"b", "c"}  # a silence without announcement


def test_future_and_silence():
    assert future_reason(10**9 * 100, 10**9, 1.0) is not None
    assert future_reason(10**9 + 5 * MS, 10**9, 1.0) is None
    assert future_reason(10**12, 0, 1.0) is None  # no clock yet
    t = SensorTimeouts()
    assert silent_topics({"imu": 0.0}, ("imu", "wheels"), t, now=0.05, since=0.0) == {}
    assert set(silent_topics({"imu": 0.0}, ("imu", "wheels"), t, now=0.2, since=0.15)) == {"imu"}


class _ReferenceGrouper(StepGrouper):
    """The grouping rule in its plainest form (StepGrouper until session 14): after every
    part, complete the oldest pending step that holds every key not known to be silent.
    ``flush_overdue`` is StepGrouper's own, which calls these."""

    def add(self, key, stamp_ns, value, now):
        self.silent.discard(key)
        if self.last_done is not None and stamp_ns <= self.last_done:
            return False
        self.pending.setdefault(stamp_ns, {})[key] = value
        self.first_seen.setdefault(stamp_ns, now)
        self._complete_ready()
        if len(self.pending) > self.max_pending:
            oldest = min(self.pending)
            del self.pending[oldest]
            self.first_seen.pop(oldest, None)
        return True

    def _complete_ready(self):
        need = tuple(k for k in self.keys if k not in self.silent)
        for stamp in sorted(self.pending):
            if need and all(k in self.pending[stamp] for k in need):
                self._finish(stamp)
                return

    def _finish(self, stamp_ns):
        parts = self.pending.pop(stamp_ns)
        self.first_seen.pop(stamp_ns, None)
        for s in [s for s in self.pending if s < stamp_ns]:
            del self.pending[s]
            self.first_seen.pop(s, None)
        self.last_done = stamp_ns
        missing = tuple(k for k in self.keys if k not in parts)
        self.silent.update(missing)
        self.on_complete(stamp_ns, parts, missing)


def test_grouper_matches_the_plain_rule_on_random_traffic():
    """StepGrouper checks only the step a part completes (class docstring): on random
    traffic (topics dropping out and coming back, out-of-order and duplicate stamps,
    flushes, a small pending limit) it completes the same steps with the same parts and
    missing keys as the plain rule, and answers every add the same."""
    import random

    keys = ("a", "b", "c", "d")
    for seed in range(200):
        rng = random.Random(seed)
        got, want = [], []
        g = StepGrouper(keys, lambda s, p, m: got.append((s, dict(p), m)), 0.01, max_pending=6)
        ref = _ReferenceGrouper(keys, lambda s, p, m: want.append((s, dict(p), m)), 0.01, max_pending=6)
        now, step = 0.0, 1
        alive = set(keys)
        for _ in range(300):
            now += rng.choice((0.0, 0.001, 0.004, 0.02))
            r = rng.random()
            if r < 0.05:
                alive.symmetric_difference_update({rng.choice(keys)})
            if r < 0.15:
                assert g.flush_overdue(now) == ref.flush_overdue(now)
                continue
            step += rng.choice((0, 0, 1, 1, 1, 2, -1))
            k = rng.choice(sorted(alive) or keys)
            v = rng.random()
            assert g.add(k, step * MS, v, now) == ref.add(k, step * MS, v, now)
        assert got == want, seed
        assert len(got) > 20
