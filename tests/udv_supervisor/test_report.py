"""udv report: metrics.json against known values, figures, index.html, bad input; the progress bar.

The bags are written here with the rosbags writer (the recorder's format:
rosbag2 MCAP, version 9, the contract's topics and types, CDR from rclpy), so
the values they hold are known exactly.
"""

from __future__ import annotations

import io
import json
import math
import os
import pty
import select

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import String, UInt8

from udv_model import paper
from udv_model.params import DEFAULT_VEHICLE
from udv_model.signals import DriveCommand, ImuReading, SliderReading, SteeringReading, WheelReading
from udv_msgs_py import convert
from udv_msgs_py.topics import topic
from udv_steering_ctrl.controller import STATE_LABELS
from udv_supervisor import cli
from udv_supervisor.progress import Progress

NS = 1_000_000_000
PNG = b"\x89PNG\r\n\x1a\n"


def strict_json(text: str):
    """JSON as a strict parser reads it: a NaN or Infinity in it (no JSON) fails the test."""
    def refuse(name):
        raise ValueError(f"{name} in the JSON")
    return json.loads(text, parse_constant=refuse)


class BagWriter:
    """The contract's topics into a rosbag2 MCAP bag."""

    def __init__(self, path):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        self.store = get_typestore(Stores.ROS2_JAZZY)
        self.w = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.w.open()
        self.conns = {}

    def write(self, name_or_key: str, t: float, msg, type_name: str | None = None) -> None:
        if name_or_key.startswith("/"):
            name, tn = name_or_key, type_name
        else:
            tp = topic(name_or_key)
            name, tn = tp.name, tp.type_name
        if name not in self.conns:
            self.conns[name] = self.w.add_connection(name, tn, typestore=self.store)
        self.w.write(self.conns[name], int(round(t * NS)), self.cdr(msg, tn))

    def cdr(self, msg, type_name: str) -> bytes:
        """rclpy's CDR, without the trailing bytes its serialize_message leaves after some
        messages (8 after a JointState here); the recorder's raw DDS bytes have none."""
        raw = serialize_message(msg)
        for n in range(len(raw), len(raw) - 17, -4):
            try:
                self.store.deserialize_cdr(raw[:n], type_name)
                return raw[:n]
            except Exception:  # noqa: BLE001 - rosbags raises several kinds for a bad size
                continue
        raise AssertionError(f"cannot serialize {type_name} for rosbags")

    def mode(self, t: float, src: int | None, dst: int) -> None:
        self.write("mode", t, UInt8(data=dst))
        if src is not None:
            self.write("transitions", t, convert.transition_msg(f"S{src}{dst}", src, dst, t))

    def vehicle(self, t: float, speed: float, yaw_rate: float, delta: float, slider_x: float,
                cmd: DriveCommand) -> None:
        ns = int(round(t * NS))
        w = speed / DEFAULT_VEHICLE.wheel_radius
        self.write("imu", t, convert.imu_to_msg(ns, ImuReading(t, yaw_rate, 0.0, speed * yaw_rate)))
        self.write("wheels", t, convert.wheels_to_msg(ns, WheelReading(t, (0.0,) * 4, (w,) * 4)))
        self.write("steering", t, convert.steering_to_msg(ns, SteeringReading(t, delta)))
        self.write("slider", t, convert.slider_to_msg(ns, SliderReading(t, (slider_x, 0.0), (0.0, 0.0))))
        self.write("cmd_drive", t, convert.drive_cmd_to_msg(cmd))

    def close(self) -> None:
        self.w.close()


# -- a synthetic K step (known Table 5 figures) ----------------------------------------------

K0, KD, TAU, T_ON, T_OFF, DT = paper.K_UNCONTROLLED, paper.K_DESIRED, 0.4, 3.0, 9.0, 0.01


def _K(t: float) -> float:
    return K0 if t < T_ON else KD + (K0 - KD) * math.exp(-(t - T_ON) / TAU)


@pytest.fixture(scope="module")
def steering_bag(tmp_path_factory):
    """Q4 -> Q3 -> Q1 (K: first-order step K0 -> K_d, tau 0.4 s) -> Q3, turning at a constant command."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    path = tmp_path_factory.mktemp("bags") / "steer"
    b = BagWriter(path)
    b.mode(0.0, None, 4)
    b.mode(0.5, 4, 3)
    b.mode(T_ON, 3, 1)
    b.mode(T_OFF, 1, 3)
    speed, delta = 15.0, 0.03
    for k in range(int(10.0 / DT) + 1):
        t = k * DT
        K = _K(t)
        r = speed * delta / (DEFAULT_VEHICLE.L * (1 + K * speed * speed))  # Eq. 7, steady
        slider_x = (K - K0) / (KD - K0) * paper.SLIDER_X_AT_K_DESIRED  # K is linear in the slider (Eq. 8)
        b.vehicle(t, speed, r, delta, slider_x, DriveCommand(speed, delta, T_ON <= t < T_OFF))
        if T_ON <= t <= T_OFF:
            row = [t, K, KD] + [0.0] * (len(STATE_LABELS) - 3)
            b.write("steering_state", t, convert.float_array(row, STATE_LABELS))
    diag = DiagnosticArray()
    diag.status = [DiagnosticStatus(name="udv_recorder", message="ok",
                                    values=[KeyValue(key="dropped_total", value="7"),
                                            KeyValue(key="rejected_total", value="0")]),
                   DiagnosticStatus(name="udv_supervisor", message="mode Q1",
                                    values=[KeyValue(key="rejected_total", value="5"),
                                            KeyValue(key="rejected.drive_status.missing", value="3"),
                                            KeyValue(key="rejected.drive_status.late", value="2"),
                                            KeyValue(key="rejected.imu.future_stamp", value="0"),
                                            KeyValue(key="rejected.bogus", value="n/a")])]
    b.write("diagnostics", 9.5, diag)
    bad = convert.slider_to_msg(int(9.7 * NS), SliderReading(9.7, (0.1, 0.0), (0.0, 0.0)))
    bad.name, bad.position = ["slider_x"], [0.1]  # one position: skipped and counted, not a crash
    b.write("slider", 9.7, bad)
    b.close()
    return path


@pytest.fixture(scope="module")
def steering_report(steering_bag, tmp_path_factory):
    out = tmp_path_factory.mktemp("out") / "report"
    assert cli.main(["report", str(steering_bag), "--out", str(out)]) == 0
    return out, strict_json((out / "metrics.json").read_text())


def test_mode_timeline(steering_report):
    _out, m = steering_report
    tl = [(s["mode"], s["t0_s"], s["t1_s"]) for s in m["mode_timeline"]]
    assert tl == [(4, 0.0, 0.5), (3, 0.5, T_ON), (1, T_ON, T_OFF), (3, T_OFF, 10.0)]
    assert m["mode_timeline"][2]["entered_by"] == f"S31 Q3->Q1 t={T_ON:.3f}"


def test_K_step_gives_the_known_table5_figures(steering_report):
    _out, m = steering_report
    (s,) = m["steering_segments"]
    assert s["K_before"] == pytest.approx(K0, rel=1e-9)
    assert s["K_after"] == pytest.approx(KD, rel=1e-6)
    assert s["overshoot_pct"] == pytest.approx(0.0, abs=1e-9)
    # First order: 10-90 % rise tau ln 9, 2 % settling tau ln 50 (to one sample).
    assert s["rise_time_s"] == pytest.approx(TAU * math.log(9), abs=DT)
    assert s["settling_time_s"] == pytest.approx(TAU * math.log(50), abs=DT)
    assert s["steady_state_error_pct"] == pytest.approx(0.0, abs=1e-3)
    assert s["characteristic_speed_before_kmh"] == pytest.approx(3.6 / math.sqrt(K0), rel=1e-6)
    assert s["characteristic_speed_after_kmh"] == pytest.approx(3.6 / math.sqrt(KD), rel=1e-5)
    assert s["slider_x_end_m"] == pytest.approx(paper.SLIDER_X_AT_K_DESIRED, abs=1e-6)


def test_steady_point_yaw_rate_gain_and_drops(steering_report):
    _out, m = steering_report
    pts = m["steady_state_points"]["points"]
    assert len(pts) == 2  # the constant command without control (0.5-3 s) and with it (3-9 s)
    by = {p["controlled"]: p for p in pts}
    for controlled, K in ((False, K0), (True, KD)):
        assert by[controlled]["yaw_rate_gain_per_s"] == pytest.approx(15.0 / DEFAULT_VEHICLE.L / (1 + K * 225),
                                                                      rel=1e-4)
    assert m["steady_state_points"]["K_fit_before"] is None  # single points: no Eq. 41 fit
    d = m["message_drops"]
    assert d["reported"] and d["total"] == 7 and d["by_node"] == {"udv_recorder": {"dropped_total": 7}}
    assert d["rejected_inputs"] == {"udv_recorder": 0, "udv_supervisor": 5}
    # By reason: the non-zero counts, the "rejected." taken off; an unreadable value left out.
    assert d["rejected_by_reason"] == {"udv_supervisor": {"drive_status.late": 2, "drive_status.missing": 3}}
    assert m["malformed_messages"] == {"/udv/slider/joint_states": 1}


def test_drops_from_the_recorders_final_accounting(tmp_path):
    """metadata.yaml's custom_data (written at close) wins over the last, earlier /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    b = BagWriter(tmp_path / "bag")
    b.mode(0.0, None, 4)
    diag = DiagnosticArray()
    diag.status = [DiagnosticStatus(name="udv_recorder", values=[KeyValue(key="lost_total", value="1"),
                                                                 KeyValue(key="lost./udv/imu", value="1")])]
    b.write("diagnostics", 1.0, diag)
    for k, v in {"lost_total": "3", "lost./udv/imu": "3", "lost./udv/mode": "0", "dds_lost_total": "2",
                 "received_total": "99"}.items():
        b.w.set_custom_data(f"udv_recorder.{k}", v)
    b.close()
    out = tmp_path / "out"
    assert cli.main(["report", str(tmp_path / "bag"), "--out", str(out)]) == 0
    d = strict_json((out / "metrics.json").read_text())["message_drops"]
    assert d["source"].startswith("metadata.yaml") and d["total"] == 5
    assert d["by_node"] == {"udv_recorder": {"lost_total": 3, "lost./udv/imu": 3, "dds_lost_total": 2}}


def test_figures_and_index(steering_report):
    out, m = steering_report
    assert m["figures"] == ["fig9_steering.png", "fig12_steady_state.png"]
    assert set(m["figures_skipped"]) == {"fig10_walking.png", "fig13_zmp.png"}
    page = (out / "index.html").read_text()
    for name in m["figures"]:
        data = (out / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000
        assert f"src='{name}'" in page
    assert "metrics.json" in page and "Q1 steady-state steering" in page


# -- a fixed-angle test (section 6.2) on the linear model: Eq. 41 gives K back exactly ----------

def test_fixed_angle_runs_give_K_by_eq41(tmp_path):
    L, delta, t_step, dt = DEFAULT_VEHICLE.L, 0.08, 2.5, 0.02
    ays = (0.5, 1.0, 1.5, 2.0, 2.5, 3.5)  # the last above 0.3 g: plotted, not fitted
    runs = ((False, +1, K0), (True, +1, KD), (True, -1, KD))
    b = BagWriter(tmp_path / "bag")
    b.mode(0.0, None, 3)
    t = 0.0
    for controlled, direction, K in runs:
        if controlled and t > 0 and not getattr(b, "_q1", False):
            b.mode(t, 3, 1)
            b._q1 = True
        for ay in ays:
            u = math.sqrt(ay * L / (delta - K * L * ay))
            r = u * delta / (L * (1 + K * u * u))  # Eq. 7
            for _k in range(int(round(t_step / dt))):
                b.vehicle(t, u, direction * r, direction * delta, 0.0, DriveCommand(u, direction * delta, controlled))
                t += dt
    b.close()
    out = tmp_path / "out"
    assert cli.main(["report", str(tmp_path / "bag"), "--out", str(out)]) == 0
    m = strict_json((out / "metrics.json").read_text())
    sp = m["steady_state_points"]
    assert len(sp["points"]) == len(runs) * len(ays)
    assert sp["K_fit_before"] == pytest.approx(K0, rel=1e-6)
    assert sp["K_fit_after"] == pytest.approx(KD, rel=1e-6)
    assert sp["characteristic_speed_kmh_after"] == pytest.approx(3.6 / math.sqrt(KD), rel=1e-6)
    assert {(p["controlled"], p["direction"]) for p in sp["points"]} == {(False, 1), (True, 1), (True, -1)}
    assert all(p["alpha_diff_deg"] >= -1e-9 for p in sp["points"])  # understeer
    assert "fig12_steady_state.png" in m["figures"]


# -- walking, from a library-loop trace ----------------------------------------------------

@pytest.fixture(scope="module")
def walking(tmp_path_factory):
    from udv_supervisor.walk_loop import run_walking

    tr = run_walking("vufc-adrc-kmeans", duration=1.5, seed=2)
    path = tmp_path_factory.mktemp("bags") / "walk"
    b = BagWriter(path)
    b.mode(0.0, None, 4)
    b.mode(float(tr.t[0]), 4, 2)
    labels = ("t", "zmp_x", "zmp_y", "zmp_d_x", "zmp_d_y", "zmp_true_x", "zmp_true_y", "level_x", "level_y",
              "rd1_x", "rd1_y", "support")
    code = {"double": 0, "left": 1, "right": 2}
    for k, t in enumerate(tr.t):
        t = float(t)
        ns = int(round(t * NS))
        row = [t, *tr.zmp[k], *tr.zmp_d[k], *tr.zmp_true[k], *tr.level[k], *tr.target[k], code[tr.support[k]]]
        b.write("/udv/walking_ctrl/state", t, convert.float_array(row, labels), "std_msgs/msg/Float64MultiArray")
        b.write("slider", t, convert.slider_to_msg(ns, SliderReading(t, tuple(tr.slider[k]), (0.0, 0.0))))
    b.close()
    out = tmp_path_factory.mktemp("out") / "walk_report"
    assert cli.main(["report", str(path), "--out", str(out)]) == 0
    return tr, out, strict_json((out / "metrics.json").read_text())


def test_walking_metrics_match_the_library_loop(walking):
    tr, _out, m = walking
    (w,) = m["walking_segments"]
    for k, v in tr.metrics.items():
        if k == "controller":
            continue
        assert w[k] == pytest.approx(v, rel=1e-6, abs=1e-12), k
    lv = tr.level[:, 0][tr.level[:, 0] > 0]
    assert w["level_histogram_x"] == {f"L{i}": int(np.sum(lv == i)) for i in range(1, 6)}
    assert w["support_phases_from"] == "telemetry"


def test_walking_figures(walking):
    _tr, out, m = walking
    assert m["figures"] == ["fig10_walking.png", "fig13_zmp.png"]
    page = (out / "index.html").read_text()
    for name in m["figures"]:
        assert (out / name).read_bytes().startswith(PNG) and f"src='{name}'" in page


def test_walking_from_the_contract_topics(walking, tmp_path):
    """ZMPs as PointStamped, the labelled state logged a step late, the gait clock's plan time."""
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import TimeReference

    from udv_sim_bridge.humanoid_plant import HumanoidPlant

    tr, _out, _m = walking
    dt = float(tr.t[1] - tr.t[0])
    plant = HumanoidPlant(1.5, dt, 2)
    t_plan0 = float(plant.plan.t[plant.k0])  # plan time of the trace's t = 0
    labels = ["plan_time", "walking", "ok"] + [f"{k}_{ax}" for ax in "xy" for k in ("level", "target", "u")]
    b = BagWriter(tmp_path / "bag")
    b.mode(0.0, None, 4)
    b.mode(float(tr.t[0]), 4, 2)

    def point(ns, xy, frame="odom"):
        m = PointStamped()
        m.header.stamp = convert.ns_to_time(ns)
        m.header.frame_id = frame
        m.point.x, m.point.y = float(xy[0]), float(xy[1])
        return m

    for k, t in enumerate(tr.t):
        t = float(t)
        ns = int(round(t * NS))
        clock = TimeReference(source="walking")
        clock.header.stamp = convert.ns_to_time(ns)
        clock.time_ref = convert.ns_to_time(int(round((t + t_plan0) * NS)))
        b.write("/udv/gait/clock", t, clock, "sensor_msgs/msg/TimeReference")
        if np.all(np.isfinite(tr.zmp[k])):
            b.write("/udv/walking_ctrl/zmp_measured", t, point(ns, tr.zmp[k]), "geometry_msgs/msg/PointStamped")
        b.write("/udv/walking_ctrl/zmp_desired", t, point(ns, tr.zmp_d[k]), "geometry_msgs/msg/PointStamped")
        b.write("/udv/sim/zmp_true", t, point(ns, tr.zmp_true[k]), "geometry_msgs/msg/PointStamped")
        row = [t + t_plan0, 1.0, 1.0] + [v for i in (0, 1) for v in (tr.level[k, i], tr.target[k, i], tr.u[k, i])]
        b.write("/udv/walking_ctrl/state", t + dt, convert.float_array(row, labels),  # recorder clock: a step late
                "std_msgs/msg/Float64MultiArray")
        b.write("slider", t, convert.slider_to_msg(ns, SliderReading(t, tuple(tr.slider[k]), (0.0, 0.0))))
    b.close()
    out = tmp_path / "out"
    assert cli.main(["report", str(tmp_path / "bag"), "--out", str(out)]) == 0
    m = strict_json((out / "metrics.json").read_text())
    (w,) = m["walking_segments"]
    assert w["support_phases_from"] == "gait plan at the recorded plan time"
    ok = np.all(np.isfinite(tr.zmp), axis=1)
    assert ok.all(), "the trace lost ground contact: the comparison below assumes every step has a ZMP"
    for k, v in tr.metrics.items():
        if k != "controller":
            assert w[k] == pytest.approx(v, rel=1e-6, abs=1e-12), k
    assert m["figures"] == ["fig10_walking.png", "fig13_zmp.png"]


def test_sim_walking_plot_uses_the_report_figure(walking, tmp_path):
    from udv_supervisor.cli import plot_walking

    tr, _out, _m = walking
    plot_walking(tr, str(tmp_path / "w.png"))
    assert (tmp_path / "w.png").read_bytes().startswith(PNG)


# -- bad input -------------------------------------------------------------------------------

def _foreign_bag(path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/chatter", "std_msgs/msg/String", typestore=get_typestore(Stores.ROS2_JAZZY))
        w.write(c, 1, serialize_message(String(data="hello")))


def _empty_bag(path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        w.add_connection("/udv/mode", "std_msgs/msg/UInt8", typestore=get_typestore(Stores.ROS2_JAZZY))


def test_bad_input_is_a_clear_error(tmp_path, capsys, steering_bag):
    empty_dir = tmp_path / "empty_dir"
    empty_dir.mkdir()
    foreign_dir = tmp_path / "foreign_dir"
    foreign_dir.mkdir()
    (foreign_dir / "notes.txt").write_text("not a bag")
    _foreign_bag(tmp_path / "foreign_bag")
    _empty_bag(tmp_path / "empty_bag")
    cases = ((tmp_path / "missing", "not a directory"), (empty_dir, "no metadata.yaml"),
             (foreign_dir, "no metadata.yaml"), (tmp_path / "foreign_bag", "none of the UDV topics"),
             (tmp_path / "empty_bag", "no messages"))
    for d, why in cases:
        before = {p.name: p.read_bytes() for p in d.iterdir()} if d.exists() else None
        assert cli.main(["report", str(d), "--out", str(tmp_path / "out")]) == 2
        err = capsys.readouterr().err
        assert err.startswith("udv report: ") and why in err and "Traceback" not in err, err
        assert before == ({p.name: p.read_bytes() for p in d.iterdir()} if d.exists() else None)
        assert not (tmp_path / "out").exists()
    assert cli.main(["report", str(steering_bag), "--out", str(steering_bag / "r")]) == 2
    assert "never changes a bag" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert cli.main(["report", str(steering_bag), "--out", str(tmp_path / "file")]) == 2
    assert "not a directory" in capsys.readouterr().err


# -- progress bar ---------------------------------------------------------------------------------

class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_silent_off_a_terminal():
    s = io.StringIO()
    with Progress(10, "work", stream=s) as bar:
        for i in range(11):
            bar.update(i)
    assert s.getvalue() == ""
    t = FakeTTY()
    with Progress(10, "work", stream=t, enabled=False) as bar:
        bar.update(5)
    assert t.getvalue() == ""


def test_progress_draws_on_a_terminal():
    now = [0.0]
    s = FakeTTY()
    bar = Progress(200, "work", stream=s, width=10, clock=lambda: now[0])
    now[0] = 1.0
    bar(60, 200)  # the callback form
    assert s.getvalue() == "\rwork [###.......]  30%  60/200  2.3 s left"
    now[0] = 1.05
    bar.update(70)  # within min_interval: not redrawn
    assert s.getvalue().count("\r") == 1
    now[0] = 4.0
    bar.update(200)
    bar.close()
    out = s.getvalue()
    assert out.endswith("\n") and out.count("\r") == 2  # the final state drawn once, then the line ends
    assert out.split("\r")[-1].rstrip() == "work [##########] 100%  200/200  4.0 s"  # padded over the longer line


def test_progress_on_a_real_pty():
    master, slave = pty.openpty()
    try:
        with os.fdopen(slave, "w", closefd=False) as stream:
            with Progress(3, "pty", stream=stream, min_interval=0.0) as bar:
                for i in range(4):
                    bar.update(i)
        out = ""
        while select.select([master], [], [], 0.5)[0]:  # everything written so far
            out += os.read(master, 4096).decode()
    finally:
        os.close(master)
        os.close(slave)
    assert "pty [" in out and "3/3" in out


def test_levels_train_off_a_terminal_prints_no_bar(tmp_path, capsys):
    assert cli.main(["levels", "train", "--samples", "500", "--seed", "1", "--out", str(tmp_path / "l.json")]) == 0
    err = capsys.readouterr().err
    assert "simulating walkers" not in err


def test_a_report_that_cannot_be_written_fails_before_the_bag_is_read(tmp_path, monkeypatch, capsys):
    """Its directory is made first (a long bag takes a while to read); a bag that cannot be read
    leaves no empty report directory behind."""
    from udv_supervisor import report

    bag = tmp_path / "bag"
    bag.mkdir()
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setattr(report, "read_bag", lambda *a, **k: (_ for _ in ()).throw(AssertionError("bag read")))
    assert cli.main(["report", str(bag), "--out", str(blocker / "report")]) == 2
    assert "cannot be created" in capsys.readouterr().err
    monkeypatch.undo()
    out = tmp_path / "new_report"
    assert cli.main(["report", str(tmp_path / "no_bag"), "--out", str(out)]) == 2
    assert not out.exists()


def test_the_launch_summary_times_transitions_from_the_bags_start(tmp_path):
    """A real-time run's supervisor stamps its transitions with the wall clock's epoch: the
    summary ``udv launch`` prints times them from the bag's start; a text that does not parse
    is timed by when the recorder got it."""
    from udv_supervisor import bagtools

    t0 = 1798211450.0
    b = BagWriter(tmp_path / "bag")
    b.write("slider", t0, convert.slider_to_msg(int(t0 * NS), SliderReading(t0, (0.0, 0.0), (0.0, 0.0))))
    b.write("transitions", t0 + 0.30, String(data=f"S43 Q4->Q3 t={t0 + 0.215:.3f}"))
    b.write("transitions", t0 + 1.00, String(data=f"S31 Q3->Q1 t={t0 + 0.960:.3f}"))
    b.write("transitions", t0 + 2.50, String(data="not a transition"))
    b.close()
    s = bagtools.summarize(tmp_path / "bag")
    assert s.transition_times_s == pytest.approx([0.215, 0.960, 2.5], abs=1e-6)
    assert s.mode_sequence == [4, 3, 1]
    text = cli.summary_text(s, tmp_path / "bag")
    assert "\n    0.215 s  S43 Q4->Q3 t=1798211450.215\n    0.960 s  S31 Q3->Q1 t=1798211450.960\n" in text, text


def test_a_run_retuned_while_running_says_so(tmp_path, steering_report):
    """A controller's gains set while it ran (node_tools.Retuning) show in metrics.json, in an
    assumption that the figures mix the gains, and in index.html; a run without has none."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    assert steering_report[1]["retuned_while_running"] == {}
    b = BagWriter(tmp_path / "bag")
    for t, vals in ((1.0, {"retunes": "0"}), (2.0, {"retunes": "1", "retuned.gains.kp0": "60.0 at t=1.500"}),
                    (3.0, {"retunes": "0"}),  # respawned: counts from 0 again
                    (4.0, {"retunes": "1", "retuned.gains.k_u": "45.0 at t=3.700"})):
        st = DiagnosticStatus(name="udv_steering_ctrl", values=[KeyValue(key=k, value=v) for k, v in vals.items()])
        b.write("diagnostics", t, DiagnosticArray(status=[st]))
    st = DiagnosticStatus(name="udv_walking_ctrl", values=[KeyValue(key="retunes", value="0")])
    b.write("diagnostics", 4.0, DiagnosticArray(status=[st]))
    b.close()
    out = tmp_path / "out"
    assert cli.main(["report", str(tmp_path / "bag"), "--out", str(out)]) == 0
    m = strict_json((out / "metrics.json").read_text())
    assert m["retuned_while_running"] == {"udv_steering_ctrl": {
        "count": 2, "latest": {"gains.k_u": "45.0 at t=3.700", "gains.kp0": "60.0 at t=1.500"}}}
    assert any(a.startswith("udv_steering_ctrl was retuned while it ran") for a in m["assumptions"])
    assert "<h2>Retuned while running</h2>" in (out / "index.html").read_text()


@pytest.mark.parametrize("counts,total", [([], 0), ([0, 0], 0), ([0, 1, 1, 3], 3), ([2, 2, 0, 1], 3),
                                          ([1, 0, 0, 2, 1], 4)])
def test_a_counter_counts_on_across_the_nodes_restarts(counts, total):
    from udv_supervisor.bagtools import count_across_restarts

    assert count_across_restarts(counts) == total
