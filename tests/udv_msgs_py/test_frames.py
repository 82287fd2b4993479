"""The step assembler at the end of a sensor silence (soak mission 20, `udv soak --seed 2`).

While a topic is silent, its steps complete without it, so the first
messages it sends again arrive after their step has completed. Those late
messages must still tell the grouper that the topic speaks again; before
the fix they were dropped before the grouper saw them, the topic stayed
"silent" for good, every later message of it came late in turn, and the
supervisor never left its safe state.
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import rclpy
from builtin_interfaces.msg import Time

from udv_msgs_py import frames
from udv_msgs_py.health import SensorHealthParams, SensorTimeouts
from udv_msgs_py.node_tools import Diagnostics

MS = 1_000_000


def _msg(stamp_ns: int):
    return SimpleNamespace(header=SimpleNamespace(stamp=Time(sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)))


@pytest.fixture
def assembler(monkeypatch):
    monkeypatch.setattr(frames, "_PARSERS", {"imu": lambda m: "imu", "legs": lambda m: "legs"})
    rclpy.init()
    node = rclpy.create_node("udv_test_frames")
    done: list[tuple[int, tuple[str, ...], tuple[str, ...]]] = []
    health = SensorHealthParams(timeout=SensorTimeouts(imu=0.01, legs=0.01), grace_s=0.5)
    diag = Diagnostics(node, "udv_test_frames")
    asm = frames.PartsAssembler(node, diag, ("imu", "legs"),
                                lambda s, parts, errors: done.append(
                                    (s, tuple(sorted(parts or ())), tuple(errors))), health)
    try:
        yield asm, done, diag
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def test_a_topic_that_speaks_again_late_is_waited_for_again(assembler):
    asm, done, diag = assembler
    step = 5 * MS
    asm._on_msg("imu", _msg(step))
    asm._on_msg("legs", _msg(step))
    assert done[-1][:2] == (step, ("imu", "legs"))
    # legs falls silent: its first missed step waits the grace, the next ones do not wait.
    for k in range(2, 30):
        asm._on_msg("imu", _msg(k * step))
        asm.sync.flush_overdue(1e12)
    assert done[-1][:2] == (29 * step, ()) and asm.stale == {"legs": pytest.approx(0.14)}
    # legs speaks again, but after imu: its step has completed already.
    asm._on_msg("imu", _msg(30 * step))
    assert done[-1][0] == 30 * step
    asm._on_msg("legs", _msg(30 * step))
    assert diag.rejected.get("legs.late") == 1
    # From the next step on, the step waits for legs, and legs is fresh again.
    asm._on_msg("imu", _msg(31 * step))
    assert done[-1][0] == 30 * step, "the step must wait for legs once it speaks again"
    asm._on_msg("legs", _msg(31 * step))
    assert done[-1][:2] == (31 * step, ("imu", "legs"))
    assert asm.stale == {} and asm.missing == ()


def test_the_next_message_completes_a_step_that_has_waited_its_grace(assembler, monkeypatch):
    """A step missing a topic completes once it has waited ``grace_s``, at the next message
    that comes (the flush timer is for when none comes, every FLUSH_PERIOD_MIN_S at least):
    before that message's own part is added, as the timer would have done."""
    asm, done, diag = assembler
    steady = [50.0]
    monkeypatch.setattr(frames.time, "monotonic", lambda: steady[0])
    grace = asm.health.grace_s  # 0.5 s
    assert asm.timer.timer_period_ns == int(min(0.05, max(frames.FLUSH_PERIOD_MIN_S, grace / 4)) * 1e9)
    asm._on_msg("imu", _msg(1 * MS))  # legs never comes for this step
    steady[0] += grace * 0.9
    asm._on_msg("imu", _msg(2 * MS))
    assert done == []  # not yet overdue
    steady[0] += grace * 0.2
    # Step 1 is overdue now: completed without legs; legs is then known silent, so step 2
    # and this message's step 3 complete at once too, in order.
    asm._on_msg("imu", _msg(3 * MS))
    assert [d[0] for d in done] == [1 * MS, 2 * MS, 3 * MS]
    assert all(d[2] == ("legs: no message for this step",) for d in done)
    assert diag.rejected["legs.missing"] == 3


def test_a_late_good_part_reaches_on_late_and_counts_for_its_age(assembler, monkeypatch):
    """A part that comes after its step completed without it (the step waited its grace) is
    counted late; a good one goes to ``on_late`` (the supervisor reads the stop announcement
    there) and keeps the topic from going stale; a bad one does neither. ``good_part`` gives
    the parts of a step that completed without some other part."""
    asm, done, diag = assembler
    from udv_msgs_py.convert import BadMessage

    late: list[tuple[str, int, object]] = []
    asm.on_late = lambda key, stamp, reading: late.append((key, stamp, reading))
    steady = [10.0]
    monkeypatch.setattr(frames.time, "monotonic", lambda: steady[0])
    asm._on_msg("imu", _msg(1 * MS))
    asm._on_msg("legs", _msg(1 * MS))
    assert asm.good_part("legs") == "legs" and asm.good_part("imu") == "imu"
    # Step 2: legs stalls past the grace, the step completes without it, then legs comes.
    asm._on_msg("imu", _msg(2 * MS))
    steady[0] += asm.health.grace_s * 1.1
    asm._flush()
    assert done[-1] == (2 * MS, (), ("legs: no message for this step",))  # a step with errors: no parts
    assert asm.good_part("imu") == "imu" and asm.good_part("legs") is None
    asm._on_msg("legs", _msg(2 * MS))
    assert late == [("legs", 2 * MS, "legs")] and diag.rejected["legs.late"] == 1
    assert asm.ages.last_good["legs"] == 2 * MS
    # 12 ms later (legs' timeout is 10 ms) legs is not stale: its last good message is step 2's.
    asm._on_msg("imu", _msg(12 * MS))
    asm._on_msg("legs", _msg(12 * MS))
    assert "legs" not in asm.stale
    # Without the late part counting, the same ages would have called it stale (11 ms).
    ages = frames.TopicAges(("imu", "legs"), asm.health.timeout)
    ages.update(1 * MS, {"imu", "legs"})
    ages.update(2 * MS, {"imu"})
    assert "legs" in ages.update(12 * MS, {"imu"})

    def bad_legs(_m):
        raise BadMessage("legs: 11 positions, expected 12")

    monkeypatch.setattr(frames, "_PARSERS", {"imu": lambda m: "imu", "legs": bad_legs})
    asm._on_msg("imu", _msg(13 * MS))
    steady[0] += asm.health.grace_s * 1.1
    asm._flush()
    asm._on_msg("legs", _msg(13 * MS))  # late and bad: counted, not handed on
    assert diag.rejected["legs.late"] == 2 and diag.rejected["legs"] == 1
    assert len(late) == 1 and asm.ages.last_good["legs"] == 12 * MS


def test_backwards_stamps_are_rejected_and_do_not_count_as_speaking(assembler):
    asm, done, diag = assembler
    asm._on_msg("imu", _msg(10 * MS))
    asm._on_msg("legs", _msg(10 * MS))
    asm._on_msg("legs", _msg(5 * MS))
    assert diag.rejected == {"legs.stamp_backwards": 1}
    assert [d[0] for d in done] == [10 * MS]


def test_passive_assembler_tracks_stamps_only_and_drops_the_half_step_on_activation(assembler, monkeypatch):
    """An inactive controller's assembler: no steps, the newest stamp kept (the activation rule
    needs it), bad messages still counted. Active again, a step half received while passive is
    ignored, not waited for, and the next step completes at once."""
    asm, done, diag = assembler
    from udv_msgs_py.convert import BadMessage

    def bad_legs(_m):
        raise BadMessage("legs: 11 positions, expected 12")

    monkeypatch.setattr(frames, "_PARSERS", {"imu": lambda m: "imu", "legs": bad_legs})
    asm.set_passive(True)
    for k in range(1, 4):
        asm._on_msg("imu", _msg(k * MS))
        asm._on_msg("legs", _msg(k * MS))
    asm._on_msg("imu", _msg(4 * MS))  # step 4: half of it before the activation
    assert done == [] and asm.sync.pending == {}
    assert asm.newest_part_ns == 4 * MS and set(asm.last_rx) == {"imu", "legs"}
    assert diag.rejected == {"legs": 3}  # a broken sensor shows before its mode comes
    # A far-future stamp is still rejected: it would silence the controller until then.
    asm._on_msg("legs", _msg(4_000_000_000 * 10**9))  # beyond the wall clock (this node has no sim time)
    assert asm.newest_part_ns == 4 * MS and diag.rejected == {"legs": 3, "legs.future_stamp": 1}

    monkeypatch.setattr(frames, "_PARSERS", {"imu": lambda m: "imu", "legs": lambda m: "legs"})
    asm.set_passive(False)
    asm._on_msg("legs", _msg(4 * MS))  # the other half of step 4: ignored
    assert done == [] and asm.sync.pending == {}
    asm._on_msg("imu", _msg(5 * MS))
    asm._on_msg("legs", _msg(5 * MS))
    assert done == [(5 * MS, ("imu", "legs"), ())]
    assert diag.rejected == {"legs": 3, "legs.future_stamp": 1}  # nothing late, missing or dropped
    assert asm.sync.dropped == 0


# -- raw inputs (the controllers): decode when used, the stamp from the CDR bytes when passive ----------

def _serialized_step(ns: int) -> dict[str, bytes]:
    """Every sensor topic's message of one step, serialized as the middleware carries it."""
    from rclpy.serialization import serialize_message

    from udv_supervisor.bench.pingpong import SENSOR_KEYS, _messages

    msgs = _messages(ns)
    return {k: serialize_message(msgs[k]) for k in SENSOR_KEYS}


@pytest.mark.parametrize("ns", [0, 5 * MS, 1_797_241_577_984_117_668, 2**31 * 10**9 - 1])
def test_the_cdr_stamp_is_the_decoded_header_stamp_of_every_sensor_topic(ns):
    from rclpy.serialization import deserialize_message

    from udv_msgs_py.convert import time_to_ns
    from udv_msgs_py.topics import topic

    for key, data in _serialized_step(ns).items():
        decoded = deserialize_message(data, topic(key).msg_class)
        assert frames.cdr_stamp_ns(data) == time_to_ns(decoded.header.stamp) == ns, key


def test_the_cdr_stamp_reads_big_endian_and_gives_up_on_other_encapsulations():
    import struct

    be = b"\x00\x00\x00\x00" + struct.pack(">iI", 12, 345)
    assert frames.cdr_stamp_ns(be) == 12 * 10**9 + 345
    le = _serialized_step(7 * MS)["imu"]
    assert le[:2] == b"\x00\x01"  # what Fast DDS writes here: CDR little-endian
    assert frames.cdr_stamp_ns(b"\x00\x07" + le[2:]) is None  # XCDR2: decode instead
    assert frames.cdr_stamp_ns(le[:11]) is None  # too short to hold a stamp


@pytest.fixture
def raw_assembler():
    """A controller's assembler (``raw``) on the walking node's inputs, with the real parsers."""
    rclpy.init()
    node = rclpy.create_node("udv_test_frames_raw")
    done: list[tuple[int, tuple[str, ...], tuple[str, ...]]] = []
    health = SensorHealthParams(grace_s=0.5, passive_check_every=10)
    diag = Diagnostics(node, "udv_test_frames_raw")
    asm = frames.PartsAssembler(node, diag, ("load_cells", "slider", "gait_clock"),
                                lambda s, parts, errors: done.append(
                                    (s, tuple(sorted(parts or ())), tuple(errors))), health, raw=True)
    try:
        yield asm, done, diag
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _feed(asm, ns: int, broken_cells: bool = False, decoded: list | None = None) -> None:
    """One step's serialized messages into a raw assembler; ``decoded`` collects the topic of
    every message it decodes."""
    from rclpy.serialization import serialize_message

    from udv_msgs_py import convert
    from udv_msgs_py.topics import topic

    step = _serialized_step(ns)
    if broken_cells:
        step["load_cells"] = serialize_message(
            convert.load_cells_to_msg(ns, [float("nan")] + [250.0] * (len(convert.CELL_NAMES) - 1)))
    for k in asm.keys:
        dec = frames.decoder(topic(k))
        counted = dec if decoded is None else (lambda data, k=k, d=dec: decoded.append(k) or d(data))
        asm._on_raw(k, counted, step[k])


def test_a_passive_raw_assembler_checks_one_message_in_n_and_keeps_every_stamp(raw_assembler):
    asm, done, diag = raw_assembler
    asm.set_passive(True)
    decoded = []
    for k in range(1, 26):
        _feed(asm, k * MS, broken_cells=True, decoded=decoded)  # a broken load cell while the robot drives
    assert done == [] and asm.newest_part_ns == 25 * MS and set(asm.last_rx) == set(asm.keys)
    assert len(decoded) == 3 * 3  # messages 1, 11 and 21 of each of the three topics
    assert diag.rejected == {"load_cells": 3}  # still reported before Q2 comes
    # Active: every message decoded and used; the broken one rejected each time.
    asm.set_passive(False)
    _feed(asm, 26 * MS)
    assert done[-1] == (26 * MS, ("gait_clock", "load_cells", "slider"), ())
    _feed(asm, 27 * MS, broken_cells=True)
    _feed(asm, 28 * MS, broken_cells=True)
    assert diag.rejected == {"load_cells": 5} and done[-1][0] == 28 * MS and done[-1][1] == ()


def test_a_raw_assembler_rejects_bytes_that_do_not_decode(raw_assembler):
    from udv_msgs_py.topics import topic

    asm, done, diag = raw_assembler
    asm._on_raw("load_cells", frames.decoder(topic("load_cells")), b"\x00\x01\x00\x00\x05")
    assert diag.rejected == {"load_cells": 1} and "undecodable message (5 bytes)" in diag.last_reject
    assert done == [] and asm.newest_part_ns is None


def test_the_clock_is_read_once_a_step_and_a_future_stamp_is_still_rejected(assembler):
    """Only a stamp newer than every accepted one is checked against the clock (rclpy's
    ``Clock.now`` costs a few µs a call): once a step, not once a message."""
    asm, done, diag = assembler
    calls = []
    real = asm._future_ok
    asm._future_ok = lambda key, stamp: calls.append(stamp) or real(key, stamp)
    for k in range(1, 4):
        asm._on_msg("imu", _msg(k * MS))
        asm._on_msg("legs", _msg(k * MS))
    assert calls == [1 * MS, 2 * MS, 3 * MS] and [d[0] for d in done] == [1 * MS, 2 * MS, 3 * MS]
    asm._on_msg("imu", _msg(4_000_000_000 * 10**9))  # beyond the wall clock: rejected, not kept
    assert diag.rejected == {"imu.future_stamp": 1} and asm.newest_part_ns == 3 * MS
    asm._on_msg("imu", _msg(4 * MS))
    asm._on_msg("legs", _msg(4 * MS))
    assert done[-1][:2] == (4 * MS, ("imu", "legs"))


def test_the_future_check_reads_the_clock_only_beyond_its_last_reading(assembler, monkeypatch):
    """A stamp within the tolerance of an earlier reading of the clock is within it of the
    clock now: the clock is read for the first step, for a stamp beyond the tolerance of the
    last reading, and again after FUTURE_RECHECK_S of steady time, which sees a clock set back."""
    asm, done, diag = assembler
    reads = []
    clock_ns = [10 * 10**9]

    class _Clock:
        def now(self):
            import sys

            from rclpy.time import Time as RosTime

            if sys._getframe(1).f_code.co_name == "_future_ok":  # not the diagnostics' stamp
                reads.append(clock_ns[0])
            return RosTime(nanoseconds=clock_ns[0])

    steady = [100.0]
    monkeypatch.setattr(asm.node, "get_clock", lambda: _Clock())
    monkeypatch.setattr(frames.time, "monotonic", lambda: steady[0])
    tol = asm.health.future_tolerance_s  # 1 s
    for k in range(1, 51):  # 50 steps, 1 ms apart, around the clock's 10 s
        steady[0] += 0.001
        asm._on_msg("imu", _msg(10 * 10**9 + k * MS))
        asm._on_msg("legs", _msg(10 * 10**9 + k * MS))
    assert len(done) == 50 and len(reads) == 1
    far = 10 * 10**9 + int((tol + 0.01) * 1e9)  # beyond the last reading's tolerance: read again
    asm._on_msg("imu", _msg(far))
    assert len(reads) == 2 and diag.rejected == {"imu.future_stamp": 1}
    clock_ns[0] = 12 * 10**9  # the clock moved on: the same stamp is now fine (read again)
    asm._on_msg("imu", _msg(far))
    assert len(reads) == 3 and diag.rejected == {"imu.future_stamp": 1}
    asm._on_msg("legs", _msg(far))
    clock_ns[0] = 5 * 10**9  # set back: seen once the reading is FUTURE_RECHECK_S old
    nxt = far + MS
    asm._on_msg("imu", _msg(nxt))
    assert len(reads) == 3 and asm.newest_part_ns == nxt  # within 0.1 s: the earlier reading stands
    steady[0] += frames.FUTURE_RECHECK_S
    asm._on_msg("imu", _msg(nxt + MS))
    assert len(reads) == 4 and diag.rejected == {"imu.future_stamp": 2}


def test_a_command_that_is_no_serialization_is_a_bad_message():
    """The sim bridge and the supervisor read commands raw: undecodable bytes, plain CDR or
    not, are a BadMessage (held and counted as a bad command), valid ones decode."""
    from rclpy.serialization import serialize_message

    from udv_model.signals import SliderCommand
    from udv_msgs_py.convert import BadMessage, slider_cmd_to_msg
    from udv_msgs_py.topics import topic

    for key in ("voltage_cmd", "steering_cmd", "walking_cmd", "cmd_drive"):
        read = frames.command_decoder(topic(key))
        for junk in (b"\x00\x01\x00\x00\x05\x00\x00\x00" + bytes(8), b"\x00\x07\x00\x00" + b"\xff" * 8, b"", b"\x00\x01"):
            with pytest.raises(BadMessage, match="undecodable"):
                read(junk)
        assert tuple(read(serialize_message(slider_cmd_to_msg(SliderCommand((1.0, -2.0))))).data) == (1.0, -2.0)


def test_two_assemblers_of_a_process_parse_a_shared_message_once_and_each_counts_a_bad_one(raw_assembler,
                                                                                         monkeypatch):
    """The second assembler given the same bytes (a shared reader's fan-out) gets the first
    one's reading; a message that fails validation is rejected by each (each node reports it)."""
    from udv_msgs_py.topics import topic

    asm, done, diag = raw_assembler
    diag2 = Diagnostics(asm.node, "udv_test_frames_raw_2")
    done2 = []
    asm2 = frames.PartsAssembler(asm.node, diag2, asm.keys, lambda s, parts, errors: done2.append((s, parts, errors)),
                                 asm.health, raw=True)
    calls = []
    parsers = {k: (lambda m, k=k, f=f: calls.append(k) or f(m)) for k, f in frames._PARSERS.items()}
    monkeypatch.setattr(frames, "_PARSERS", parsers)
    for ns, broken in ((1 * MS, False), (2 * MS, True), (3 * MS, False)):
        step = _serialized_step(ns)
        if broken:
            from rclpy.serialization import serialize_message

            from udv_msgs_py import convert
            step["load_cells"] = serialize_message(
                convert.load_cells_to_msg(ns, [float("nan")] + [250.0] * (len(convert.CELL_NAMES) - 1)))
        for k in asm.keys:  # the fan-out: the same bytes object to both, in turn
            for a in (asm, asm2):
                a._on_raw(k, frames.decoder(topic(k)), step[k])
    # good messages parsed once for both; the broken one by each
    assert calls.count("slider") == 3 and calls.count("gait_clock") == 3 and calls.count("load_cells") == 4
    assert diag.rejected == diag2.rejected == {"load_cells": 1}
    assert [d[0] for d in done] == [d[0] for d in done2] == [1 * MS, 2 * MS, 3 * MS]
    assert done2[0][1]["slider"] is not None and done2[1][1] is None  # the bad step: no parts, as in the first
    assert done[0][1] == tuple(sorted(done2[0][1]))
