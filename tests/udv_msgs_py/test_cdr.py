"""udv_msgs_py.cdr: the CDR readers against rclpy's own serialization, field by field.

Random messages of each type are serialized by rclpy and read back; a small
encoder written here from the layout rules (checked byte for byte against
rclpy's little-endian output) gives the big-endian form; cut, garbled and
foreign-encapsulation bytes raise CdrError, never anything else.
"""

from __future__ import annotations

import math
import random
import struct

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState, TimeReference
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from udv_msgs_py import cdr, convert, frames
from udv_msgs_py.topics import topic

ALPHABET = "abcxyz_019 ÄéΩ漢"


def _float(rng: random.Random) -> float:
    return rng.choice([0.0, -0.0, 1e-300, -1e300, math.inf, -math.inf, rng.uniform(-1e6, 1e6), rng.gauss(0, 1)])


def _str(rng: random.Random) -> str:
    return "".join(rng.choice(ALPHABET) for _ in range(rng.randrange(0, 12)))


def _header(m, rng):
    m.header.stamp.sec = rng.randrange(-2**31, 2**31)
    m.header.stamp.nanosec = rng.randrange(0, 10**9)
    m.header.frame_id = _str(rng)


def _imu(rng):
    m = Imu()
    _header(m, rng)
    for v in (m.orientation, m.angular_velocity, m.linear_acceleration):
        for f in ("x", "y", "z"):
            setattr(v, f, _float(rng))
    m.orientation.w = _float(rng)
    for c in ("orientation_covariance", "angular_velocity_covariance", "linear_acceleration_covariance"):
        setattr(m, c, [_float(rng) for _ in range(9)])
    return m


def _joint_state(rng):
    m = JointState()
    _header(m, rng)
    m.name = [_str(rng) for _ in range(rng.randrange(0, 14))]
    for f in ("position", "velocity", "effort"):
        setattr(m, f, [_float(rng) for _ in range(rng.randrange(0, 14))])
    return m


def _diagnostic_array(rng):
    m = DiagnosticArray()
    _header(m, rng)
    m.status = [DiagnosticStatus(level=bytes([rng.randrange(4)]), name=_str(rng), message=_str(rng),
                                 hardware_id=_str(rng),
                                 values=[KeyValue(key=_str(rng), value=_str(rng)) for _ in range(rng.randrange(4))])
                for _ in range(rng.randrange(0, 4))]
    return m


def _time_reference(rng):
    m = TimeReference()
    _header(m, rng)
    m.time_ref.sec, m.time_ref.nanosec = rng.randrange(-2**31, 2**31), rng.randrange(0, 10**9)
    m.source = _str(rng)
    return m


def _float64_multi_array(rng):
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=_str(rng), size=rng.randrange(2**32), stride=rng.randrange(2**32))
                    for _ in range(rng.randrange(0, 4))]
    m.layout.data_offset = rng.randrange(2**32)
    m.data = [_float(rng) for _ in range(rng.randrange(0, 14))]
    return m


MAKERS = {"sensor_msgs/msg/Imu": (_imu, cdr.imu), "sensor_msgs/msg/JointState": (_joint_state, cdr.joint_state),
          "diagnostic_msgs/msg/DiagnosticArray": (_diagnostic_array, cdr.diagnostic_array),
          "sensor_msgs/msg/TimeReference": (_time_reference, cdr.time_reference),
          "std_msgs/msg/Float64MultiArray": (_float64_multi_array, cdr.float64_multi_array)}


def _same(view, msg, path="msg") -> None:
    """Every field of the reader's view equals the rclpy message's (NaN-free data, -0.0 kept)."""
    if hasattr(view, "_fields"):
        for f in view._fields:
            _same(getattr(view, f), getattr(msg, f), f"{path}.{f}")
    elif isinstance(view, tuple):
        assert len(view) == len(msg), path
        for i, (a, b) in enumerate(zip(view, msg)):
            _same(a, b, f"{path}[{i}]")
    else:
        # rclpy holds fixed float arrays as numpy arrays (numpy.float64 is a float)
        assert type(view) is (float if isinstance(msg, float) else type(msg)) and view == msg, (path, view, msg)
        if isinstance(view, float):
            assert math.copysign(1, view) == math.copysign(1, msg), path


# -- a reference encoder from the layout rules (tests only) -------------------------------------

class _Writer:
    def __init__(self, e: str) -> None:
        self.e, self.b = e, bytearray(b"\x00\x01\x00\x00" if e == "<" else b"\x00\x00\x00\x00")
        self.pads: set[int] = set()  # where alignment padding went (rclpy leaves it unset)

    def _align(self, n: int) -> None:
        k = -(len(self.b) - 4) % n
        self.pads.update(range(len(self.b), len(self.b) + k))
        self.b += b"\x00" * k

    def put(self, fmt: str, *v) -> None:
        self._align(struct.calcsize(fmt[-1]))  # a primitive aligns to its own size
        self.b += struct.pack(self.e + fmt, *v)

    def string(self, s: str) -> None:
        raw = s.encode() + b"\x00"
        self.put("I", len(raw))
        self.b += raw

    def doubles(self, v) -> None:
        self.put("I", len(v))
        if v:
            self.put(f"{len(v)}d", *v)


def _encode(msg, e: str, pads: set | None = None) -> bytes:
    w = _Writer(e)
    if isinstance(msg, Float64MultiArray):  # no header
        w.put("I", len(msg.layout.dim))
        for d in msg.layout.dim:
            w.string(d.label)
            w.put("I", d.size)
            w.put("I", d.stride)
        w.put("I", msg.layout.data_offset)
        w.doubles(list(msg.data))
        if pads is not None:
            pads.update(w.pads)
        return bytes(w.b)
    w.put("i", msg.header.stamp.sec)
    w.put("I", msg.header.stamp.nanosec)
    w.string(msg.header.frame_id)
    if isinstance(msg, Imu):
        o = msg.orientation
        w.put("4d", o.x, o.y, o.z, o.w)
        w.put("9d", *msg.orientation_covariance)
        for v, c in ((msg.angular_velocity, msg.angular_velocity_covariance),
                     (msg.linear_acceleration, msg.linear_acceleration_covariance)):
            w.put("3d", v.x, v.y, v.z)
            w.put("9d", *c)
    elif isinstance(msg, JointState):
        w.put("I", len(msg.name))
        for n in msg.name:
            w.string(n)
        for f in (msg.position, msg.velocity, msg.effort):
            w.doubles(list(f))
    elif isinstance(msg, DiagnosticArray):
        w.put("I", len(msg.status))
        for st in msg.status:
            w.put("B", st.level[0])
            for s in (st.name, st.message, st.hardware_id):
                w.string(s)
            w.put("I", len(st.values))
            for kv in st.values:
                w.string(kv.key)
                w.string(kv.value)
    else:
        w.put("i", msg.time_ref.sec)
        w.put("I", msg.time_ref.nanosec)
        w.string(msg.source)
    if pads is not None:
        pads.update(w.pads)
    return bytes(w.b)


@pytest.mark.parametrize("type_name", sorted(MAKERS))
def test_every_field_read_back_from_rclpys_serialization(type_name):
    make, read = MAKERS[type_name]
    rng = random.Random(type_name)
    for _ in range(300):
        msg = make(rng)
        _same(read(serialize_message(msg)), msg)


@pytest.mark.parametrize("type_name", sorted(MAKERS))
def test_big_endian_reads_the_same(type_name):
    """The reference encoder's little-endian bytes are rclpy's to the byte (but for the
    alignment padding, which rclpy leaves unset, and what follows the message), so its big-endian
    bytes are a faithful big-endian serialization."""
    make, read = MAKERS[type_name]
    rng = random.Random(1 + len(type_name))
    for _ in range(100):
        msg = make(rng)
        pads: set[int] = set()
        ours, theirs = _encode(msg, "<", pads), serialize_message(msg)
        assert len(ours) <= len(theirs), type_name  # rclpy may hand a few bytes more (its buffer)
        assert all(a == b for i, (a, b) in enumerate(zip(ours, theirs)) if i not in pads), type_name
        _same(read(_encode(msg, ">")), msg)


@pytest.mark.parametrize("type_name", sorted(MAKERS))
def test_cut_short_bytes_raise_cdr_error(type_name):
    make, read = MAKERS[type_name]
    rng = random.Random(2)
    for _ in range(20):
        full = _encode(make(rng), "<")  # no trailing padding: every cut loses a field
        for n in range(len(full)):
            with pytest.raises(cdr.CdrError):
                read(full[:n])


@pytest.mark.parametrize("type_name", sorted(MAKERS))
def test_garbage_raises_only_cdr_error(type_name):
    _, read = MAKERS[type_name]
    rng = random.Random(3)
    for _ in range(2000):
        data = b"\x00\x01\x00\x00" + bytes(rng.randrange(256) for _ in range(rng.randrange(0, 120)))
        try:
            read(data)
        except cdr.CdrError:
            pass
    huge = b"\x00\x01\x00\x00" + struct.pack("<iII", 1, 2, 0xFFFFFFF0)  # a frame_id of 4 GB
    if type_name == "std_msgs/msg/Float64MultiArray":  # no header: a dimension's label of 4 GB
        huge = b"\x00\x01\x00\x00" + struct.pack("<III", 1, 0xFFFFFFF0, 0)
    with pytest.raises(cdr.CdrError, match="cut short"):
        read(huge)


def test_a_sequence_count_beyond_the_limit_is_refused():
    data = _encode(JointState(), "<")[:-12] + struct.pack("<I", cdr.MAX_SEQUENCE + 1)
    with pytest.raises(cdr.CdrError, match="sequence of"):
        cdr.joint_state(data)


def test_other_encapsulations_are_left_to_rclpy():
    b = bytearray(serialize_message(convert.gait_clock_to_msg(5, True, 7)))
    b[1] = 0x07  # PL_CDR2_LE
    with pytest.raises(cdr.NotPlainCdr):
        cdr.time_reference(bytes(b))


def test_the_name_cache_never_mixes_up_names():
    """Same count, other names; same names, other values: each read as serialized."""
    a, b = JointState(), JointState()
    a.name, b.name = ["x1", "y22"], ["x1", "y23"]
    a.position, b.position = [1.0, 2.0], [3.0, 4.0]
    for m in (a, b, a, a, b):
        v = cdr.joint_state(serialize_message(m))
        assert v.name == tuple(m.name) and v.position == tuple(m.position)
    a.position = [5.0, 6.0]
    assert cdr.joint_state(serialize_message(a)).position == (5.0, 6.0)


def _fresh(read, data):
    """What the full read gives (no layout or names kept): its repr (NaN equal to NaN), or the error."""
    cdr._LAYOUTS.clear()
    cdr._NAMES.clear()
    try:
        return repr(read(data))
    except cdr.CdrError as exc:
        return type(exc)


def _kept(read, seen, data):
    """The same after reading ``seen``, whose layout the reader keeps."""
    cdr._LAYOUTS.clear()
    cdr._NAMES.clear()
    read(seen)
    try:
        return repr(read(data))
    except cdr.CdrError as exc:
        return type(exc)


def _layout_cases():
    """(type, reader, bytes) of each type: random messages, and the bridge's and commands' own."""
    from udv_model.signals import DriveCommand, SliderCommand
    from udv_supervisor.bench.pingpong import _messages

    rng = random.Random(17)
    # The readers with the message's end (what cdr.trimmed cuts a bag's message at).
    cases = [(t, cdr._READERS[t], _encode(make(rng), e)) for t, (make, _read) in sorted(MAKERS.items())
             for e in "<>"]
    own = list(_messages(123_456_789_000).items())
    own += [("voltage_cmd", convert.slider_cmd_to_msg(SliderCommand((1.5, -0.25)))),
            ("cmd_drive", convert.drive_cmd_to_msg(DriveCommand(8.0, 0.05, True)))]
    for key, msg in own:
        t = topic(key).type_name
        if t in MAKERS:
            cases.append((t, cdr._READERS[t], serialize_message(msg)))  # with rclpy's trailing bytes
    return cases


def test_every_one_byte_change_reads_as_the_full_read():
    """After a message whose layout the reader keeps, a message that differs from it in any one
    byte (a reading, a stamp, a count, a name, a padding byte, a trailing byte) reads as the full
    read reads it: the same fields and the same end of the message, or the same refusal."""
    n = 0
    for t, read, seen in _layout_cases():
        for i in range(len(seen)):
            for delta in (1, 0x80, 0xFF):
                b = bytearray(seen)
                b[i] = (b[i] + delta) % 256
                data = bytes(b)
                assert _kept(read, seen, data) == _fresh(read, data), (t, i, delta)
                n += 1
    assert n > 10_000


def test_a_kept_layout_reads_new_readings_and_stamps_without_the_full_read(monkeypatch):
    """The step-to-step case: the same names and counts, other stamps and values. Read from the
    kept layout (the full read's string and count readers are not called), field by field
    rclpy's message."""
    rng = random.Random(23)
    for type_name, (make, read) in sorted(MAKERS.items()):
        first = make(rng)
        cdr._LAYOUTS.clear()
        read(serialize_message(first))
        for _ in range(20):
            msg = make(random.Random(0))  # a fresh message of the first one's shape, new readings
            msg.__init__(**{f: getattr(first, f) for f in msg.get_fields_and_field_types()})
            if hasattr(msg, "header"):
                msg.header.stamp.sec, msg.header.stamp.nanosec = rng.randrange(2**31), rng.randrange(10**9)
            for f in ("position", "velocity", "effort", "data"):
                if hasattr(msg, f):
                    setattr(msg, f, [_float(rng) for _ in getattr(first, f)])
            if hasattr(msg, "angular_velocity"):
                msg.angular_velocity.z = _float(rng)
                msg.linear_acceleration_covariance[4] = _float(rng)
            if hasattr(msg, "time_ref"):
                msg.time_ref.sec, msg.time_ref.nanosec = rng.randrange(2**31), rng.randrange(10**9)
            data = serialize_message(msg)
            with monkeypatch.context() as m:
                m.setattr(cdr, "_string", None)  # a full read would call these
                m.setattr(cdr, "_count", None)
                view = read(data)
            _same(view, msg)


def test_the_kept_layouts_are_bounded():
    cdr._LAYOUTS.clear()
    for n in range(cdr.MAX_LAYOUTS + 50):
        m = Float64MultiArray(data=[1.0] * n)
        assert cdr.float64_multi_array(serialize_message(m)).data == (1.0,) * n
        assert len(cdr._LAYOUTS) <= cdr.MAX_LAYOUTS


@pytest.mark.parametrize("key", ["imu", "wheels", "steering", "slider", "drive_status", "legs", "load_cells",
                                 "gait_clock"])
def test_every_sensor_topic_has_a_reader_and_parses_as_rclpy_does(key):
    """The assemblers read each contract topic with a cdr reader, and the topic's parser
    gives the same reading from the view as from rclpy's message (the bridge's messages)."""
    from udv_supervisor.bench.pingpong import _messages

    cls = topic(key).msg_class
    assert topic(key).type_name in cdr.DECODERS
    data = serialize_message(_messages(123_456_789_000)[key])
    view = frames.decoder(topic(key))(data)
    assert type(view).__module__ == cdr.__name__  # the fast path, not rclpy's
    assert frames._PARSERS[key](view) == frames._PARSERS[key](deserialize_message(data, cls))


@pytest.mark.parametrize("type_name", sorted(MAKERS))
def test_trimmed_is_the_message_as_a_strict_reader_wants_it(type_name):
    """rclpy's serialize_message can hand bytes beyond the message; ``trimmed`` cuts them to
    the message and at most its padding to 4, which rosbags (at most 3 bytes after) accepts."""
    from rosbags.typesys import Stores, get_typestore

    make, read = MAKERS[type_name]
    store = get_typestore(Stores.ROS2_JAZZY)
    rng = random.Random(9)
    for _ in range(100):
        full = serialize_message(make(rng))
        cut = cdr.trimmed(type_name, full)
        assert len(cut) <= len(full)
        assert read(cut) == read(full)
        store.deserialize_cdr(cut, type_name)  # raises on a size mismatch


def test_the_bridges_commands_read_from_bytes_parse_as_rclpy_does():
    """The sim bridge reads voltage_cmd and cmd_drive raw with the cdr reader: the same
    command, and the same refusal of a bad one, as from rclpy's message."""
    from udv_model.signals import DriveCommand, SliderCommand

    cases = [("voltage_cmd", convert.slider_cmd_to_msg(SliderCommand((1.5, -0.25))),
              lambda m: convert.slider_cmd_from_msg(m, 12.0)),
             ("voltage_cmd", convert.slider_cmd_to_msg(SliderCommand((99.0, 0.0))),
              lambda m: convert.slider_cmd_from_msg(m, 12.0)),
             ("cmd_drive", convert.drive_cmd_to_msg(DriveCommand(8.0, 0.05, True)),
              lambda m: convert.drive_cmd_from_msg(m, 20.0, 0.6))]
    results = []
    for key, msg, parse in cases:
        data = serialize_message(msg)
        view = frames.decoder(topic(key))(data)
        assert type(view).__module__ == cdr.__name__
        outcomes = []
        for m in (view, deserialize_message(data, topic(key).msg_class)):
            try:
                outcomes.append(parse(m))
            except convert.BadMessage as exc:
                outcomes.append(str(exc))
        assert outcomes[0] == outcomes[1], key
        results.append(outcomes[0])
    assert results[0] == SliderCommand((1.5, -0.25)) and results[2] == DriveCommand(8.0, 0.05, True)
    assert "beyond the 12 V limit" in results[1]


# -- the writer ------------------------------------------------------------------------------------

def _statuses(msg):
    return [(st.level[0], st.name, st.message, st.hardware_id, [(kv.key, kv.value) for kv in st.values])
            for st in msg.status]


def test_diagnostic_array_writer_is_rclpys_serialization():
    """Byte for byte the reference encoder's (zero padding), rclpy's but for the padding it leaves
    unset, and rclpy reads it back to the same message."""
    rng = random.Random(11)
    for _ in range(300):
        msg = _diagnostic_array(rng)
        ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        ours = cdr.diagnostic_array_bytes(ns, _statuses(msg), msg.header.frame_id)
        pads: set[int] = set()
        ref = _encode(msg, "<", pads)
        assert ours == ref
        theirs = cdr.trimmed("diagnostic_msgs/msg/DiagnosticArray", serialize_message(msg))
        assert len(theirs) == len(ours)
        assert all(a == b for i, (a, b) in enumerate(zip(ours, theirs)) if i not in pads)
        assert deserialize_message(ours, DiagnosticArray) == msg
        _same(cdr.diagnostic_array(ours), msg)


def test_diagnostic_array_writer_keeps_odd_text_readable():
    data = cdr.diagnostic_array_bytes(5, [(2, "n\x00ode", "a \ud800 b", "hw", [("k\x00", "v")])])
    st = deserialize_message(data, DiagnosticArray).status[0]
    assert (st.name, st.message, st.values[0].key, st.level) == ("n\\0ode", "a ? b", "k\\0", b"\x02")
    with pytest.raises(ValueError, match="not a byte"):
        cdr.diagnostic_array_bytes(5, [(256, "n", "m", "hw", [])])


@pytest.mark.parametrize("sec,nanosec", [(0, 0), (12, 345), (-3, 999_999_999), (2**31 - 1, 1), (-(2**31), 0)])
def test_stamp_into_writes_the_stamp_rclpy_and_the_stamp_reader_read(sec, nanosec):
    """The one stamp writer of the patched bytes (sim bridge, ping-pong): into a serialized
    Imu, read back by rclpy's deserializer and by cdr_stamp_ns (the recorder, live view,
    resim and frames read stamps with it)."""
    buf = bytearray(serialize_message(Imu()))
    assert buf[:2] == b"\x00\x01"
    cdr.stamp_into(buf, 4, sec, nanosec)
    m = deserialize_message(bytes(buf), Imu)
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (sec, nanosec)
    assert cdr.cdr_stamp_ns(bytes(buf)) == sec * 1_000_000_000 + nanosec


def test_the_stamp_reader_leaves_unknown_representations_alone():
    """A representation id other than CDR's (first byte not 0, or XCDR2): None, so the
    recorder falls back on its clock instead of reading a stamp from the wrong place."""
    data = bytearray(serialize_message(Imu()))
    cdr.stamp_into(data, 4, 5, 6)
    assert cdr.cdr_stamp_ns(bytes(data)) == 5_000_000_006
    for head in (b"\x01\x01", b"\x00\x07", b"\x00\x03"):
        assert cdr.cdr_stamp_ns(head + bytes(data[2:])) is None, head
