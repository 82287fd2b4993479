"""StepSync groups a step's messages whatever order they arrive in."""

from udv_msgs_py.node_tools import StepSync


def test_step_sync_completes_only_full_steps_in_any_order():
    done = []
    s = StepSync(("a", "b", "c"), lambda ns, parts: done.append((ns, dict(parts))))
    s.add("b", 10, 1)
    s.add("a", 20, 2)  # a newer step starts before step 10 completes
    s.add("c", 10, 3)
    s.add("a", 10, 4)
    assert done == [(10, {"b": 1, "c": 3, "a": 4})]
    s.add("c", 20, 5)
    s.add("b", 20, 6)
    assert done[-1] == (20, {"a": 2, "c": 5, "b": 6})


def test_step_sync_drops_stale_partial_steps_and_late_parts():
    done = []
    s = StepSync(("a", "b"), lambda ns, parts: done.append(ns))
    s.add("a", 10, 0)  # step 10 never completes
    s.add("a", 20, 0)
    s.add("b", 20, 0)
    assert done == [20] and s.dropped == 1
    s.add("b", 10, 0)  # too late: step 10 was dropped
    assert done == [20] and s.late == 1
