"""Who publishes a controller's request topic (udv_msgs_py.writers, used by the supervisor)."""

from types import SimpleNamespace

from udv_msgs_py.writers import UNKNOWN_NODE, classify, command_writer_fault, gid_of, unnamed_writer

NODE = "udv_steering_ctrl"
G1, G2, G3, G7 = bytes([1] * 16), bytes([2] * 16), bytes([3] * 16), bytes([7] * 16)


def ep(node: str, gid: int, ns: str = "/"):
    """An endpoint as rclpy lists it: a 24-byte GID, of which Fast DDS fills 16."""
    return SimpleNamespace(node_name=node, node_namespace=ns, endpoint_gid=[gid] * 16 + [0] * 8)


def test_the_controller_alone():
    w = classify([ep(NODE, 1)], NODE, frozenset(), was_alive=False)
    assert w.alive and w.extra == () and w.gids == {G1} and w.new == frozenset() and w.seen == {G1}
    # The same instance at the next look: nothing new.
    w2 = classify([ep(NODE, 1)], NODE, w.seen, was_alive=True)
    assert w2.alive and w2.new == frozenset() and w2.lingering == ()


def test_no_publisher_is_dead_and_the_gids_are_remembered():
    w = classify([], NODE, frozenset({G1}), was_alive=True)
    assert not w.alive and w.gids == frozenset() and w.new == frozenset()
    assert w.seen == {G1}  # to compare the next instance with


def test_a_new_instance_is_told_from_the_old_one_by_its_gid():
    w = classify([ep(NODE, 2)], NODE, frozenset({G1}), was_alive=True)
    assert w.alive and w.new == {G2} and w.extra == () and w.replaced_now == frozenset()
    # The very first instance is no "new" one: nothing was seen before it.
    assert classify([ep(NODE, 2)], NODE, frozenset(), was_alive=False).new == frozenset()


def test_an_unknown_endpoint_keeps_the_last_verdict_and_the_old_gids():
    for was in (True, False):
        w = classify([ep(UNKNOWN_NODE, 2)], NODE, frozenset({G1}), was_alive=was)
        assert w.alive is was and w.extra == () and w.new == frozenset() and w.seen == {G1}
    # Once its node is known, the respawned instance is new against the old GIDs.
    w = classify([ep(UNKNOWN_NODE, 2)], NODE, frozenset({G1}), True)
    assert classify([ep(NODE, 2)], NODE, w.seen, True).new == {G2}


def test_an_endpoint_unknown_for_too_long_is_a_second_publisher_and_not_the_controller():
    w = classify([ep(NODE, 1), ep(UNKNOWN_NODE, 7)], NODE, frozenset({G1}), True, unknown_overdue=frozenset({G7}))
    assert w.alive and w.extra == (f"(no ROS node known) gid={'07' * 16}",) and w.gids == {G1}
    # Alone and overdue, it does not keep a dead controller alive, as a fresh unknown one would.
    w = classify([ep(UNKNOWN_NODE, 7)], NODE, frozenset({G1}), True, unknown_overdue=frozenset({G7}))
    assert not w.alive and len(w.extra) == 1 and w.seen == {G1}
    assert classify([ep(UNKNOWN_NODE, 7)], NODE, frozenset({G1}), True).alive


def test_other_publishers_are_listed_with_their_gids():
    w = classify([ep(NODE, 1), ep("rogue", 3, "/x/"), ep(NODE, 4)], NODE, frozenset(), was_alive=False)
    assert w.alive
    assert w.extra == (f"/x/rogue gid={'03' * 16}", f"{NODE} (instance 2) gid={'04' * 16}")
    assert w.gids == {G1, bytes([4] * 16)}
    # Another node alone does not make the controller alive.
    assert not classify([ep("rogue", 3)], NODE, frozenset(), was_alive=True).alive


def test_a_respawned_instance_beside_the_old_ones_lingering_endpoints():
    """A killed controller's endpoints stay listed until its DDS lease runs out; the new instance
    that shows up beside them replaces it: no second instance, the old endpoints lingering."""
    w = classify([ep(NODE, 1), ep(NODE, 2)], NODE, frozenset({G1}), was_alive=True)
    assert w.alive and w.new == {G2} and w.replaced_now == {G1}
    assert w.extra == () and w.gids == {G2} and w.lingering == (f"/{NODE} gid={'01' * 16}",)
    # The next look, the replaced GIDs still expected to expire: lingering, nothing new, no conflict.
    w2 = classify([ep(NODE, 2), ep(NODE, 1)], NODE, w.seen, True, expiring=frozenset({G1}))
    assert w2.new == frozenset() and w2.replaced_now == frozenset() and w2.extra == ()
    assert w2.gids == {G2} and len(w2.lingering) == 1
    # Expired (gone from the list): nothing lingers.
    w3 = classify([ep(NODE, 2)], NODE, w2.seen, True, expiring=frozenset({G1}))
    assert w3.lingering == () and w3.extra == () and w3.alive and w3.gids == {G2}
    # Still listed once no longer expected to expire: a second instance after all, and never a
    # new one (its GID was seen), so the instance in charge is not taken for replaced.
    w4 = classify([ep(NODE, 2), ep(NODE, 1)], NODE, w2.seen, True)
    assert w4.extra == (f"{NODE} (instance 2) gid={'01' * 16}",) and w4.lingering == ()
    assert w4.new == frozenset() and w4.replaced_now == frozenset()


def test_a_third_instance_replaces_the_second_while_the_first_still_lingers():
    w = classify([ep(NODE, 1), ep(NODE, 2), ep(NODE, 3)], NODE, frozenset({G1, G2}), True, expiring=frozenset({G1}))
    assert w.new == {G3} and w.replaced_now == {G2} and w.gids == {G3} and w.extra == ()
    assert len(w.lingering) == 2


def test_only_lingering_endpoints_are_not_alive():
    """The new instance gone too, the old one's endpoints still listed: nobody publishes."""
    w = classify([ep(NODE, 1)], NODE, frozenset({G1, G2}), was_alive=True, expiring=frozenset({G1}))
    assert not w.alive and w.gids == frozenset() and w.new == frozenset() and len(w.lingering) == 1


def test_gid_of_takes_the_first_16_bytes():
    assert gid_of(SimpleNamespace(endpoint_gid=list(range(24)))) == bytes(range(16))


# -- the lower computer's command writer (the sim bridge) ------------------------------------

SUP = "/udv_supervisor"


def test_the_expected_writer_alone_is_obeyed_and_no_writer_is_no_fault():
    assert command_writer_fault([ep("udv_supervisor", 1)], SUP, matched=1) is None
    assert command_writer_fault([], SUP, matched=0) is None
    assert command_writer_fault([], SUP) is None


def test_another_node_alone_is_not_obeyed_and_names_itself():
    why = command_writer_fault([ep("udv_replay", 4)], SUP, matched=1)
    assert why is not None and "/udv_replay" in why and SUP in why and bytes([4] * 16).hex() in why
    # Same name in another namespace: another node.
    assert command_writer_fault([ep("udv_supervisor", 1, ns="/robot2")], SUP) is not None
    # Without an expected node any single writer is obeyed (the check of sessions before).
    assert command_writer_fault([ep("udv_replay", 4)], "") is None


def test_two_writers_are_a_fault_even_without_an_expected_node():
    for expected in (SUP, ""):
        why = command_writer_fault([ep("udv_supervisor", 1), ep("udv_test_probe", 2)], expected)
        assert why is not None and why.startswith("2 writers") and "/udv_test_probe" in why


def test_a_writer_whose_node_is_unknown_or_unlisted_is_not_obeyed():
    why = command_writer_fault([ep(UNKNOWN_NODE, 5, ns="_NODE_NAMESPACE_UNKNOWN_")], SUP, matched=1)
    assert why is not None and "not known yet" in why
    # The reader has matched a writer the graph does not list yet.
    why = command_writer_fault([], SUP, matched=1)
    assert why is not None and "does not list" in why
    why = command_writer_fault([ep("udv_supervisor", 1)], SUP, matched=2)
    assert why is not None and "does not list" in why
    # Listed but not matched (an incompatible QoS): the listed one decides.
    assert command_writer_fault([ep("udv_supervisor", 1)], SUP, matched=0) is None


def test_an_unnamed_writer_is_told_from_a_named_one():
    assert unnamed_writer([ep(UNKNOWN_NODE, 5)], matched=1)
    assert unnamed_writer([], matched=1) and unnamed_writer([ep("udv_supervisor", 1)], matched=2)
    assert not unnamed_writer([ep("udv_replay", 4)], matched=1)
    assert not unnamed_writer([ep("udv_supervisor", 1), ep("udv_test_probe", 2)], matched=2)
    assert not unnamed_writer([], matched=0) and not unnamed_writer([ep("udv_supervisor", 1)])


def test_two_writers_of_one_node_name_say_what_they_likely_are():
    """Two /udv_supervisor writers: another graph on the domain (or a killed instance not yet
    expired), said in the reason; two different nodes get no such hint."""
    why = command_writer_fault([ep("udv_supervisor", 1), ep("udv_supervisor", 2)], SUP)
    assert why.startswith("2 writers (/udv_supervisor gid=")
    assert "; /udv_supervisor twice: another graph on this DDS domain" in why and "lease" in why
    # Only a repeated name gets the hint, and a repeated unknown node is no name.
    for infos in ([ep("udv_supervisor", 1), ep("udv_test_probe", 2)],
                  [ep(UNKNOWN_NODE, 1, ns="_NODE_NAMESPACE_UNKNOWN_"), ep(UNKNOWN_NODE, 2, ns="_NODE_NAMESPACE_UNKNOWN_")],
                  [ep("udv_supervisor", 1), ep("udv_supervisor", 2, ns="/robot2")]):
        assert "twice" not in command_writer_fault(infos, SUP)
