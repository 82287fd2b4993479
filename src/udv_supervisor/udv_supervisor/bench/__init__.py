"""``make bench``: the project beside its peers and the middleware, in one run.

Sections (issue 6), each a module of this package:

1. :mod:`.fuzzy`: fuzzy inference per call on Tables 2 and 3 (and 4), the
   project's engine against scikit-fuzzy's ``ControlSystemSimulation`` and
   pyfuzzylite on the same sets and rules, with the largest disagreement
   with scikit-fuzzy on the same 1000 inputs;
2. :mod:`.steps`: whole control steps (Fuzzy-PID, VUFC-ADRC with level
   grading) and the ADRC alone beside pyadrc's discrete linear ADRC;
3.-5. :mod:`.graph`: the node graph in lockstep and in real time beside a
   bare two-process rclpy ping-pong (:mod:`.pingpong`) with the same
   messages and QoS, the recorder's lossless message rate and every
   process's peak memory;
6. :mod:`.offline`: ``udv levels train`` and ``udv sim walking`` wall times.

Every figure is a median with its spread: per-call figures (sections 1-2)
are thread CPU time over many short passes, spread = interquartile range
(their wall-clock medians are in ``results.json``); the rest are wall clock
over repeated runs, spread = max - min; the core count and the load are printed; figures are only compared
within one run. The table goes to stdout and, with the raw figures,
to ``bench/results.json``. Peer libraries (pyfuzzylite, pyadrc) are optional:
``make bench`` installs them from ``requirements-bench.txt``; without them
their columns say "not installed".
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, NamedTuple

__all__ = ["Peer", "Row", "Timing", "cpu_times", "iqr", "median_spread", "percentile", "reference_loop_s",
           "steal_share", "time_per_call"]


@dataclass
class Peer:
    """A figure the project's is compared with, measured in the same run.

    ``ratio`` reads like the target: > 1 means the project is better (a
    speed-up, or the share of a bound when ``ratio_is_share``).
    """

    name: str
    value: float | None
    unit: str
    spread: float | None = None
    ratio: float | None = None
    note: str = ""


@dataclass
class Row:
    """One line of the results table: the project's figure (median, spread),
    its peers, the target and whether it holds (``met`` None: no target)."""

    section: int
    item: str
    value: float | None
    unit: str
    spread: float | None = None
    peers: list[Peer] = field(default_factory=list)
    target: str = ""
    met: bool | None = None
    note: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def median_spread(values: Sequence[float]) -> tuple[float, float]:
    """``(median, max - min)``."""
    if not values:
        raise ValueError("no values")
    return statistics.median(values), max(values) - min(values)


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q``-th percentile (0-100), nearest rank on the sorted values."""
    if not values:
        raise ValueError("no values")
    s = sorted(values)
    k = min(len(s) - 1, max(0, math.ceil(q / 100.0 * len(s)) - 1))
    return s[k]


class Timing(NamedTuple):
    """Seconds per call: thread CPU time (median, interquartile range) and
    the wall-clock median of the same passes."""

    median: float
    spread: float
    wall: float


def time_per_call(fn: Callable[..., Any], args_list: Sequence[tuple], repeats: int = 3,
                  setup: Callable[[], Any] | None = None, chunk: int = 100) -> Timing:
    """Per-call cost of ``fn(*args)`` over ``args_list``.

    Each repeat runs ``setup()`` (untimed; e.g. a controller reset, so that
    stamps never go backwards) and then the whole argument list in order,
    timing every ``chunk`` consecutive calls as one pass, on the thread's CPU
    clock (``time.thread_time``: what the call costs, not how long it waited
    for a core on a shared machine) and on the wall clock. The median over
    all passes, with their interquartile range as the spread, keeps a pass
    that the scheduler interrupted from moving the figure.
    """
    cpu, wall = [], []
    n = len(args_list)
    chunk = max(1, min(chunk, n))
    for _ in range(repeats):
        if setup is not None:
            setup()
        for c0 in range(0, n - chunk + 1, chunk):
            part = args_list[c0:c0 + chunk]
            w0 = time.perf_counter()
            t0 = time.thread_time()
            for a in part:
                fn(*a)
            cpu.append((time.thread_time() - t0) / chunk)
            wall.append((time.perf_counter() - w0) / chunk)
    return Timing(statistics.median(cpu), iqr(cpu), statistics.median(wall))


def iqr(values: Sequence[float]) -> float:
    """Interquartile range (0 for fewer than two values)."""
    if len(values) < 2:
        return 0.0
    q = statistics.quantiles(values, n=4)
    return q[2] - q[0]


#: The fields of ``/proc/stat``'s ``cpu`` line that add up to the machine's time (guest time
#: is inside user already): user, nice, system, idle, iowait, irq, softirq, steal.
_CPU_FIELDS = 8


def cpu_times(stat: str | None = None) -> tuple[int, ...] | None:
    """The machine's CPU time counters, in clock ticks (the first :data:`_CPU_FIELDS` of
    ``/proc/stat``'s ``cpu`` line, or of ``stat``'s); None where there is no ``/proc/stat``."""
    if stat is None:
        try:
            with open("/proc/stat") as f:
                stat = f.readline()
        except OSError:
            return None
    fields = stat.split()
    if not fields or fields[0] != "cpu" or len(fields) < 1 + _CPU_FIELDS:
        raise ValueError(f"not a /proc/stat cpu line: {stat[:80]!r}")
    return tuple(int(x) for x in fields[1:1 + _CPU_FIELDS])


def steal_share(before: tuple[int, ...] | None, after: tuple[int, ...] | None) -> float | None:
    """Share of the busy time between two :func:`cpu_times` readings that the hypervisor took
    ("steal": a virtual core that wanted to run while the host ran something else):
    steal / (every field but idle and iowait). On a shared virtual machine the time figures
    measured meanwhile are not the software's alone (it does not say by how much they moved:
    a stolen slice can delay a whole chain of waiting processes); 0 on bare metal; None
    without readings or without busy time."""
    if before is None or after is None:
        return None
    d = [b - a for a, b in zip(before, after)]
    busy = sum(d) - d[3] - d[4]
    return d[7] / busy if busy > 0 else None


def reference_loop_s(n: int = 2_000_000, repeats: int = 5) -> float:
    """Thread CPU time of a fixed pure-Python loop (``n`` integer additions), median of
    ``repeats``: the machine's own speed, printed with every table so that tables of different
    machines can be told apart (the per-call figures of sections 1-2 and the offline commands
    scale with it; the graph's figures with the cores and the middleware too)."""
    def loop() -> int:
        x = 0
        for i in range(n):
            x += i
        return x

    times = []
    for _ in range(repeats):
        t0 = time.thread_time()
        loop()
        times.append(time.thread_time() - t0)
    return statistics.median(times)
