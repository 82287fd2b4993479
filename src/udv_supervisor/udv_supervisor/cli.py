"""The ``udv`` command line.

  udv launch SCENARIO [--params FILE] [--seed N] [--realtime] [--record DIR | --no-record]
             [--foxglove [--foxglove-port 8765] [--foxglove-max-rate HZ]]   live view on a Foxglove WebSocket
             [--no-sim] [--respawn] [--compose | --single-process] [--domain-id N] [--discovery {localhost,subnet}] [--peers H1,H2]
             [--driver-rate HZ]   real time: the scenario driver's command rate (100 Hz, at most the control rate)
  udv sim-bridge --realtime [--scenario S] [--rate HZ] [--driver-rate HZ] [--duration S] [--domain-id N] [--peers H]
                 the lower computer
  udv sim steering --controller {pid,fuzzy-pid} [--json] [--plot FILE] [--seed N] [--params FILE]
  udv sim walking --controller {pid,vufc-adrc,vufc-adrc-kmeans} [--duration 6] [--seed N] [--json] [--plot FILE]
                  [--params FILE]
  udv sim walking --compare [--seeds 0,1,2] [--duration 6] [--json] [--plot FILE] [--params FILE]
  udv sim walking --tune {pid,vufc-adrc,vufc-adrc-kmeans} [--seeds 0,1,2] [--top N] [--json] [--params FILE]
  udv gait [--plot FILE] [--cycles 2]   the gait plan and Fig. 5
  udv circular-test [--json] [--plot FILE] [--seed N] [--params FILE]
  udv levels train --samples 100000 [--seed N] --out FILE
  udv bag info DIR [--json]
  udv replay DIR [--rate R] [--loop] [--topics T ...] [--start S] [--duration D]
  udv resim DIR --node {steering,walking} [--params FILE] [--out DIR2] [--json]
  udv report DIR --out OUT   metrics.json, paper-style figures and index.html of a bag
  udv bag repair DIR [--out NEW_DIR]   rebuild a bag a crash cut short (originals untouched)
  udv topics        the topic contract as a markdown table
  udv params        every node's parameters as markdown tables
  udv shm-clean     remove the Fast DDS shared memory that killed processes left in /dev/shm
  udv soak --minutes M [--seed N] [--rate HZ] [--faults K] [--keep DIR]   missions with injected faults; a table
"""

from __future__ import annotations

import argparse
import math
import sys

from pathlib import Path
from typing import TYPE_CHECKING

from udv_model import config, paper
from udv_model.config import ParameterError
from udv_supervisor import json_out


from udv_supervisor.cli_args import out_file as _out_file, positive as _positive, seed as _seed

if TYPE_CHECKING:  # for the annotations only: building the parser loads none of them (test_startup_imports)
    from udv_sim_bridge.humanoid_plant import WalkDisturbances
    from udv_supervisor.bagtools import RunSummary
    from udv_supervisor.loop import Trace
    from udv_supervisor.metrics import StepMetrics
    from udv_supervisor.walk_loop import WalkTrace
    from udv_walking_ctrl.controller import WalkingParams


# -- launch --------------------------------------------------------------------

def cmd_launch(a: argparse.Namespace) -> int:
    """``udv launch SCENARIO``: run it through the node graph; the recorded run's summary after it."""
    from udv_supervisor import bagtools
    from udv_supervisor.launcher import (LOCKSTEP_RATE_HZ, REALTIME_RATE_HZ, LaunchConfig, LaunchError,
                                         apply_dds_args, check, default_bag_dir, failure_lines,
                                         launch, transport_of)
    from udv_sim_bridge.scenarios import SCENARIOS

    if a.scenario not in SCENARIOS:
        print(f"udv launch: unknown scenario {a.scenario!r}; choose one of {', '.join(SCENARIOS)}", file=sys.stderr)
        return 2
    if a.params and not Path(a.params).is_file():
        print(f"udv launch: parameter file {a.params} does not exist", file=sys.stderr)
        return 2
    record = None if a.no_record else Path(a.record) if a.record else default_bag_dir(a.scenario)
    if a.rate is None:
        a.rate = REALTIME_RATE_HZ if a.realtime else LOCKSTEP_RATE_HZ
    cfg = LaunchConfig(a.scenario, Path(a.params) if a.params else None, a.seed, a.realtime, record,
                       a.rate, a.duration, driver_rate_hz=a.driver_rate)
    if a.foxglove_max_rate is not None and not a.foxglove:
        print("udv launch: --foxglove-max-rate is for the live view: add --foxglove", file=sys.stderr)
        return 2
    if a.foxglove:
        from udv_supervisor.foxglove_node import port_problem

        if (why := port_problem("127.0.0.1", a.foxglove_port)):
            print(f"udv launch: --foxglove-port: {why}", file=sys.stderr)
            return 2
        cfg.foxglove_port = a.foxglove_port
        cfg.foxglove_max_rate_hz = a.foxglove_max_rate
    cfg.sim, cfg.respawn, cfg.compose, cfg.single_process = not a.no_sim, a.respawn, a.compose, a.single_process
    apply_dds_args(a, cfg)
    try:
        notes = check(cfg)
    except LaunchError as exc:
        print(f"udv launch: {exc}", file=sys.stderr)
        return 2
    for note in notes:
        print(f"udv launch: {note}", file=sys.stderr)
    print(f"udv launch {a.scenario}: {'real time' if a.realtime else 'lockstep'}, seed {a.seed}, "
          f"{a.rate:g} Hz" + (f", recording to {record}" if record else "")
          + (", onboard nodes only" if a.no_sim else "") + (", respawn" if a.respawn else "")
          + (", UDP alone" if transport_of(cfg) == "udp" else "")
          + (", composed processes" if a.compose else "")
          + (", one process" if a.single_process else ""), flush=True)
    res = launch(cfg)
    for n, k in res.restarts.items():
        print(f"respawned {n} {k} time(s)")
    print(f"run {'finished' if res.ok else 'FAILED'} in {res.wall_s:.1f} s wall (node logs: {res.log_dir})")
    if not res.ok:
        print("\n".join(failure_lines(res)))
    if record is not None and (record / "metadata.yaml").exists():
        s = bagtools.summarize(record)
        phases = None
        if not a.realtime:  # lockstep: the transitions are timed on the scenario's own clock
            from udv_model.params import DEFAULT_VEHICLE
            from udv_sim_bridge.scenarios import by_name

            sc = by_name(a.scenario, DEFAULT_VEHICLE.L)
            end = a.duration or sc.duration
            phases = [seg for seg in sc.segments if seg.t1 <= end + 1e-9]  # those the run lasted through
        print(summary_text(s, record, phases))
    return 0 if res.ok else 1


def summary_text(s: RunSummary, bag: Path, phases: list | None = None) -> str:
    """What ``udv launch`` prints of a recorded run; ``phases``: the scenario's segments the run
    lasted through, checked against its transitions (``scenarios.segment_faults``)."""
    from udv_sim_bridge.scenarios import segment_faults

    lines = ["", "Mode timeline: " + (" -> ".join(f"Q{m}" for m in s.mode_sequence))]
    for t_s, text in zip(s.transition_times_s, s.transitions):
        lines.append(f"  {t_s:7.3f} s  {text}")  # as ``udv bag info`` has them
    if phases:
        faults = segment_faults(tuple(phases), s.mode_sequence[0] if s.mode_sequence else 4, s.mode_changes)
        lines.append(f"Phases: each of the {len(phases)} ended in its mode" if not faults
                     else "Phases NOT as planned: " + "; ".join(faults))
    if s.K_before is not None:
        lines.append(f"Stability factor K (Q1): {s.K_before:.5f} -> {s.K_after:.5f} s^2/m^2 "
                     f"(target {paper.K_DESIRED}, paper Fig. 9: {paper.K_UNCONTROLLED} -> {paper.K_DESIRED})")
    else:
        lines.append("Stability factor K: the steering controller never ran (no Q1)")
    lines.append(f"X slider: travel [{s.slider_x_min:+.3f}, {s.slider_x_max:+.3f}] m, final {s.slider_x_final:+.3f} m "
                 f"(paper: {paper.SLIDER_X_AT_K_DESIRED} m)")
    lines.append(f"Bag: {bag}  ({sum(s.counts.values())} messages, {len(s.counts)} topics, "
                 f"{s.duration_s:.1f} s)")
    return "\n".join(lines)


# -- library loop --------------------------------------------------------------------

def run_steering(controller: str, seed: int = 0, params_file: str | None = None,
                 duration: float = 10.0) -> tuple[Trace, StepMetrics, float]:
    """The section 5.1 steady turn in the library loop: (trace, step metrics, the time Q1 began [s])."""
    from udv_model.params import DEFAULT_VEHICLE
    from udv_sim_bridge.scenarios import steady_turn
    from udv_supervisor.loop import params_from_file, run
    from udv_supervisor.metrics import step_metrics

    steering, supervisor, plant = params_from_file(params_file, seed, controller=controller)
    sc = steady_turn(DEFAULT_VEHICLE.L, duration=duration)
    tr = run(sc, seed=seed, steering=steering, supervisor=supervisor, plant=plant)
    q1 = [t for t, name, _s, dst in tr.transitions if dst == 1]
    if not q1:
        raise RuntimeError("the steady turn never reached Q1")
    m = step_metrics(tr.t, tr.K, steering.k_desired, q1[0])
    return tr, m, q1[0]


def walking_setup(params_file: str | None, controller: str) -> tuple[WalkingParams, WalkDisturbances]:
    """``(WalkingParams, WalkDisturbances)`` for the walking library loop from a ROS 2 parameter
    file, read as the graph reads it: the ``udv_walking_ctrl`` section for the controller (its
    node-only parameters are accepted and unused here) and the ``walk.*`` parameters of the
    ``udv_sim_bridge`` section for the disturbances, so that one file drives ``udv sim walking``
    and ``udv launch walk`` alike. ``controller`` overrides the file's."""
    from udv_sim_bridge.humanoid_plant import WalkDisturbances
    from udv_supervisor.param_files import of_class, views
    from udv_walking_ctrl.controller import WalkingParams

    ctrl, bridge = views(params_file, "udv_walking_ctrl", "udv_sim_bridge")  # one reading
    params = of_class(WalkingParams, ctrl, controller=controller)
    dist = of_class(WalkDisturbances, bridge, "walk.")
    return params, dist


def cmd_sim(a: argparse.Namespace) -> int:
    """``udv sim steering``: the steady turn in the library loop, its metrics beside Table 5's
    (``udv sim walking``: :func:`cmd_sim_walking`)."""
    if a.what == "walking":
        return cmd_sim_walking(a)
    if a.controller not in ("pid", "fuzzy-pid"):
        print(f"udv sim steering: --controller must be pid or fuzzy-pid, not {a.controller!r}", file=sys.stderr)
        return 2
    duration = STEERING_DURATION_S if a.duration is None else a.duration
    try:
        tr, m, t_on = run_steering(a.controller, a.seed, a.params, duration)
    except RuntimeError as exc:  # too short a run to reach Q1: the input's fault, said as such
        from udv_model.params import DEFAULT_VEHICLE
        from udv_sim_bridge.scenarios import steady_turn

        t_on = steady_turn(DEFAULT_VEHICLE.L).control_on
        print(f"udv sim steering: {exc} in --duration {duration:g} s (the stability switch goes on at "
              f"{t_on:g} s, Q1 follows after the flags' debounce)", file=sys.stderr)
        return 2
    out = {"controller": a.controller, "K_initial": float(tr.K[0]), "K_final": m.final,
           "slider_x_final_m": float(tr.slider_x[-1]), "steady_state_error_pct": m.steady_state_error_pct,
           "overshoot_pct": m.overshoot_pct, "rise_time_s": m.rise_time_s, "settling_time_s": m.settling_time_s}
    if a.plot:
        plot_steering({a.controller: (tr, t_on)}, a.plot)
    if a.json:
        print(json_out.dumps(out))
        return 0
    ref = paper.TABLE5[a.controller]
    print(f"udv sim steering --controller {a.controller} (seed {a.seed}): section 5.1 steady turn at 0.3 g")
    print(f"  control on (Q1) at t = {t_on:.3f} s; K {out['K_initial']:.5f} -> {out['K_final']:.5f} s^2/m^2; "
          f"X slider final {out['slider_x_final_m']:+.4f} m")
    print(f"  {'':26s}{'this run':>10s}{'paper (Table 5)':>18s}")
    for key, label in (("steady_state_error_pct", "steady-state error [%]"), ("overshoot_pct", "overshoot [%]"),
                       ("rise_time_s", "rise time 10-90 % [s]"), ("settling_time_s", "settling time 2 % [s]")):
        print(f"  {label:26s}{out[key]:10.3f}{ref[key]:18.2f}")
    return 0


#: ``udv sim steering``'s run (Table 5's metrics need K settled) and ``udv sim walking``'s.
STEERING_DURATION_S = 10.0
WALKING_DURATION_S = 6.0

WALK_KEYS = ("controller", "zmp_x_max_error_m", "zmp_y_max_error_m", "zmp_x_overshoot_pct", "zmp_y_overshoot_pct",
             "zmp_x_steady_state_error_m", "zmp_y_steady_state_error_m", "level_max_x", "level_max_y",
             "level_share_1_2_x", "level_share_1_2_y", "slider_x_overshoot_pct", "slider_y_overshoot_pct")


def cmd_sim_walking(a: argparse.Namespace) -> int:
    """``udv sim walking``: one controller's walk in the library loop and its metrics (or
    ``--compare``, ``--tune``)."""
    from udv_supervisor.walk_loop import run_walking
    from udv_walking_ctrl.controller import CONTROLLERS

    if a.compare and a.tune:
        print("udv sim walking: --compare and --tune are separate runs; give one", file=sys.stderr)
        return 2
    if a.compare:
        return cmd_walking_compare(a)
    if a.tune:
        return cmd_walking_tune(a)
    if a.controller not in CONTROLLERS:
        print(f"udv sim walking: --controller must be one of {', '.join(CONTROLLERS)}", file=sys.stderr)
        return 2
    params, dist = walking_setup(a.params, a.controller)
    duration = WALKING_DURATION_S if a.duration is None else a.duration
    if _too_short(duration, params.dt, ""):
        return 2
    tr = run_walking(a.controller, duration=duration, seed=a.seed,
                     dt=params.dt, params=params, disturbances=dist)
    # NaN (e.g. the slider overshoot of the PID, which has no slider target): null, and "-" below.
    out = json_out.finite({k: tr.metrics[k] for k in WALK_KEYS})
    if a.plot:
        plot_walking(tr, a.plot)
    if a.plot_zmp:
        from udv_supervisor.report import fig13_zmp

        fig13_zmp(tr, a.plot_zmp)
    if a.json:
        print(json_out.dumps(out))
        return 0
    print(f"udv sim walking --controller {a.controller} (seed {a.seed}): section 5.2, first {tr.t[-1]:.1f} s")
    for k in WALK_KEYS[1:]:
        v = out[k]
        text = "-" if v is None else f"{v:.4f}" if isinstance(v, float) else str(v)
        print(f"  {k:28s} {text:>10s}")
    return 0


def _too_short(duration: float, dt: float, what: str) -> bool:
    """A walk shorter than one control period has no step to evaluate: said, True."""
    if duration >= dt:
        return False
    print(f"udv sim walking{what}: --duration {duration:g} s is shorter than one control period ({dt:g} s)",
          file=sys.stderr)
    return True


def _seeds(text: str, what: str) -> tuple[int, ...] | None:
    """``--seeds`` as a tuple, or None after printing why it is not one."""
    try:
        seeds = tuple(_seed(x) for x in text.split(",") if x.strip())
    except argparse.ArgumentTypeError as exc:
        print(f"udv sim walking {what}: --seeds must be comma-separated integers in 0..{config.SEED_MAX}, "
              f"got {text!r} ({exc})", file=sys.stderr)
        return None
    if not seeds:
        print(f"udv sim walking {what}: --seeds names no seed", file=sys.stderr)
        return None
    return seeds


def cmd_walking_compare(a: argparse.Namespace) -> int:
    """``udv sim walking --compare``: every controller on --seeds, a table and the paper's claims."""
    from udv_supervisor import walk_compare

    seeds = _seeds(a.seeds, "--compare")
    if seeds is None:
        return 2
    duration = paper.WALK_EVAL_WINDOW_S if a.duration is None else a.duration
    params, dist = walking_setup(a.params, "vufc-adrc-kmeans")
    if _too_short(duration, params.dt, " --compare"):
        return 2
    res = walk_compare.compare(seeds, duration, params=params, disturbances=dist)
    if a.plot:
        walk_compare.plot(res, a.plot)
    claims = res.claims()
    if a.json:
        print(json_out.dumps({"seeds": list(seeds), "duration_s": duration,
                          "mean": res.mean,
                          "claims": [{"claim": c, "holds": h, "figures": f} for c, h, f in claims]}))
        return 0
    print(f"udv sim walking --compare: section 5.2, first {duration:g} s, seeds {a.seeds}")
    print(walk_compare.table(res))
    print()
    print("| the paper says | here | figures |")
    print("|---|---|---|")
    for c, h, f in claims:
        print(f"| {c} | {'holds' if h else 'does not hold'} | {f} |")
    return 0


def cmd_walking_tune(a: argparse.Namespace) -> int:
    """``udv sim walking --tune C``: C's grid (udv_supervisor.walk_tune) on --seeds, best first."""
    from udv_supervisor import walk_tune
    from udv_supervisor.progress import Progress
    from udv_walking_ctrl.controller import CONTROLLERS

    if a.tune not in CONTROLLERS:
        print(f"udv sim walking --tune: the controller must be one of {', '.join(CONTROLLERS)}, got {a.tune!r}",
              file=sys.stderr)
        return 2
    seeds = _seeds(a.seeds, "--tune")
    if seeds is None:
        return 2
    if a.top is not None and a.top < 1:
        print(f"udv sim walking --tune: --top must be at least 1, got {a.top}", file=sys.stderr)
        return 2
    duration = paper.WALK_EVAL_WINDOW_S if a.duration is None else a.duration
    params, dist = walking_setup(a.params, a.tune)
    if _too_short(duration, params.dt, " --tune"):
        return 2
    grid = walk_tune.GRIDS[a.tune]
    n = math.prod(len(v) for v in grid.values()) * len(seeds)
    with Progress(n, f"tuning {a.tune}", enabled=not a.json) as bar:
        points = walk_tune.tune(a.tune, seeds, duration, params=params, disturbances=dist, progress=bar)
    best = walk_tune.parameter_block(points[0].params, a.tune)
    if a.json:
        print(json_out.dumps({"controller": a.tune, "seeds": list(seeds), "duration_s": duration,
                          "points": [{"values": p.values, "score_m": p.score, "mean": p.mean} for p in points],
                          "best": {"udv_walking_ctrl": {"ros__parameters": best}}}))
        return 0
    print(f"udv sim walking --tune {a.tune}: {len(points)} points x seeds {a.seeds}, first {duration:g} s, "
          f"ranked by the mean of the X and Y RMS ZMP errors")
    print(walk_tune.table(points, a.top))
    print()
    print("Best, as a parameter block:")
    print("udv_walking_ctrl:\n  ros__parameters:")
    for group, vals in best.items():
        print(f"    {group}:")
        for k, v in vals.items():
            print(f"      {k}: {float(v)!r}")  # a float: ROS 2 refuses an integer for a double parameter
    return 0


def plot_walking(tr: WalkTrace, path: str) -> None:
    """Fig. 10 of a library-loop trace (the same figure ``udv report`` draws from a bag)."""
    from udv_supervisor.report import fig10_walking

    fig10_walking(tr, path)


def plot_steering(runs: dict, path: str) -> None:
    """K and the X slider of library-loop ``runs`` (name -> ``(trace, t_on)``), as paper Fig. 9, to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for name, (tr, _t_on) in runs.items():
        ax1.plot(tr.t, tr.K, label=name)
        ax2.plot(tr.t, tr.slider_x, label=name)
    ax1.axhline(paper.K_DESIRED, color="k", ls="--", lw=0.8, label=f"K_d = {paper.K_DESIRED:g}")
    ax1.set_ylabel("stability factor K [s²/m²]")
    ax1.set_title("Steady turn at 0.3 g (paper Fig. 9)")
    ax1.legend()
    ax1.grid(alpha=0.3)
    ax2.axhline(paper.SLIDER_X_AT_K_DESIRED, color="k", ls="--", lw=0.8, label=f"{paper.SLIDER_X_AT_K_DESIRED:g} m")
    ax2.set_ylabel("X slider position [m]")
    ax2.set_xlabel("time [s]")
    ax2.legend()
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cmd_circular(a: argparse.Namespace) -> int:
    """``udv circular-test``: the section 6.2 fixed-steering-angle test in the library loop."""
    from udv_supervisor.circular import run_circular_test, plot_circular

    res = run_circular_test(seed=a.seed, params_file=a.params, progress=not a.json and sys.stderr.isatty())
    if a.plot:
        plot_circular(res, a.plot)
    if a.json:
        print(json_out.dumps(res.as_json()))
        return 0
    print(res.text())
    return 0


def cmd_levels(a: argparse.Namespace) -> int:
    """``udv levels train``: section 4.2-1's data set and K-means, centres beside Table 1."""
    from udv_sim_bridge.walk_data import training_data
    from udv_walking_ctrl.levels import save_levels, train_levels

    if a.samples < 10 * paper.KMEANS_LEVELS:
        print(f"udv levels train: --samples must be at least {10 * paper.KMEANS_LEVELS}", file=sys.stderr)
        return 2
    per = paper.KMEANS_SAMPLES_PER_STEP
    steps = max(1, a.samples // per)
    from udv_supervisor.progress import Progress

    with Progress(steps, "simulating walkers") as bar:  # drawn on a terminal only
        e, ec = training_data(n_steps=steps, samples_per_step=per, seed=a.seed, progress=bar)
    levels = train_levels(e, ec, seed=a.seed, source=f"udv levels train --samples {a.samples} --seed {a.seed}")
    save_levels(levels, Path(a.out))
    print(f"udv levels train: {len(e)} samples ({steps} steps x {per}), K-means into {paper.KMEANS_LEVELS} levels "
          f"per axis, weights {paper.KMEANS_WEIGHTS}; written to {a.out}")
    print(f"  {'level':6s} {'|ZMPe_x| m':>11s} {'|ZMPec_x|':>11s} {'|ZMPe_y| m':>11s} {'|ZMPec_y|':>11s}   "
          f"Table 1: {'e_x':>7s} {'ec_x':>7s} {'e_y':>7s} {'ec_y':>7s}")
    cx, cy = levels.centres("x"), levels.centres("y")
    for i in range(paper.KMEANS_LEVELS):
        t1 = paper.TABLE1[i]
        print(f"  L{i + 1:<5d} {cx[i][0]:11.4f} {cx[i][1]:11.4f} {cy[i][0]:11.4f} {cy[i][1]:11.4f}   "
              f"         {t1[0]:7.4f} {t1[1]:7.4f} {t1[2]:7.4f} {t1[3]:7.4f}")
    print("  (ZMPec: change of ZMPe between consecutive samples, 0.06 s apart, in m; Table 1 gives no unit)")
    return 0


def cmd_bag(a: argparse.Namespace) -> int:
    """``udv bag info DIR`` (or ``--json``) and ``udv bag repair DIR``."""
    from udv_supervisor import bagtools

    if a.what == "repair":
        try:
            print(bagtools.repair(Path(a.dir), Path(a.out) if a.out else None).text())
        except bagtools.BagError as exc:
            print(f"udv bag repair: {exc}", file=sys.stderr)
            return 2
        return 0

    try:
        d = bagtools.info(Path(a.dir))
    except bagtools.BagError as exc:
        print(f"udv bag info: {exc}", file=sys.stderr)
        return 2
    print(json_out.dumps(d) if a.json else bagtools.info_text(d))
    return 0


def _cmd_report(a: argparse.Namespace) -> int:
    from udv_supervisor.report import cmd_report

    return cmd_report(a)


def cmd_topics(_a: argparse.Namespace) -> int:
    """``udv topics``: the topic contract as a markdown table."""
    from udv_msgs_py.topics import markdown_table

    print(markdown_table())
    return 0


def cmd_params(_a: argparse.Namespace) -> int:
    """``udv params``: every node's parameters as markdown tables, each marked tunable (``ros2
    param set`` while the node runs) or read-only."""
    from udv_supervisor.param_files import NODES, param_classes

    for node in NODES:
        for i, cls in enumerate(param_classes(node)):
            title = node if i == 0 else f"{node} ({cls.__name__})"
            print(f"\n#### {title}\n\n| parameter | type | default | range | unit | while running | description |\n"
                  "|---|---|---|---|---|---|---|")
            for r in config.describe(cls):
                d = r["default"]
                d = f"{d:.6g}" if isinstance(d, float) and math.isfinite(d) else d
                desc = r["description"].replace("|", "\\|")  # a literal bar inside a markdown table cell
                live = "tunable" if r["tunable"] else "read-only"  # ros2 param set (node_tools.Retuning)
                print(f"| `{r['name']}` | {r['type']} | {d} | {r['range']} | {r['unit']} | {live} | {desc} |")
    return 0


def cmd_gait(a: argparse.Namespace) -> int:
    """``udv gait``: the gait plan in one line and, with ``--plot``, Fig. 5's joint trajectories."""
    from udv_model import gait

    p = gait.plan(a.cycles * paper.WALK_CYCLE_S, 1e-3)
    m = gait.zmp_support_margin(p)
    print(f"gait plan: cycle {p.gait.cycle:g} s, stride {paper.WALK_STRIDE} m, step height "
          f"{paper.WALK_STEP_HEIGHT} m; desired ZMP at least {100 * m.min():.1f} cm inside the support polygon")
    if a.plot:
        gait.plot_joint_trajectories(p, a.plot, cycles=a.cycles)
        print(f"Fig. 5 joint trajectories written to {a.plot}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``udv`` argument parser, every subcommand with its handler (``func``)."""
    from udv_supervisor.launcher import LOCKSTEP_RATE_HZ, REALTIME_RATE_HZ

    p = argparse.ArgumentParser(prog="udv", description="UDV stability stack: launch, simulate, inspect.")
    sub = p.add_subparsers(dest="cmd", required=True)
    la = sub.add_parser("launch", help="run a scenario through the node graph (one process per node)")
    la.add_argument("scenario")
    la.add_argument("--params", help="ROS 2 parameter YAML passed to every node")
    la.add_argument("--seed", type=_seed, default=0)
    la.add_argument("--realtime", action="store_true", help="wall clock instead of lockstep")
    la.add_argument("--record", help="bag directory (default bags/<time>_<scenario>/)")
    la.add_argument("--no-record", action="store_true")
    la.add_argument("--rate", type=float, default=None,
                    help=f"control rate [Hz]; default {LOCKSTEP_RATE_HZ:g} in lockstep, {REALTIME_RATE_HZ:g} in real time")
    la.add_argument("--duration", type=float, default=0.0, help="run length [s]; 0 = the scenario's")
    la.add_argument("--foxglove", action="store_true",
                    help="serve every topic live on a Foxglove WebSocket (ws://localhost:PORT)")
    la.add_argument("--foxglove-port", type=int, default=8765, help="port of --foxglove (default 8765)")
    la.add_argument("--foxglove-max-rate", type=float, default=None, metavar="HZ",
                    help="with --foxglove: at most HZ messages a second of log time per topic to the clients, "
                         "for a slow client or link (udv_foxglove's max_rate_hz; 0: every message, the default)")
    from udv_supervisor.launcher import add_sim_bridge_parser, add_split_args

    add_split_args(la)
    la.set_defaults(func=cmd_launch)
    add_sim_bridge_parser(sub)
    ga = sub.add_parser("gait", help="the walking gait plan (Fig. 5)")
    ga.add_argument("--plot", type=_out_file, help="PNG of the joint trajectories (Fig. 5)")
    ga.add_argument("--cycles", type=_positive, default=2.0)
    ga.set_defaults(func=cmd_gait)
    si = sub.add_parser("sim", help="the library loop, without ROS")
    si.add_argument("what", choices=["steering", "walking"])
    si.add_argument("--controller", default=None,
                    help="steering: pid | fuzzy-pid (default); walking: pid | vufc-adrc | vufc-adrc-kmeans (default)")
    si.add_argument("--json", action="store_true")
    si.add_argument("--plot", type=_out_file)
    si.add_argument("--seed", type=_seed, default=0)
    si.add_argument("--params", help="ROS 2 parameter YAML: the controller's section (steering: "
                    "udv_steering_ctrl; walking: udv_walking_ctrl) and the sim bridge's plant.* / walk.*")
    si.add_argument("--duration", type=_positive, default=None,
                    help=f"steering {STEERING_DURATION_S:g} s, walking {WALKING_DURATION_S:g} s by default "
                         f"(--compare, --tune: {paper.WALK_EVAL_WINDOW_S:g} s)")
    si.add_argument("--plot-zmp", type=_out_file, help="walking: Fig. 13 (load-cell ZMP against the simulated ZMP, levels)")
    si.add_argument("--compare", action="store_true",
                    help="walking: all three controllers on --seeds, a table beside the paper's claims")
    si.add_argument("--seeds", default="0,1,2", help="walking --compare / --tune: comma-separated seeds")
    si.add_argument("--tune", metavar="CONTROLLER",
                    help="walking: run CONTROLLER's grid of free gains on --seeds, best first (udv_supervisor.walk_tune)")
    si.add_argument("--top", type=int, help="walking --tune: print only the best N points")
    si.set_defaults(func=cmd_sim)
    ci = sub.add_parser("circular-test", help="section 6.2 fixed-steering-angle test, library loop")
    ci.add_argument("--json", action="store_true")
    ci.add_argument("--plot", type=_out_file)
    ci.add_argument("--seed", type=_seed, default=0)
    ci.add_argument("--params")
    ci.set_defaults(func=cmd_circular)
    lv = sub.add_parser("levels", help="K-means stability levels (section 4.2-1)")
    lv.add_argument("what", choices=["train"])
    lv.add_argument("--samples", type=int, default=paper.KMEANS_STEPS * paper.KMEANS_SAMPLES_PER_STEP)
    lv.add_argument("--seed", type=_seed, default=0)
    lv.add_argument("--out", type=_out_file, required=True)
    lv.set_defaults(func=cmd_levels)
    bg = sub.add_parser("bag", help="inspect a recorded run")
    bg.add_argument("what", choices=["info", "repair"])
    bg.add_argument("dir")
    bg.add_argument("--json", action="store_true")
    bg.add_argument("--out", help="repair: write the repaired bag to this new directory "
                                  "(default: <stem>.repaired.mcap + metadata.yaml inside DIR)")
    bg.set_defaults(func=cmd_bag)
    rp = sub.add_parser("report", help="metrics, figures and an HTML page of a recorded run")
    rp.add_argument("dir")
    rp.add_argument("--out", required=True, help="report directory (created; files in it are replaced)")
    rp.set_defaults(func=_cmd_report)
    from udv_supervisor import dds_shm, kill_loop, param_cli, replay, resim, soak

    param_cli.add_parser(sub)
    replay.add_parser(sub)
    resim.add_parser(sub)
    soak.add_parser(sub)
    kill_loop.add_parser(sub)
    dds_shm.add_parser(sub)
    sub.add_parser("topics", help="print the topic contract").set_defaults(func=cmd_topics)
    sub.add_parser("params", help="print every node's parameters").set_defaults(func=cmd_params)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the ``udv`` command ``argv`` (default ``sys.argv[1:]``); its exit status."""
    args = build_parser().parse_args(argv)
    if getattr(args, "what", None) in ("steering", "walking") and args.controller is None:
        args.controller = "fuzzy-pid" if args.what == "steering" else "vufc-adrc-kmeans"
    try:
        return args.func(args)
    except (ParameterError, FileNotFoundError, FileExistsError) as exc:
        print(f"udv {args.cmd}: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # Ctrl-C on a long offline run (circular-test, levels train, --tune, a report): the run
        # is given up; a traceback would say nothing the user does not know. (The commands that
        # run nodes, launch and replay among them, stop on SIGINT by their own handlers.)
        print(f"\nudv {args.cmd}: interrupted", file=sys.stderr)
        return 130  # 128 + SIGINT
    except BrokenPipeError:
        # The reader went away (``udv topics | head``): not an error of ours. Point stdout at
        # /dev/null so that the interpreter's final flush does not raise again.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a writer cut off this way


if __name__ == "__main__":
    sys.exit(main())
