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
