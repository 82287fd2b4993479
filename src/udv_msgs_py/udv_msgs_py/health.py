"""Sensor health without ROS: per-topic timeouts, missing parts, stamp checks.

Pure logic behind :class:`udv_msgs_py.frames.PartsAssembler` (the nodes'
sensor input), so that it can be tested without processes.

* :class:`SensorHealthParams` is the one declaration of the per-topic
  timeouts (a ROS parameter each, ``sensor_timeout.<topic>``) and of the
  stamp checks; every node that reads sensors nests it.
* :class:`StepGrouper` groups parts by stamp like ``StepSync`` and, in
  addition, completes a step *without* a topic that has not come: after
  ``sensor.grace_s`` on the steady clock for the first step a topic misses,
  at once for the following steps while it stays silent. A lockstep graph
  therefore keeps stepping (holding) when a sensor dies, instead of
  stalling, and the topic's age grows in step time.
* :class:`TopicAges` measures each topic's age on the step stamps (sim time
  in lockstep, the lower computer's clock in real time): a topic whose last
  good message is older than its timeout is *stale*.

Time bases (the defaults are chosen for both): the age is measured between
step stamps, so in lockstep it is simulation time (a 1 kHz graph holds 100
steps before a 0.1 s timeout trips, however slow the machine); in real time
the stamps are the lower computer's wall clock, and a topic silent with no
step at all is caught on the steady clock (``silent_topics``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from udv_model.config import param

#: Description of the lockstep nodes' ``await_readers`` parameter: the readers each first
#: message on a recorded topic waits for (``node_tools.hold_first_publish``); the launcher
#: sets it to the recorder when it records. Here, not in node_tools, so that parameter
#: classes stay importable without rclpy (the library loops read them).
AWAIT_READERS_DESC = ("lockstep: comma-separated nodes (e.g. udv_recorder) whose readers the first message "
                      "on each output topic waits for, until the graph lists them and they are matched")

#: Every sensor topic key of the contract that a node may read.
SENSOR_TOPICS = ("imu", "wheels", "steering", "slider", "drive_status", "legs", "load_cells", "gait_clock")

_T = "s; measured between step stamps: sim time in lockstep, the lower computer's clock in real time"


@dataclass(frozen=True)
class SensorTimeouts:
    """How long each sensor topic may be silent (or bad) before it is stale."""

    imu: float = param(0.1, f"/udv/imu stale after this ({_T})", lo=0.001, hi=60.0, unit="s")
    wheels: float = param(0.1, f"/udv/wheels/joint_states stale after this ({_T})", lo=0.001, hi=60.0, unit="s")
    steering: float = param(0.1, f"/udv/steering/joint_states stale after this ({_T})", lo=0.001, hi=60.0, unit="s")
    slider: float = param(0.1, f"/udv/slider/joint_states stale after this ({_T})", lo=0.001, hi=60.0, unit="s")
    drive_status: float = param(0.1, f"/udv/slider/drive_status stale after this ({_T})", lo=0.001, hi=60.0,
                                unit="s")
    legs: float = param(0.1, f"/udv/legs/joint_states stale after this ({_T})", lo=0.001, hi=60.0, unit="s")
    load_cells: float = param(0.1, f"/udv/feet/load_cells stale after this ({_T})", lo=0.001, hi=60.0, unit="s")
    gait_clock: float = param(0.1, f"/udv/gait/clock stale after this ({_T})", lo=0.001, hi=60.0, unit="s")

    def of(self, key: str) -> float:
        """The timeout of the topic ``key`` [s]."""
        return float(getattr(self, key))


@dataclass(frozen=True)
class SensorHealthParams:
    """Nested in a node's parameters as ``sensor``: ``sensor.timeout.imu``, ``sensor.grace_s``, ..."""

    timeout: SensorTimeouts = field(default_factory=SensorTimeouts)
    grace_s: float = param(1.5, "steady clock: how long a step waits for a topic that has not come before it "
                           "completes without it (then at once while that topic stays silent); lockstep: above "
                           "the sim bridge's resend_after_s (a step re-published after a discovery race is still "
                           "complete) and any DDS delay on a loaded machine; real time: a few control periods "
                           "(udv launch --realtime sets 3)",
                           lo=0.0001, hi=60.0, unit="s")
    future_tolerance_s: float = param(1.0, "a sensor stamp further than this ahead of the node's clock is rejected",
                                      lo=0.001, hi=3600.0, unit="s")
    passive_check_every: int = param(10, "an inactive controller decodes and checks one message in this many of "
                                     "each topic (it uses none of them; the supervisor checks every vehicular and "
                                     "leg message); 1: every message", lo=1, hi=1000)


class StepGrouper:
    """Group parts by stamp; complete a step without topics known to be silent.

    ``on_complete(stamp_ns, parts, missing)`` gets the parts that came and the
    keys that did not. ``add`` returns False for a stamp not newer than the
    last completed step (late or backwards; the caller counts it).

    Which step completes: the oldest pending step that holds every key not known to be
    silent. After :meth:`add` no pending step is complete, so the next part can only
    complete its own step, and ``add`` checks that one alone (it is called for every
    message of every node's sensor topics). Other steps can become complete only when a
    topic turns silent (:meth:`_finish`), or when one speaks again while every topic was
    silent (no step could complete); the next ``add`` then looks at every pending step,
    oldest first, as ``flush_overdue`` does.
    """

    def __init__(self, keys: tuple[str, ...], on_complete: Callable[[int, dict, tuple[str, ...]], None],
                 grace_s: float, max_pending: int = 64) -> None:
        self.keys = tuple(keys)
        self.on_complete = on_complete
        self.grace_s = grace_s
        self.max_pending = max_pending
        self.pending: dict[int, dict[str, Any]] = {}
        self.first_seen: dict[int, float] = {}
        #: Keys that missed a step and have not sent anything since.
        self.silent: set[str] = set()
        self.last_done: int | None = None
        self.dropped = 0
        self.duplicates = 0
        #: The keys a step needs (``keys`` less ``silent``), kept with ``silent``.
        self._need: tuple[str, ...] = self.keys
        self._need_set = frozenset(self._need)  # a step is complete when its parts hold all of it
        #: True when a pending step other than the one a part is added to may be complete.
        self._rescan = False

    def add(self, key: str, stamp_ns: int, value: Any, now: float) -> bool:
        """Store ``value`` as ``key``'s part of step ``stamp_ns`` at steady time ``now`` [s], and
        complete the step once it has every key not silent; False (nothing stored) for a stamp not
        newer than the last completed step."""
        if key in self.silent:  # it speaks again (even late): wait for it from the next step on
            self.silent.discard(key)
            # A step needs more keys now; but with every key silent none could complete, and
            # now those holding this one can.
            self._rescan = self._rescan or not self._need
            self._set_need()
        if self.last_done is not None and stamp_ns <= self.last_done:
            return False
        parts = self.pending.get(stamp_ns)
        if parts is None:
            parts = self.pending[stamp_ns] = {}
            self.first_seen[stamp_ns] = now
        elif key in parts:
            self.duplicates += 1
        parts[key] = value
        if self._rescan:
            self._complete_ready()
        else:
            if self._need and parts.keys() >= self._need_set:
                self._finish(stamp_ns)
        if len(self.pending) > self.max_pending:
            oldest = min(self.pending)
            del self.pending[oldest]
            self.first_seen.pop(oldest, None)
            self.dropped += 1
        return True

    def _set_need(self) -> None:
        """The keys a step needs now: ``keys`` less ``silent``."""
        self._need = tuple(k for k in self.keys if k not in self.silent)
        self._need_set = frozenset(self._need)

    def _complete_ready(self) -> None:
        """Complete the oldest complete pending step, if any; with none left, only an added
        part can complete a step again."""
        need = self._need_set
        for stamp in sorted(self.pending):
            parts = self.pending[stamp]
            if need and parts.keys() >= need:
                self._finish(stamp)
                return
        self._rescan = False

    def _finish(self, stamp_ns: int) -> None:
        parts = self.pending.pop(stamp_ns)
        self.first_seen.pop(stamp_ns, None)
        for s in [s for s in self.pending if s < stamp_ns]:
            del self.pending[s]
            self.first_seen.pop(s, None)
            self.dropped += 1
        self.last_done = stamp_ns
        missing = tuple(k for k in self.keys if k not in parts)
        if missing:
            self.silent.update(missing)
            self._set_need()
            self._rescan = bool(self.pending)  # fewer keys needed: a newer step may be complete now
        self.on_complete(stamp_ns, parts, missing)

    def flush_overdue(self, now: float) -> bool:
        """Complete the oldest step that has waited longer than the grace; True if one did."""
        if not self.pending:
            return False
        oldest = min(self.pending)
        if now - self.first_seen.get(oldest, now) < self.grace_s:
            return False
        self._finish(oldest)
        self._complete_ready()
        return True


class TopicAges:
    """Each topic's age on the step stamps, and which are stale.

    A topic never good counts from the first step (start-up). After a step that announced the
    lower computer's stop (:meth:`planned_stop`), the next step begins a new run: a topic that
    was good in the announced step counts from that next step, as at start-up, so a part late
    in the new run's first step is not stale by the length of the planned silence; a topic
    already stale at the stop stays stale."""

    def __init__(self, keys: tuple[str, ...], timeouts: SensorTimeouts) -> None:
        self.keys = tuple(keys)
        self.timeouts = timeouts
        self.last_good: dict[str, int] = {}
        self.first_ns: int | None = None
        self.stale: dict[str, float] = {}
        #: How often each topic went stale (an entry, not a step count).
        self.stale_events: dict[str, int] = {}
        #: The stamp of a step that announced the stop, until the next step (:meth:`planned_stop`).
        self.stop_ns: int | None = None

    def planned_stop(self, stamp_ns: int) -> None:
        """The step at ``stamp_ns`` announced the lower computer's stop: the silence after it is
        planned, and the topics good in it restart their ages at the next step."""
        self.stop_ns = stamp_ns

    def good_late(self, key: str, stamp_ns: int) -> None:
        """A good message of ``key`` for the step at ``stamp_ns``, which completed without it: the
        topic's last good message is that one from now on (its staleness is judged at the next
        step; a late part of a step that announced the stop restarts its age with the others)."""
        if stamp_ns > self.last_good.get(key, -1):
            self.last_good[key] = stamp_ns

    def update(self, stamp_ns: int, good: set[str]) -> dict[str, float]:
        """Record the topics good at ``stamp_ns``; return the stale ones with their ages [s]."""
        if self.first_ns is None:
            self.first_ns = stamp_ns
        if self.stop_ns is not None and stamp_ns > self.stop_ns:
            for k, last in self.last_good.items():
                if last == self.stop_ns:  # fresh when the run stopped: its age restarts now
                    self.last_good[k] = stamp_ns
            self.stop_ns = None
        for k in good:
            self.last_good[k] = stamp_ns
        stale: dict[str, float] = {}
        for k in self.keys:
            age = (stamp_ns - self.last_good.get(k, self.first_ns)) * 1e-9
            if k not in good and age > self.timeouts.of(k):
                stale[k] = age
                if k not in self.stale:
                    self.stale_events[k] = self.stale_events.get(k, 0) + 1
        self.stale = stale
        return stale


def silent_topics(last_rx: dict[str, float], keys: tuple[str, ...], timeouts: SensorTimeouts,
                  now: float, since: float) -> dict[str, float]:
    """Topics with nothing received for longer than their timeout on a wall clock.

    ``last_rx`` maps key -> time of the last message (any content), ``since``
    is when the node started listening (a topic never heard counts from then).
    """
    out = {}
    for k in keys:
        age = now - last_rx.get(k, since)
        if age > timeouts.of(k):
            out[k] = age
    return out


def future_reason(stamp_ns: int, now_ns: int, tolerance_s: float) -> str | None:
    """Why a stamp is too far ahead of the node's clock, or None.

    ``now_ns <= 0`` (sim time before the first /clock) skips the check.
    """
    if now_ns <= 0:
        return None
    ahead = (stamp_ns - now_ns) * 1e-9
    if ahead > tolerance_s:
        return f"stamp {stamp_ns * 1e-9:.6f} s is {ahead:.3g} s ahead of the node's clock (tolerance {tolerance_s:g} s)"
    return None
