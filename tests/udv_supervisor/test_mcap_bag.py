"""The crash-safe MCAP bag writer and its repair (pure module; one real SIGKILL of a writer process)."""

import hashlib
import signal
import subprocess
import sys
import textwrap
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from udv_supervisor import cli
from udv_supervisor.mcap_bag import (BagError, BagWriter, iter_decoded, qos_profile_dict, repair, scan_mcap)


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _joint(k: int) -> bytes:
    m = JointState()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
    m.name = ["slider_x"]
    m.position = [float(k)]
    return serialize_message(m)


def _write(path: Path, n: int = 400, compression: str = "none", close: bool = True, clock=None):
    """n JointStates at 1 kHz log time and a String every 100; returns the writer."""
    w = BagWriter(path, compression=compression, clock=clock or FakeClock(), chunk_bytes=4096)
    j = w.add_topic("/udv/slider/joint_states", "sensor_msgs/msg/JointState",
                    [qos_profile_dict(depth=2000)])
    s = w.add_topic("/udv/mode_transitions", "std_msgs/msg/String",
                    [qos_profile_dict(depth=100, durability="transient_local")])
    for k in range(n):
        w.write(j, k * 1_000_000, _joint(k), sequence=k + 1)
        if k % 100 == 0:
            w.write(s, k * 1_000_000, serialize_message(String(data=f"t={k}")), sequence=k // 100 + 1)
    if close:
        w.close({"note": "test"})
    return w


def _digest(d: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.iterdir())}


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_bag_opens_with_rosbags_and_the_mcap_ros2_decoder(tmp_path, compression):
    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    _write(tmp_path / "bag", compression=compression)
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag.mcap"] and meta["message_count"] == 404
    assert meta["custom_data"] == {"note": "test"}
    with Reader(tmp_path / "bag") as r:
        conns = {c.topic: c for c in r.connections}
        assert conns["/udv/slider/joint_states"].msgcount == 400
        q = conns["/udv/mode_transitions"].ext.offered_qos_profiles[0]
        assert q.depth == 100 and q.durability.name == "TRANSIENT_LOCAL"
        assert "MSG: std_msgs/Header" in conns["/udv/slider/joint_states"].msgdef.data
        assert sum(1 for _ in r.messages()) == 404
    with open(tmp_path / "bag" / "bag.mcap", "rb") as f:
        rd = make_reader(f)
        assert rd.get_header().profile == "ros2"
        summ = rd.get_summary()
        assert {s.encoding for s in summ.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summ.channels.values()} == {"cdr"}
        for c in summ.channels.values():
            assert yaml.safe_load(c.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
            assert c.metadata["topic_type_hash"].startswith("RIHS01_")
        assert summ.statistics.message_count == 404 and len(summ.chunk_indexes) > 1
        assert [m.name for m in rd.iter_metadata()] == ["rosbag2"]
    # A linear pass as a streaming viewer reads it: every record, CRCs checked, footer and magic at the end.
    from mcap.records import Footer
    from mcap.stream_reader import StreamReader

    with open(tmp_path / "bag" / "bag.mcap", "rb") as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    assert isinstance(records[-1], Footer) and records[-1].summary_start > 0
    decoded = list(iter_decoded(tmp_path / "bag" / "bag.mcap"))
    joints = [m for t, _ns, m in decoded if t == "/udv/slider/joint_states"]
    assert [m.position[0] for m in joints] == [float(k) for k in range(400)]
    assert Counter(t for t, _, _ in decoded)["/udv/mode_transitions"] == 4


def test_chunks_are_flushed_by_log_time_and_by_wall_time(tmp_path):
    clock = FakeClock()
    w = BagWriter(tmp_path / "bag", clock=clock, flush_period_s=0.05, chunk_bytes=1 << 20)
    c = w.add_topic("/udv/slider/joint_states", "sensor_msgs/msg/JointState")
    for k in range(49):  # 48 ms of log time, no wall time: one open chunk
        w.write(c, k * 1_000_000, _joint(k))
    assert w.flushes == 0
    w.write(c, 50_000_000, _joint(50))  # spans 50 ms of log time
    assert w.flushes == 1
    w.write(c, 51_000_000, _joint(51))
    clock.t = 0.049
    assert not w.tick()
    clock.t = 0.051  # 51 ms of wall time since the chunk opened
    assert w.tick() and w.flushes == 2
    # What a SIGKILL leaves now: every message written so far is on disk.
    size = w.path.stat().st_size
    (tmp_path / "kill").mkdir()
    (tmp_path / "kill" / "kill.mcap").write_bytes(w.path.read_bytes()[:size])
    assert repair(tmp_path / "kill").messages == 51
    w.close()


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_repair_of_every_cut_keeps_a_prefix_of_the_messages(tmp_path, compression):
    _write(tmp_path / "bag", n=120, compression=compression)
    data = (tmp_path / "bag" / "bag.mcap").read_bytes()
    expected = [float(k) for k in range(120)]
    last = -1
    partial = 0
    for i, cut in enumerate(range(0, len(data) + 1, max(1, len(data) // 100))):
        d = tmp_path / f"cut{i}"
        d.mkdir()
        (d / "cut.mcap").write_bytes(data[:cut])
        before = _digest(d)
        try:
            rep = repair(d)
        except BagError as exc:  # nothing recoverable yet: a clear error
            assert "cut" in str(exc) or "no channel" in str(exc) or "empty" in str(exc)
            assert _digest(d) == before
            continue
        if i % 10 == 0:  # an external reader now and then (slow), our scanner of the result always
            got = [m.position[0] for t, _ns, m in iter_decoded(rep.mcap) if t == "/udv/slider/joint_states"]
        else:
            sc = scan_mcap(rep.mcap)
            assert sc.complete
            jid = next((c for c, ch in sc.channels.items() if ch[0] == "/udv/slider/joint_states"), None)
            got = [deserialize_message(m[4], JointState).position[0] for m in sc.messages if m[0] == jid]
        assert got == expected[:len(got)], "repair must keep a prefix, in order, nothing invented"
        assert len(got) >= last
        last = len(got)
        partial += sum(f.partial_chunk_messages for f in rep.files)
        assert (d / "cut.mcap").read_bytes() == data[:cut], "the original file is never changed"
        assert (d / "metadata.yaml").exists()
    assert last == 120
    if compression == "none":  # (a cut-off zstd block cannot be decoded)
        assert partial > 0, "the complete records of a cut-off chunk are recovered too"


def test_repair_report_and_outputs(tmp_path):
    w = _write(tmp_path / "bag", n=300, close=False)
    w.flush()
    w.abort()  # what SIGKILL leaves after a flush: no summary, no footer, no metadata.yaml
    assert scan_mcap(w.path).complete is False
    rep = repair(tmp_path / "bag", tmp_path / "fixed")
    assert rep.counts == {"/udv/slider/joint_states": 300, "/udv/mode_transitions": 3}
    assert "unchanged" in rep.text()
    from rosbags.rosbag2 import Reader

    with Reader(tmp_path / "fixed") as r:
        assert sum(c.msgcount for c in r.connections) == 303
    # In place: the directory becomes a valid bag, the cut-off file stays as it was.
    before = (tmp_path / "bag" / "bag.mcap").read_bytes()
    rep2 = repair(tmp_path / "bag")
    assert rep2.mcap == tmp_path / "bag" / "bag.repaired.mcap"
    assert (tmp_path / "bag" / "bag.mcap").read_bytes() == before
    with Reader(tmp_path / "bag") as r:
        assert sum(c.msgcount for c in r.connections) == 303
    with pytest.raises(BagError, match="already has a metadata.yaml"):
        repair(tmp_path / "bag")
    with pytest.raises(BagError, match="already exists"):
        repair(tmp_path / "bag", tmp_path / "fixed")


def test_cli_repair_bad_input_is_a_clear_error_and_changes_nothing(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("not a bag")
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "fake.mcap").write_bytes(b"PK\x03\x04 a zip file")
    sqlite = tmp_path / "sqlite"
    sqlite.mkdir()
    (sqlite / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n")
    (sqlite / "sqlite.db3").write_bytes(b"SQLite format 3\x00")
    afile = tmp_path / "afile"
    afile.write_text("x")
    cases = ((tmp_path / "missing", "does not exist"), (afile, "not a directory"), (empty, "empty directory"),
             (foreign, "no .mcap file"), (fake, "not an MCAP file"), (sqlite, "storage 'sqlite3'"))
    for d, why in cases:
        before = _digest(d) if d.is_dir() else None
        assert cli.main(["bag", "repair", str(d)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("udv bag repair: ") and why in err and "Traceback" not in err, err
        assert (_digest(d) if d.is_dir() else None) == before


def test_cli_repair_of_a_cut_bag(tmp_path, capsys):
    w = _write(tmp_path / "bag", n=200, close=False)
    w.flush()
    w.abort()
    assert cli.main(["bag", "info", str(tmp_path / "bag")]) == 2
    assert "udv bag repair" in capsys.readouterr().err
    assert cli.main(["bag", "repair", str(tmp_path / "bag")]) == 0
    out = capsys.readouterr().out
    assert "202 messages on 2 topics" in out
    assert cli.main(["bag", "info", str(tmp_path / "bag"), "--json"]) == 0


_KILLED_WRITER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import String
    from udv_supervisor.mcap_bag import BagWriter
    w = BagWriter(Path(sys.argv[1]))
    c = w.add_topic("/udv/mode_transitions", "std_msgs/msg/String")
    k = 0
    while True:
        ns = time.time_ns()
        w.write(c, ns, serialize_message(String(data=str(ns))))
        k += 1
        if k == 200:
            print("running", flush=True)
        time.sleep(0.001)
""")


def test_sigkill_of_a_writing_process_loses_under_0_2_s(tmp_path):
    """A real process writing at ~1 kHz (log time = wall time), killed with SIGKILL."""
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_WRITER, str(tmp_path / "bag")],
                            stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == "running"
        time.sleep(0.3)
        t_kill = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert not (tmp_path / "bag" / "metadata.yaml").exists()
    rep = repair(tmp_path / "bag")
    last = max(int(m.data) for _t, _ns, m in iter_decoded(rep.mcap))
    lost_s = (t_kill - last) * 1e-9
    print(f"writer killed after {rep.messages} messages: {lost_s * 1e3:.1f} ms of data lost")
    assert rep.messages >= 200
    assert lost_s <= 0.2, f"SIGKILL lost {lost_s:.3f} s of data"
