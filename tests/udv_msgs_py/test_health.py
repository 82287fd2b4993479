"""Sensor health logic: steps without a silent topic, ages on step stamps, stamp checks."""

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


def test_future_and_silence():
    assert future_reason(10**9 * 100, 10**9, 1.0) is not None
    assert future_reason(10**9 + 5 * MS, 10**9, 1.0) is None
    assert future_reason(10**12, 0, 1.0) is None  # no clock yet
    t = SensorTimeouts()
    assert silent_topics({"imu": 0.0}, ("imu", "wheels"), t, now=0.05, since=0.0) == {}
    assert set(silent_topics({"imu": 0.0}, ("imu", "wheels"), t, now=0.2, since=0.15)) == {"imu"}
