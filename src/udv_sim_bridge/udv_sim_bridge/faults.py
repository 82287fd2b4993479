"""Sensor faults the simulated lower computer can inject (pure, no rclpy).

The sim bridge's ``faults`` parameter is a ``;``-separated list of
``KIND:TOPIC:START_S:DURATION_S`` entries (simulation time), e.g.
``silence:imu:2.0:0.3;nan:slider:4:0.01``. While an entry is active, every
step's message of ``TOPIC`` (a sensor topic key of the contract) is:

* ``silence``: not published at all (a dead sensor or a cut cable);
* ``nan``: published with a NaN reading;
* ``range``: published with a reading far outside the physical range;
* ``length``: published with one array element missing (the JointState
  topics; the IMU, the gait clock and the drive status have no arrays:
  the IMU's yaw rate is then infinite, the gait clock's source unknown);
* ``backwards``: published as usual, plus a copy stamped 5 ms before the
  step (a stamp going backwards);
* ``future``: published as usual, plus a copy stamped 1000 s ahead.

The drive status has one bad form for ``nan``, ``range`` and ``length``
alike: its ``enabled`` value reads ``maybe``. The gait clock's ``nan`` is
its unknown source too, its ``range`` a negative plan time.

The onboard nodes must reject every bad message, count it, report it, and
hold the sliders; they never see which fault it was.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

KINDS = ("silence", "nan", "range", "length", "backwards", "future")
TOPICS = ("imu", "wheels", "steering", "slider", "drive_status", "legs", "load_cells", "gait_clock")
BACKWARDS_NS = 5_000_000
FUTURE_NS = 1000 * 1_000_000_000


class FaultSpecError(ValueError):
    """A malformed ``faults`` parameter."""


@dataclass(frozen=True)
class Fault:
    """One entry of the ``faults`` parameter (module docstring): ``kind`` on the sensor topic key
    ``topic`` from ``start_s`` for ``duration_s`` [s, simulation time]."""

    kind: str
    topic: str
    start_s: float
    duration_s: float

    def active(self, t: float) -> bool:
        """Whether the fault is active at simulation time ``t`` [s]: ``start_s <= t < start_s + duration_s``."""
        return self.start_s <= t < self.start_s + self.duration_s

    def spec(self) -> str:
        """The fault as a ``KIND:TOPIC:START_S:DURATION_S`` entry (what :func:`parse` reads)."""
        return f"{self.kind}:{self.topic}:{self.start_s:g}:{self.duration_s:g}"


def parse(spec: str) -> tuple[Fault, ...]:
    """Faults from the parameter string; ``FaultSpecError`` names a bad entry."""
    out = []
    for raw in (s.strip() for s in spec.split(";")):
        if not raw:
            continue
        parts = raw.split(":")
        if len(parts) != 4:
            raise FaultSpecError(f"fault {raw!r}: expected KIND:TOPIC:START_S:DURATION_S")
        kind, top, a, b = parts
        if kind not in KINDS:
            raise FaultSpecError(f"fault {raw!r}: kind must be one of {', '.join(KINDS)}")
        if top not in TOPICS:
            raise FaultSpecError(f"fault {raw!r}: topic must be one of {', '.join(TOPICS)}")
        try:
            start, dur = float(a), float(b)
        except ValueError:
            raise FaultSpecError(f"fault {raw!r}: start and duration must be numbers") from None
        if not (math.isfinite(start) and math.isfinite(dur) and start >= 0.0 and dur > 0.0):
            raise FaultSpecError(f"fault {raw!r}: start must be >= 0 and duration > 0, finite")
        out.append(Fault(kind, top, start, dur))
    return tuple(out)


def _set_stamp(msg, ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000


def _corrupt(kind: str, key: str, msg) -> None:
    """Make ``msg`` (the topic ``key``'s message) bad in the way ``kind`` says, in place."""
    if key == "imu":
        msg.angular_velocity.z = math.nan if kind == "nan" else 1e3 if kind == "range" else math.inf
    elif key == "drive_status":
        msg.status[0].values[0].value = "maybe"
    elif key == "gait_clock":
        if kind == "range":
            msg.time_ref.sec = -5
        else:
            msg.source = "bogus"
    else:  # JointState: position / velocity / effort arrays
        field = "effort" if key == "load_cells" else "position"
        values = list(getattr(msg, field)) or [0.0]  # already shortened by another fault
        if kind == "length":
            values = values[:-1]
        else:
            values[0] = math.nan if kind == "nan" else 1e6
        setattr(msg, field, values)


def apply(faults: tuple[Fault, ...], t: float, ns: int, msgs: list[tuple[str, object]],
          counts: dict[str, int]) -> list[tuple[str, object]]:
    """The step's ``(key, msg)`` list with the faults active at ``t`` applied.

    ``counts`` gets one per faulted message, as ``KIND:TOPIC``.
    """
    active = [f for f in faults if f.active(t)]
    if not active:
        return msgs
    out: list[tuple[str, object]] = []
    for key, msg in msgs:
        extra = []
        keep = True
        for f in active:
            if f.topic != key:
                continue
            counts[f"{f.kind}:{key}"] = counts.get(f"{f.kind}:{key}", 0) + 1
            if f.kind == "silence":
                keep = False
            elif f.kind in ("backwards", "future"):
                dup = copy.deepcopy(msg)
                _set_stamp(dup, ns - BACKWARDS_NS if f.kind == "backwards" else ns + FUTURE_NS)
                if ns - BACKWARDS_NS >= 0 or f.kind == "future":
                    extra.append((key, dup))
            else:
                msg = copy.deepcopy(msg)
                _corrupt(f.kind, key, msg)
        if keep:
            out.append((key, msg))
        out.extend(extra)
    return out
