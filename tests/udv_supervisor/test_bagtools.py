"""udv bag info on good and bad bag directories (never a traceback, never a change)."""

import json

from rclpy.serialization import serialize_message
from std_msgs.msg import String

from udv_supervisor import cli


def _tiny_bag(path, transitions: bool = True):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        m = w.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=store)
        if transitions:
            c = w.add_connection("/udv/mode_transitions", "std_msgs/msg/String", typestore=store)
            w.write(c, 2_000_000_000, serialize_message(String(data="S43 Q4->Q3 t=2.000")))
        from rosgraph_msgs.msg import Clock

        for k in range(11):
            w.write(m, k * 500_000_000, serialize_message(Clock()))


def test_info_of_a_bag(tmp_path, capsys):
    bag = tmp_path / "bag"
    _tiny_bag(bag)
    assert cli.main(["bag", "info", str(bag), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    counts = {t["topic"]: t["count"] for t in d["topics"]}
    assert counts == {"/clock": 11, "/udv/mode_transitions": 1}
    assert abs(d["duration_s"] - 5.0) < 1e-6
    assert d["mode_timeline"] == [{"t_s": 2.0, "transition": "S43 Q4->Q3 t=2.000"}]
    by = {t["topic"]: t for t in d["topics"]}
    # A topic's rate is over its own span: /clock 10 intervals in 5 s; one message has no rate.
    assert (by["/clock"]["first_s"], by["/clock"]["last_s"]) == (0.0, 5.0)
    assert abs(by["/clock"]["rate_hz"] - 2.0) < 1e-9
    assert by["/udv/mode_transitions"]["first_s"] == by["/udv/mode_transitions"]["last_s"] == 2.0
    assert by["/udv/mode_transitions"]["rate_hz"] == 0.0


def test_info_rates_over_each_topics_span_and_without_spans_over_the_bag(tmp_path, monkeypatch, capsys):
    """A topic published in one phase shows the rate it ran at (a bag's walk topics: 1000 Hz,
    not their share of the whole bag). Without the spans (a file with no summary to seek),
    the counts stand and the rate is over the whole bag."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    from rosgraph_msgs.msg import Clock

    from udv_supervisor import bagtools

    store = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        every = w.add_connection("/clock", "rosgraph_msgs/msg/Clock", typestore=store)
        late = w.add_connection("/late", "rosgraph_msgs/msg/Clock", typestore=store)
        for k in range(101):  # 0..10 s at 10 Hz
            w.write(every, k * 100_000_000, serialize_message(Clock()))
        for k in range(21):  # 8..9 s at 20 Hz
            w.write(late, 8_000_000_000 + k * 50_000_000, serialize_message(Clock()))
    by = {t["topic"]: t for t in bagtools.info(bag)["topics"]}
    assert abs(by["/clock"]["rate_hz"] - 10.0) < 1e-9 and abs(by["/late"]["rate_hz"] - 20.0) < 1e-9
    assert (by["/late"]["first_s"], by["/late"]["last_s"]) == (8.0, 9.0)
    text = bagtools.info_text(bagtools.info(bag))
    assert "    8.000    9.000" in text

    def no_spans(path):
        raise OSError("no summary")

    monkeypatch.setattr(bagtools, "topic_spans", no_spans)
    by = {t["topic"]: t for t in bagtools.info(bag)["topics"]}
    assert by["/late"]["count"] == 21 and by["/late"]["first_s"] is None
    assert abs(by["/late"]["rate_hz"] - 21 / 10.0) < 1e-9
    line = next(x for x in bagtools.info_text(bagtools.info(bag)).splitlines() if x.startswith("/late "))
    assert line.split()[-2:] == ["-", "-"]


def test_info_of_a_bag_without_transitions(tmp_path, capsys):
    """No /udv/mode_transitions at all (a recorder killed before the first one): an empty
    timeline. rosbags reads an empty connection list as every connection; asked for none,
    read_topics once took the /clock messages and failed on them (KeyError)."""
    from udv_supervisor import bagtools

    bag = tmp_path / "bag"
    _tiny_bag(bag, transitions=False)
    assert bagtools.read_topics(bag, ["/udv/mode_transitions"]) == {"/udv/mode_transitions": []}
    assert cli.main(["bag", "info", str(bag), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["mode_timeline"] == [] and d["topics"][0]["count"] == 11


def test_bad_bag_directories_get_a_clear_error_and_stay_untouched(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("not a bag")
    truncated = tmp_path / "trunc"
    _tiny_bag(truncated)
    mcap = next(truncated.glob("*.mcap"))
    mcap.write_bytes(mcap.read_bytes()[:40])
    for d, why in ((tmp_path / "missing", "not a directory"), (empty, "no metadata.yaml"),
                   (foreign, "no metadata.yaml"), (truncated, "unreadable bag")):
        before = {p.name: p.read_bytes() for p in d.iterdir()} if d.exists() else None
        assert cli.main(["bag", "info", str(d)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("udv bag info: ") and why in err and "Traceback" not in err
        after = {p.name: p.read_bytes() for p in d.iterdir()} if d.exists() else None
        assert before == after
