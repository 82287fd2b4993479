"""Reading recorded runs: rosbag2 MCAP directories, decoded with rosbags.

Used by ``udv launch``'s summary, ``udv bag info``, ``udv bag repair`` and
by the tests that compare the node graph with the library loop. Decoding
uses the definitions embedded in the bag, so a bag from another machine or
version reads the same. Writing and repair live in
:mod:`udv_supervisor.mcap_bag`.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from udv_msgs_py import convert
from udv_steering_ctrl.controller import STATE_LABELS


from udv_supervisor.mcap_bag import BagError, RepairReport, repair as _repair

__all__ = ["BagError", "bag_metadata", "info", "info_text", "read_topics", "repair", "summarize", "topic_counts"]


@contextlib.contextmanager
def _reader(path: Path):
    """An open rosbags Reader; any failure, opening or reading, is a BagError."""
    from rosbags.rosbag2 import Reader

    path = Path(path)
    if not path.is_dir():
        raise BagError(f"{path}: not a directory")
    if not (path / "metadata.yaml").exists():
        hint = (f"; a bag cut short by a crash: run 'udv bag repair {path}'" if any(path.glob("*.mcap"))
                else " (not a rosbag2 bag, or not closed)")
        raise BagError(f"{path}: no metadata.yaml{hint}")
    try:
        with Reader(path) as reader:
            yield reader
    except BagError:
        raise
    except Exception as exc:  # rosbags raises several kinds; all mean "unreadable"
        raise BagError(f"{path}: unreadable bag: {exc}") from exc


def repair(path: Path, out: Path | None = None) -> RepairReport:
    """``udv bag repair``: a valid bag from what a crash left; then checked with rosbags."""
    rep = _repair(Path(path), Path(out) if out is not None else None)
    with _reader(rep.output) as reader:  # the result must open where the user will open it
        n = sum(c.msgcount for c in reader.connections)
    if n != rep.messages:
        raise BagError(f"{rep.output}: repaired bag reads back {n} messages, wrote {rep.messages}")
    return rep


def read_topics(path: Path, topics: Iterable[str]) -> dict[str, list[tuple[int, object]]]:
    """``{topic: [(log_time_ns, message), ...]}`` for the given topics."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    want = set(topics)
    out: dict[str, list] = {t: [] for t in want}
    with _reader(path) as reader:
        conns = [c for c in reader.connections if c.topic in want]
        if not conns:  # rosbags reads an empty list as "every connection"
            return out
        for conn, ns, raw in reader.messages(connections=conns):
            out[conn.topic].append((ns, store.deserialize_cdr(raw, conn.msgtype)))
    return out


def topic_counts(path: Path) -> dict[str, int]:
    """``{topic: message count}`` of the bag, from its metadata."""
    with _reader(path) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def bag_metadata(path: Path) -> dict:
    """The ``rosbag2_bagfile_information`` of the bag's ``metadata.yaml``, or {} when there is
    none or it cannot be read."""
    import yaml

    try:
        meta = yaml.safe_load((Path(path) / "metadata.yaml").read_text())
        info = meta["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError):
        return {}
    return info if isinstance(info, dict) else {}


def topic_spans(path: Path) -> dict[str, tuple[int, int]]:
    """``{topic: (first, last)}`` log times [ns] of each topic's messages in the bag's MCAP files
    (those ``metadata.yaml`` lists), read through the files' chunk indexes: the first and the
    last message of each topic, not the whole bag. Empty when a file has no summary to seek with
    (then nothing is known per topic)."""
    from mcap.reader import make_reader

    path = Path(path)
    spans: dict[str, tuple[int, int]] = {}
    for name in bag_metadata(path).get("relative_file_paths") or []:
        with open(path / name, "rb") as fh:
            reader = make_reader(fh)
            summary = reader.get_summary()
            if summary is None or not summary.chunk_indexes:
                return {}
            for topic in sorted({c.topic for c in summary.channels.values()}):
                first = next(reader.iter_messages(topics=[topic]), None)
                last = next(reader.iter_messages(topics=[topic], reverse=True), None)
                if first is None or last is None:
                    continue
                a, b = first[2].log_time, last[2].log_time
                if topic in spans:
                    a, b = min(a, spans[topic][0]), max(b, spans[topic][1])
                spans[topic] = (a, b)
    return spans


def count_across_restarts(counts: Iterable[int]) -> int:
    """The total of a counter a node reports again and again (``/diagnostics``), across the
    restarts of the node: a respawned instance counts from 0 again, so a fall starts a new
    instance whose count adds to the ones before."""
    total = prev = 0
    for n in counts:
        if n < prev:
            total += prev
        prev = n
    return total + prev


def retunes(reports: Iterable[tuple[str, dict[str, str]]]) -> dict[str, dict]:
    """The nodes whose parameters were set while they ran (``udv_msgs_py.node_tools.Retuning``),
    from their ``/diagnostics`` reports in bag order (``(status name, key-values)``):
    ``{node: {"count": n, "latest": {parameter: "value at t=..."}}}``, the nodes with a retune
    only; ``count`` over the node's instances (:func:`count_across_restarts`)."""
    counts: dict[str, list[int]] = {}
    latest: dict[str, dict[str, str]] = {}
    for name, values in reports:
        n = values.get("retunes", "")
        if n.isdigit():
            counts.setdefault(name, []).append(int(n))
        latest.setdefault(name, {}).update({k[len("retuned."):]: v for k, v in values.items()
                                            if k.startswith("retuned.")})
    out = {}
    for name in sorted(set(counts) | set(latest)):
        n = count_across_restarts(counts.get(name, []))
        if n or latest.get(name):
            out[name] = {"count": n, "latest": dict(sorted(latest.get(name, {}).items()))}
    return out


def info(path: Path) -> dict:
    """What ``udv bag info`` prints: topics, types, counts, when each topic was published and at
    what rate (its count over its own first-to-last span: a topic of one phase shows the rate it
    ran at, not its share of the whole bag), duration, modes."""
    path = Path(path)
    with _reader(path) as reader:
        start, end = reader.start_time, reader.end_time
        dur = max(end - start, 0) * 1e-9
        conns = [(c.topic, c.msgtype, c.msgcount) for c in reader.connections]
        storage = reader.metadata.get("storage_identifier", "") if hasattr(reader, "metadata") else ""
    try:
        spans = topic_spans(path)
    except Exception:  # rosbags read it: the counts stand, the spans are unknown
        spans = {}
    topics = []
    for topic, msgtype, count in conns:
        t = {"topic": topic, "type": msgtype, "count": count, "first_s": None, "last_s": None,
             "rate_hz": (count / dur) if dur > 0 else 0.0}  # without its span: over the whole bag
        if topic in spans:
            a, b = spans[topic]
            t["first_s"], t["last_s"] = (a - start) * 1e-9, (b - start) * 1e-9
            t["rate_hz"] = (count - 1) / ((b - a) * 1e-9) if count > 1 and b > a else 0.0
        topics.append(t)
    timeline = []
    data = read_topics(path, ["/udv/mode_transitions"])
    for ns, m in data["/udv/mode_transitions"]:
        timeline.append({"t_s": (ns - start) * 1e-9, "transition": m.data})
    return {"path": str(path), "storage": storage or "mcap", "start_ns": start, "duration_s": dur,
            "messages": sum(t["count"] for t in topics), "topics": sorted(topics, key=lambda t: t["topic"]),
            "mode_timeline": timeline}


def info_text(d: dict) -> str:
    """The text ``udv bag info`` prints of an :func:`info` dict: topic table, then mode timeline."""
    lines = [f"bag:       {d['path']}", f"duration:  {d['duration_s']:.3f} s", f"messages:  {d['messages']}",
             "", f"{'topic':34s} {'type':38s} {'count':>8s} {'rate Hz':>9s} {'from s':>8s} {'to s':>8s}"]
    for t in d["topics"]:
        span = (f" {t['first_s']:8.3f} {t['last_s']:8.3f}" if t.get("first_s") is not None else f" {'-':>8s} {'-':>8s}")
        lines.append(f"{t['topic']:34s} {t['type']:38s} {t['count']:8d} {t['rate_hz']:9.1f}{span}")
    lines.append("(rate: a topic's messages over its own first-to-last span)")
    lines += ["", "mode timeline:"]
    lines += [f"  {e['t_s']:9.3f} s  {e['transition']}" for e in d["mode_timeline"]] or ["  (no transitions)"]
    return "\n".join(lines)


@dataclass
class RunSummary:
    """What :func:`summarize` reads of a recorded run: its transitions and modes, the steering
    gain ``K`` (first, last and its series), the X slider's range [m] and the counts per topic."""

    transitions: list[str]
    #: When the supervisor made each of ``transitions``, in seconds from the bag's start (its
    #: ``t=`` is sim time in lockstep but the wall clock's epoch in real time); for a text that
    #: does not parse, when the recorder got it.
    transition_times_s: list[float]
    mode_sequence: list[int]
    #: ``(t, target mode)`` of each transition, ``t`` the supervisor's step time [s] (sim time in
    #: lockstep: the scenario's own clock, as its segments are; ``scenarios.segment_faults``).
    mode_changes: list[tuple[float, int]]
    K_before: float | None
    K_after: float | None
    slider_x_min: float
    slider_x_max: float
    slider_x_final: float
    duration_s: float
    K_t: np.ndarray
    K: np.ndarray
    counts: dict[str, int]


def summarize(path: Path) -> RunSummary:
    """The :class:`RunSummary` of a recorded run (what ``udv launch`` prints after it)."""
    data = read_topics(path, ["/udv/mode_transitions", "/udv/steering_ctrl/state",
                              "/udv/slider/joint_states", "/udv/mode"])
    with _reader(path) as reader:
        start = reader.start_time
    transitions = [m.data for _ns, m in data["/udv/mode_transitions"]]
    modes = [int(m.data) for _ns, m in data["/udv/mode"]]
    records, transition_times = [], []
    for ns, m in data["/udv/mode_transitions"]:
        try:
            r = convert.transition_from_text(m.data)
        except convert.BadMessage:  # timed by when the recorder got it
            transition_times.append((ns - start) * 1e-9)
            continue
        records.append(r)
        transition_times.append(r.t - start * 1e-9)
    seq = [records[0].source] + [r.target for r in records] if records else modes[:1]
    iK = STATE_LABELS.index("K")
    it = STATE_LABELS.index("t")
    st = data["/udv/steering_ctrl/state"]
    K_t = np.array([m.data[it] for _ns, m in st])
    K = np.array([m.data[iK] for _ns, m in st])
    xs = np.array([m.position[0] for _ns, m in data["/udv/slider/joint_states"]])
    times = [ns for ns, _m in data["/udv/slider/joint_states"]]
    return RunSummary(transitions, transition_times, seq, [(r.t, r.target) for r in records], float(K[0]) if len(K) else None, float(K[-1]) if len(K) else None,
                      float(xs.min()) if len(xs) else 0.0, float(xs.max()) if len(xs) else 0.0,
                      float(xs[-1]) if len(xs) else 0.0,
                      (times[-1] - times[0]) * 1e-9 if len(times) > 1 else 0.0, K_t, K, topic_counts(path))
