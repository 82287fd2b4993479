"""Who publishes a topic that one node alone should publish on.

* A controller's request topic (the supervisor, :func:`classify`): the controller itself,
  nobody, a new instance of it, or someone else (README, Faults: "controller killed",
  "second publisher").
* The slider voltage command (the lower computer, :func:`command_writer_fault`): the one
  writer it obeys, or why it holds.

Pure (no rclpy): the callers hand these the endpoint list that
``Node.get_publishers_info_by_topic`` gives (objects with ``node_name``,
``node_namespace`` and ``endpoint_gid``) and what they knew from the look before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

#: The node name the ROS graph gives an endpoint whose node it does not know yet.
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def gid_of(info: Any) -> bytes:
    """An endpoint's GID (rmw gives 24 bytes; Fast DDS fills the first 16)."""
    return bytes(info.endpoint_gid[:16])


@dataclass(frozen=True)
class Writers:
    """One look at a topic's publishers, for the node ``node_name`` that should be its only one."""

    #: The node publishes: an endpoint of its current instance, or (``was_alive``) one whose node
    #: is not known yet (a look taken just as a new endpoint shows up must not count it as dead).
    alive: bool
    #: Every other publisher (another node, or a second instance of the same node), for the log.
    extra: tuple[str, ...]
    #: The GIDs of the current instance's endpoints; empty while only unknown ones are listed.
    gids: frozenset[bytes]
    #: GIDs among ``gids`` never seen before, while some had been: a new instance of the node
    #: (respawned before the old one's endpoints expired), which starts inactive.
    new: frozenset[bytes]
    #: Every GID of the node seen so far, this look's included: pass it to the next look. (A
    #: respawned instance first shows as an unknown node just as the old one expires; its GID
    #: must still be compared with the old one's, else it is taken for the instance in charge.)
    seen: frozenset[bytes]
    #: The older GIDs still listed beside ``new``: the instance replaced at this look.
    replaced_now: frozenset[bytes] = frozenset()
    #: Endpoints of replaced instances still listed, for the log: a killed process's endpoints
    #: stay listed until its DDS participant lease runs out.
    lingering: tuple[str, ...] = ()


def full_name(info: Any) -> str:
    """An endpoint's node as ``namespace/name`` (``/udv_supervisor``)."""
    return f"{info.node_namespace.rstrip('/')}/{info.node_name}"


def _describe(info, node_name: str | None = None) -> str:
    return f"{node_name or full_name(info)} gid={gid_of(info).hex()}"


def unnamed_writer(infos: Iterable, matched: int | None = None) -> bool:
    """Whether a writer in ``infos`` has no node name yet, or the reader has matched more writers
    (``matched``) than the graph lists: the ROS graph learns a new endpoint's node a moment
    after the endpoint (at most 1.2 ms in session 22's measurement), so this is usually
    transient."""
    infos = list(infos)
    return bool(unknown_gids(infos)) or (matched is not None and matched > len(infos))


def command_writer_fault(infos: Iterable, expected: str, matched: int | None = None) -> str | None:
    """Why the lower computer must not obey the writers ``infos`` of its command topic, or None.

    It obeys one writer, and with ``expected`` (a node's ``namespace/name``) only that node's:
    a second writer, another node, or a writer whose node the ROS graph does not name yet (a
    respawned supervisor for a millisecond; a plain DDS application for good) is a reason to
    hold. No writer is no fault (there is no command to obey). ``matched``: the writers the
    command reader has matched (its ``get_publisher_count``): more than the graph lists is a
    writer the graph does not list yet, unknown as well. Empty ``expected``: any single
    writer. Writers of which two have one node name get a hint at what they likely are."""
    infos = list(infos)
    if len(infos) > 1:
        return f"{len(infos)} writers ({', '.join(sorted(_describe(i) for i in infos))})" + _same_name_hint(infos)
    if not expected:
        return None
    if matched is not None and matched > len(infos):
        return f"a writer the ROS graph does not list yet ({matched} matched, {len(infos)} listed)"
    if not infos:
        return None
    if infos[0].node_name == UNKNOWN_NODE:
        return f"a writer whose node is not known yet ({_describe(infos[0], '(no ROS node known)')})"
    if full_name(infos[0]) != expected:
        return f"the writer {_describe(infos[0])} is not {expected}"
    return None


def _same_name_hint(infos: list) -> str:
    """What two writers of one node name most likely are, for :func:`command_writer_fault`."""
    names = [full_name(i) for i in infos if i.node_name != UNKNOWN_NODE]
    twice = sorted({n for n in names if names.count(n) > 1})
    if not twice:
        return ""
    return (f"; {' and '.join(twice)} twice: another graph on this DDS domain (`udv launch --domain-id N` "
            "runs on another), or a killed instance whose participant lease has not run out")


def unknown_gids(infos: Iterable) -> frozenset[bytes]:
    """The GIDs of the endpoints in ``infos`` whose node the ROS graph does not know."""
    return frozenset(gid_of(i) for i in infos if i.node_name == UNKNOWN_NODE)


def classify(infos: Iterable, node_name: str, seen: frozenset[bytes], was_alive: bool,
             expiring: frozenset[bytes] = frozenset(), unknown_overdue: frozenset[bytes] = frozenset()) -> Writers:
    """The publishers ``infos`` of a topic that only ``node_name`` should publish on.

    ``seen``: the node's GIDs seen by the looks before (:attr:`Writers.seen`); ``was_alive``:
    the look before's verdict; ``expiring``: GIDs of instances replaced by a newer one
    (:attr:`Writers.replaced_now` of earlier looks) that the caller still expects to expire;
    ``unknown_overdue``: GIDs of endpoints whose node has been unknown for longer than the
    node information takes to come (a writer that is no ROS node, a plain DDS application in
    the domain, never gets a name): those are second publishers, not the controller.

    An instance is replaced when an endpoint of the node with a GID never seen shows up beside
    older ones: those are then the old instance's (a killed process's endpoints outlive it by
    the DDS lease) and are listed as ``lingering``, not as a second instance. A second instance
    started beside a live one looks the same at first; its endpoints stay, and once the caller
    no longer passes them in ``expiring`` they count as a second instance (``extra``)."""
    infos = list(infos)
    unknown = [i for i in infos if i.node_name == UNKNOWN_NODE and gid_of(i) not in unknown_overdue]
    nameless = [i for i in infos if i.node_name == UNKNOWN_NODE and gid_of(i) in unknown_overdue]
    named = [i for i in infos if i.node_name != UNKNOWN_NODE]
    own = [i for i in named if i.node_name == node_name]
    listed = frozenset(gid_of(i) for i in own)
    new = listed - seen if seen else frozenset()
    replaced_now = (listed & seen) - expiring if new else frozenset()
    stale = (expiring | replaced_now) & listed
    current = [i for i in own if gid_of(i) not in stale]
    extra = tuple([_describe(i) for i in named if i.node_name != node_name]
                  + [_describe(i, f"{node_name} (instance {j + 2})") for j, i in enumerate(current[1:])]
                  + [_describe(i, "(no ROS node known)") for i in nameless])
    return Writers(alive=bool(current) or (bool(unknown) and was_alive), extra=extra,
                   gids=frozenset(gid_of(i) for i in current), new=new, seen=seen | listed,
                   replaced_now=replaced_now, lingering=tuple(_describe(i) for i in own if gid_of(i) in stale))
