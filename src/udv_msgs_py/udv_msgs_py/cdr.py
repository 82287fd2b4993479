"""The sensor topics' and the commands' messages read straight from their CDR bytes.

A controller subscribes raw (:class:`udv_msgs_py.frames.PartsAssembler`) and
needs a handful of fields of each message; so does the sim bridge of the two
commands (``Float64MultiArray``) that start each lockstep step. rclpy's
:func:`~rclpy.serialization.deserialize_message` builds the whole Python
message first: every nested message, stamp and array is a Python object with
checked setters, 10-20 µs a message (an IMU has seven sub-messages and three
covariance arrays). The readers here walk the same bytes with
:mod:`struct` and return named tuples (read-only) with the attribute names of
the ROS messages, so the ``convert.*_from_msg`` checks read either one.

The layout is XCDR1 (plain CDR), what Fast DDS writes for ROS 2: a 4-byte
encapsulation header (``00 01`` little-endian, ``00 00`` big-endian), then the
fields in declaration order, each primitive aligned to its size counted from
the end of that header; a string is a uint32 length that counts its NUL, the
bytes and the NUL; a sequence is a uint32 count and its elements; a fixed
array has no count. Every field is read, so a message that is cut short or
whose counts run past its end raises :class:`CdrError`, as
``deserialize_message`` refuses it (trailing bytes are ignored by both). Any
other encapsulation (XCDR2, a parameter list) raises :class:`NotPlainCdr`: the
caller decodes it with rclpy.

No rclpy import: the readers are tested field by field against rclpy's own
serialization (``tests/udv_msgs_py/test_cdr.py``).
"""

from __future__ import annotations

import struct
from collections import namedtuple
from typing import Callable, Sequence

__all__ = ["CdrError", "NotPlainCdr", "DECODERS", "imu", "joint_state", "diagnostic_array", "time_reference",
           "float64_multi_array"]


class CdrError(ValueError):
    """The bytes are not a valid serialization of the message type."""


class NotPlainCdr(CdrError):
    """An encapsulation this reader does not handle (decode with rclpy instead)."""


#: A sequence longer than this is not a sensor reading (rclpy would try to allocate it).
MAX_SEQUENCE = 1 << 16


class _Order:
    """The precompiled formats of one byte order."""

    def __init__(self, e: str) -> None:
        self.e = e
        self.u32 = struct.Struct(e + "I").unpack_from
        self.stamp = struct.Struct(e + "iI").unpack_from
        self.u32x2 = struct.Struct(e + "II").unpack_from
        self.u8 = struct.Struct(e + "B").unpack_from
        self.imu_block = struct.Struct(e + "37d").unpack_from  # orientation .. linear_acceleration_covariance
        self._doubles: dict[int, Callable] = {}

    def doubles(self, n: int) -> Callable:
        f = self._doubles.get(n)
        if f is None:
            f = struct.Struct(f"{self.e}{n}d").unpack_from
            if n <= 64:
                self._doubles[n] = f
        return f


_ORDERS = {b"\x00\x01": _Order("<"), b"\x00\x00": _Order(">")}


def _order(data: bytes) -> _Order:
    if len(data) < 12:
        raise CdrError(f"{len(data)} bytes: shorter than any message here")
    o = _ORDERS.get(bytes(data[:2]))
    if o is None:
        raise NotPlainCdr(f"encapsulation {bytes(data[:2]).hex()} is not plain CDR")
    return o


def _pad(pos: int, align: int) -> int:
    """``pos`` moved to the next multiple of ``align`` counted from the end of the 4-byte header."""
    return pos + (-(pos - 4) % align)


def _room(data: bytes, pos: int, align: int, size: int, what: str) -> int:
    """``pos`` aligned, where ``size`` bytes of ``what`` must fit in ``data``."""
    pos = _pad(pos, align)
    if pos + size > len(data):
        raise CdrError(f"cut short: {what} at offset {pos} of {len(data)}")
    return pos


def _string(o: _Order, data: bytes, pos: int) -> tuple[str, int]:
    pos = _room(data, pos, 4, 4, "a string's length")
    end = len(data)
    n = o.u32(data, pos)[0]
    pos += 4
    if n == 0:  # what some writers send for ""
        return "", pos
    if pos + n > end:
        raise CdrError(f"cut short: a string of {n} bytes at offset {pos} of {end}")
    if data[pos + n - 1] != 0:
        raise CdrError(f"a string at offset {pos} does not end with NUL")
    try:
        return bytes(data[pos:pos + n - 1]).decode("utf-8"), pos + n
    except UnicodeDecodeError as exc:
        raise CdrError(f"a string at offset {pos} is not UTF-8: {exc}") from None


def _count(o: _Order, data: bytes, pos: int) -> tuple[int, int]:
    pos = _room(data, pos, 4, 4, "a sequence's count")
    n = o.u32(data, pos)[0]
    if n > MAX_SEQUENCE:
        raise CdrError(f"a sequence of {n} elements")
    return n, pos + 4


def _doubles(o: _Order, data: bytes, pos: int) -> tuple[tuple, int]:
    n, pos = _count(o, data, pos)
    if n == 0:
        return (), pos
    pos = _room(data, pos, 8, 8 * n, f"{n} doubles")
    return o.doubles(n)(data, pos), pos + 8 * n


#: The last block of names read per (byte order, count): a topic's joint names are the same in
#: every message, and identical bytes at the same alignment decode to the same names.
_NAMES: dict[tuple[str, int], tuple[bytes, tuple[str, ...]]] = {}


def _names(o: _Order, data: bytes, pos: int, n: int) -> tuple[tuple[str, ...], int]:
    """``n`` strings from ``pos`` (just after their count, so 4-aligned)."""
    last = _NAMES.get((o.e, n))
    if last is not None and data[pos:pos + len(last[0])] == last[0]:
        return last[1], pos + len(last[0])
    start, names = pos, []
    for _ in range(n):
        name, pos = _string(o, data, pos)
        names.append(name)
    out = tuple(names)
    _NAMES[(o.e, n)] = (bytes(data[start:pos]), out)
    return out, pos


def _header(o: _Order, data: bytes) -> tuple["Header", int]:
    sec, nanosec = o.stamp(data, 4)
    frame_id, pos = _string(o, data, 12)
    return Header(Time(sec, nanosec), frame_id), pos


Time = namedtuple("Time", "sec nanosec")
Header = namedtuple("Header", "stamp frame_id")
Vector3 = namedtuple("Vector3", "x y z")
Quaternion = namedtuple("Quaternion", "x y z w")
Imu = namedtuple("Imu", "header orientation orientation_covariance angular_velocity angular_velocity_covariance "
                 "linear_acceleration linear_acceleration_covariance")
JointState = namedtuple("JointState", "header name position velocity effort")
KeyValue = namedtuple("KeyValue", "key value")
DiagnosticStatus = namedtuple("DiagnosticStatus", "level name message hardware_id values")
DiagnosticArray = namedtuple("DiagnosticArray", "header status")
TimeReference = namedtuple("TimeReference", "header time_ref source")
MultiArrayDimension = namedtuple("MultiArrayDimension", "label size stride")
MultiArrayLayout = namedtuple("MultiArrayLayout", "dim data_offset")
Float64MultiArray = namedtuple("Float64MultiArray", "layout data")
Point = namedtuple("Point", "x y z")
PointStamped = namedtuple("PointStamped", "header point")


# -- the layout of the last message of each kind ----------------------------------------------
#
# A topic's messages differ from step to step only in their stamps and readings: the frame id,
# the names, the counts and so every offset are the same. After a full read, each reader keeps
# where the readings of that message lay (a ``_Layout``, one per reader, byte order and length);
# a message of that length whose bytes outside the readings are the same as the last one's
# (one bytes comparison) is read with one precompiled unpack. Equal bytes at equal offsets give
# the full read's fields, so the result is the same in every case (tested against the full read
# on every one-byte change of a message); any other message gets the full read, and its layout
# replaces the one kept.

class _Layout:
    __slots__ = ("head_end", "head", "body", "counts", "frame_id", "names", "fixed", "end")

    def __init__(self, head_end: int, head: bytes, body: Callable | None, counts: tuple, frame_id: str,
                 names: tuple | str, fixed: object, end: int) -> None:
        self.head_end = head_end  # the bytes compared end here (from 12: after the stamp; 4 without header)
        self.head = head
        self.body = body  # the readings from head_end: unpack_from
        self.counts = counts  # a JointState's three sequence lengths; a Float64MultiArray's one
        self.frame_id = frame_id
        self.names = names  # a JointState's joint names; a TimeReference's source
        # What else equal bytes give: a DiagnosticArray's statuses, a Float64MultiArray's layout;
        # a TimeReference's bytes after its time_ref, compared as well.
        self.fixed = fixed
        self.end = end


#: (reader, byte order, length) -> the layout of the last message so read.
_LAYOUTS: dict[tuple[str, str, int], _Layout] = {}
#: More kinds of message than this (a reader fed messages of ever new lengths): start afresh.
MAX_LAYOUTS = 256


def _keep(key: tuple[str, str, int], layout: _Layout) -> None:
    if len(_LAYOUTS) >= MAX_LAYOUTS and key not in _LAYOUTS:
        _LAYOUTS.clear()
    _LAYOUTS[key] = layout


def _arrays_format(e: str, pos: int, counts: tuple[int, ...]) -> tuple[Callable, int]:
    """An unpack of ``len(counts)`` double sequences laid out from ``pos``, where the first one's
    count has just been read: its doubles, then each later sequence's count (a uint32) and its
    doubles, with the padding the full read skips (an empty sequence's doubles take no
    alignment). The values come flat: first's doubles, count, doubles, count, ...; and the end."""
    fmt, cur = [e], pos
    for i, n in enumerate(counts):
        if i:
            c = _pad(cur, 4)
            fmt.append(f"{c - cur}xI")
            cur = c + 4
        start = _pad(cur, 8) if n else cur
        fmt.append(f"{start - cur}x{n}d")
        cur = start + 8 * n
    return struct.Struct("".join(fmt)).unpack_from, cur


def _imu(data: bytes) -> tuple[Imu, int]:
    o = _order(data)
    key = ("imu", o.e, len(data))
    lay = _LAYOUTS.get(key)
    if lay is not None and data[12:lay.head_end] == lay.head:
        pos = lay.head_end
        h = Header(Time(*o.stamp(data, 4)), lay.frame_id)
    else:
        h, pos = _header(o, data)
        pos = _room(data, pos, 8, 296, "an IMU's 37 doubles")
        _keep(key, _Layout(pos, bytes(data[12:pos]), None, (), h.frame_id, (), None, pos + 296))
    v = o.imu_block(data, pos)
    return Imu(h, Quaternion(*v[0:4]), v[4:13], Vector3(*v[13:16]), v[16:25], Vector3(*v[25:28]),
               v[28:37]), pos + 296


def _joint_state(data: bytes) -> tuple[JointState, int]:
    o = _order(data)
    key = ("joint_state", o.e, len(data))
    lay = _LAYOUTS.get(key)
    if lay is not None and data[12:lay.head_end] == lay.head:
        v = lay.body(data, lay.head_end)
        n1, n2, n3 = lay.counts
        if v[n1] == n2 and v[n1 + 1 + n2] == n3:  # the later counts, which lie between the readings
            return JointState(Header(Time(*o.stamp(data, 4)), lay.frame_id), lay.names, v[:n1],
                              v[n1 + 1:n1 + 1 + n2], v[n1 + 2 + n2:]), lay.end
    h, pos = _header(o, data)
    n, pos = _count(o, data, pos)
    names, pos = _names(o, data, pos, n)
    head_end = _pad(pos, 4) + 4  # just after the position count
    position, pos = _doubles(o, data, pos)
    velocity, pos = _doubles(o, data, pos)
    effort, pos = _doubles(o, data, pos)
    counts = (len(position), len(velocity), len(effort))
    body, end = _arrays_format(o.e, head_end, counts)
    _keep(key, _Layout(head_end, bytes(data[12:head_end]), body, counts, h.frame_id, names, None, end))
    return JointState(h, names, position, velocity, effort), pos


def _diagnostic_array(data: bytes) -> tuple[DiagnosticArray, int]:
    o = _order(data)
    key = ("diagnostic_array", o.e, len(data))
    lay = _LAYOUTS.get(key)
    if lay is not None and data[12:] == lay.head:  # the statuses are text: all of it the same
        return DiagnosticArray(Header(Time(*o.stamp(data, 4)), lay.frame_id), lay.fixed), lay.end
    h, pos = _header(o, data)
    n, pos = _count(o, data, pos)
    status = []
    for _ in range(n):
        if pos >= len(data):
            raise CdrError(f"cut short: a status's level at offset {pos} of {len(data)}")
        level = o.u8(data, pos)[0]
        name, pos = _string(o, data, pos + 1)
        message, pos = _string(o, data, pos)
        hardware_id, pos = _string(o, data, pos)
        m, pos = _count(o, data, pos)
        values = []
        for _ in range(m):
            key_, pos = _string(o, data, pos)
            value, pos = _string(o, data, pos)
            values.append(KeyValue(key_, value))
        status.append(DiagnosticStatus(bytes((level,)), name, message, hardware_id, tuple(values)))
    out = tuple(status)
    _keep(key, _Layout(len(data), bytes(data[12:]), None, (), h.frame_id, (), out, pos))
    return DiagnosticArray(h, out), pos


def _time_reference(data: bytes) -> tuple[TimeReference, int]:
    o = _order(data)
    key = ("time_reference", o.e, len(data))
    lay = _LAYOUTS.get(key)
    if (lay is not None and data[12:lay.head_end] == lay.head
            and data[lay.head_end + 8:] == lay.fixed):  # the frame id, and the source after time_ref
        return TimeReference(Header(Time(*o.stamp(data, 4)), lay.frame_id),
                             Time(*o.stamp(data, lay.head_end)), lay.names), lay.end
    h, pos = _header(o, data)
    at = pos = _room(data, pos, 4, 8, "time_ref")
    sec, nanosec = o.stamp(data, pos)
    source, pos = _string(o, data, pos + 8)
    _keep(key, _Layout(at, bytes(data[12:at]), None, (), h.frame_id, source, bytes(data[at + 8:]), pos))
    return TimeReference(h, Time(sec, nanosec), source), pos


def _float64_multi_array(data: bytes) -> tuple[Float64MultiArray, int]:
    o = _order(data)
    key = ("float64_multi_array", o.e, len(data))
    lay = _LAYOUTS.get(key)
    if lay is not None and data[4:lay.head_end] == lay.head:
        return Float64MultiArray(lay.fixed, lay.body(data, lay.head_end)), lay.end
    n, pos = _count(o, data, 4)  # no header: the layout's dimensions come first
    dims = []
    for _ in range(n):
        label, pos = _string(o, data, pos)
        pos = _room(data, pos, 4, 8, "a dimension's size and stride")
        size, stride = o.u32x2(data, pos)
        dims.append(MultiArrayDimension(label, size, stride))
        pos += 8
    pos = _room(data, pos, 4, 4, "data_offset")
    offset = o.u32(data, pos)[0]
    head_end = _pad(pos + 4, 4) + 4  # just after the data's count
    values, pos = _doubles(o, data, pos + 4)
    layout = MultiArrayLayout(tuple(dims), offset)
    body, end = _arrays_format(o.e, head_end, (len(values),))
    _keep(key, _Layout(head_end, bytes(data[4:head_end]), body, (len(values),), "", (), layout, end))
    return Float64MultiArray(layout, values), pos


def _point_stamped(data: bytes) -> tuple[PointStamped, int]:
    o = _order(data)
    h, pos = _header(o, data)
    pos = _room(data, pos, 8, 24, "point")
    return PointStamped(h, Point(*o.doubles(3)(data, pos))), pos + 24


def _odometry_layout(data: bytes) -> tuple[_Order, Header, str, int, int, int]:
    """A ``nav_msgs/Odometry``'s byte order, header, child frame, and the offsets of its pose (7
    doubles and 36 of covariance) and twist (6 and 36), and its end."""
    o = _order(data)
    h, pos = _header(o, data)
    child, pos = _string(o, data, pos)
    pose = _room(data, pos, 8, 8 * 43, "the pose with its covariance")
    twist = _room(data, pose + 8 * 43, 8, 8 * 42, "the twist with its covariance")
    return o, h, child, pose, twist, twist + 8 * 42


def _odometry(data: bytes) -> tuple[tuple, int]:
    """The layout's fields (the writer's check; no reader takes odometry): header, child frame,
    the pose's and the twist's doubles, and the end."""
    o, h, child, pose, twist, end = _odometry_layout(data)
    return (h, child, o.doubles(43)(data, pose), o.doubles(42)(data, twist)), end


def odometry_offsets(data: bytes) -> tuple[int, int]:
    """The offsets of an Odometry's ``pose.pose`` (position x, y, z; orientation x, y, z, w) and
    ``twist.twist`` (linear x, y, z; angular x, y, z) doubles."""
    return _odometry_layout(data)[3:5]


def imu(data: bytes) -> Imu:
    """``sensor_msgs/msg/Imu``."""
    return _imu(data)[0]


def joint_state(data: bytes) -> JointState:
    """``sensor_msgs/msg/JointState``."""
    return _joint_state(data)[0]


def diagnostic_array(data: bytes) -> DiagnosticArray:
    """``diagnostic_msgs/msg/DiagnosticArray``."""
    return _diagnostic_array(data)[0]


def time_reference(data: bytes) -> TimeReference:
    """``sensor_msgs/msg/TimeReference``."""
    return _time_reference(data)[0]


_READERS = {"sensor_msgs/msg/Imu": _imu, "sensor_msgs/msg/JointState": _joint_state,
            "diagnostic_msgs/msg/DiagnosticArray": _diagnostic_array,
            "sensor_msgs/msg/TimeReference": _time_reference,
            "std_msgs/msg/Float64MultiArray": _float64_multi_array,
            "geometry_msgs/msg/PointStamped": _point_stamped, "nav_msgs/msg/Odometry": _odometry}


def float64_multi_array(data: bytes) -> Float64MultiArray:
    """``std_msgs/msg/Float64MultiArray`` (the slider and drive commands)."""
    return _float64_multi_array(data)[0]


def trimmed(type_name: str, data: bytes) -> bytes:
    """``data`` cut to its message and at most the padding to a multiple of 4 bytes.
    rclpy's ``serialize_message`` can hand a few bytes more (its buffer), which strict readers
    (rosbags: at most 3) refuse in a bag."""
    end = _READERS[type_name](data)[1]
    end += -end % 4
    return bytes(data[:end])


#: ROS type name -> reader.
DECODERS: dict[str, Callable[[bytes], tuple]] = {
    "sensor_msgs/msg/Imu": imu,
    "sensor_msgs/msg/JointState": joint_state,
    "diagnostic_msgs/msg/DiagnosticArray": diagnostic_array,
    "sensor_msgs/msg/TimeReference": time_reference,
    "std_msgs/msg/Float64MultiArray": float64_multi_array,
}


# -- where the fields lie (for writers that patch a serialized template) -----------------------

def imu_block_offset(data: bytes) -> int:
    """The offset of an IMU's 37 doubles (``orientation`` to ``linear_acceleration_covariance``):
    ``angular_velocity`` is doubles 13-15 of the block, ``linear_acceleration`` 25-27."""
    o = _order(data)
    _, pos = _header(o, data)
    return _pad(pos, 8)


def joint_state_offsets(data: bytes) -> tuple[tuple[int, int], tuple[int, int], tuple[int, int]]:
    """``(offset, count)`` of a JointState's ``position``, ``velocity`` and ``effort`` doubles."""
    o = _order(data)
    _, pos = _header(o, data)
    n, pos = _count(o, data, pos)
    _, pos = _names(o, data, pos, n)
    out = []
    for _ in range(3):
        n, pos = _count(o, data, pos)
        start = _pad(pos, 8) if n else pos
        out.append((start, n))
        pos = start + 8 * n
    return tuple(out)


def time_reference_offset(data: bytes) -> int:
    """The offset of a TimeReference's ``time_ref`` (int32 sec, uint32 nanosec)."""
    o = _order(data)
    _, pos = _header(o, data)
    return _pad(pos, 4)


def point_stamped_offset(data: bytes) -> int:
    """The offset of a PointStamped's ``point`` (three doubles)."""
    o = _order(data)
    _, pos = _header(o, data)
    return _pad(pos, 8)


def float64_multi_array_data(data: bytes) -> tuple[int, int]:
    """``(offset, count)`` of a Float64MultiArray's ``data`` doubles."""
    msg, end = _float64_multi_array(data)
    n = len(msg.data)
    return end - 8 * n, n


_CDR_STAMP = {b"\x00\x01": struct.Struct("<iI"), b"\x00\x00": struct.Struct(">iI")}  # CDR_LE, CDR_BE


def cdr_stamp_ns(data: bytes) -> int | None:
    """The ``header.stamp`` of a serialized message whose first field is a
    ``std_msgs/Header`` (every sensor topic of the contract), in ns, or the
    time of a ``rosgraph_msgs/Clock`` (whose one field is a
    ``builtin_interfaces/Time``, at the same place); None when the
    encapsulation is not plain CDR (the caller decodes it instead).

    CDR (XCDR1, what Fast DDS writes for ROS 2): a 4-byte encapsulation
    header (representation id, options), then the fields in order, each
    aligned to its size from the end of that header: ``stamp.sec`` (int32)
    at offset 4 and ``stamp.nanosec`` (uint32) at 8.
    """
    st = _CDR_STAMP.get(bytes(data[:2]))
    if st is None or len(data) < 12:
        return None
    sec, nsec = st.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


# -- a writer ---------------------------------------------------------------------------------

_LE_U32 = struct.Struct("<I").pack
_LE_STAMP = _CDR_STAMP[b"\x00\x01"].pack  # the stamp reader's own format, little-endian
#: ``stamp_into(buf, offset, sec, nanosec)``: a little-endian ``builtin_interfaces/Time`` written in place,
#: the layout :func:`cdr_stamp_ns` reads (the writers that patch a stamp into ready bytes).
stamp_into = _CDR_STAMP[b"\x00\x01"].pack_into
_PADS = (b"", b"\x00\x00\x00", b"\x00\x00", b"\x00")  # by (offset - 4) % 4
#: Encoded strings (length, UTF-8, NUL) by text: the keys, names and most values repeat.
_ENCODED: dict[str, bytes] = {}


def _put_string(out: bytearray, s: str) -> None:
    """A CDR string at the end of ``out``: aligned length (with the NUL), UTF-8 bytes, NUL.
    A NUL inside ``s`` would end the string early for every reader: it is written as ``\\0``;
    what UTF-8 cannot hold (a lone surrogate) as ``?``."""
    e = _ENCODED.get(s)
    if e is None:
        b = s.replace("\x00", "\\0").encode("utf-8", errors="replace")
        e = _LE_U32(len(b) + 1) + b + b"\x00"
        if len(_ENCODED) < 4096:
            _ENCODED[s] = e
    out += _PADS[(len(out) - 4) % 4]
    out += e


def diagnostic_array_bytes(stamp_ns: int, statuses: Sequence[tuple[int, str, str, str, Sequence[tuple[str, str]]]],
                           frame_id: str = "") -> bytes:
    """A ``diagnostic_msgs/DiagnosticArray`` serialized (little-endian plain CDR), as rclpy's
    ``serialize_message`` would (no padding after the last field): ``statuses`` are ``(level, name,
    message, hardware_id, values)`` with ``values`` ``(key, value)`` string pairs.

    Every node reports once a second (and at each rejection); built as rclpy messages, forty
    key-values took about 90 µs and their typed publish 110 µs more, a stall of the executor's
    thread in each node (a test holds the bytes to rclpy's)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    out = bytearray(b"\x00\x01\x00\x00")
    out += _LE_STAMP(sec, nanosec)
    _put_string(out, frame_id)
    out += _PADS[(len(out) - 4) % 4]
    out += _LE_U32(len(statuses))
    for level, name, message, hardware_id, values in statuses:
        if not 0 <= int(level) <= 255:
            raise ValueError(f"diagnostic level {level!r} is not a byte")
        out.append(int(level))
        _put_string(out, name)
        _put_string(out, message)
        _put_string(out, hardware_id)
        out += _PADS[(len(out) - 4) % 4]
        out += _LE_U32(len(values))
        for key, value in values:
            _put_string(out, key)
            _put_string(out, value)
    return bytes(out)
