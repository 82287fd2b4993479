"""Whom the lower computer obeys on a command topic (udv_sim_bridge.node.CommandWriters), with the
ROS graph faked: the verdict of each look, when a command looks again, and what is logged."""

from types import SimpleNamespace

from udv_msgs_py.writers import UNKNOWN_NODE
from udv_sim_bridge.node import RELOOK_UNNAMED_S, UNNAMED_LOG_AFTER_S, CommandWriters

TOPIC = "/udv/slider/voltage_cmd"


def ep(node: str, gid: int, ns: str = "/"):
    return SimpleNamespace(node_name=node, node_namespace=ns, endpoint_gid=[gid] * 16 + [0] * 8)


class Graph:
    """A node whose graph lists ``infos`` and whose logger keeps the lines; the reader's count."""

    def __init__(self) -> None:
        self.infos: list = []
        self.lines: list[tuple[str, str]] = []
        self.queries = 0

    # the Node calls CommandWriters and PublisherWatch make
    def resolve_topic_name(self, name: str) -> str:
        return name

    def get_publishers_info_by_topic(self, name: str) -> list:
        self.queries += 1
        return list(self.infos)

    def get_logger(self):
        return SimpleNamespace(info=lambda m: self.lines.append(("info", m)),
                               error=lambda m: self.lines.append(("error", m)))

    def get_publisher_count(self) -> int:  # the command reader's
        return len(self.infos)


def writers(expected: str = "/udv_supervisor"):
    g = Graph()
    return g, CommandWriters(g, TOPIC, expected, g)


def test_the_expected_writer_is_obeyed_and_nothing_is_logged():
    g, w = writers()
    g.infos = [ep("udv_supervisor", 1)]
    assert w.look(0.0) is False and w.ok and w.fault is None and w.names == ["/udv_supervisor"]
    assert g.lines == [] and not w.relook_due(10.0)


def test_another_node_is_held_and_logged_at_once_and_the_return_is_logged():
    g, w = writers()
    g.infos = [ep("udv_replay", 4)]
    assert w.look(0.0) is False and not w.ok and "/udv_replay" in w.fault
    assert [lvl for lvl, _m in g.lines] == ["error"] and TOPIC in g.lines[0][1]
    assert not w.relook_due(10.0)  # a named writer: the periodic look is enough
    w.look(0.1)
    assert len(g.lines) == 1  # logged once
    g.infos = [ep("udv_supervisor", 1)]
    w.watch.changed()
    assert w.look(0.2) is True and w.ok  # obeyed again: True once
    assert g.lines[-1][0] == "info" and "obeyed again" in g.lines[-1][1]
    assert w.look(0.3) is False


def test_a_nameless_writer_is_held_at_once_logged_late_and_looked_at_again_by_its_commands():
    g, w = writers()
    g.infos = [ep(UNKNOWN_NODE, 5, ns="_NODE_NAMESPACE_UNKNOWN_")]
    assert w.look(0.0) is False and not w.ok and "not known yet" in w.fault
    assert g.lines == []  # a new endpoint is nameless for a moment: not logged yet
    assert not w.relook_due(RELOOK_UNNAMED_S / 2) and w.relook_due(RELOOK_UNNAMED_S)
    w.look(UNNAMED_LOG_AFTER_S / 2)
    assert g.lines == []
    w.look(UNNAMED_LOG_AFTER_S + 0.01)  # nameless for longer: logged, still held
    assert [lvl for lvl, _m in g.lines] == ["error"] and not w.ok
    # ... and no longer looked at again by its commands: the graph will not name it any more.
    assert not w.relook_due(UNNAMED_LOG_AFTER_S + 0.01 + 2 * RELOOK_UNNAMED_S)
    # Named at last, as the supervisor: obeyed, and no more looks from commands.
    g.infos = [ep("udv_supervisor", 5)]
    assert w.look(UNNAMED_LOG_AFTER_S + 0.05) is True and w.ok and not w.relook_due(100.0)


def test_a_nameless_writer_that_turns_out_to_be_the_expected_node_is_never_logged():
    g, w = writers()
    g.infos = [ep(UNKNOWN_NODE, 5, ns="_NODE_NAMESPACE_UNKNOWN_")]
    w.look(0.0)
    g.infos = [ep("udv_supervisor", 5)]
    assert w.look(0.01) is True and w.ok and g.lines == []


def test_two_writers_are_logged_at_once_even_while_one_is_nameless():
    g, w = writers()
    g.infos = [ep("udv_supervisor", 1), ep(UNKNOWN_NODE, 2, ns="_NODE_NAMESPACE_UNKNOWN_")]
    w.look(0.0)
    assert not w.ok and w.fault.startswith("2 writers") and [lvl for lvl, _m in g.lines] == ["error"]
    assert not w.relook_due(10.0)
