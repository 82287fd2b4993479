"""The sim bridge's parameters, without rclpy: ``udv sim steering --params`` and ``udv circular-test
--params`` read the plant's (``plant.*``) from the node's section of a parameter file."""

from __future__ import annotations

from dataclasses import dataclass, field

from udv_model.config import param
from udv_msgs_py.topics import PUBLISHER_DEPTH, RECORDER_PROGRESS_EVERY
from udv_sim_bridge.humanoid_plant import WalkDisturbances
from udv_sim_bridge.plant import PlantParams
from udv_sim_bridge.scenarios import SCENARIOS


@dataclass(frozen=True)
class SimBridgeParams:
    """The sim bridge's parameters (:mod:`udv_sim_bridge.node`), with the plant's as ``plant.*``
    and the walk's disturbances as ``walk.*``."""

    scenario: str = param("mission", "scenario (initial speed and duration)", choices=SCENARIOS)
    duration_s: float = param(0.0, "run length; 0 = the scenario's own", lo=0.0, hi=1e6, unit="s")
    realtime: bool = param(False, "step on the wall clock instead of lockstep")
    expect_subscribers: int = param(2, "lockstep starts when every sensor topic has this many readers", lo=0, hi=100)
    expect_humanoid_subscribers: int = param(0, "... and the legs, load-cell and gait-clock topics this many",
                                             lo=0, hi=100)
    expect_clock_subscribers: int = param(0, "... and /clock this many (each use_sim_time node has one, the driver two)",
                                          lo=0, hi=100)
    wait_for_recorder: bool = param(False, "lockstep: start only after /udv/recorder/ready")
    observer_nodes: str = param("udv_foxglove", "comma-separated nodes that only watch (the live view): "
                                "not in the expect_* counts; their readers are waited for on top of them "
                                "while the graph lists them, so that they never stand in for a needed "
                                "reader, and a live view that died is not waited for")
    start_settle_s: float = param(0.25, "lockstep: the graph must stay matched this long before the run "
                                  "starts (a reader can match a moment before the graph lists its node)",
                                  lo=0.0, hi=10.0, unit="s")
    resend_after_s: float = param(1.0, "lockstep: re-publish a step nobody answered after this long (dedup by stamp)",
                                  lo=0.01, hi=600.0, unit="s")
    start_timeout_s: float = param(60.0, "give up if the graph is not matched by then", lo=0.1, hi=3600.0, unit="s")
    voltage_hold_after_s: float = param(
        10.0, "lockstep: a step whose slider command has not come this long after it was first published "
        "is held at 0 V and the run goes on (counted as stall_holds, /diagnostics WARN): liveness when "
        "an answer was lost. Above the supervisor's command_wait_s", lo=0.01, hi=3600.0, unit="s")
    stall_warning_s: float = param(2.0, "report a lockstep step waiting longer than this", lo=0.01, hi=600.0, unit="s")
    command_timeout_s: float = param(0.05, "real time: a slider command older than this is replaced by a hold",
                                     lo=0.001, hi=10.0, unit="s")
    faults: str = param("", "sensor faults to inject, ';'-separated KIND:TOPIC:START_S:DURATION_S "
                        "(udv_sim_bridge.faults; empty: none)")
    writer_check_s: float = param(0.2, "how often the publishers of /udv/slider/voltage_cmd are checked (steady clock)",
                                  lo=0.01, hi=60.0, unit="s")
    command_writer: str = param("/udv_supervisor", "the node (namespace/name, as the ROS graph lists it) whose "
                                "/udv/slider/voltage_cmd the lower computer obeys: any other writer, or a writer "
                                "whose node is not known, means a hold; empty: any single writer")
    drive_writer: str = param("/udv_driver", "the same for /udv/cmd_drive (a hold: the last trusted speed and "
                              "wheel angle, the stability switch off)")
    ground_truth_decimation: int = param(10, "publish the simulated truth every N steps", lo=1, hi=10000)
    drain_timeout_s: float = param(
        15.0, "at the end, wait this long at most for every reliable reader (the recorder) to acknowledge "
        "the last messages before exiting", lo=0.0, hi=3600.0, unit="s")
    recorder_lag_steps: int = param(
        PUBLISHER_DEPTH // 2, "lockstep with the recorder (wait_for_recorder): the next step waits while the "
        "recorder's progress (/udv/recorder/progress) is more than this many steps behind it, so that no "
        f"publisher's history ({PUBLISHER_DEPTH} messages) drops one the recorder has not received. At least "
        f"the recorder's reporting interval ({RECORDER_PROGRESS_EVERY} steps)",
        lo=RECORDER_PROGRESS_EVERY, hi=PUBLISHER_DEPTH // 2, unit="steps")
    recorder_wait_s: float = param(
        15.0, "lockstep: a wait for the recorder that lasts this long (a recorder frozen for good) ends the "
        "waiting for the rest of the run (logged, /diagnostics WARN); a recorder whose progress publisher is "
        "gone is not waited for", lo=0.1, hi=3600.0, unit="s")
    plant: PlantParams = field(default_factory=PlantParams)
    walk: WalkDisturbances = field(default_factory=WalkDisturbances)
