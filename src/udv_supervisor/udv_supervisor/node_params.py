"""The supervisor node's parameters (its core's ``SupervisorParams`` under ``core.``), without
rclpy: ``udv sim steering --params`` reads a node's parameter file and must know which names are
the node's."""

from __future__ import annotations

from dataclasses import dataclass, field

from udv_model.config import param
from udv_msgs_py.health import AWAIT_READERS_DESC, SensorHealthParams
from udv_supervisor.core import SupervisorParams


@dataclass(frozen=True)
class SupervisorNodeParams:
    """Parameters of :class:`udv_supervisor.node.SupervisorNode`, its core's under ``core``."""

    core: SupervisorParams = field(default_factory=SupervisorParams)
    await_readers: str = param("", AWAIT_READERS_DESC)
    command_wait_s: float = param(3.0, "longest wait for the active controller's command of a step; then hold "
                                  "(lockstep: above the controllers' sensor.grace_s)",
                                  lo=0.0001, hi=600.0, unit="s")
    leg_encoders: bool = param(False, "take STthetadot from /udv/legs/joint_states (part of every step); "
                               "false: a vehicular-only graph, STthetadot = 0, Q2 unreachable")
    control_rate_hz: float = param(1000.0, "the lower computer's step rate: nominal loop period of the "
                                   "/diagnostics loop statistics", lo=1.0, hi=10000.0, unit="Hz")
    lifecycle_timeout_s: float = param(5.0, "longest wait for a controller's lifecycle transition",
                                       lo=0.01, hi=600.0, unit="s")
    writer_check_s: float = param(0.1, "how often the request topics' publishers are checked (steady clock): "
                                  "a killed controller, a rogue publisher", lo=0.005, hi=60.0, unit="s")
    replaced_expiry_s: float = param(25.0, "a controller replaced by a new instance (its publisher's GID never "
                                     "seen): the old instance's endpoints, still listed, are taken for a killed "
                                     "process's, which vanish once its DDS lease runs out (Fast DDS: 20 s; "
                                     "udv launch --respawn: 2 s), and its requests are held meanwhile. Listed for "
                                     "longer, they count as a second instance (a conflict)",
                                     lo=0.1, hi=3600.0, unit="s")
    unknown_writer_s: float = param(2.0, "a publisher of a request topic whose node the ROS graph still does not "
                                    "know after this long counts as a second publisher (a writer that is no ROS "
                                    "node; a ROS node's name comes with its endpoints, within milliseconds)",
                                    lo=0.05, hi=600.0, unit="s")
    reactivate_after_s: float = param(1.0, "a controller that came back is activated again at most this often "
                                      "(steady clock)", lo=0.01, hi=600.0, unit="s")
    lockstep_lost_s: float = param(120.0, "lockstep: no sensor step for this long (steady clock) once the run has "
                                   "started means the lower computer is gone or no longer matched; the node "
                                   "then exits with an error (--respawn restarts it, else the run ends failed "
                                   "instead of waiting for its timeout). Above the sim bridge's "
                                   "voltage_hold_after_s and the launcher's stop of the nodes before this one",
                                   lo=1.0, hi=86400.0, unit="s")
    sensor: SensorHealthParams = field(default_factory=SensorHealthParams)
