"""``make bench``'s pure-Python parts in quick form (no timing assertions).

The peer libraries (pyfuzzylite, pyadrc) are bench-only dependencies: where
they are not installed their figures are skipped, never faked.
"""

from __future__ import annotations

import importlib.util
import json

import pytest

from udv_supervisor.bench import Row, cpu_times, percentile, steal_share
from udv_supervisor.bench.__main__ import main, markdown, run
from udv_supervisor.bench.graph import _realtime_summary, realtime_stats

HAVE_FL = importlib.util.find_spec("fuzzylite") is not None
HAVE_ADRC = importlib.util.find_spec("pyadrc") is not None


@pytest.fixture(scope="module")
def quick_rows() -> list[Row]:
    rows, _ = run([1, 2], quick=True)
    return rows


def test_fuzzy_rows_and_agreement(quick_rows: list[Row]) -> None:
    fuzzy = [r for r in quick_rows if r.section == 1]
    assert [r.item.split(":")[0].split()[:2] for r in fuzzy] == [["Table", "2"], ["Table", "3"], ["Table", "4"]]
    for r in fuzzy:
        worst = r.extra["max_diff_of_range_vs_skfuzzy"]
        assert 0.0 <= worst <= 1e-6, (r.item, worst)
        assert r.value is not None and r.value > 0.0
        sk = r.peers[0]
        assert sk.name.startswith("scikit-fuzzy") and sk.value > 0.0 and sk.ratio > 0.0
        fl = r.peers[1]
        if HAVE_FL:
            assert fl.value > 0.0 and r.extra["pyfuzzylite_max_diff_of_range_vs_skfuzzy"] < 1e-3
        else:
            assert fl.value is None and "not installed" in fl.note


def test_step_rows(quick_rows: list[Row]) -> None:
    items = [r.item for r in quick_rows if r.section == 2]
    for want in ("steering step, pid", "steering step, fuzzy-pid", "walking step (2 axes), vufc-adrc-kmeans"):
        assert any(i.startswith(want) for i in items), (want, items)
    adrc = next(r for r in quick_rows if r.item.startswith("ADRC of one axis"))
    assert adrc.value > 0.0
    if HAVE_ADRC:
        assert adrc.peers[0].value > 0.0
        # Both controllers actually track the step on the same plant.
        assert adrc.extra["final_error_m"] < 1e-3 and adrc.extra["pyadrc_final_error_m"] < 1e-3
    else:
        assert adrc.peers[0].value is None


def test_table_renders(quick_rows: list[Row]) -> None:
    md = markdown(quick_rows, "header")
    lines = md.splitlines()
    assert lines[2].startswith("| # | measurement")
    assert sum(1 for ln in lines if ln.startswith("| 1 |")) == 3
    assert lines[-1].startswith("Targets missed:")
    assert "no target" in md  # Table 4: shown, not judged


def test_main_writes_results(tmp_path) -> None:
    assert main(["--quick", "--sections", "2", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "results.json").read_text())
    assert doc["cores"] and doc["quick"] is True and len(doc["rows"]) == 6
    assert "| 2 |" in doc["table_markdown"]
    assert doc["reference_loop_s"] > 0 and "reference loop" in doc["table_markdown"]
    assert "cpu_steal" in doc  # None where the machine has no /proc/stat
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


def test_bad_sections_is_a_clear_error(capsys) -> None:
    assert main(["--sections", "9"]) == 2
    assert main(["--sections", "x"]) == 2
    assert "--sections" in capsys.readouterr().err


def test_realtime_stats_counts_latency_overruns_and_jitter() -> None:
    ms = 1_000_000
    sensors = [(k * ms, k * ms + 100_000) for k in range(100)]
    sensors[50] = (50 * ms + 300_000, 50 * ms + 400_000)  # a late period
    commands = [k * ms + 400_000 for k in range(100) if k not in (60, 61)]  # two missed steps
    st = realtime_stats(sensors, commands, 1e-3, settle_s=0.0)
    assert st["periods"] == 99
    assert st["overruns"] == 2
    assert st["latency_p50_s"] == pytest.approx(0.4e-3)
    assert st["jitter_p99_s"] == pytest.approx(0.3e-3)


def test_realtime_stats_at_200_hz_and_a_run_too_short_to_settle() -> None:
    ms = 1_000_000
    sensors = [(5 * k * ms, 5 * k * ms + 100_000) for k in range(400)]  # 2 s at 200 Hz
    commands = [5 * k * ms + 2 * ms for k in range(400)]
    st = realtime_stats(sensors, commands, 5e-3, settle_s=1.0)
    assert st["periods"] == 199 and st["overruns"] == 0
    assert st["jitter_p99_s"] == pytest.approx(0.0, abs=1e-12)  # 5 ms periods at the 5 ms nominal
    assert st["latency_p50_s"] == pytest.approx(2e-3)
    with pytest.raises(RuntimeError, match="only 6 sensor messages after the first 1.97 s"):
        realtime_stats(sensors, commands, 5e-3, settle_s=1.97)


def test_realtime_stats_split_by_mode_and_the_rate_the_loop_held() -> None:
    """Each period goes to the mode in force at its first message's stamp (the supervisor's
    transition times); the loop that skipped every other period after t = 1 s held about 75 % of it."""
    ms = 1_000_000
    stamps = list(range(0, 1000)) + list(range(1000, 2000, 2))  # ms: 1 kHz, then 500 Hz
    sensors = [(k * ms, k * ms + 50_000) for k in stamps]
    # an answer 0.3 ms after every message, but none in Q1 from 1.2 s on
    commands = [k * ms + 300_000 for k in stamps if not 1200 <= k < 1400]
    modes = [(0.5, "Q3"), (1.1, "Q1"), (1.5, "Q3")]
    st = realtime_stats(sensors, commands, 1e-3, settle_s=0.0, modes=modes)
    assert st["rate_share"] == pytest.approx(1499 / 1998)  # 1499 periods x 1 ms over 1998 ms of stamps
    assert st["overruns"] == 100 and st["periods"] == 1499
    g = st["modes"]
    assert set(g) == {"Q3/Q4 (no controller)", "Q1 (steering controller)"}
    q1 = g["Q1 (steering controller)"]
    assert q1["periods"] == 200 and q1["overruns"] == 100  # stamps 1100..1498, every other ms
    assert q1["latency_p50_s"] == pytest.approx(0.3e-3)
    assert g["Q3/Q4 (no controller)"]["overruns"] == 0
    assert g["Q3/Q4 (no controller)"]["periods"] == 1299


def test_cpu_steal_is_the_share_of_busy_time_the_host_took() -> None:
    a = cpu_times("cpu  100 0 50 1000 10 0 5 20 7 0")
    b = cpu_times("cpu  160 0 60 1900 20 0 5 50 9 0")  # +60 user, +10 system, +30 steal; idle and iowait out
    assert a == (100, 0, 50, 1000, 10, 0, 5, 20)  # guest time (inside user) is not counted twice
    assert steal_share(a, b) == pytest.approx(30 / 100)
    assert steal_share(a, a) is None and steal_share(None, b) is None
    with pytest.raises(ValueError, match="not a /proc/stat cpu line"):
        cpu_times("intr 1 2 3")
    now = cpu_times()
    assert now is None or len(now) == 8


def test_the_paced_ping_skips_the_slots_it_was_late_for_as_an_rcl_timer() -> None:
    from udv_supervisor.bench.pingpong import next_slot

    assert next_slot(10.0, 1e-3, 0, 10.0002) == 1  # on time: the next period
    assert next_slot(10.0, 1e-3, 4, 10.0049) == 5  # started late, within its period
    assert next_slot(10.0, 1e-3, 4, 10.0071) == 8  # started 3.1 periods late: 5, 6 and 7 are skipped


def test_a_paced_ping_pong_keeps_its_period() -> None:
    """Paced at 5 ms, 100 steps cannot take less than 99 periods, whatever the machine; every
    round trip is counted, and a round trip longer than the period is late."""
    import os

    from udv_supervisor.bench.graph import pingpong

    d = pingpong(100, {**os.environ, "UDV_EXECUTOR": "events"}, serialized=True, period=5e-3)
    assert d["period_s"] == 5e-3 and len(d["rtt_s"]) == 100
    assert d["wall_s"] >= 99 * 5e-3
    assert d["late"] == sum(x > 5e-3 for x in d["rtt_s"])
    assert d["missed_slots"] >= 0


def test_realtime_summary_takes_medians_and_sums_the_periods() -> None:
    runs = [{"latency_p99_s": p99, "latency_p50_s": 1e-3, "overrun_share": ov, "jitter_p99_s": 2e-3,
             "overruns": n, "periods": 100} for p99, ov, n in ((4e-3, 0.02, 2), (9e-3, 0.05, 5), (5e-3, 0.03, 3))]
    p99, spread, note = _realtime_summary(runs)
    assert p99 == pytest.approx(5e-3) and spread == pytest.approx(5e-3)  # median, max - min
    assert note == "p50 1.00 ms; overruns 3.0% (10 of 300 periods); jitter p99 2.00 ms"


def test_percentile() -> None:
    v = list(range(1, 101))
    assert percentile(v, 50) == 50
    assert percentile(v, 99) == 99
    assert percentile(v, 100) == 100
    with pytest.raises(ValueError):
        percentile([], 50)


def test_process_names_for_the_memory_table() -> None:
    from udv_supervisor.bench.graph import _process_name

    assert _process_name([b"/v/bin/python", b"/v/bin/udv_supervisor", b"--ros-args", b""]) == "udv_supervisor"
    assert _process_name([b"/v/bin/python", b"/v/bin/udv_compose", b"udv_driver", b"udv_sim_bridge",
                          b"--ros-args", b"--params-file", b"x"]) == "udv_compose(udv_driver+udv_sim_bridge)"
    assert _process_name([b"/v/bin/python", b"/v/bin/udv_compose", b"--hub", b"udv_lower", b"udv_driver",
                          b"udv_sim_bridge", b"--ros-args"]) == "udv_compose(udv_driver+udv_sim_bridge)"
    assert _process_name([b"python", b"-m", b"udv_supervisor.bench.pingpong", b"echo"]) == \
        "udv_supervisor.bench.pingpong"


def test_the_ping_pong_carries_the_bridge_step() -> None:
    """The bound's step is the sim bridge's: the same topics (a topic added to the bridge but not here
    made the bound lighter than the graph it bounds)."""
    from udv_sim_bridge.node import STEP_KEYS, SimBridgeParams

    from udv_supervisor.bench import pingpong

    assert pingpong.SENSOR_KEYS == STEP_KEYS
    assert pingpong.GROUND_TRUTH_DECIMATION == SimBridgeParams().ground_truth_decimation
    msgs = pingpong._messages(5_000_000)
    assert set(msgs) == {"clock", "ground_truth", *STEP_KEYS}
    from udv_msgs_py.topics import topic

    for k, m in msgs.items():
        assert isinstance(m, topic(k).msg_class), k


def test_the_serialized_ping_pong_sends_the_typed_one_s_messages() -> None:
    """``--serialized``: each patched buffer decodes (rclpy) to the typed ping-pong's message of
    the same step, so the tighter bound carries the same bytes, not fewer."""
    from rclpy.serialization import deserialize_message

    from udv_msgs_py.topics import topic
    from udv_supervisor.bench import pingpong

    typed, raw = pingpong._messages(0), pingpong._serialized(pingpong._messages(0))
    for ns in (1_000_000, 2_345_000_000):
        for k, m in typed.items():
            pingpong._set_stamp(k, m, ns)
            data = pingpong._patch_stamp(raw[k], ns)
            assert deserialize_message(data, topic(k).msg_class) == m, (k, ns)


def test_graph_rows_judge_the_lockstep_on_the_serialized_bound_and_quote_the_right_figures() -> None:
    """Synthetic measurements through ``graph_rows``: each share is the median of the
    interleaved pairs' ratios, the target follows the serialized bound, and the recorded run
    is compared with the unrecorded lockstep median (a loop variable once took its place)."""
    from udv_supervisor.bench.graph import graph_rows

    def pp(rate):
        return {"steps_per_s": rate * 1000.0, "rtt_s": [1e-3, 2e-3, 3e-3], "late": 2}

    rt = {"latency_p99_s": 5e-3, "latency_p50_s": 1e-3, "overrun_share": 0.02, "jitter_p99_s": 2e-3,
          "overruns": 2, "periods": 100, "rate_share": 0.9, "steal": 0.25,
          "modes": {"Q2 (walking controller)": {"periods": 50, "latency_p99_s": 8e-3, "overrun_share": 0.04},
                    "Q1 (steering controller)": {"periods": 0, "latency_p99_s": None, "overrun_share": None}}}
    m = {"pingpong": [pp(1.0), pp(1.2), pp(1.1)], "pingpong_serialized": [pp(2.0), pp(2.4), pp(2.2)],
         "pingpong_realtime": [pp(1.0)] * 3, "pingpong_realtime_default_rate": [pp(0.2)] * 3,
         "lockstep": [{"sim_per_wall": v, "sim_s": 3.0, "steal": st} for v, st in ((0.5, 0.1), (0.6, 0.3), (0.55, 0.2))],
         "lockstep_composed": [{"sim_per_wall": v, "sim_s": 3.0, "modes": {
             "Q1 (steering controller)": {"sim_s": 1.0, "wall_s": w}, "Q3/Q4 (no controller)": {"sim_s": 2.0, "wall_s": 1.0}}}
             for v, w in ((1.5, 1.0), (1.8, 2.0), (1.7, 4.0))],
         "lockstep_single": [{"sim_per_wall": v, "sim_s": 3.0} for v in (1.4, 2.4, 2.6)],
         "realtime": [rt] * 3, "realtime_composed": [rt] * 3, "realtime_default_rate": [rt] * 3,
         "realtime_single": [{**rt, "latency_p99_s": 0.5e-3, "overrun_share": v, "overruns": n}
                             for v, n in ((0.0002, 1), (0.05, 5), (0.0001, 1))],
         "realtime_default_rate_composed": [rt] * 3,
         "recorded_lockstep": [{"sim_per_wall": v, "sim_s": 3.0, "stepping_wall_s": w} for v, w in
                               ((0.5, 6.0), (0.3, 10.0), (0.44, 7.0))],
         "recorded_counts": [{"/udv/imu": 3000}, {"/udv/imu": 3000, "/udv/wheels/joint_states": 2000},
                             {"/udv/imu": 3500}],
         "recorder_trials": [{"send_rate": 2000.0, "lost": 0, "sent": 4000}], "peak_rss_kib": {"udv_supervisor": 2048}}
    rows = graph_rows(m)
    sep, comp, one = [r for r in rows if r.section == 3]
    assert "--single-process" in one.item and one.peers[0].ratio == pytest.approx(1.0)  # 1.4/2.0, 2.4/2.4, 2.6/2.2
    assert "3 s sim" in sep.item
    # Q1 rates 1.0, 0.5, 0.25 against bounds 2.0, 2.4, 2.2: median rate 0.5, median share 0.5/2.4
    assert comp.note == ("per mode: Q1 (steering controller) 0.500 (0.21 of the bound); "
                         "Q3/Q4 (no controller) 2.000 (0.91 of the bound); CPU steal not known")
    assert sep.note == "CPU steal during the runs 20% (median)"  # no mode figures
    assert [p.value for p in sep.peers] == [pytest.approx(2.2), pytest.approx(1.1)]
    assert sep.peers[0].ratio == pytest.approx(0.25) and sep.peers[1].ratio == pytest.approx(0.5)
    assert comp.peers[0].ratio == pytest.approx(0.75) and comp.peers[1].ratio == pytest.approx(1.5)  # per pair
    assert (sep.met, comp.met) == (False, True)  # 0.25 and 0.75 of the serialized bound
    rec = next(r for r in rows if r.item.startswith("recorded lockstep"))
    assert rec.peers[0].value == pytest.approx(0.55)
    # 3000 steps, 5 topics a run: 12000 missing, 10000, 12000 (a topic with more adds nothing)
    assert "missing from the bags: 34000 of 45000" in rec.note
    assert rec.value == pytest.approx(500.0) and rec.spread == pytest.approx(0.0)  # 3000/6, 5000/10, 3500/7
    # each recorded run against the unrecorded run of its round: 0.5/0.5, 0.3/0.6, 0.44/0.55
    assert "sim s per wall s with recording 0.440 (runs 0.500, 0.300, 0.440), 0.80 of the unrecorded" in rec.note
    assert any(r.item == "peak memory (VmHWM) udv_supervisor" and r.value == 2.0 for r in rows)
    # 4: the paced ping-pong beside each rate; the 1 kHz rows judged, the 200 Hz ones not
    p99_1k = next(r for r in rows if r.item == "real time 1 kHz: sensor-to-command latency p99")
    assert p99_1k.met is False and p99_1k.peers[0].value == pytest.approx(3e-3)
    assert p99_1k.note == "per mode: Q2 (walking controller) p99 8.00 ms, overruns 4.0%"  # Q1 had no period
    ov = next(r for r in rows if r.item == "real time 1 kHz: overruns (periods without a command)")
    assert ov.peers[0].value == pytest.approx(2 / 3) and ov.note == "6 of 300 periods"
    assert next(r for r in rows if r.item.endswith("latency p50")).note == "CPU steal during the runs 25% (median)"
    p99_200 = next(r for r in rows if r.item == "real time 200 Hz (the --realtime default): sensor-to-command "
                   "latency p99")
    assert p99_200.met is None and "paced at 200 Hz" in p99_200.peers[0].name
    one_rt = next(r for r in rows if r.item == "real time 1 kHz, --single-process: sensor-to-command latency p99")
    assert one_rt.met is True and one_rt.value == pytest.approx(0.5e-3)  # the one process's own runs
    assert not any("200 Hz" in r.item and "--single-process" in r.item for r in rows)  # 1 kHz only
    one_ov = next(r for r in rows if r.item == "real time 1 kHz, --single-process: overruns (periods without a command)")
    assert one_ov.met is True and one_ov.value == pytest.approx(0.0002) and one_ov.note == "7 of 300 periods"
    comp_ov = next(r for r in rows if r.item == "real time 1 kHz, --compose: overruns (periods without a command)")
    assert comp_ov.met is False and comp_ov.value == pytest.approx(0.02)  # judged for every layout at 1 kHz
    assert not any("200 Hz" in r.item and "--compose: overruns" in r.item for r in rows)


def test_mode_rates_cut_the_run_at_the_logged_transitions() -> None:
    """Sim and wall time per mode group between the bridge's start and finish: the lines as
    the supervisor logs them (other lines and other nodes' lines are not cuts)."""
    from udv_supervisor.bench.graph import mode_rates

    log = "\n".join([
        "[INFO] [100.000000000] [udv_supervisor]: configured",
        "[INFO] [101.000000000] [udv_supervisor]: S43: Q4 -> Q3 at t=1.000 s",
        "[INFO] [103.000000000] [udv_steering_ctrl]: S31: Q3 -> Q1 at t=9.000 s",  # not the supervisor's
        "[INFO] [104.000000000] [udv_supervisor]: S31: Q3 -> Q1 at t=4.000 s",
        "[WARN] [105.500000000] [udv_supervisor]: activating udv_steering_ctrl again (Q1)",
        "[INFO] [108.000000000] [udv_supervisor]: S13: Q1 -> Q3 at t=6.000 s",
    ])
    got = mode_rates(log, 100.5, 109.0, 7.0)
    assert got == {"Q3/Q4 (no controller)": {"sim_s": pytest.approx(1.0 + 3.0 + 1.0), "wall_s": pytest.approx(0.5 + 3.0 + 1.0)},
                   "Q1 (steering controller)": {"sim_s": pytest.approx(2.0), "wall_s": pytest.approx(4.0)}}


def test_bridge_times_read_the_start_the_finish_and_the_sim_seconds(tmp_path) -> None:
    from udv_supervisor.bench.graph import _bridge_times

    log = tmp_path / "udv_sim_bridge.log"
    log.write_text("[INFO] [10.5] [udv_sim_bridge]: graph matched: lockstep run of 'mission', 29800 steps\n"
                   "[INFO] [12.0] [udv_supervisor]: finished 1 steps (1.00 s sim) in 1 s wall\n"
                   "[INFO] [40.25] [udv_sim_bridge]: finished 29800 steps (29.80 s sim) in 29.75 s wall\n")
    assert _bridge_times(log) == (10.5, 40.25, 29.8)
    log.write_text("[INFO] [10.5] [udv_sim_bridge]: graph matched: lockstep run of 'mission', 29800 steps\n")
    assert _bridge_times(log) == (10.5, None, None)


@pytest.mark.parametrize("reader", ["remote", "local"])
def test_publish_cost_times_every_publish_and_every_reader_gets_them(reader) -> None:
    """``pingpong publish-cost``: the figures come with the readers' acknowledgement (and, in
    the process, the count delivered), and the remote reader it starts is gone afterwards."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "udv_supervisor.bench.pingpong", "publish-cost", "--reader", reader,
                          "--count", "200"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    d = json.loads(out.stdout.strip().splitlines()[-1])
    assert d["reader"] == reader and d["count"] == 200 and d["acked"] is True
    assert 0 < d["p50_us"] <= d["p90_us"] <= d["p99_us"]
    if reader == "local":
        assert d["delivered"] == 200 and "sink_pid" not in d
    else:
        from pathlib import Path

        assert not Path(f"/proc/{d['sink_pid']}").exists(), "the sink process was left running"


def test_callback_summary_per_callback_share_rate_and_long_calls(tmp_path, capsys):
    from udv_supervisor.bench import callbacks

    # 2 s of a 1 kHz tick of 200 us (every tenth 500 us) and a 1 Hz diagnostics of 1 ms;
    # the first 0.5 s is start-up (one 50 ms callback) and left out.
    recs = [(0.0, 0.05, "a:startup")]
    for k in range(2000):
        recs.append((0.5 + k * 1e-3, 500e-6 if k % 10 == 0 else 200e-6, "b:timer1000"))
    recs += [(0.6, 1e-3, "b:timer1000000"), (1.6, 1e-3, "b:timer1000000")]
    recs.sort()
    span, rows = callbacks.summary(recs, skip_s=0.4)
    assert abs(span - 2.0) < 1e-3 and [r["callback"] for r in rows] == ["b:timer1000", "b:timer1000000"]
    tick = rows[0]
    assert abs(tick["per_s"] - 1000) < 1 and tick["p50_s"] == 200e-6 and tick["max_s"] == 500e-6
    assert abs(tick["long_per_s"] - 100) < 1 and abs(tick["core_share"] - 0.23) < 0.002
    f = tmp_path / "x.callbacks.json"
    f.write_text(json.dumps(recs))
    assert callbacks.main([str(f), "--skip", "0.4"]) == 0
    assert "b:timer1000" in capsys.readouterr().out
    assert callbacks.main([str(tmp_path / "none.json")]) == 2


def test_timer_cost_fires_every_timer_and_reports_the_process_cpu() -> None:
    """``pingpong timer-cost``: the timers fire at their rate under the nodes' spin, and the
    process's CPU share is a share of a core."""
    import os
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "udv_supervisor.bench.pingpong", "timer-cost", "--timers", "2",
                          "--period", "0.01", "--seconds", "1.0"], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "UDV_EXECUTOR": "events"})
    assert out.returncode == 0, out.stderr[-2000:]
    d = json.loads(out.stdout.strip().splitlines()[-1])
    assert d["timers"] == 2 and 0.9 <= d["wall_s"] <= 1.5
    assert 120 <= d["calls_per_s"] <= 210  # two timers at 100 Hz
    assert 0.0 < d["core_share"] < 1.0


def test_a_late_reader_is_timed_from_the_lockstep_start() -> None:
    from udv_supervisor.bench.graph import first_sensor_after_start

    got = first_sensor_after_start([(12_000_000_000, 1_000_002_500_000_000), (12_005_000_000, 1_000_002_501_000_000)],
                                   1_000_000.0)
    assert got["first_after_start_s"] == pytest.approx(2.5) and got["first_stamp_s"] == pytest.approx(12.0)
    assert first_sensor_after_start([], 1.0) == {"first_after_start_s": None, "first_stamp_s": None}


def test_the_recorder_row_says_what_bounded_a_trial_without_loss() -> None:
    """The recorder's lossless rate is bounded either by the rates tried or by the blaster
    itself (on two cores it shares them with the recorder): the row says which."""
    from udv_supervisor.bench.graph import blaster_limit

    assert blaster_limit({"target_rate": 80000.0, "send_rate": 59467.0}) == (
        "the blaster's own limit: 59467 of 80000 msgs/s asked for")
    assert blaster_limit({"target_rate": 20000.0, "send_rate": 19991.0}) == "the highest rate tried: 19991 msgs/s"
