"""The launcher's pure parts: which nodes start, the DDS environment, bad configurations."""

from __future__ import annotations

import os
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from udv_supervisor import cli
from udv_supervisor.launcher import (ANNOUNCE_S, MAX_INITIAL_PEERS, UDP_LAYOUTS, WRITER_HEARTBEAT_S, LaunchConfig,
                                     LaunchError, _node_args, _overrides, _process_args, check, dds_env,
                                     expected_readers, fastdds_profile, node_names, overrides_yaml, process_of,
                                     launch, processes, run_env, transport_of, udp_layout)


def test_split_starts_each_side_only():
    full = node_names(LaunchConfig("mission", record=Path("/tmp/x")))
    assert full[0] == "udv_recorder" and full[-1] == "udv_sim_bridge" and "udv_driver" in full
    onboard = node_names(LaunchConfig("mission", realtime=True, record=Path("/tmp/x"), sim=False))
    assert onboard == ["udv_recorder", "udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl"]
    lower = node_names(LaunchConfig("mission", realtime=True, onboard=False))
    assert lower == ["udv_driver", "udv_sim_bridge"]


def test_compose_groups_each_side_in_one_process():
    cfg = LaunchConfig("mission", record=Path("/tmp/x"), compose=True)
    assert processes(cfg) == {"udv_recorder": ("udv_recorder",),
                              "udv_onboard": ("udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl"),
                              "udv_lower": ("udv_driver", "udv_sim_bridge")}
    assert list(processes(LaunchConfig("mission"))) == node_names(LaunchConfig("mission"))  # one each
    onboard = processes(LaunchConfig("mission", realtime=True, sim=False, compose=True))
    assert list(onboard) == ["udv_onboard"]


def test_single_process_runs_every_composable_node_together_and_the_recorder_alone():
    cfg = LaunchConfig("mission", record=Path("/tmp/x"), foxglove_port=8765, single_process=True)
    assert processes(cfg) == {"udv_recorder": ("udv_recorder",), "udv_foxglove": ("udv_foxglove",),
                              "udv_graph": ("udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl",
                                            "udv_driver", "udv_sim_bridge")}
    assert process_of(processes(cfg), "udv_sim_bridge") == process_of(processes(cfg), "udv_supervisor") == "udv_graph"
    assert cli.build_parser().parse_args(["launch", "mission", "--single-process"]).single_process


def test_composed_overrides_are_per_node_and_equal_the_command_line():
    """A composed process gets the launcher's -p overrides as a params file, one section per
    node: parsed the way rcl parses -p values, nested at the dots."""
    cfg = LaunchConfig("mission", seed=7, compose=True, extra={"udv_supervisor": ["command_wait_s:=0.5"]})
    doc = yaml.safe_load(overrides_yaml(("udv_driver", "udv_sim_bridge"), cfg))
    bridge = doc["udv_sim_bridge"]["ros__parameters"]
    assert bridge["plant"]["seed"] == 7 and bridge["plant"]["control_rate_hz"] == 1000.0
    assert bridge["scenario"] == "mission" and bridge["realtime"] is False
    assert bridge["use_sim_time"] is False  # it makes the sim time, whatever the user's file says
    assert doc["udv_driver"]["ros__parameters"]["rate_hz"] == 100.0  # the driver's rate (lockstep: unused)
    assert "plant" not in doc["udv_driver"]["ros__parameters"]
    for node in ("udv_supervisor", "udv_steering_ctrl"):
        flat = {}
        args = _node_args(node, cfg)
        for i, a in enumerate(args):
            if a == "-p":
                k, _, v = args[i + 1].partition(":=")
                flat[k] = yaml.safe_load(v)
        sec = yaml.safe_load(overrides_yaml((node,), cfg))[node]["ros__parameters"]
        assert sec == flat, node
    assert yaml.safe_load(overrides_yaml(("udv_supervisor",), cfg))["udv_supervisor"]["ros__parameters"][
        "command_wait_s"] == 0.5


def test_discovery_is_localhost_whatever_the_environment_says(tmp_path):
    base = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": "10.0.0.9", "ROS_LOCALHOST_ONLY": "0",
            "ROS_DOMAIN_ID": "7"}
    env = dds_env(LaunchConfig("mission"), base)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_STATIC_PEERS" not in env and "ROS_LOCALHOST_ONLY" not in env
    assert env["ROS_DOMAIN_ID"] == "7"  # inherited unless given
    env = dds_env(LaunchConfig("mission", domain_id=42, peers=("10.1.0.2", "robot.local")), base, tmp_path)
    assert env["ROS_DOMAIN_ID"] == "42" and env["ROS_STATIC_PEERS"] == "10.1.0.2;robot.local"
    assert Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).parent == tmp_path
    env = dds_env(LaunchConfig("mission", discovery="subnet"), {"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"},
                  tmp_path)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/mine.xml"  # the user's own profile wins


def test_fastdds_profile_is_valid_xml_with_the_lease():
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.fromstring(fastdds_profile(2.5))
    part = root.find("f:participant", ns)
    assert part.get("is_default_profile") == "true"
    lease = part.find(".//f:leaseDuration", ns)
    assert lease.find("f:sec", ns).text == "2" and lease.find("f:nanosec", ns).text == "500000000"
    for xml in (fastdds_profile(2.5), fastdds_profile(None)):
        writer = ET.fromstring(xml).find("f:data_writer", ns)
        assert writer.get("is_default_profile") == "true"
        hb = writer.find("f:times/f:heartbeatPeriod", ns)
        assert int(hb.find("f:sec", ns).text) + int(hb.find("f:nanosec", ns).text) * 1e-9 == WRITER_HEARTBEAT_S
    assert ET.fromstring(fastdds_profile(None)).find(".//f:leaseDuration", ns) is None  # Fast DDS's own lease


def _announcement_s(xml: str) -> float:
    part = ET.fromstring(xml).find("f:participant", NS)
    assert part.get("is_default_profile") == "true"
    ann = part.find("f:rtps/f:builtin/f:discovery_config/f:leaseAnnouncement", NS)
    return int(ann.find("f:sec", NS).text) + int(ann.find("f:nanosec", NS).text) * 1e-9


def test_every_profile_announces_the_participant_often():
    """Every participant announces itself every ANNOUNCE_S, or every quarter lease where that is
    shorter, whatever the lease and transport: a reader started before the graph (live view,
    recorder) is found by the nodes started after it at its next announcement (Fast DDS's 3 s:
    up to 3 s late, tests/integration/test_lockstep_start.py)."""
    assert ANNOUNCE_S == 0.5
    for udp in (None, *UDP_LAYOUTS):
        assert _announcement_s(fastdds_profile(None, udp)) == ANNOUNCE_S
        assert _announcement_s(fastdds_profile(2.5, udp)) == ANNOUNCE_S  # 0.625 s a quarter lease
        assert _announcement_s(fastdds_profile(1.0, udp)) == 0.25


def test_lockstep_gets_the_heartbeat_but_keeps_the_default_lease(tmp_path):
    """Lockstep without respawn: the writers' heartbeat (the run's end is not held 2-3 s), no
    short lease (a process starved for 2 s must not drop out); respawn: both."""
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    for lease, has_lease in ((False, False), (True, True)):
        env = dds_env(LaunchConfig("mission"), {}, tmp_path, lease=lease)
        xml = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).read_text()
        root = ET.fromstring(xml)
        assert root.find("f:data_writer", ns) is not None
        assert (root.find(".//f:leaseDuration", ns) is not None) == has_lease
        assert _announcement_s(xml) == ANNOUNCE_S


NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _transport(root):
    """(builtin transports on?, the user transport descriptors as {id: (type, whitelist)}) of a profile."""
    part = root.find("f:participant", NS)
    rtps = part.find("f:rtps", NS) if part is not None else None
    builtin = rtps is None or rtps.find("f:useBuiltinTransports", NS) is None or \
        rtps.find("f:useBuiltinTransports", NS).text != "false"
    used = [] if rtps is None else [t.text for t in rtps.findall("f:userTransports/f:transport_id", NS)]
    desc = {d.find("f:transport_id", NS).text: (d.find("f:type", NS).text,
                                                [a.text for a in d.findall("f:interfaceWhiteList/f:address", NS)])
            for d in root.findall("f:transport_descriptors/f:transport_descriptor", NS)}
    return builtin, {t: desc[t] for t in used}


def test_respawn_runs_over_udp_alone_on_the_loopback(tmp_path):
    """With respawn (and only then, unless asked) the profile turns Fast DDS's built-in transports
    (shared memory among them) off for one UDPv4 transport on 127.0.0.1, with discovery by unicast
    to this machine and no multicast; the range handed to rmw is SUBNET, since its LOCALHOST
    would add shared memory again."""
    assert transport_of(LaunchConfig("mission")) == "shm"
    assert transport_of(LaunchConfig("mission", respawn=True)) == "udp"
    assert transport_of(LaunchConfig("mission", respawn=True, transport="shm")) == "shm"
    assert transport_of(LaunchConfig("mission", realtime=True, transport="udp")) == "udp"
    env = run_env(LaunchConfig("mission", respawn=True), tmp_path, {})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    root = ET.fromstring(Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).read_text())
    builtin, used = _transport(root)
    assert not builtin and list(used.values()) == [("UDPv4", ["127.0.0.1"])]
    assert int(root.find(".//f:maxInitialPeersRange", NS).text) == MAX_INITIAL_PEERS
    b = root.find("f:participant/f:rtps/f:builtin", NS)
    assert [a.text for a in b.findall("f:initialPeersList/f:locator/f:udpv4/f:address", NS)] == ["127.0.0.1"]
    assert [a.text for a in b.findall("f:metatrafficUnicastLocatorList/f:locator/f:udpv4/f:address", NS)] \
        == ["127.0.0.1"]
    assert b.find("f:metatrafficMulticastLocatorList", NS) is None
    assert b.find("f:discovery_config/f:leaseDuration/f:sec", NS).text == "2"  # the respawn lease stays
    # Without respawn, or with shm asked for: rmw's own transports and range.
    for cfg in (LaunchConfig("mission", realtime=True), LaunchConfig("mission", respawn=True, transport="shm")):
        env = run_env(cfg, tmp_path, {})
        assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
        assert _transport(ET.fromstring(Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).read_text())) == (True, {})
    # UDP on every interface with subnet discovery (Fast DDS's multicast; no loopback peer).
    env = run_env(LaunchConfig("mission", respawn=True, discovery="subnet"), tmp_path, {})
    root = ET.fromstring(Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).read_text())
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert _transport(root) == (False, {"udv_udp": ("UDPv4", [])})
    assert root.find(".//f:initialPeersList", NS) is None and root.find(".//f:metatrafficUnicastLocatorList",
                                                                        NS) is None
    # Localhost discovery with peers: every interface (the peers are elsewhere), unicast only.
    env = run_env(LaunchConfig("mission", respawn=True, peers=("10.0.0.2",)), tmp_path, {})
    root = ET.fromstring(Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).read_text())
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET" and env["ROS_STATIC_PEERS"] == "10.0.0.2"
    assert _transport(root) == (False, {"udv_udp": ("UDPv4", [])})
    b = root.find("f:participant/f:rtps/f:builtin", NS)
    assert [a.text for a in b.findall("f:initialPeersList/f:locator/f:udpv4/f:address", NS)] == ["127.0.0.1"]
    assert [a.text for a in b.findall("f:metatrafficUnicastLocatorList/f:locator/f:udpv4/f:address", NS)] \
        == ["0.0.0.0"]
    # A profile of the user's own decides the transport: nothing written, the range as configured.
    env = run_env(LaunchConfig("mission", respawn=True), tmp_path, {"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"})
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/mine.xml" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    with pytest.raises(ValueError, match="udp must be"):
        fastdds_profile(2.0, "tcp")
    assert [udp_layout(c) for c in (LaunchConfig("m"), LaunchConfig("m", respawn=True),
                                    LaunchConfig("m", transport="udp", peers=("h",)),
                                    LaunchConfig("m", transport="udp", discovery="subnet", peers=("h",)))] \
        == [None, "loopback", "unicast", "multicast"]


@pytest.mark.parametrize("cfg, match", [
    (LaunchConfig("mission", sim=False), "real time only"),
    (LaunchConfig("mission", transport="tcp"), "transport must be one of"),
    (LaunchConfig("mission", realtime=True, sim=False, onboard=False), "nothing to start"),
    (LaunchConfig("mission", discovery="internet"), "discovery"),
    (LaunchConfig("mission", domain_id=233), "domain ID"),
    (LaunchConfig("mission", peers=("a;b",)), "bad peer"),
    (LaunchConfig("mission", realtime=True, peers=("robot.invalid",)), "does not resolve"),  # RFC 2606: never does
    (LaunchConfig("mission", seed=-1), "seed must be in"),
    (LaunchConfig("mission", duration_s=float("inf")), "duration must be finite"),
    (LaunchConfig("mission", control_rate_hz=0.0), "control rate"),
    (LaunchConfig("mission", lease_s=0.0), "lease"),
    (LaunchConfig("mission", realtime=True, driver_rate_hz=0.5), "driver rate"),
    (LaunchConfig("mission", compose=True, respawn=True), "--compose and --respawn"),
    (LaunchConfig("mission", single_process=True, respawn=True), "--single-process and --respawn"),
    (LaunchConfig("mission", compose=True, single_process=True), "two process layouts"),
    (LaunchConfig("mission", foxglove_port=8765, foxglove_max_rate_hz=-1.0), "max rate.*below its minimum"),
    (LaunchConfig("mission", foxglove_port=8765, foxglove_max_rate_hz=float("nan")), "max rate.*finite"),
])
def test_bad_configurations_are_clear_errors(cfg, match):
    with pytest.raises(LaunchError, match=match):
        check(cfg)


def test_cli_rejects_the_split_in_lockstep_and_bad_options(capsys):
    assert cli.main(["launch", "mission", "--no-sim", "--no-record"]) == 2
    assert "real time only" in capsys.readouterr().err
    assert cli.main(["sim-bridge", "--scenario", "mission"]) == 2
    assert "--realtime" in capsys.readouterr().err
    assert cli.main(["sim-bridge", "--realtime", "--scenario", "nowhere"]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    assert cli.main(["launch", "mission", "--realtime", "--no-record", "--domain-id", "999"]) == 2
    assert "domain ID" in capsys.readouterr().err
    assert cli.main(["launch", "mission", "--no-record", "--foxglove-max-rate", "50"]) == 2
    assert "add --foxglove" in capsys.readouterr().err


def test_the_live_views_max_rate_reaches_it_only_when_given():
    """``--foxglove-max-rate HZ`` becomes udv_foxglove's ``max_rate_hz`` (a float); without it the
    node keeps its own value (0, or a parameter file's), which a -p would override."""
    def foxglove_params(cfg):
        args = _node_args("udv_foxglove", cfg)
        return [args[i + 1] for i, a in enumerate(args) if a == "-p"]

    given = LaunchConfig("mission", foxglove_port=8765, foxglove_max_rate_hz=50)
    assert "max_rate_hz:=50.0" in foxglove_params(given) and "port:=8765" in foxglove_params(given)
    assert not any(p.startswith("max_rate_hz") for p in foxglove_params(LaunchConfig("mission", foxglove_port=8765)))
    a = cli.build_parser().parse_args(["launch", "mission", "--foxglove", "--foxglove-max-rate", "20"])
    assert a.foxglove_max_rate == 20.0


def test_the_driver_sends_at_an_operators_rate_in_real_time_at_most_the_control_rate():
    """Real time: the scenario driver's timer runs at --driver-rate (default 100 Hz), not at the
    control rate, and never faster than it; ``udv launch`` and ``udv sim-bridge`` take the flag."""
    def rate(cfg):
        return [a for a in _node_args("udv_driver", cfg) if a.startswith("rate_hz:=")]

    assert rate(LaunchConfig("mission", realtime=True, control_rate_hz=1000.0)) == ["rate_hz:=100.0"]
    assert rate(LaunchConfig("mission", realtime=True, control_rate_hz=50.0)) == ["rate_hz:=50.0"]
    assert rate(LaunchConfig("mission", realtime=True, control_rate_hz=1000.0, driver_rate_hz=1000)) == \
        ["rate_hz:=1000.0"]
    a = cli.build_parser().parse_args(["launch", "mission", "--realtime", "--driver-rate", "250"])
    assert a.driver_rate == 250.0
    assert cli.build_parser().parse_args(["sim-bridge", "--realtime", "--driver-rate", "20"]).driver_rate == 20.0
    assert cli.build_parser().parse_args(["launch", "mission"]).driver_rate == 100.0


def test_a_second_interrupt_while_stopping_kills_every_node_left():
    """``timeout`` sends SIGTERM, the launcher starts its graceful stop, a
    second signal arrives: no node may survive the launcher (they run in
    sessions of their own, so nothing else would stop them)."""
    import signal
    import subprocess
    import sys

    from udv_supervisor.launcher import _stop

    stubborn = "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); print('up', flush=True); time.sleep(60)"
    procs = {n: subprocess.Popen([sys.executable, "-c", stubborn], stdout=subprocess.PIPE, start_new_session=True)
             for n in ("a", "b")}
    for p in procs.values():
        assert p.stdout.readline() == b"up\n"

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 0.3)
    try:
        _stop(procs, ["a", "b"], grace=30.0)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    assert all(p.returncode == -signal.SIGKILL for p in procs.values())


def test_nodes_die_with_a_killed_launcher(tmp_path):
    """SIGKILL of the launcher (a test's last resort, the OOM killer) takes its nodes along:
    they run in sessions of their own, so nothing else would stop them."""
    import os
    import signal
    import subprocess
    import sys
    import time

    script = (
        "import subprocess, sys, time\n"
        "from udv_supervisor.launcher import _die_with_parent\n"
        "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'], start_new_session=True,"
        " preexec_fn=_die_with_parent)\n"
        "print(p.pid, flush=True)\n"
        "time.sleep(60)\n")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE)
    child = int(parent.stdout.readline())
    parent.kill()
    parent.wait()
    t0 = time.monotonic()
    while time.monotonic() - t0 < 10:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    os.kill(child, signal.SIGKILL)
    raise AssertionError("the child outlived its killed launcher")


def test_an_empty_override_is_an_empty_string_not_a_parse_error():
    """``-p faults:=`` stops rcl at init ("Couldn't parse parameter override rule"): a soak
    mission whose faults were all rogue writers died that way."""
    cfg = LaunchConfig("mission", extra={"udv_sim_bridge": ["faults:="]})
    args = _node_args("udv_sim_bridge", cfg)
    assert "faults:=''" in args and "faults:=" not in args
    sec = yaml.safe_load(overrides_yaml(("udv_sim_bridge",), cfg))["udv_sim_bridge"]["ros__parameters"]
    assert sec["faults"] == ""


def test_the_recorder_is_ready_only_when_it_has_matched_every_topic_of_the_bridge_step():
    """DDS matches writer and reader separately: the bridge's start sees its writers matched, the
    recorder's ready must see its readers matched to them (step 0 was once lost to the bag)."""
    from udv_msgs_py.topics import TOPICS, topic
    from udv_sim_bridge.node import STEP_KEYS

    from udv_supervisor.launcher import RECORDER_READY_TOPICS

    bridge = {topic(k).name for k in ("clock",) + STEP_KEYS + ("ground_truth", "sim_zmp")}
    assert bridge <= set(RECORDER_READY_TOPICS)
    assert set(RECORDER_READY_TOPICS) <= {t.name for t in TOPICS}  # the recorder refuses others
    assert len(set(RECORDER_READY_TOPICS)) == len(RECORDER_READY_TOPICS)


def test_integer_rates_and_durations_become_floats():
    """The nodes declare them as doubles; 200 (an int) stopped every node with a type error."""
    from udv_supervisor.launcher import LaunchConfig, _overrides

    cfg = LaunchConfig("mission", control_rate_hz=200, duration_s=3)
    assert isinstance(cfg.control_rate_hz, float) and isinstance(cfg.duration_s, float)
    assert "plant.control_rate_hz:=200.0" in _overrides("udv_sim_bridge", cfg)


@pytest.mark.parametrize("layout, record, want", [
    ({}, None, {"vehicular": 2, "legs": 1, "feet": 1, "clock": 5}),
    ({}, Path("/tmp/x"), {"vehicular": 3, "legs": 2, "feet": 2, "clock": 7}),
    # Composed: the onboard process has one shared reader per topic, the lower one /clock reader.
    ({"compose": True}, None, {"vehicular": 1, "legs": 1, "feet": 1, "clock": 2}),
    ({"compose": True}, Path("/tmp/x"), {"vehicular": 2, "legs": 2, "feet": 2, "clock": 4}),
    # One process: one reader per topic for the whole graph (the sim bridge reads no sensor topic).
    ({"single_process": True}, None, {"vehicular": 1, "legs": 1, "feet": 1, "clock": 1}),
    ({"single_process": True}, Path("/tmp/x"), {"vehicular": 2, "legs": 2, "feet": 2, "clock": 3}),
])
def test_the_sim_bridge_expects_one_reader_per_composed_process(layout, record, want):
    cfg = LaunchConfig("mission", record=record, **layout)
    assert {w: expected_readers(cfg, w) for w in want} == want
    bridge = dict(a.partition(":=")[::2] for a in _overrides("udv_sim_bridge", cfg))
    assert (bridge["expect_subscribers"], bridge["expect_humanoid_subscribers"], bridge["expect_clock_subscribers"]) \
        == (str(want["vehicular"]), str(min(want["legs"], want["feet"])), str(want["clock"]))


def test_a_composed_process_names_its_shared_readers_node_after_itself(tmp_path):
    cfg = LaunchConfig("mission", compose=True)
    args = _process_args("udv_onboard", processes(cfg)["udv_onboard"], cfg, tmp_path)
    assert args[1:6] == ["--hub", "udv_onboard", "udv_supervisor", "udv_steering_ctrl", "udv_walking_ctrl"]


@pytest.mark.parametrize("cfg, executor", [
    (LaunchConfig("mission"), "events"),
    (LaunchConfig("mission", realtime=True), "events"),
    (LaunchConfig("mission", realtime=True, compose=True), "events"),
    (LaunchConfig("mission", realtime=True, respawn=True), "events"),
    (LaunchConfig("mission", respawn=True), "events"),
])
def test_every_run_gets_the_events_executor_unless_the_user_names_one(cfg, executor, tmp_path):
    assert run_env(cfg, tmp_path, {}).get("UDV_EXECUTOR") == executor
    assert run_env(cfg, tmp_path, {"UDV_EXECUTOR": "single"})["UDV_EXECUTOR"] == "single"  # the user's choice


@pytest.mark.parametrize("cfg, local", [
    (LaunchConfig("mission", single_process=True), None),  # the hub's default: on
    (LaunchConfig("mission", single_process=True, realtime=True), None),
    (LaunchConfig("mission", compose=True), "0"),
    (LaunchConfig("mission", compose=True, realtime=True), "0"),
])
def test_only_the_one_process_hands_messages_on_inside_unless_the_user_says(cfg, local, tmp_path):
    assert run_env(cfg, tmp_path, {}).get("UDV_LOCAL_DELIVERY") == local
    assert run_env(cfg, tmp_path, {"UDV_LOCAL_DELIVERY": "1"})["UDV_LOCAL_DELIVERY"] == "1"  # the user's choice


def test_children_names_each_child_by_its_script_and_leaves_out_others(tmp_path):
    """``launcher.children`` / ``child_pid``: the kill loop's and the soak's way to find a node's process."""
    import os
    import subprocess
    import sys

    from udv_supervisor.launcher import child_pid, children

    script = tmp_path / "udv_fake_node"
    script.write_text("import time\ntime.sleep(60)\n")
    a = subprocess.Popen([sys.executable, str(script)])
    b = subprocess.Popen(["sleep", "60"])
    want = {a.pid: (Path(sys.executable).name, "udv_fake_node"), b.pid: ("sleep", "60")}
    try:
        # A child that is still in its exec has no command line yet, or its parent's (seen once in
        # CI: ``sleep`` not listed right after Popen); the kill loop looks at long-running nodes.
        t0 = time.monotonic()
        while {p: n for p, n in children(os.getpid()) if p in want} != want and time.monotonic() - t0 < 10:
            time.sleep(0.02)
        kids = dict(children(os.getpid()))
        assert kids[a.pid] == want[a.pid]
        assert kids[b.pid] == want[b.pid]
        assert child_pid(os.getpid(), "udv_fake_node") == a.pid and child_pid(os.getpid(), "sleep") == b.pid
        assert child_pid(os.getpid(), "udv_other") is None
        assert child_pid(b.pid, "udv_fake_node") is None  # not a child of that process
    finally:
        for p in (a, b):
            p.kill()
            p.wait()
    assert a.pid not in dict(children(os.getpid()))


def test_use_run_profile_here_leaves_the_environment_as_it_was(monkeypatch):
    """The profile is named in the environment only while this process's first participant is
    made (the children must get the launcher's own); a user's own profile is left to rule."""
    from udv_supervisor.launcher import PROFILE_VARS, use_run_profile_here

    for v in PROFILE_VARS:
        monkeypatch.delenv(v, raising=False)
    before = dict(os.environ)
    assert use_run_profile_here() is True
    assert dict(os.environ) == before
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", "/mine.xml")
    assert use_run_profile_here() is False
    assert os.environ["FASTRTPS_DEFAULT_PROFILES_FILE"] == "/mine.xml"


def test_a_users_file_with_sim_time_for_every_node_runs(tmp_path):
    """``/**: use_sim_time: true`` (a common line in a robot's file) once gave the sim bridge sim
    time too: it waited for its own /clock, and the run hung with every log empty."""
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n")
    res = launch(LaunchConfig("steady-turn", params_file=f, duration_s=0.3, record=None, timeout_s=60.0))
    assert res.ok, f"{res.returncodes}, logs in {res.log_dir}"


def test_a_failed_run_says_why_from_each_failed_process_log(tmp_path):
    """``failure_reasons``: a failed process's own ``failed:`` / ``parameter error:`` line (the
    last one, not a ROS log line that mentions a failure), else its log's last line; processes
    that exited 0 are left out."""
    from udv_supervisor.launcher import LaunchResult, failure_lines, failure_reasons

    (tmp_path / "udv_sim_bridge.log").write_text(
        "[ERROR] [1.0] [udv_sim_bridge]: graph not matched ...; giving up\n"
        "[udv_sim_bridge] failed: an older reason\n"
        "[udv_sim_bridge] failed: graph not matched within start_timeout_s (3 s) on ROS_DOMAIN_ID 7\n"
        "Traceback (most recent call last):\n  File x\n")
    (tmp_path / "udv_supervisor.log").write_text("[udv_supervisor] parameter error: parameter 'core.k': bad\n")
    (tmp_path / "udv_walking_ctrl.log").write_text("starting\nSegmentation fault\n\n")
    (tmp_path / "udv_driver.log").write_text("[udv_driver] failed: not this one, it exited 0\n")
    res = LaunchResult(None, {"udv_sim_bridge": 1, "udv_supervisor": 3, "udv_walking_ctrl": -11,
                              "udv_driver": 0, "udv_steering_ctrl": -9}, 1.0, tmp_path, False)
    assert failure_reasons(res) == {
        "udv_sim_bridge": "[udv_sim_bridge] failed: graph not matched within start_timeout_s (3 s) on ROS_DOMAIN_ID 7",
        "udv_supervisor": "[udv_supervisor] parameter error: parameter 'core.k': bad",
        "udv_walking_ctrl": "Segmentation fault",
        "udv_steering_ctrl": "(no log)",
    }
    lines = failure_lines(res)  # what udv launch prints under the run's FAILED line
    assert lines[0] == ("exit codes: udv_sim_bridge=1, udv_supervisor=3, udv_walking_ctrl=-11, udv_driver=0, "
                        "udv_steering_ctrl=-9")
    assert lines[1:] == [f"  {n}: {w}" for n, w in failure_reasons(res).items()] and len(lines) == 5
    (tmp_path / "udv_sim_bridge.log").write_text("[udv_sim_bridge] failed: " + "x" * 2000 + "\n")
    why = failure_reasons(res, max_chars=100)["udv_sim_bridge"]
    assert len(why) == 104 and why.endswith(" ...")
