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
