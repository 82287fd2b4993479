"""Message accounting from DDS publication sequence numbers (pure, no rclpy).

Every DDS writer numbers its samples 1, 2, 3, ... and rmw hands the number
to the reader (``publication_sequence_number`` of the message info). A gap
in one writer's numbers is a message that writer sent and the recorder never
got: dropped by a full reader history, a best-effort loss, or a reliable
writer whose history overran before the reader acknowledged.

rmw does not say which writer a sample came from, so a topic with several
publishers (``/diagnostics``: one per node) is split into *streams*: a
number continues the stream that ended just before it; a number nobody
continues starts a stream when it is 1 (a new publisher) or when there are
fewer streams than matched publishers (a publisher met mid-run: its earlier
numbers count as ``before_join``, not as lost); a number that ends a stream
already is a duplicate (a re-delivery) when every matched publisher has its
stream; otherwise a number continues the highest stream below it and the
difference is counted as lost. With one
publisher per topic, as in the contract's control topics, this is exact.
With several it is an estimate: a gap can be found a few messages late or
in another publisher's stream, and it can be missed when the writers'
numbers run in step (a loss in one looks like the next number of another).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable


@dataclass
class TopicAccount:
    """The counts of one topic; ``tails``: the last number of each stream."""

    received: int = 0
    lost: int = 0  # gaps inside a publisher's sequence
    before_join: int = 0  # numbers before the first one seen from a publisher met mid-run
    duplicates: int = 0  # a number at or below a stream's last (re-delivery)
    untracked: int = 0  # messages without a sequence number (rmw does not provide one)
    tails: list[int] = field(default_factory=list)

    @property
    def sent(self) -> int:
        """What the publishers sent up to the last number received."""
        return self.received - self.duplicates - self.untracked + self.lost + self.before_join


class SequenceTracker:
    """Per-topic received / lost counts from publication sequence numbers."""

    def __init__(self) -> None:
        self.topics: dict[str, TopicAccount] = {}

    def add(self, topic: str, seq: int | None, publishers: Callable[[], int] = lambda: 1) -> int:
        """Account one received message; returns how many were newly found lost."""
        a = self.topics.setdefault(topic, TopicAccount())
        a.received += 1
        if seq is None or seq <= 0:
            a.untracked += 1
            return 0
        tails = a.tails
        for i, t in enumerate(tails):
            if t == seq - 1:
                tails[i] = seq
                return 0
        if seq in tails and len(tails) >= max(1, publishers()):  # no publisher left to be new
            a.duplicates += 1
            return 0
        if seq == 1:
            tails.append(seq)
            return 0
        if len(tails) < max(1, publishers()):
            tails.append(seq)
            a.before_join += seq - 1
            return 0
        below = [i for i, t in enumerate(tails) if t < seq]
        if not below:
            a.duplicates += 1
            return 0
        i = max(below, key=lambda k: tails[k])
        gap = seq - tails[i] - 1
        tails[i] = seq
        a.lost += gap
        return gap

    def lost_total(self) -> int:
        """Messages found lost, all topics."""
        return sum(a.lost for a in self.topics.values())

    def account(self, topic: str) -> TopicAccount:
        """The counts of ``topic`` (zero before its first message)."""
        return self.topics.setdefault(topic, TopicAccount())
