"""The steering node's own parameters (beside the controller's ``SteeringParams``), without rclpy:
``udv sim steering --params`` reads a node's parameter file and must know which names are the node's."""

from __future__ import annotations

from dataclasses import dataclass, field

from udv_model.config import param
from udv_msgs_py.health import AWAIT_READERS_DESC, SensorHealthParams


@dataclass(frozen=True)
class SteeringNodeParams:
    """The steering node's own parameters (module docstring): the sensor health checks and
    the lockstep ``await_readers``."""

    sensor: SensorHealthParams = field(default_factory=SensorHealthParams)
    await_readers: str = param("", AWAIT_READERS_DESC)
