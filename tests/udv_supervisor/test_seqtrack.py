"""Loss accounting from publication sequence numbers."""

from udv_supervisor.seqtrack import SequenceTracker


def test_one_publisher_without_and_with_gaps():
    s = SequenceTracker()
    for k in range(1, 101):
        assert s.add("/a", k) == 0
    a = s.account("/a")
    assert (a.received, a.lost, a.sent) == (100, 0, 100)
    assert s.add("/a", 105) == 4  # 101..104 never arrived
    assert s.add("/a", 106) == 0
    a = s.account("/a")
    assert (a.received, a.lost, a.sent) == (102, 4, 106)
    assert s.lost_total() == 4


def test_interleaved_publishers_are_separate_streams():
    s = SequenceTracker()
    pubs = lambda: 3  # noqa: E731
    for k in range(1, 51):
        for _p in range(3):
            assert s.add("/diagnostics", k, pubs) == 0
    a = s.account("/diagnostics")
    assert (a.received, a.lost, a.sent) == (150, 0, 150)
    # One publisher (sending at a third of the others' rate) loses 51..52;
    # the gap is found once its stream and the others have moved on.
    for k in range(51, 60):
        s.add("/diagnostics", k, pubs)
        s.add("/diagnostics", k, pubs)
    s.add("/diagnostics", 53, pubs)
    assert s.account("/diagnostics").lost == 2


def test_publisher_met_mid_run_is_not_a_loss_and_missing_numbers_are_untracked():
    s = SequenceTracker()
    s.add("/a", 1, lambda: 2)
    assert s.add("/a", 40, lambda: 2) == 0  # a second publisher, met at its 40th message
    a = s.account("/a")
    assert (a.lost, a.before_join, a.sent) == (0, 39, 41)
    assert s.add("/b", None) == 0 and s.account("/b").untracked == 1
    assert s.add("/a", 40, lambda: 2) == 0 and s.account("/a").duplicates == 1


def test_a_first_number_delivered_twice_is_a_duplicate_unless_a_publisher_is_new():
    s = SequenceTracker()
    s.add("/a", 1)
    assert s.add("/a", 1) == 0  # one publisher, 1 again: a re-delivery, not a second stream
    assert s.add("/a", 2) == 0
    a = s.account("/a")
    assert (a.received, a.duplicates, a.sent, a.tails) == (3, 1, 2, [2])
    s.add("/b", 1, lambda: 2)
    s.add("/b", 1, lambda: 2)  # two publishers, both at their first: two streams
    assert s.account("/b").tails == [1, 1] and s.account("/b").duplicates == 0
    s.add("/b", 1, lambda: 2)  # a third 1 with two publishers: a duplicate
    assert s.account("/b").duplicates == 1
