"""``udv sim walking --compare``: section 5.2's three controllers side by side.

Runs the library loop (:func:`udv_supervisor.walk_loop.run_walking`) for the
PID baseline, VUFC-ADRC with fixed universes and VUFC-ADRC with K-means
grading on the same seeds (same disturbances for all three), averages the
metrics over the seeds and sets them beside what the paper reports
(:mod:`udv_model.paper`). The checks are the paper's claims, evaluated on the
simulation's numbers, never assumed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from udv_model import paper
from udv_sim_bridge.humanoid_plant import WalkDisturbances
from udv_supervisor.walk_loop import WalkTrace, run_walking
from udv_walking_ctrl.controller import CONTROLLERS, WalkingParams

#: Metrics averaged over seeds (keys of walk_loop.walking_metrics).
AVERAGED = ("zmp_x_max_error_m", "zmp_y_max_error_m", "zmp_x_rms_error_m", "zmp_y_rms_error_m",
            "zmp_x_overshoot_pct", "zmp_y_overshoot_pct",
            "zmp_x_steady_state_error_m", "zmp_y_steady_state_error_m", "level_share_1_2_x",
            "level_share_1_2_y", "level_share_le_3_x", "level_share_le_3_y",
            "zmp_x_mean_error_m", "zmp_y_mean_error_m", "slider_x_mean_target_m", "slider_y_mean_target_m",
            "slider_x_overshoot_pct", "slider_y_overshoot_pct")
#: A slider overshoot [% of the target's range] below which neither variant overshoots: the
#: ADRC follows its tracking differentiator's target to a few thousandths of a per cent, and a
#: ratio of two such figures says nothing about the paper's 23 % reduction (section 5.2). Not
#: a paper number: half a per cent of a 10 cm range is 0.5 mm, finer than the slider's use.
SLIDER_OVERSHOOT_FLOOR_PCT = 0.5
#: Worst case over seeds.
WORST = ("level_max_x", "level_max_y")


@dataclass
class Comparison:
    """The comparison's result: the seeds, the run length [s], each controller's metrics over the
    seeds (:data:`AVERAGED`: means, :data:`WORST`: worst) and its trace of the first seed."""

    seeds: tuple[int, ...]
    duration: float
    mean: dict[str, dict[str, float | int]] = field(default_factory=dict)  # controller -> metric -> value
    traces: dict[str, WalkTrace] = field(default_factory=dict)  # controller -> trace of seeds[0]

    def claims(self) -> list[tuple[str, bool, str]]:
        """The paper's section 5.2 statements, each ``(claim, holds, figures)``."""
        p, f, k = (self.mean[c] for c in ("pid", "vufc-adrc", "vufc-adrc-kmeans"))
        out = []
        for ax in "xy":
            key = f"zmp_{ax}_rms_error_m"
            out.append((f"PID tracks the {ax.upper()} ZMP worst (RMS error)",
                        p[key] > max(f[key], k[key]),
                        f"PID {p[key]:.4f}, VUFC-ADRC {f[key]:.4f}, with K-means {k[key]:.4f} m"))
        for ax in "xy":
            key = f"zmp_{ax}_overshoot_pct"
            out.append((f"K-means lowers the {ax.upper()} ZMP overshoot (paper: by "
                        f"{paper.WALK_KMEANS_OVERSHOOT_REDUCTION_PCT} %)", k[key] < f[key],
                        f"{_reduction(f[key], k[key]):+.1f} %"))
            key = f"zmp_{ax}_steady_state_error_m"
            out.append((f"K-means lowers the {ax.upper()} steady-state error (paper: by "
                        f"{paper.WALK_KMEANS_SSE_REDUCTION_PCT} %)", k[key] < f[key],
                        f"{_reduction(f[key], k[key]):+.1f} %"))
        for ax in "xy":
            key = f"slider_{ax}_overshoot_pct"
            claim = (f"K-means lowers the {ax.upper()} slider overshoot (paper: by "
                     f"{paper.WALK_KMEANS_SLIDER_OVERSHOOT_REDUCTION_PCT} %)")
            if not max(f[key], k[key]) >= SLIDER_OVERSHOOT_FLOOR_PCT:  # NaN too
                out.append((claim, False, f"neither overshoots: VUFC-ADRC {f[key]:.4f} %, with K-means "
                                          f"{k[key]:.4f} % of the target's range (under "
                                          f"{SLIDER_OVERSHOOT_FLOOR_PCT:g} %: nothing to lower)"))
            else:
                out.append((claim, k[key] < f[key], f"{_reduction(f[key], k[key]):+.1f} %"))
        for ax in "xy":
            out.append((f"with K-means the {ax.upper()} level is never above 3",
                        k[f"level_max_{ax}"] <= 3,
                        f"max {k[f'level_max_{ax}']}, at most 3 for "
                        f"{100 * k[f'level_share_le_3_{ax}']:.1f} % of the time, 1-2 for "
                        f"{100 * k[f'level_share_1_2_{ax}']:.1f} %"))
        key = "zmp_x_max_error_m"
        out.append((f"PID's largest X error is the paper's {paper.WALK_PID_MAX_ZMP_X_ERROR:g} m (within 30 %)",
                    abs(p[key] - paper.WALK_PID_MAX_ZMP_X_ERROR) <= 0.3 * paper.WALK_PID_MAX_ZMP_X_ERROR,
                    f"{p[key]:.4f} m"))
        return out


def _reduction(before: float, after: float) -> float:
    """Reduction in per cent of ``before`` (positive: ``after`` is lower)."""
    if not (math.isfinite(before) and math.isfinite(after)) or before == 0.0:
        return float("nan")
    return 100.0 * (before - after) / before


def extra_metrics(tr: WalkTrace) -> dict[str, float]:
    """Beside walking_metrics: the RMS error, the mean (signed) error, i.e. the bias a
    proportional law leaves against a constant COM offset, the slider's mean target (NaN for
    the PID, which has none) and the share of time at level 3 or lower."""
    e = tr.zmp - tr.zmp_d
    out = {}
    for i, ax in enumerate("xy"):
        out[f"zmp_{ax}_rms_error_m"] = float(np.sqrt(np.nanmean(e[:, i] ** 2)))
        out[f"zmp_{ax}_mean_error_m"] = float(np.nanmean(e[:, i]))
        tgt = tr.target[:, i]
        out[f"slider_{ax}_mean_target_m"] = float("nan") if np.all(np.isnan(tgt)) else float(np.nanmean(tgt))
        lv = tr.level[:, i]
        lv = lv[lv > 0]
        out[f"level_share_le_3_{ax}"] = float(np.mean(lv <= 3)) if len(lv) else 0.0
    return out


def compare(seeds: tuple[int, ...] = (0, 1, 2), duration: float = paper.WALK_EVAL_WINDOW_S,
            progress: Callable[[int, int], None] | None = None, params: WalkingParams | None = None,
            disturbances: WalkDisturbances = WalkDisturbances()) -> Comparison:
    """Run every controller on every seed; ``progress(done, total)`` if given. ``params``:
    the walking parameters (their ``controller`` is replaced by each in turn; default the
    defaults), ``disturbances``: the plant's (the same for every controller)."""
    params = params or WalkingParams()
    if not seeds:
        raise ValueError("compare needs at least one seed")
    res = Comparison(tuple(seeds), duration)
    total = len(CONTROLLERS) * len(seeds)
    done = 0
    for c in CONTROLLERS:
        rows = []
        for s in seeds:
            tr = run_walking(c, duration=duration, seed=s, dt=params.dt,
                             params=replace(params, controller=c), disturbances=disturbances)
            tr.metrics.update(extra_metrics(tr))
            rows.append(tr.metrics)
            if s == seeds[0]:
                res.traces[c] = tr
            done += 1
            if progress is not None:
                progress(done, total)
        m = {k: float(np.mean([r[k] for r in rows])) for k in AVERAGED}
        m.update({k: int(max(r[k] for r in rows)) for k in WORST})
        res.mean[c] = m
    return res


def table(res: Comparison) -> str:
    """Markdown table of the mean metrics, one column per controller."""
    head = "| metric (mean over seeds " + ", ".join(map(str, res.seeds)) + ") | " + \
        " | ".join(CONTROLLERS) + " |"
    lines = [head, "|---|" + "---:|" * len(CONTROLLERS)]
    for k in AVERAGED + WORST:
        vals = []
        for c in CONTROLLERS:
            v = res.mean[c][k]
            vals.append("-" if isinstance(v, float) and math.isnan(v) else
                        f"{v:.4f}" if k.endswith("_m") else f"{v:.1f}" if k.endswith("pct")
                        else f"{v:.3f}" if isinstance(v, float) else str(v))
        lines.append(f"| {k} | " + " | ".join(vals) + " |")
    return "\n".join(lines)


def plot(res: Comparison, path: str | Path) -> None:
    """Fig. 10 layout: X/Y ZMP of the three controllers against the desired
    ZMP, the levels of both VUFC variants, the slider displacements."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"pid": "tab:red", "vufc-adrc": "tab:green", "vufc-adrc-kmeans": "tab:blue"}
    labels = {"pid": "PID", "vufc-adrc": "VUFC-ADRC", "vufc-adrc-kmeans": "VUFC-ADRC + K-means"}
    any_tr = next(iter(res.traces.values()))
    fig, ax = plt.subplots(4, 2, figsize=(13, 11.5), sharex=True)
    for i, name in enumerate("XY"):
        ax[0, i].plot(any_tr.t, any_tr.zmp_d[:, i], "k--", lw=1.2, label="desired ZMP")
        for c, tr in res.traces.items():
            ax[0, i].plot(tr.t, tr.zmp[:, i], lw=0.8, color=colors[c], label=labels[c])
            ax[2, i].plot(tr.t, tr.slider[:, i], lw=1.0, color=colors[c], label=labels[c])
            ax[3, i].plot(tr.t, 100 * (tr.zmp[:, i] - tr.zmp_d[:, i]), lw=0.7, color=colors[c], label=labels[c])
        for c in ("vufc-adrc", "vufc-adrc-kmeans"):
            tr = res.traces[c]
            ax[1, i].step(tr.t, tr.level[:, i], where="post", lw=0.9, color=colors[c], label=labels[c],
                          alpha=0.8)
        ax[0, i].set_ylabel(f"{name} ZMP [m]")
        ax[0, i].set_title(f"({'ab'[i]}) {name} ZMP (measured, load cells)")
        ax[1, i].set_ylabel(f"{name} stability level")
        ax[1, i].set_yticks([1, 2, 3, 4, 5])
        ax[1, i].set_ylim(0.5, 5.5)
        ax[1, i].set_title(f"({'cd'[i]}) {name} stability level (1 = very stable)")
        ax[2, i].set_ylabel(f"{name} slider position [m]")
        ax[2, i].set_title(f"({'ef'[i]}) {name} slider displacement")
        ax[3, i].axhline(0.0, color="k", lw=0.8)
        ax[3, i].set_ylabel(f"{name} ZMP - ZMP_d [cm]")
        ax[3, i].set_xlabel("time [s]")
        ax[3, i].set_title(f"({'gh'[i]}) {name} tracking error (not in the paper's figure)")
        for r in range(4):
            ax[r, i].grid(alpha=0.3)
            ax[r, i].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"Walking stability control, first {res.duration:g} s, seed {res.seeds[0]} (paper Fig. 10)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
