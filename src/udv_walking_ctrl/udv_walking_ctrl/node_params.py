"""The walking node's own parameters (beside the controller's ``WalkingParams``), without rclpy:
``udv sim walking --params`` reads a node's parameter file and must know which names are the node's."""

from __future__ import annotations

from dataclasses import dataclass, field

from udv_model.config import param
from udv_msgs_py.health import AWAIT_READERS_DESC, SensorHealthParams


@dataclass(frozen=True)
class WalkingNodeParams:
    """The walking node's own parameters (module docstring): the gait plan's horizon, how long
    held walking steps take to turn ``/diagnostics`` ERROR, the sensor health checks and the
    lockstep ``await_readers``."""

    gait_horizon_s: float = param(30.0, "length of the shared gait plan (longest walk from one gait start)",
                                  lo=1.0, hi=3600.0, unit="s")
    error_after_s: float = param(0.1, "diagnostics go to ERROR after this long of consecutive held walking steps",
                                 lo=0.0, hi=60.0, unit="s")
    sensor: SensorHealthParams = field(default_factory=SensorHealthParams)
    await_readers: str = param("", AWAIT_READERS_DESC)
