"""Crash-safe rosbag2 MCAP bags, and the repair of what a crash left behind.

Pure module (no rclpy): the recorder node feeds it CDR bytes, ``udv bag
repair`` uses it offline, and the unit tests drive both without ROS.

**Writing** (:class:`BagWriter`). A rosbag2 directory: ``<name>.mcap`` plus
``metadata.yaml`` (version 9, storage identifier ``mcap``). The MCAP is the
standard rosbag2 layout that rosbags, the mcap reader with
mcap-ros2-support and Foxglove read: profile ``ros2``, one schema per type
(encoding ``ros2msg``, the full message definition with its dependencies,
as rosbags and rosbag2 embed it), one channel per topic (message encoding
``cdr``, metadata ``offered_qos_profiles`` as YAML and ``topic_type_hash``),
chunks with message indexes, summary with chunk indexes and statistics, and
a ``rosbag2`` metadata record holding the serialised ``metadata.yaml``.

Crash safety: messages go into small chunks (``chunk_bytes``); the open chunk
is closed and handed to the operating system (``flush``, no fsync) as soon
as it is ``flush_period_s`` old in wall time or spans ``flush_period_s`` of
log time, whichever comes first, and :meth:`BagWriter.tick` does the same
when no message arrives. A SIGKILL therefore loses at most the open chunk:
under ``flush_period_s`` of data (plus whatever the process had not yet
received). The summary, footer and ``metadata.yaml`` come on
:meth:`BagWriter.close`; what a killed writer leaves (a data section without
summary, footer or ``metadata.yaml``) is turned back into a bag by
:func:`repair`.

**Repair** (:func:`repair`). Scans the MCAP data section record by record,
keeps every complete message whose channel is known (inside complete
chunks, and the complete records of a cut-off last chunk), and writes them
into a new MCAP file with a fresh summary and ``metadata.yaml``. The
original file is never modified: by default the repaired bag is written
into the same directory as ``<stem>.repaired.mcap`` plus ``metadata.yaml``
(the directory becomes a valid bag; the cut-off file stays beside it,
untouched), or into a new directory with ``out=``.
"""

from __future__ import annotations

import contextlib
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from importlib.metadata import version
from pathlib import Path
from typing import Callable, Iterable, Iterator

import yaml

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"
#: Defaults of the recorder: 64 KiB chunks, closed at the latest after 50 ms.
CHUNK_BYTES = 64 * 1024
FLUSH_PERIOD_S = 0.05
ROS_DISTRO = "jazzy"
#: What a repaired MCAP file is called next to the original.
REPAIRED_SUFFIX = ".repaired.mcap"

_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_OP_DATA_END = 0x0F


class BagError(ValueError):
    """A directory or file that is not a readable (or repairable) rosbag2 bag."""


# -- message definitions and QoS ---------------------------------------------------

def message_definition(type_name: str) -> tuple[str, str]:
    """``(definition, RIHS01 hash)`` of a ROS 2 Jazzy type, as rosbags embeds it.

    The definition is the ``.msg`` text followed by every dependency after an
    ``=====...`` line and ``MSG: pkg/msg/Type``: what rosbag2 writes and what
    mcap-ros2-support and Foxglove parse.
    """
    store = _typestore()
    try:
        text, _ = store.generate_msgdef(type_name, ros_version=2)
        return text, store.hash_rihs01(type_name)
    except Exception as exc:  # rosbags raises its own TypesysError
        raise BagError(f"unknown message type {type_name!r} (ROS 2 Jazzy): {exc}") from exc


_STORE = None


def _typestore():
    global _STORE
    if _STORE is None:
        from rosbags.typesys import Stores, get_typestore

        _STORE = get_typestore(Stores.ROS2_JAZZY)
    return _STORE


def qos_profile_dict(history: str = "keep_last", depth: int = 10, reliability: str = "reliable",
                     durability: str = "volatile", liveliness: str = "system_default",
                     deadline_ns: int = 0, lifespan_ns: int = 0, lease_ns: int = 0) -> dict:
    """One offered QoS profile as rosbag2 (metadata version 9) stores it."""
    def t(ns: int) -> dict:
        return {"sec": int(ns // 1_000_000_000), "nsec": int(ns % 1_000_000_000)}

    return {"history": history, "depth": int(depth), "reliability": reliability, "durability": durability,
            "deadline": t(deadline_ns), "lifespan": t(lifespan_ns), "liveliness": liveliness,
            "liveliness_lease_duration": t(lease_ns), "avoid_ros_namespace_conventions": False}


def qos_yaml(profiles: list[dict]) -> str:
    """The channel-metadata string ``offered_qos_profiles`` (YAML list)."""
    return yaml.safe_dump(list(profiles), default_flow_style=False).strip() if profiles else ""


def parse_qos_yaml(text: str) -> list[dict]:
    """The profiles of an ``offered_qos_profiles`` string; ``[]`` when empty or not a YAML list."""
    if not text:
        return []
    try:
        out = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    return out if isinstance(out, list) else []


# -- writing -------------------------------------------------------------------------

@dataclass
class _Chan:
    id: int
    topic: str
    type_name: str
    metadata: dict[str, str]
    count: int = 0


class BagWriter:
    """A rosbag2 MCAP bag that survives SIGKILL up to ``flush_period_s`` of data.

    ``directory`` must not exist (rosbag2 never overwrites); with
    ``mcap_name`` the MCAP file gets another name (repair writes
    ``<stem>.repaired.mcap`` into an existing directory).
    """

    def __init__(self, directory: Path, *, chunk_bytes: int = CHUNK_BYTES, flush_period_s: float = FLUSH_PERIOD_S,
                 compression: str = "none", clock: Callable[[], float] = time.monotonic,
                 mcap_name: str | None = None, allow_existing_dir: bool = False) -> None:
        from mcap.writer import CompressionType, Writer

        self.dir = Path(directory)
        if self.dir.exists() and not allow_existing_dir:
            raise FileExistsError(f"bag directory {self.dir} already exists (a bag is never overwritten)")
        if compression not in ("none", "zstd", "lz4"):
            raise ValueError(f"compression must be none, zstd or lz4, not {compression!r}")
        self.dir.mkdir(parents=True, exist_ok=allow_existing_dir)
        self.path = self.dir / (mcap_name or f"{self.dir.name}.mcap")
        self._file = open(self.path, "xb")
        self._w = Writer(self._file, chunk_size=chunk_bytes,
                         compression={"none": CompressionType.NONE, "zstd": CompressionType.ZSTD,
                                      "lz4": CompressionType.LZ4}[compression])
        self._w.start(profile=PROFILE, library=f"udv_supervisor.mcap_bag (mcap-python {version('mcap')})")
        self.flush_period_s = flush_period_s
        self._clock = clock
        self._schemas: dict[tuple[str, str, bytes], int] = {}
        self.channels: dict[int, _Chan] = {}
        self._by_topic: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self._chunk_open_wall: float | None = None
        self._chunk_first_ns: int | None = None
        self.flushes = 0
        self.closed = False

    # channels
    def add_channel(self, topic: str, type_name: str, schema_encoding: str, schema_data: bytes,
                    message_encoding: str = "cdr", metadata: dict[str, str] | None = None) -> int:
        """A channel with an explicit schema (repair copies the original's)."""
        if topic in self._by_topic:
            raise ValueError(f"topic {topic} added twice")
        key = (type_name, schema_encoding, bytes(schema_data))
        sid = self._schemas.get(key)
        if sid is None:
            sid = self._w.register_schema(type_name, schema_encoding, bytes(schema_data))
            self._schemas[key] = sid
        md = dict(metadata or {})
        cid = self._w.register_channel(topic, message_encoding, sid, md)
        self.channels[cid] = _Chan(cid, topic, type_name, md)
        self._by_topic[topic] = cid
        return cid

    def add_topic(self, topic: str, type_name: str, offered_qos_profiles: list[dict] | None = None,
                  msgdef: str | None = None, rihs01: str | None = None) -> int:
        """A ROS 2 topic: definition embedded, offered QoS in the channel metadata."""
        if msgdef is None or rihs01 is None:
            d, h = message_definition(type_name)
            msgdef = d if msgdef is None else msgdef
            rihs01 = h if rihs01 is None else rihs01
        md = {"offered_qos_profiles": qos_yaml(offered_qos_profiles or []), "topic_type_hash": rihs01}
        return self.add_channel(topic, type_name, "ros2msg", msgdef.encode(), "cdr", md)

    def channel_id(self, topic: str) -> int | None:
        """The channel id of ``topic``; None before it is added."""
        return self._by_topic.get(topic)

    # messages
    def write(self, channel_id: int, log_time_ns: int, data: bytes, sequence: int = 0,
              publish_time_ns: int | None = None) -> None:
        """Add one message; closes and flushes the chunk when it is due."""
        if self.closed:
            raise ValueError("bag already closed")
        ch = self.channels[channel_id]
        self._w.add_message(channel_id, log_time_ns, bytes(data),
                            log_time_ns if publish_time_ns is None else publish_time_ns, sequence & 0xFFFFFFFF)
        ch.count += 1
        self.start_ns = log_time_ns if self.start_ns is None else min(self.start_ns, log_time_ns)
        self.end_ns = log_time_ns if self.end_ns is None else max(self.end_ns, log_time_ns)
        if self._chunk_open_wall is None:
            self._chunk_open_wall = self._clock()
            self._chunk_first_ns = log_time_ns
        elif abs(log_time_ns - self._chunk_first_ns) >= self.flush_period_s * 1e9:
            self.flush()
            return
        self.tick()

    def tick(self) -> bool:
        """Flush if the open chunk is older than ``flush_period_s``; call regularly."""
        opened = self._chunk_open_wall
        if not self.closed and opened is not None and self._clock() - opened >= self.flush_period_s:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Close the open chunk and hand everything to the operating system."""
        self._w.flush()
        self._chunk_open_wall = None
        self._chunk_first_ns = None
        self.flushes += 1

    @property
    def message_count(self) -> int:
        """Messages written so far, all channels."""
        return sum(c.count for c in self.channels.values())

    def counts(self) -> dict[str, int]:
        """``{topic: messages written}``."""
        return {c.topic: c.count for c in self.channels.values()}

    def metadata(self, custom_data: dict[str, str] | None = None) -> dict:
        """The ``metadata.yaml`` content (rosbag2 version 9)."""
        start = self.start_ns or 0
        dur = (self.end_ns - self.start_ns) if self.start_ns is not None else 0
        n = self.message_count
        topics = []
        for c in self.channels.values():
            topics.append({"topic_metadata": {
                "name": c.topic, "type": c.type_name, "serialization_format": "cdr",
                "offered_qos_profiles": parse_qos_yaml(c.metadata.get("offered_qos_profiles", "")),
                "type_description_hash": c.metadata.get("topic_type_hash", "")}, "message_count": c.count})
        return {"rosbag2_bagfile_information": {
            "version": 9, "storage_identifier": "mcap", "relative_file_paths": [self.path.name],
            "duration": {"nanoseconds": dur}, "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": n, "topics_with_message_count": topics,
            "compression_format": "", "compression_mode": "",
            "files": [{"path": self.path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": dur}, "message_count": n}],
            "custom_data": dict(custom_data) if custom_data else None, "ros_distro": ROS_DISTRO}}

    def close(self, custom_data: dict[str, str] | None = None) -> Path:
        """Summary, footer, fsync, then ``metadata.yaml`` (atomically). Returns its path."""
        if self.closed:
            return self.dir / "metadata.yaml"
        self.closed = True
        meta = self.metadata(custom_data)
        info = yaml.safe_dump(meta["rosbag2_bagfile_information"], default_flow_style=False)
        self._w.add_metadata("rosbag2", {"serialized_metadata": info, "ROS_DISTRO": ROS_DISTRO})
        self._w.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        target = self.dir / "metadata.yaml"
        tmp = self.dir / "metadata.yaml.tmp"
        tmp.write_text(yaml.safe_dump(meta, default_flow_style=False))
        os.replace(tmp, target)
        return target

    def abort(self) -> None:
        """Close the file without summary (what a crash leaves): after a write error (also one
        in :meth:`close`), and in tests. Closing flushes what is buffered, which may fail the
        same way: that error is dropped (the file is closed all the same), since what is lost
        is what a crash would lose."""
        self.closed = True
        if not self._file.closed:
            with contextlib.suppress(OSError):
                self._file.close()


# -- scanning (repair) ---------------------------------------------------------------

@dataclass
class ScanResult:
    """What a linear scan of one MCAP file found."""

    path: Path
    schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)  # id -> (name, encoding, data)
    channels: dict[int, tuple[str, int, str, dict[str, str]]] = field(default_factory=dict)  # topic, sid, enc, md
    messages: list[tuple[int, int, int, int, bytes]] = field(default_factory=list)  # cid, seq, log, pub, data
    complete: bool = False  # a DataEnd or footer was reached
    valid_bytes: int = 0  # where the last complete record ends
    size: int = 0
    partial_chunk_messages: int = 0  # recovered from a cut-off last chunk
    bad_chunks: int = 0  # complete chunks that failed their CRC or decompression
    orphans: int = 0  # messages whose channel record was lost


class _Cut(Exception):
    """The data ends inside a record."""


def _str(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise _Cut()
    return buf[pos:pos + n].decode(), pos + n


def _bytes(buf: bytes, pos: int, width: str = "<I") -> tuple[bytes, int]:
    (n,) = struct.unpack_from(width, buf, pos)
    pos += struct.calcsize(width)
    if pos + n > len(buf):
        raise _Cut()
    return buf[pos:pos + n], pos + n


def _map(buf: bytes) -> dict[str, str]:
    out, pos = {}, 0
    while pos < len(buf):
        k, pos = _str(buf, pos)
        v, pos = _str(buf, pos)
        out[k] = v
    return out


def _records(buf: bytes, start: int = 0) -> Iterator[tuple[int, bytes, int]]:
    """``(opcode, content, end)`` of every complete record; stops at a cut."""
    pos = start
    while pos + 9 <= len(buf):
        op = buf[pos]
        (n,) = struct.unpack_from("<Q", buf, pos + 1)
        if pos + 9 + n > len(buf):
            return
        yield op, buf[pos + 9:pos + 9 + n], pos + 9 + n
        pos += 9 + n


def _decompress_partial(compression: str, data: bytes) -> bytes:
    """As much of a cut-off compressed chunk as can be decoded."""
    if compression == "":
        return data
    try:
        if compression == "zstd":
            import zstandard

            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        if compression == "lz4":
            import lz4.frame

            return lz4.frame.LZ4FrameDecompressor().decompress(data)
    except Exception:
        return b""
    return b""


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise BagError(f"unsupported chunk compression {compression!r}")


def _inner(res: ScanResult, buf: bytes) -> int:
    """Schemas, channels and messages of a chunk's records; messages found."""
    n = 0
    for op, c, _end in _records(buf):
        try:
            if op == _OP_MESSAGE:
                cid, seq, log, pub = struct.unpack_from("<HIQQ", c, 0)
                res.messages.append((cid, seq, log, pub, c[22:]))
                n += 1
            else:
                _definition(res, op, c)
        except (struct.error, _Cut, UnicodeDecodeError):
            break
    return n


def _definition(res: ScanResult, op: int, c: bytes) -> None:
    if op == _OP_SCHEMA:
        (sid,) = struct.unpack_from("<H", c, 0)
        name, p = _str(c, 2)
        enc, p = _str(c, p)
        data, p = _bytes(c, p)
        res.schemas[sid] = (name, enc, data)
    elif op == _OP_CHANNEL:
        cid, sid = struct.unpack_from("<HH", c, 0)
        topic, p = _str(c, 4)
        enc, p = _str(c, p)
        md, p = _bytes(c, p)
        res.channels[cid] = (topic, sid, enc, _map(md))


def scan_mcap(path: Path) -> ScanResult:
    """Every complete record of an MCAP file, complete or cut off."""
    path = Path(path)
    buf = path.read_bytes()
    res = ScanResult(path, size=len(buf))
    if len(buf) < len(MAGIC) or buf[:len(MAGIC)] != MAGIC:
        raise BagError(f"{path}: not an MCAP file (no MCAP magic)" if buf else f"{path}: empty file")
    pos = len(MAGIC)
    res.valid_bytes = pos
    first = True
    for op, c, end in _records(buf, pos):
        if first:
            if op != _OP_HEADER:
                raise BagError(f"{path}: MCAP without a header record")
            prof, _ = _str(c, 0)
            if prof != PROFILE:
                raise BagError(f"{path}: MCAP profile {prof!r}, not a ROS 2 (rosbag2) bag")
            first = False
        elif op in (_OP_DATA_END, _OP_FOOTER):
            res.complete = True
            res.valid_bytes = end
            break
        elif op == _OP_CHUNK:
            try:
                _s, _e, size, crc = struct.unpack_from("<QQQI", c, 0)
                comp, p = _str(c, 28)
                data, p = _bytes(c, p, "<Q")
                raw = _decompress(comp, data, size)
                if len(raw) != size or (crc and zlib.crc32(raw) != crc):
                    raise ValueError("chunk CRC or size mismatch")
            except Exception:
                res.bad_chunks += 1
                res.valid_bytes = end
                continue
            _inner(res, raw)
        elif op == _OP_MESSAGE:
            cid, seq, log, pub = struct.unpack_from("<HIQQ", c, 0)
            res.messages.append((cid, seq, log, pub, c[22:]))
        else:
            try:
                _definition(res, op, c)
            except (struct.error, _Cut, UnicodeDecodeError):
                break
        res.valid_bytes = end
    if first:
        raise BagError(f"{path}: MCAP file cut off before its header")
    if not res.complete and res.valid_bytes < len(buf):
        # The last record is cut off: if it is a chunk, keep its complete records.
        tail = buf[res.valid_bytes:]
        if tail[0] == _OP_CHUNK and len(tail) > 9 + 28:
            try:
                comp, p = _str(tail, 9 + 28)
                (_n,) = struct.unpack_from("<Q", tail, p)
                res.partial_chunk_messages = _inner(res, _decompress_partial(comp, tail[p + 8:]))
            except (struct.error, _Cut, UnicodeDecodeError):
                pass
    known = set(res.channels)
    before = len(res.messages)
    res.messages = [m for m in res.messages if m[0] in known]
    res.orphans = before - len(res.messages)
    return res


# -- repair --------------------------------------------------------------------------

@dataclass
class RepairReport:
    """What :func:`repair` did: the source, the repaired bag, each file's scan and the counts per topic."""

    source: Path
    output: Path  # the directory that is now a valid bag
    mcap: Path
    files: list[ScanResult]
    counts: dict[str, int]
    messages: int
    start_ns: int | None
    end_ns: int | None

    def text(self) -> str:
        """What ``udv bag repair`` prints: each file's state, the messages recovered per topic."""
        lines = [f"repaired {self.source} -> {self.mcap} (+ {self.output / 'metadata.yaml'})"]
        for f in self.files:
            state = "complete (had a footer)" if f.complete else (
                f"cut off: {f.size - f.valid_bytes} trailing bytes of an incomplete record dropped")
            lines.append(f"  {f.path.name}: {f.size} bytes, {state}")
            if f.partial_chunk_messages:
                lines.append(f"    {f.partial_chunk_messages} messages recovered from the cut-off last chunk")
            if f.bad_chunks:
                lines.append(f"    {f.bad_chunks} corrupt chunk(s) skipped")
            if f.orphans:
                lines.append(f"    {f.orphans} messages dropped: their channel record was lost")
        dur = (self.end_ns - self.start_ns) * 1e-9 if self.start_ns is not None else 0.0
        lines.append(f"  {self.messages} messages on {len(self.counts)} topics, {dur:.3f} s")
        for t, n in sorted(self.counts.items()):
            lines.append(f"    {t:34s} {n:8d}")
        lines.append("  the original file(s) are unchanged")
        return "\n".join(lines)


def _sources(src: Path) -> list[Path]:
    if not src.exists():
        raise BagError(f"{src}: does not exist")
    if not src.is_dir():
        raise BagError(f"{src}: not a directory (a rosbag2 bag is a directory)")
    entries = list(src.iterdir())
    if not entries:
        raise BagError(f"{src}: empty directory (nothing to repair)")
    meta = src / "metadata.yaml"
    if meta.exists():
        try:
            info = (yaml.safe_load(meta.read_text()) or {}).get("rosbag2_bagfile_information", {})
        except (yaml.YAMLError, AttributeError, UnicodeDecodeError):
            info = {}
        sid = info.get("storage_identifier") if isinstance(info, dict) else None
        if sid and sid != "mcap":
            raise BagError(f"{src}: storage {sid!r}; only MCAP bags can be repaired")
    files = sorted(p for p in entries if p.suffix == ".mcap" and not p.name.endswith(REPAIRED_SUFFIX))
    if not files:
        raise BagError(f"{src}: no .mcap file (not a rosbag2 MCAP bag)")
    return files


def repair(src: Path, out: Path | None = None) -> RepairReport:
    """Rebuild a valid bag from what is left in ``src``; the originals stay as they are.

    ``out=None``: ``src/<stem>.repaired.mcap`` and ``src/metadata.yaml``
    (refused when ``src`` already has a ``metadata.yaml``: nothing is ever
    overwritten). ``out``: a new bag directory.
    """
    src = Path(src)
    files = _sources(src)
    if out is None:
        if (src / "metadata.yaml").exists():
            raise BagError(f"{src}: already has a metadata.yaml; repair into a new directory with --out")
        stem = files[0].stem
        if (src / f"{stem}{REPAIRED_SUFFIX}").exists():
            raise BagError(f"{src}: {stem}{REPAIRED_SUFFIX} already exists")
    else:
        out = Path(out)
        if out.exists():
            raise BagError(f"{out}: already exists (choose a new directory)")
    scans = [scan_mcap(p) for p in files]
    if not any(s.channels for s in scans):
        raise BagError(f"{src}: no channel survived in {', '.join(p.name for p in files)}; nothing to recover")
    offline = {"flush_period_s": 1e9, "chunk_bytes": 1024 * 1024}  # no crash to fear: large chunks
    w = (BagWriter(src, mcap_name=f"{files[0].stem}{REPAIRED_SUFFIX}", allow_existing_dir=True, **offline)
         if out is None else BagWriter(out, **offline))
    try:
        topic_ids: dict[str, int] = {}
        for s in scans:
            remap: dict[int, int] = {}
            for cid, (topic, sid, enc, md) in sorted(s.channels.items()):
                if topic not in topic_ids:
                    name, senc, sdata = s.schemas.get(sid, ("", "", b""))
                    topic_ids[topic] = w.add_channel(topic, name, senc, sdata, enc, md)
                remap[cid] = topic_ids[topic]
            for cid, seq, log, pub, data in s.messages:
                w.write(remap[cid], log, data, seq, pub)
        w.close({"udv.repaired_from": ", ".join(p.name for p in files)})
    except BaseException:  # leave no half-written output behind (ours; the originals are untouched)
        w.abort()
        w.path.unlink(missing_ok=True)
        for extra in (w.dir / "metadata.yaml.tmp",) + ((w.dir / "metadata.yaml",) if out is not None else ()):
            extra.unlink(missing_ok=True)
        if out is not None and w.dir.exists() and not any(w.dir.iterdir()):
            w.dir.rmdir()
        raise
    return RepairReport(src, w.dir, w.path, scans, w.counts(), w.message_count, w.start_ns, w.end_ns)


def iter_decoded(mcap_path: Path) -> Iterable[tuple[str, int, object]]:
    """``(topic, log_time_ns, message)`` with the mcap reader and mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(mcap_path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            yield channel.topic, message.log_time, decoded
