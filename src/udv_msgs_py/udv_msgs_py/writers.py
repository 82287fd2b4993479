"""Who publishes a controller's request topic: the controller itself, nobody, a new instance of
it, or someone else (README, Faults: "controller killed", "second publisher").

Pure (no rclpy): the supervisor hands :func:`classify` the endpoint list that
``Node.get_publishers_info_by_topic`` gives (objects with ``node_name``,
``node_namespace`` and ``endpoint_gid``) and what it knew from the look before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

#: The node name the ROS graph gives an endpoint whose node it does not know yet.
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def gid_of(info) -> bytes:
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


def _describe(info, node_name: str | None = None) -> str:
    name = node_name or f"{info.node_namespace.rstrip('/')}/{info.node_name}"
    return f"{name} gid={gid_of(info).hex()}"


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
