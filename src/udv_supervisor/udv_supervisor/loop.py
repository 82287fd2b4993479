"""The library loop: the whole stack in one process, without ROS.

Same cores, same order of operations as the node graph in lockstep, so the
two agree step for step (an integration test holds them to it):

    frame_k   = plant.observe()                 # sim bridge publishes sensors
    drive_k   = scenario.drive(t_k)              # driver answers /clock
    cmd_k     = controller.step(frame_k)         # only if active during step k
    decision  = supervisor.decide(frame_k)       # flags + automaton
    u_k       = supervisor.arbitrate(decision, cmd_k)
    (de)activate controllers on a transition     # lifecycle, before step k+1
    plant.step(u_k, drive_k)                     # sim bridge integrates
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from udv_model.params import DEFAULT_VEHICLE
from udv_model.signals import SliderCommand
from udv_sim_bridge.plant import PlantParams, SimulatedPlant
from udv_sim_bridge.scenarios import Scenario
from udv_steering_ctrl.controller import SteeringController, SteeringParams
from udv_supervisor.core import SupervisorCore, SupervisorParams
from udv_model.vehicle import stability_factor


@dataclass
class Trace:
    """Per-step record of a run (arrays after :meth:`finish`)."""

    t: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    K: list = field(default_factory=list)  # K(y_x) from the measured slider position
    K_true: list = field(default_factory=list)  # K(y_x) at the true slider position
    slider_x: list = field(default_factory=list)
    slider_y: list = field(default_factory=list)
    u_x: list = field(default_factory=list)
    yaw_rate: list = field(default_factory=list)
    speed: list = field(default_factory=list)
    delta: list = field(default_factory=list)
    transitions: list = field(default_factory=list)  # (t, name, src, dst)

    def finish(self) -> "Trace":
        """This trace, its per-step lists turned into float arrays (``transitions`` kept a list)."""
        for k, v in self.__dict__.items():
            if k != "transitions":
                setattr(self, k, np.asarray(v, float))
        return self

    def mode_sequence(self) -> list[int]:
        """The first mode, then the target of each transition."""
        seq = [int(self.mode[0])] if len(self.mode) else []
        for _t, _n, _s, dst in self.transitions:
            seq.append(int(dst))
        return seq


def params_from_file(params_file: str | None, seed: int = 0, control_rate_hz: float | None = None,
                     plant_overrides: dict | None = None, **steering: object) -> tuple:
    """``(SteeringParams, SupervisorParams, PlantParams)`` for the vehicular library loop from a
    ROS 2 parameter file, read once, as the graph's nodes read it (``param_files.views``: each
    node's section and ``/**``, its node-only parameters accepted and unused here): the steering
    controller's, the supervisor's ``core.*``, the sim bridge's ``plant.*``. ``seed``,
    ``control_rate_hz`` (default: the steering controller's) and ``steering`` (flat names)
    override the file's; ``plant_overrides``: more of the plant's (flat names)."""
    from udv_supervisor.param_files import of_class, views

    if control_rate_hz is not None:
        steering["control_rate_hz"] = control_rate_hz
    ctrl, sup_v, bridge = views(params_file, "udv_steering_ctrl", "udv_supervisor", "udv_sim_bridge")
    s = of_class(SteeringParams, ctrl, **steering)
    sup = of_class(SupervisorParams, sup_v, "core.")
    plant = of_class(PlantParams, bridge, "plant.",
                     **{"seed": seed, "control_rate_hz": s.control_rate_hz, **(plant_overrides or {})})
    return s, sup, plant


def run(scenario: Scenario, *, seed: int = 0, steering: SteeringParams = SteeringParams(),
        supervisor: SupervisorParams = SupervisorParams(), plant: PlantParams = PlantParams(),
        duration: float | None = None) -> Trace:
    """Run ``scenario`` through plant, supervisor and controllers."""
    if abs(steering.control_rate_hz - plant.control_rate_hz) > 1e-9:
        raise ValueError("steering.control_rate_hz must equal plant.control_rate_hz (one step per sensor frame)")
    sim = SimulatedPlant(plant)
    sim.reset(seed, scenario.initial_speed)
    sup = SupervisorCore(supervisor)
    controllers = {"steering": SteeringController(steering)}
    active: str | None = None
    tr = Trace()
    n_steps = int(round((scenario.duration if duration is None else duration) / sim.dt))
    for _ in range(n_steps):
        frame = sim.observe()
        drive = scenario.drive(frame.stamp)
        cmds: dict[str, SliderCommand] = {}
        if active is not None:
            cmds[active] = controllers[active].step(frame)
        d = sup.decide(frame)
        u = sup.arbitrate(d, cmds)
        if d.transition is not None:
            tr.transitions.append((d.t, d.transition.name, int(d.transition.source), int(d.transition.target)))
            active = d.active
            if active is not None:
                controllers[active].reset()
        tr.t.append(frame.stamp)
        tr.mode.append(int(d.mode))
        tr.K.append(stability_factor(frame.slider.position[0], DEFAULT_VEHICLE))
        truth = sim.truth()
        tr.K_true.append(stability_factor(truth.slider_position[0], DEFAULT_VEHICLE))
        tr.slider_x.append(truth.slider_position[0])
        tr.slider_y.append(truth.slider_position[1])
        tr.u_x.append(u.voltage[0])
        tr.yaw_rate.append(frame.imu.yaw_rate)
        tr.speed.append(frame.wheels.speed(DEFAULT_VEHICLE.wheel_radius))
        tr.delta.append(frame.steering.angle)
        sim.step(u, drive)
    return tr.finish()
