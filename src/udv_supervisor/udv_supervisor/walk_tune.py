"""``udv sim walking --tune CONTROLLER``: the grid that chooses a walking controller's free gains.

The paper gives the ADRC's bandwidths (section 5.2) and the fuzzy universes
(section 4.2-2), not the quantisation factors, the tracking differentiator's
speed factor or any PID gain. Each controller of the comparison is tuned the
same way, so that none is handicapped: every point of its grid
(:data:`GRIDS`) runs :func:`udv_supervisor.walk_loop.run_walking` on the same
seeds and disturbances, and the points are ranked by the mean RMS ZMP error,
X and Y averaged. The grid is over what the paper leaves free:

* ``pid``: ``kp``, ``ki``, ``kd`` (both axes share them);
* ``vufc-adrc`` and ``vufc-adrc-kmeans``: a factor on both quantisation
  factors ``k_e`` and ``k_ec`` of both axes, the output factor ``k_y`` (its
  largest value keeps ``1.5 k_y`` on the rail) and the tracking
  differentiator's ``td_r``.

The best point prints as a ``udv_walking_ctrl`` parameter block, to be pasted
into a parameter file (docs/params/walk_paper_zmp.yaml was made so).
"""

from __future__ import annotations

import itertools
import math
import os
import signal
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from typing import Any, Callable

import numpy as np

from udv_model import paper
from udv_sim_bridge.humanoid_plant import WalkDisturbances
from udv_supervisor.walk_compare import extra_metrics
from udv_supervisor.walk_loop import run_walking
from udv_walking_ctrl.controller import CONTROLLERS, WalkingParams

#: The grids, per controller: ``{name: values}``; names are those of :func:`apply`.
GRIDS: dict[str, dict[str, tuple[float, ...]]] = {
    "pid": {"kp": (20.0, 60.0, 200.0, 600.0, 2000.0, 6000.0), "ki": (3.0, 10.0, 40.0), "kd": (0.7, 3.0, 10.0)},
    "vufc-adrc": {"gain": (0.5, 1.0, 2.0, 4.0, 8.0), "k_y": (0.1, 0.15, 0.2), "td_r": (0.05, 0.2, 0.5, 1.0)},
}
GRIDS["vufc-adrc-kmeans"] = GRIDS["vufc-adrc"]

#: Columns of the ranking (keys of walking_metrics / extra_metrics, averaged over the seeds).
COLUMNS = ("zmp_x_rms_error_m", "zmp_y_rms_error_m", "zmp_x_max_error_m", "zmp_y_max_error_m",
           "zmp_x_overshoot_pct", "zmp_y_overshoot_pct", "zmp_x_steady_state_error_m",
           "zmp_y_steady_state_error_m")


def apply(params: WalkingParams, point: dict[str, float]) -> WalkingParams:
    """``params`` with one grid point's values set (``kp``/``ki``/``kd``: the PID; ``gain``: a
    factor on ``k_e`` and ``k_ec`` of both axes; ``k_y``, ``td_r``: both axes)."""
    p = params
    pid = {k: point[k] for k in ("kp", "ki", "kd") if k in point}
    if pid:
        p = replace(p, pid=replace(p.pid, **pid))
    vx, vy = p.vufc_x, p.vufc_y
    if "gain" in point:
        g = point["gain"]
        vx = replace(vx, k_e=vx.k_e * g, k_ec=vx.k_ec * g)
        vy = replace(vy, k_e=vy.k_e * g, k_ec=vy.k_ec * g)
    if "k_y" in point:
        vx, vy = replace(vx, k_y=point["k_y"]), replace(vy, k_y=point["k_y"])
    p = replace(p, vufc_x=vx, vufc_y=vy)
    if "td_r" in point:
        p = replace(p, adrc_x=replace(p.adrc_x, td_r=point["td_r"]), adrc_y=replace(p.adrc_y, td_r=point["td_r"]))
    unknown = set(point) - {"kp", "ki", "kd", "gain", "k_y", "td_r"}
    if unknown:
        raise ValueError(f"unknown grid parameter(s): {', '.join(sorted(unknown))}")
    p.validate()
    return p


@dataclass(frozen=True)
class Point:
    """One grid point's result: its values, its parameters and the metrics averaged over the seeds."""

    values: dict[str, float]
    params: WalkingParams
    mean: dict[str, float]

    @property
    def score(self) -> float:
        """The ranking's measure: mean of the X and Y RMS ZMP errors [m]."""
        return 0.5 * (self.mean["zmp_x_rms_error_m"] + self.mean["zmp_y_rms_error_m"])


def _run(job: tuple[str, WalkingParams, WalkDisturbances, int, float]) -> dict[str, float]:
    controller, params, dist, seed, duration = job
    tr = run_walking(controller, duration=duration, seed=seed, dt=params.dt, params=params, disturbances=dist)
    m = dict(tr.metrics)
    m.update(extra_metrics(tr))
    return {k: float(m[k]) for k in COLUMNS}


def tune(controller: str, seeds: tuple[int, ...] = (0, 1, 2), duration: float = paper.WALK_EVAL_WINDOW_S,
         params: WalkingParams | None = None, disturbances: WalkDisturbances = WalkDisturbances(),
         grid: dict[str, tuple[float, ...]] | None = None, workers: int | None = None,
         progress: Callable[[int, int], None] | None = None) -> list[Point]:
    """Every point of ``grid`` (default :data:`GRIDS` of the controller) on every seed; best first."""
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    if not seeds:
        raise ValueError("tune needs at least one seed")
    grid = GRIDS[controller] if grid is None else grid
    base = replace(params or WalkingParams(), controller=controller)
    names = list(grid)
    points = [dict(zip(names, vals)) for vals in itertools.product(*(grid[n] for n in names))]
    configs = [apply(base, pt) for pt in points]
    jobs = [(controller, cfg, disturbances, s, duration) for cfg in configs for s in seeds]
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        results = []
        for i, j in enumerate(jobs):
            results.append(_run(j))
            if progress is not None:
                progress(i + 1, len(jobs))
    else:
        # The workers leave Ctrl-C to this process (a terminal sends it to all of them): it
        # cancels what has not started and the pool ends, with no traceback from each worker.
        pool = ProcessPoolExecutor(workers, initializer=_ignore_sigint)
        try:
            results = []
            for i, r in enumerate(pool.map(_run, jobs)):
                results.append(r)
                if progress is not None:
                    progress(i + 1, len(jobs))
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    n = len(seeds)
    out = []
    for i, (pt, cfg) in enumerate(zip(points, configs)):
        rows = results[i * n:(i + 1) * n]
        out.append(Point(pt, cfg, {k: float(np.mean([r[k] for r in rows])) for k in COLUMNS}))
    out.sort(key=lambda p: (math.isnan(p.score), p.score))
    return out


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def table(points: list[Point], top: int | None = None) -> str:
    """Markdown ranking, best first."""
    names = list(points[0].values) if points else []
    head = ["rank"] + names + ["RMS X / Y [m]", "max X / Y [m]", "overshoot X / Y [%]", "steady-state X / Y [m]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---:|" * len(head)]
    for i, p in enumerate(points[:top] if top else points):
        m = p.mean
        lines.append("| " + " | ".join(
            [str(i + 1)] + [f"{p.values[n]:g}" for n in names]
            + [f"{m['zmp_x_rms_error_m']:.4f} / {m['zmp_y_rms_error_m']:.4f}",
               f"{m['zmp_x_max_error_m']:.4f} / {m['zmp_y_max_error_m']:.4f}",
               f"{m['zmp_x_overshoot_pct']:.1f} / {m['zmp_y_overshoot_pct']:.1f}",
               f"{m['zmp_x_steady_state_error_m']:.4f} / {m['zmp_y_steady_state_error_m']:.4f}"]) + " |")
    return "\n".join(lines)


def parameter_block(p: WalkingParams, controller: str) -> dict[str, Any]:
    """The tuned values as a ``udv_walking_ctrl`` ROS 2 parameter block (nested dict)."""
    if controller == "pid":
        return {"pid": {"kp": p.pid.kp, "ki": p.pid.ki, "kd": p.pid.kd}}
    return {"vufc_x": {"k_e": p.vufc_x.k_e, "k_ec": p.vufc_x.k_ec, "k_y": p.vufc_x.k_y},
            "vufc_y": {"k_e": p.vufc_y.k_e, "k_ec": p.vufc_y.k_ec, "k_y": p.vufc_y.k_y},
            "adrc_x": {"td_r": p.adrc_x.td_r}, "adrc_y": {"td_r": p.adrc_y.td_r}}
