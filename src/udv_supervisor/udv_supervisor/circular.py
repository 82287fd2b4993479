"""Section 6.2: the fixed-front-wheel-angle steady-state test, in simulation.

The ``circular-test`` scenario (``udv_sim_bridge.scenarios``) drives three
left and three right runs on the 15 m circle without control, then the same
with the stability control switched on; in each run the speed is raised so
that a_y grows by at most 0.5 m/s^2 per step up to 5 m/s^2. This module runs
that scenario through the library loop and evaluates it as the paper does:
at the end of each speed step the sensors (wheel speed, IMU yaw rate) are
averaged, then R (Eq. 38), a_y (Eq. 39), alpha1 - alpha2 (Eq. 40, degrees,
with R0 the radius measured at the lowest speed) and K by the corrected
Eq. 41 (K = (alpha1 - alpha2)[rad] / (a_y L), fitted below 0.3 g). The
characteristic speed is u_ch = 1/sqrt(K).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from udv_model import handling, paper
from udv_model.params import DEFAULT_VEHICLE
from udv_sim_bridge.scenarios import circular_test, segment_faults
from udv_supervisor.loop import params_from_file, run
from udv_supervisor.progress import Progress


@dataclass
class CircularPoint:
    """One speed step's averages: direction (+1 left, -1 right), run number (from 1), speed
    [m/s], yaw rate [rad/s], front-wheel angle [rad], R [m], a_y [m/s^2], alpha1 - alpha2 [deg]."""

    controlled: bool
    direction: int
    run: int
    speed: float
    yaw_rate: float
    delta: float
    radius: float
    lateral_accel: float
    alpha_diff_deg: float


@dataclass
class CircularResult:
    """The evaluated test: every point, K before and after control [s^2/m^2], the X slider at the
    end of the last controlled run [m] and the mode faults."""

    points: list[CircularPoint] = field(default_factory=list)
    K_before: float = math.nan
    K_after: float = math.nan
    slider_x_after: float = math.nan
    #: How the run's modes broke the scenario's segments (``scenarios.segment_faults``): a run
    #: with control that never reached Q1 measured the uncontrolled vehicle. Empty: none.
    mode_faults: list[str] = field(default_factory=list)

    @property
    def runs_per_direction(self) -> int:
        """The most runs in one direction (0 without points)."""
        return max((p.run for p in self.points), default=0)

    def _sel(self, controlled: bool) -> list[CircularPoint]:
        return [p for p in self.points if p.controlled == controlled]

    @staticmethod
    def kmh(K: float) -> float:
        """The characteristic speed 1/sqrt(K) [km/h] (inf where K <= 0)."""
        return math.sqrt(1.0 / K) * 3.6 if K > 0 else math.inf

    def as_json(self) -> dict:
        """The result as a JSON-ready dict (points without and with control apart)."""
        def pts(c: bool) -> list[dict]:
            return [{"direction": p.direction, "run": p.run, "speed_mps": p.speed, "yaw_rate": p.yaw_rate,
                     "radius_m": p.radius, "lateral_accel": p.lateral_accel, "alpha_diff_deg": p.alpha_diff_deg,
                     "yaw_rate_gain": p.yaw_rate / p.delta} for p in self._sel(c)]
        return {"K_before": self.K_before, "K_after": self.K_after,
                "characteristic_speed_kmh_before": self.kmh(self.K_before),
                "characteristic_speed_kmh_after": self.kmh(self.K_after),
                "slider_x_after_m": self.slider_x_after, "mode_faults": self.mode_faults,
                "points_before": pts(False), "points_after": pts(True)}

    def text(self) -> str:
        """The summary ``udv circular-test`` prints: K and u_ch against the paper's."""
        j = self.as_json()
        return "\n".join([
            "udv circular-test: section 6.2, fixed front-wheel angle, R0 = 15 m, a_y up to 5 m/s^2,",
            f"  {self.runs_per_direction} run{'s' if self.runs_per_direction != 1 else ''} left + "
            f"{self.runs_per_direction} right, without and with control; K by the corrected Eq. 41 below 0.3 g",
            f"  {'':30s}{'this run':>12s}{'paper':>12s}",
            f"  {'K before control [s^2/m^2]':30s}{self.K_before:12.5f}{paper.K_UNCONTROLLED:12.5f}",
            f"  {'K after control [s^2/m^2]':30s}{self.K_after:12.5f}{paper.K_DESIRED:12.5f}",
            f"  {'u_ch before [km/h]':30s}{j['characteristic_speed_kmh_before']:12.1f}{'> 105':>12s}",
            f"  {'u_ch after [km/h]':30s}{j['characteristic_speed_kmh_after']:12.1f}{'~75':>12s}",
            f"  X slider with control: {self.slider_x_after:+.3f} m",
            "  modes: " + ("each run in its own (Q3 without control, Q1 with)" if not self.mode_faults
                           else "NOT as planned: " + "; ".join(self.mode_faults))])


def run_circular_test(seed: int = 0, params_file: str | None = None, progress: bool = False,
                      control_rate_hz: float = 200.0, t_step: float = 3.0,
                      runs_per_direction: int | None = None, substeps: int = 4) -> CircularResult:
    """Run and evaluate the section 6.2 test (library loop).

    200 Hz is plenty for steady states (each point is a 1 s mean after the
    speed has settled); the plant integrates at 4x that.
    """
    L = DEFAULT_VEHICLE.L
    sc = circular_test(L, t_step=t_step, runs_per_direction=(paper.CIRCLE_RUNS_PER_DIRECTION
                                                             if runs_per_direction is None else runs_per_direction))
    runs = sc.meta["runs"]
    # The file's controller, supervisor and plant (udv sim steering reads it the same way), at
    # this test's rate and substeps.
    steering, supervisor, plant = params_from_file(params_file, seed, control_rate_hz,
                                                   plant_overrides={"substeps": substeps})
    bar = Progress(sc.duration, f"circular test, {len(runs)} runs", unit=" s sim", enabled=progress)
    sc = replace(sc, drive=_ticking(sc.drive, bar))  # the loop asks the driver once a step
    with bar:
        tr = run(sc, seed=seed, steering=steering, supervisor=supervisor, plant=plant)
    run_len, settle = sc.meta["run_len"], sc.meta["settle"]
    res = CircularResult(mode_faults=segment_faults(sc.segments, int(tr.mode[0]),
                                                    [(t, target) for t, _n, _s, target in tr.transitions]))
    counts: dict = {}
    for i, (controlled, plan) in enumerate(runs):
        key = (controlled, plan.direction)
        counts[key] = counts.get(key, 0) + 1
        t_run = i * run_len
        rows = []
        for j in range(len(plan.speeds)):
            t1 = t_run + settle + (j + 1) * plan.t_step
            sel = (tr.t >= t1 - plan.t_measure) & (tr.t < t1)
            u, w, d = float(np.mean(tr.speed[sel])), float(np.mean(tr.yaw_rate[sel])), float(np.mean(tr.delta[sel]))
            rows.append((u, w, d))
        R0 = abs(handling.turn_radius(rows[0][0], rows[0][1]))
        for u, w, d in rows:
            R = abs(float(handling.turn_radius(u, w)))
            ay = abs(float(handling.lateral_acceleration(u, w)))
            ad = float(handling.slip_angle_difference_deg(R, R0, L))
            res.points.append(CircularPoint(controlled, plan.direction, counts[key], u, w, d, R, ay, ad))
        if controlled:
            res.slider_x_after = float(tr.slider_x[int((t_run + run_len) / (1.0 / control_rate_hz)) - 1])
    for controlled in (False, True):
        pts = res._sel(controlled)
        fit = handling.fit_stability_factor([p.alpha_diff_deg for p in pts], [p.lateral_accel for p in pts], L)
        if controlled:
            res.K_after = fit.K
        else:
            res.K_before = fit.K
    return res


def _ticking(drive, bar: Progress):
    """``drive`` that also reports the simulated time to ``bar``."""
    def ticking(t: float):
        bar.update(t)
        return drive(t)
    return ticking


def plot_circular(res: CircularResult, path: str) -> None:
    """Fig. 12 of the test (the same figure ``udv report`` draws from a bag)."""
    from udv_supervisor.report import fig12_steady_state

    fig12_steady_state(path, res.points, res.points, res.K_before, res.K_after, "fitted, Eq. 41")
