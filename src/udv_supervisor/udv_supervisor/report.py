"""``udv report DIR --out OUT``: metrics, paper-style figures and an HTML page of a recorded run.

Reads a rosbag2 MCAP bag with rosbags (decoding with the definitions the bag
embeds, like :mod:`udv_supervisor.bagtools`) and writes into OUT:

* ``metrics.json``: the mode timeline; per steering segment (Q1) the Table 5
  figures of :func:`udv_supervisor.metrics.step_metrics` on the stability
  factor K, K before and after, the characteristic speed ``u_ch = 1/sqrt(K)``;
  the steady points of fixed-angle driving (section 6.2, Eq. 38-41) when the
  bag has them; per walking segment (Q2) the measures of
  :func:`udv_supervisor.walk_loop.walking_metrics` (ZMP tracking errors,
  overshoot, steady-state error) and the level histogram; message drops
  and rejected inputs as the nodes' ``/diagnostics`` report them;
* PNG figures modelled on the paper's, each only when its data is in the bag:
  ``fig9_steering.png`` (K and X slider against time), ``fig10_walking.png``
  (desired and actual X/Y ZMP, levels, slider displacements),
  ``fig12_steady_state.png`` (alpha1 - alpha2 against a_y; yaw-rate gain
  against speed with the neutral-steer line and u_ch), ``fig13_zmp.png``
  (ZMP from the load cells against the simulated ZMP, levels);
* ``index.html``: the figures with the metrics.

The figure functions take plain traces, so the library loop uses the same
ones (``udv sim walking --plot`` draws Fig. 10 with :func:`fig10_walking`,
``udv circular-test --plot`` Fig. 12 with :func:`fig12_steady_state`).

Walking data, in either of two forms. (1) The walking node's topics of the
contract: measured and desired ZMP (``/udv/walking_ctrl/zmp_measured``,
``zmp_desired``, PointStamped), joined on the measured ZMP's stamps with the
labelled ``/udv/walking_ctrl/state`` (``level_x``, ``level_y``, ``target_*``,
...), the gait clock's plan time (support phases from the gait plan) and a
simulated ZMP (a PointStamped under ``/udv/sim/`` named ``*zmp*``, for
Fig. 13) where present. (2) One ``std_msgs/Float64MultiArray`` topic whose
layout labels include ``zmp_d_x, zmp_d_y`` (or ``zmp_desired_*``), ``zmp_x,
zmp_y`` (or ``zmp_measured_*``, or ``e_x, e_y`` = measured - desired) and
``level_x, level_y``; optional ``zmp_true_*``, ``rd1_*``/``target_*``,
``support`` (a code per phase) or ``plan_time``. Without a phase or plan time
the phases follow the default gait timing from the start of the Q2 segment.
Slider positions come from ``/udv/slider/joint_states``.

Assumptions, stated in ``metrics.json``: speed from the wheel encoders uses
the default wheel radius, K outside Q1 (the grey line of Fig. 9) is Eq. 8 at
the measured slider position with the default vehicle.
"""

from __future__ import annotations

import html
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np

from udv_model import paper
from udv_model.params import DEFAULT_VEHICLE
from udv_msgs_py import convert
from udv_msgs_py.topics import BY_KEY, topic
from udv_supervisor import json_out
from udv_supervisor.bagtools import BagError, _reader, bag_metadata

if TYPE_CHECKING:
    import argparse

    from udv_supervisor.circular import CircularPoint
    from udv_supervisor.walk_loop import WalkTrace


def _name(key: str, default: str) -> str:
    """A topic's name from the contract, or ``default`` while the contract lacks it."""
    return BY_KEY[key].name if key in BY_KEY else default


# -- topics --------------------------------------------------------------------

T_MODE = topic("mode").name
T_TRANSITIONS = topic("transitions").name
T_STEER_STATE = topic("steering_state").name
T_SLIDER = topic("slider").name
T_IMU = topic("imu").name
T_WHEELS = topic("wheels").name
T_STEERING = topic("steering").name
T_CMD = topic("cmd_drive").name
T_DIAG = topic("diagnostics").name
T_WALK_STATE = _name("walking_state", "/udv/walking_ctrl/state")
T_ZMP_D = _name("zmp_desired", "/udv/walking_ctrl/zmp_desired")
T_ZMP_M = _name("zmp_measured", "/udv/walking_ctrl/zmp_measured")
T_GAIT = _name("gait_clock", "/udv/gait/clock")
_FIXED = {T_MODE, T_TRANSITIONS, T_STEER_STATE, T_SLIDER, T_IMU, T_WHEELS, T_STEERING, T_CMD, T_DIAG, T_GAIT}
#: Read as series besides the fixed topics (PointStamped: ZMPs; a simulated one lives under /udv/sim/).
_SERIES_TYPES = {"std_msgs/msg/Float64MultiArray", "geometry_msgs/msg/PointStamped"}
#: Float64MultiArray topics that are commands, never walking telemetry.
_NOT_TELEMETRY = {T_CMD, T_STEER_STATE, topic("voltage_cmd").name, topic("steering_cmd").name}

MODE_NAMES = {1: "Q1 steady-state steering", 2: "Q2 walking", 3: "Q3 straight driving", 4: "Q4 parked"}

FIGURES = {
    "fig9": ("fig9_steering.png", "Fig. 9: stability factor K and X slider against time (steady-state steering)"),
    "fig10": ("fig10_walking.png", "Fig. 10: desired and actual ZMP, stability levels and slider displacements"),
    "fig12": ("fig12_steady_state.png", "Fig. 12: steady-state response, slip-angle difference and yaw-rate gain"),
    "fig13": ("fig13_zmp.png", "Fig. 13: ZMP from the load cells against the simulated ZMP, stability levels"),
}


class ReportError(ValueError):
    """A bag that holds nothing this report can use, or an unusable OUT."""


# -- reading ---------------------------------------------------------------------

@dataclass
class Series:
    """Samples of one topic: times [s from bag start] and rows of values."""

    t: np.ndarray
    v: np.ndarray  # (N, k)
    labels: tuple[str, ...] = ()

    def col(self, name: str) -> np.ndarray:
        """The values of the column labelled ``name``, one per sample."""
        return self.v[:, self.labels.index(name)]

    def between(self, t0: float, t1: float) -> "Series":
        """Samples with t0 <= t <= t1 (times are sorted: the bag yields log-time order)."""
        a, b = np.searchsorted(self.t, t0, "left"), np.searchsorted(self.t, t1, "right")
        return Series(self.t[a:b], self.v[a:b], self.labels)


@dataclass
class BagData:
    """What the report needs from a bag, decoded into arrays."""

    path: Path
    start_ns: int
    duration_s: float
    counts: dict[str, int]
    types: dict[str, str]
    modes: list[tuple[float, int]] = field(default_factory=list)
    transitions: list[tuple[float, str]] = field(default_factory=list)
    series: dict[str, Series] = field(default_factory=dict)  # topic -> samples
    diagnostics: list[tuple[float, str, int, str, dict[str, str]]] = field(default_factory=list)
    malformed: dict[str, int] = field(default_factory=dict)  # topic -> messages skipped (wrong shape)


def _row(tp: str, m) -> tuple[list[float], tuple[str, ...]]:
    """Values (and labels) of one decoded message of the topics read as series."""
    if tp == T_SLIDER:
        return [m.position[0], m.position[1]], ("x", "y")
    if tp == T_IMU:
        return [m.angular_velocity.z, m.linear_acceleration.y], ("yaw_rate", "a_y")
    if tp == T_WHEELS:
        return [float(np.mean(m.velocity)) * DEFAULT_VEHICLE.wheel_radius], ("speed",)
    if tp == T_STEERING:
        return [m.position[0]], ("delta",)
    if tp == T_CMD:
        return list(m.data[:3]), ("speed", "angle", "enable")
    if tp == T_GAIT:
        walking = m.source == "walking"
        return [m.time_ref.sec + m.time_ref.nanosec * 1e-9 if walking else math.nan, float(walking)], \
            ("plan_time", "walking")
    if hasattr(m, "point"):
        return [m.point.x, m.point.y], ("x", "y")
    labels = tuple(m.layout.dim[0].label.split(",")) if m.layout.dim else ()
    return list(m.data), labels


def read_bag(path: Path, progress: Callable[[int, int], None] | None = None) -> BagData:
    """Decode the report's topics of the bag at ``path``; :class:`BagError` if unreadable."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    path = Path(path)
    with _reader(path) as reader:
        start, end = reader.start_time, reader.end_time
        conns = [c for c in reader.connections
                 if c.topic in _FIXED or c.msgtype in _SERIES_TYPES]
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        if sum(counts.values()) == 0:
            raise ReportError(f"{path}: the bag holds no messages")
        if not conns:
            raise ReportError(f"{path}: none of the UDV topics (udv topics) is in this bag; "
                              f"it has {', '.join(sorted(counts)) or 'no topics'}")
        total = sum(c.msgcount for c in conns)
        d = BagData(path, start, max(end - start, 0) * 1e-9, counts, types)
        rows: dict[str, list] = {}
        labels: dict[str, tuple[str, ...]] = {}
        times: dict[str, list] = {}
        for i, (conn, ns, raw) in enumerate(reader.messages(connections=conns)):
            if progress is not None and i % 2000 == 0:
                progress(i, total)
            m = store.deserialize_cdr(raw, conn.msgtype)
            t = (ns - start) * 1e-9
            tp = conn.topic
            if tp == T_MODE:
                d.modes.append((t, int(m.data)))
            elif tp == T_TRANSITIONS:
                d.transitions.append((t, str(m.data)))
            elif tp == T_DIAG:
                for st in m.status:
                    d.diagnostics.append((t, st.name, int(st.level), st.message,
                                          {kv.key: kv.value for kv in st.values}))
            else:
                try:
                    vals, lab = _row(tp, m)
                except (IndexError, ValueError, AttributeError, TypeError):
                    vals, lab = None, ()
                if vals is None or (tp in labels and (lab != labels[tp] or len(vals) != len(rows[tp][0]))):
                    d.malformed[tp] = d.malformed.get(tp, 0) + 1  # skipped: keeps the series rectangular
                    continue
                labels.setdefault(tp, lab)
                rows.setdefault(tp, []).append(vals)
                times.setdefault(tp, []).append(t)
        if progress is not None:
            progress(total, total)
    for tp in rows:
        t, v = np.asarray(times[tp], float), np.asarray(rows[tp], float)
        if np.any(np.diff(t) < 0):  # keep every series in time order (between() relies on it)
            order = np.argsort(t, kind="stable")
            t, v = t[order], v[order]
        d.series[tp] = Series(t, v, labels[tp])
    return d


# -- modes -----------------------------------------------------------------------

def mode_timeline(d: BagData) -> list[dict]:
    """Segments ``{mode, name, t0_s, t1_s, entered_by}`` from ``/udv/mode`` (or the transitions)."""
    changes: list[tuple[float, int, str | None]] = []
    if d.modes:
        for t, m in d.modes:
            if not changes or changes[-1][1] != m:
                changes.append((t, m, None))
    else:
        changes.append((0.0, 4, None))  # Init is Q4 (section 4.1)
    for t_log, s in d.transitions:
        try:
            rec = convert.transition_from_text(s)
        except convert.BadMessage:
            continue
        # The supervisor's own time of the decision ('... t=12.345'): unstamped messages are
        # logged when the recorder takes them, which can be later.
        dst, t = rec.target, rec.t - d.start_ns * 1e-9
        if not d.modes:
            changes.append((t, dst, s))
        else:  # name the mode change this transition caused (the nearest in time) and time it
            best = min(range(len(changes)), key=lambda i: abs(changes[i][0] - t_log) + (changes[i][1] != dst) * 1e9)
            if changes[best][1] == dst and changes[best][2] is None:
                changes[best] = (t if best > 0 else changes[best][0], dst, s)
    changes.sort(key=lambda c: c[0])
    out = []
    for i, (t, m, s) in enumerate(changes):
        t1 = changes[i + 1][0] if i + 1 < len(changes) else d.duration_s
        out.append({"mode": m, "name": MODE_NAMES.get(m, f"Q{m}"), "t0_s": t, "t1_s": t1, "entered_by": s})
    if out:
        out[0]["t0_s"] = 0.0
    return out


def _segments(timeline: list[dict], mode: int) -> list[tuple[float, float]]:
    return [(s["t0_s"], s["t1_s"]) for s in timeline if s["mode"] == mode]


# -- steering (Q1) -------------------------------------------------------------------

def characteristic_speed(K: float | None) -> float | None:
    """``u_ch = 1/sqrt(K)`` [m/s] for an understeering vehicle (K > 0), else None."""
    return 1.0 / math.sqrt(K) if K is not None and math.isfinite(K) and K > 0 else None


def steering_segment(d: BagData, t0: float, t1: float) -> dict:
    """Table 5 figures, K before/after and u_ch of one Q1 segment."""
    from udv_supervisor.metrics import step_metrics

    out: dict = {"t0_s": t0, "t1_s": t1}
    st = d.series.get(T_STEER_STATE)
    if st is None or "K" not in st.labels:
        out["error"] = f"no {T_STEER_STATE} telemetry"
        return out
    seg = st.between(t0, t1)
    out["samples"] = len(seg.t)
    if len(seg.t) < 3:
        out["error"] = f"only {len(seg.t)} controller samples in the segment"
        return out
    K = seg.col("K")
    Kd = float(seg.col("K_d")[-1]) if "K_d" in seg.labels else paper.K_DESIRED
    out["K_desired"] = Kd
    try:
        m = step_metrics(seg.t, K, Kd, t0)
        out.update(K_before=m.initial, K_after=m.final, steady_state_error_pct=m.steady_state_error_pct,
                   overshoot_pct=m.overshoot_pct, rise_time_s=m.rise_time_s, settling_time_s=m.settling_time_s)
    except ValueError as exc:
        out.update(K_before=float(K[0]), K_after=float(K[-1]), error=f"no Table 5 figures: {exc}")
    for key in ("before", "after"):
        u = characteristic_speed(out[f"K_{key}"])
        out[f"characteristic_speed_{key}_mps"] = u
        out[f"characteristic_speed_{key}_kmh"] = None if u is None else u * 3.6
    sl = d.series.get(T_SLIDER)
    if sl is not None:
        s = sl.between(t0, t1)
        if len(s.t):
            x = s.col("x")
            out.update(slider_x_start_m=float(x[0]), slider_x_end_m=float(x[-1]), slider_x_min_m=float(x.min()),
                       slider_x_max_m=float(x.max()))
    out["paper_table5"] = paper.TABLE5
    return out


# -- steady points (section 6.2, Fig. 12) -------------------------------------------------

def _constant_windows(cmd: Series, tol: float = 1e-9) -> list[tuple[float, float, np.ndarray]]:
    """Spans over which the driver's command (speed, angle, switch) stays the same."""
    if len(cmd.t) == 0:
        return []
    v = cmd.v
    jump = np.any(np.abs(np.diff(v, axis=0)) > tol * np.maximum(1.0, np.abs(v[1:])), axis=1)
    starts = np.concatenate([[0], np.nonzero(jump)[0] + 1])
    ends = np.concatenate([starts[1:] - 1, [len(cmd.t) - 1]])
    return [(float(cmd.t[a]), float(cmd.t[b]), v[a]) for a, b in zip(starts, ends)]


def steady_points(d: BagData, timeline: list[dict], t_measure: float = 1.0, min_window: float = 2.0,
                  steady_rel: float = 0.03) -> tuple[list[CircularPoint], list[CircularPoint], float, float]:
    """Steady cornering points and, per run of a fixed angle, Eq. 38-41.

    A point is the mean of speed, yaw rate and wheel angle over the last
    ``t_measure`` s of a span of constant driver command at least
    ``min_window`` s long, turning, and steady (yaw-rate spread below
    ``steady_rel`` of its mean). Consecutive points with the same angle and
    control state and rising speed form a run; its lowest speed gives R0
    (Eq. 40), as in :mod:`udv_supervisor.circular`. Returns
    ``(run_points, single_points, K_fit_before, K_fit_after)``: the points of
    runs of two or more (for Fig. 12a and the K fit), those standing alone
    (Fig. 12b only), and the fitted K without and with control (NaN when the
    runs give too few points below 0.3 g).
    """
    from udv_model import handling
    from udv_supervisor.circular import CircularPoint

    need = (T_CMD, T_WHEELS, T_IMU, T_STEERING)
    if any(k not in d.series for k in need):
        return [], [], math.nan, math.nan
    cmd, wh, imu, st = (d.series[k] for k in need)
    q1 = _segments(timeline, 1)
    raw = []
    for ta, tb, c in _constant_windows(cmd):
        if tb - ta < min_window or abs(c[1]) < 1e-3 or c[0] < 0.5:
            continue
        ws = imu.between(tb - t_measure, tb)
        us, ds = wh.between(tb - t_measure, tb), st.between(tb - t_measure, tb)
        if len(ws.t) < 3 or len(us.t) < 3 or len(ds.t) < 3:
            continue
        w = ws.col("yaw_rate")
        if abs(np.mean(w)) < 1e-6 or np.std(w) > steady_rel * abs(np.mean(w)):
            continue
        controlled = any(a <= tb - t_measure and tb <= b + 1e-9 for a, b in q1)
        raw.append((controlled, float(c[1]), float(np.mean(us.col("speed"))), float(np.mean(w)),
                    float(np.mean(ds.col("delta")))))
    runs: list[list] = []
    for p in raw:
        if runs and runs[-1][-1][0] == p[0] and abs(runs[-1][-1][1] - p[1]) < 1e-9 and p[2] > runs[-1][-1][2]:
            runs[-1].append(p)
        else:
            runs.append([p])
    L = DEFAULT_VEHICLE.L
    multi, single, count = [], [], {}
    for r in runs:
        key = (r[0][0], int(np.sign(r[0][1])))
        count[key] = count.get(key, 0) + 1
        R0 = abs(float(handling.turn_radius(r[0][2], r[0][3])))
        for controlled, _c, u, w, delta in r:
            R = abs(float(handling.turn_radius(u, w)))
            pt = CircularPoint(controlled, key[1], count[key], u, w, delta, R,
                               abs(float(handling.lateral_acceleration(u, w))),
                               float(handling.slip_angle_difference_deg(R, R0, L)))
            (multi if len(r) > 1 else single).append(pt)
    fits = []
    for controlled in (False, True):
        pts = [p for p in multi if p.controlled == controlled]
        try:
            fits.append(handling.fit_stability_factor([p.alpha_diff_deg for p in pts],
                                                      [p.lateral_accel for p in pts], L).K)
        except ValueError:
            fits.append(math.nan)
    return multi, single, fits[0], fits[1]


def _point_json(p) -> dict:
    return {"controlled": p.controlled, "direction": p.direction, "run": p.run, "speed_mps": p.speed,
            "yaw_rate_radps": p.yaw_rate, "front_wheel_angle_rad": p.delta, "radius_m": p.radius,
            "lateral_accel_mps2": p.lateral_accel, "alpha_diff_deg": p.alpha_diff_deg,
            "yaw_rate_gain_per_s": p.yaw_rate / p.delta}


# -- walking (Q2) ------------------------------------------------------------------------

_ALIASES = {"zmp_d": ("zmp_d", "zmp_desired"), "zmp": ("zmp", "zmp_measured"), "zmp_true": ("zmp_true",),
            "level": ("level",), "target": ("rd1", "target"), "u": ("u",)}


def _pair(s: Series, base: str) -> np.ndarray | None:
    for name in _ALIASES[base]:
        if f"{name}_x" in s.labels and f"{name}_y" in s.labels:
            return np.stack([s.col(f"{name}_x"), s.col(f"{name}_y")], axis=1)
    return None


def walking_telemetry(d: BagData) -> tuple[str, Series] | None:
    """The first Float64MultiArray topic that carries walking telemetry (see the module doc)."""
    for tp in sorted(d.series):
        s = d.series[tp]
        if tp in _NOT_TELEMETRY or tp in _FIXED or s.labels == ("x", "y"):
            continue
        has_zmp = _pair(s, "zmp") is not None or ("e_x" in s.labels and "e_y" in s.labels)
        if _pair(s, "zmp_d") is not None and has_zmp and _pair(s, "level") is not None:
            return tp, s
    return None


def _nearest(src: Series, t: np.ndarray, tol: float) -> np.ndarray:
    """``src``'s rows at the times ``t`` (nearest sample within ``tol``; NaN elsewhere)."""
    out = np.full((len(t), src.v.shape[1]), np.nan)
    n = len(src.t)
    if n == 0:
        return out
    i = np.searchsorted(src.t, t)
    hi, lo = np.clip(i, 0, n - 1), np.clip(i - 1, 0, n - 1)
    j = np.where(np.abs(src.t[hi] - t) <= np.abs(src.t[lo] - t), hi, lo)
    ok = np.abs(src.t[j] - t) <= tol
    out[ok] = src.v[j[ok]]
    return out


def contract_walking_telemetry(d: BagData) -> tuple[str, Series] | None:
    """The walking node's topics joined on the measured ZMP's stamps (one row per walking step).

    ``zmp_measured`` and ``zmp_desired`` (PointStamped, stamped like the step's sensors), the
    walking state's labels (level, target, u, ...: nearest within 1.5 steps, as its log time is
    the recorder's clock), the gait clock's plan time, and a simulated ZMP (a PointStamped
    under ``/udv/sim/`` with 'zmp' in its name) where the bag has one.
    """
    zm, zd = d.series.get(T_ZMP_M), d.series.get(T_ZMP_D)
    st = d.series.get(T_WALK_STATE)
    if zm is None or zd is None or len(zm.t) < 2:
        return None
    t = zm.t
    step = float(np.median(np.diff(t)))
    cols = [zm.v, _nearest(zd, t, 0.5 * step)]
    labels = ["zmp_x", "zmp_y", "zmp_d_x", "zmp_d_y"]
    sim = [tp for tp in d.series if tp.startswith("/udv/sim/") and "zmp" in tp and d.series[tp].labels == ("x", "y")]
    if sim:
        cols.append(_nearest(d.series[sim[0]], t, 0.5 * step))
        labels += ["zmp_true_x", "zmp_true_y"]
    gc = d.series.get(T_GAIT)
    plan_t = _nearest(gc, t, 0.5 * step)[:, 0] if gc is not None else None
    if plan_t is not None:
        cols.append(plan_t[:, None])
        labels.append("plan_time")
    if st is not None:
        keep = [i for i, lab in enumerate(st.labels) if lab not in labels]
        if plan_t is not None and "plan_time" in st.labels:
            # Exact: the step's plan time (gait clock, stamped) names the state row of that step.
            pt = st.col("plan_time")
            ok = np.isfinite(pt)
            order = np.argsort(pt[ok])
            rows = _nearest(Series(pt[ok][order], st.v[ok][order][:, keep]), plan_t, 0.5 * step)
        else:  # the state's log time is the recorder's clock: nearest within 1.5 steps
            rows = _nearest(Series(st.t, st.v[:, keep]), t, 1.5 * step)
        cols.append(rows)
        labels += [st.labels[i] for i in keep]
    s = Series(t, np.concatenate(cols, axis=1), tuple(labels))
    if _pair(s, "level") is None:
        return None
    return T_ZMP_M, s


def walk_trace(d: BagData, tel: Series, t0: float, t1: float) -> tuple[WalkTrace, str]:
    """The segment's telemetry as a :class:`udv_supervisor.walk_loop.WalkTrace`."""
    from udv_model import gait
    from udv_supervisor.walk_loop import WalkTrace

    s = tel.between(t0, t1)
    n = len(s.t)
    nan2 = np.full((n, 2), np.nan)
    zd = _pair(s, "zmp_d")
    zmp = _pair(s, "zmp")
    if zmp is None:
        zmp = zd + np.stack([s.col("e_x"), s.col("e_y")], axis=1)
    zt = _pair(s, "zmp_true")
    target = _pair(s, "target")
    u = _pair(s, "u")
    sl = d.series.get(T_SLIDER)
    if sl is not None and len(sl.t):
        slider = np.stack([np.interp(s.t, sl.t, sl.col("x")), np.interp(s.t, sl.t, sl.col("y"))], axis=1)
    else:
        slider = nan2.copy()
    if "support" in s.labels:
        support = s.col("support").astype(int).astype(object)
        source = "telemetry"
    elif "plan_time" in s.labels and np.all(np.isfinite(s.col("plan_time"))):
        support = gait.phases(s.col("plan_time"))[0].astype(object)
        source = "gait plan at the recorded plan time"
    else:
        support = gait.phases(s.t - t0)[0].astype(object)
        source = "default gait timing from the start of the Q2 segment"
    tr = WalkTrace(s.t, zmp, nan2.copy() if zt is None else zt, zd, _pair(s, "level"), slider,
                   nan2.copy() if target is None else target, nan2.copy() if u is None else u, support)
    return tr, source


def walking_segment(tr: WalkTrace, controller: str = "recorded") -> dict:
    """walk_loop's measures of one walking trace, plus the level histogram."""
    from udv_supervisor.walk_loop import walking_metrics

    out = dict(walking_metrics(tr, controller))
    for i, ax in enumerate("xy"):
        lv = tr.level[:, i]
        lv = lv[lv > 0].astype(int)
        out[f"level_histogram_{ax}"] = {f"L{k}": int(np.sum(lv == k)) for k in range(1, paper.KMEANS_LEVELS + 1)}
    return out


# -- diagnostics ------------------------------------------------------------------------

def _counts(vals: dict[str, str], keep: Callable[[str], bool]) -> dict[str, int]:
    """The values of the keys ``keep`` selects that read as counts; the others left out."""
    found: dict[str, int] = {}
    for k, v in vals.items():
        if keep(k):
            try:
                found[k] = int(float(v))
            except ValueError:
                continue
    return found


def _lost_keys(vals: dict[str, str]) -> tuple[dict[str, int], int | None]:
    """The drop counts among diagnostic / custom-data values: per key, and their total.

    Keys naming a loss ('lost', 'drop'); ``*_total`` keys are the totals (the
    recorder reports ``lost.<topic>``, ``lost_total``, ``dds_lost.<topic>``,
    ``dds_lost_total``); without them the total is the sum of the rest.
    """
    found = _counts(vals, lambda k: "lost" in k.lower() or "drop" in k.lower())
    totals = [n for k, n in found.items() if k.lower().endswith("_total")]
    if not found:
        return found, None
    return found, sum(totals) if totals else sum(found.values())


def custom_data(path: Path) -> dict[str, str]:
    """``custom_data`` of the bag's metadata.yaml (the recorder's final accounting), or {}."""
    cd = bag_metadata(path).get("custom_data") or {}
    return {str(k): str(v) for k, v in cd.items()} if isinstance(cd, dict) else {}


def live_retunes(d: BagData) -> dict:
    """The nodes whose parameters were set while they ran (``ros2 param set`` / ``udv param set``
    of a controller's gains), from their ``/diagnostics``: :func:`udv_supervisor.bagtools.retunes`."""
    from udv_supervisor.bagtools import retunes

    return retunes((name, values) for _t, name, _lvl, _msg, values in d.diagnostics)


def message_drops(d: BagData) -> dict:
    """Lost messages as the recorder accounted them, and inputs the nodes rejected.

    The recorder's final accounting in metadata.yaml's ``custom_data``
    (``udv_recorder.*``) where the bag has it, else each node's last values
    on ``/diagnostics``. Only non-zero per-topic counts are listed.
    ``rejected_by_reason`` breaks each node's rejected inputs down by the
    reasons its diagnostics count (``rejected.<reason>``, e.g.
    ``drive_status.missing``, ``drive_status.late``), the non-zero ones.
    """
    last: dict[str, dict[str, str]] = {}
    for _t, name, _lvl, _msg, values in d.diagnostics:
        last.setdefault(name, {}).update(values)
    rejected = {}
    reasons: dict[str, dict[str, int]] = {}
    for name, vals in last.items():
        try:
            rejected[name] = int(float(vals["rejected_total"]))
        except (KeyError, ValueError):
            pass
        found = {k[len("rejected."):]: n for k, n in _counts(vals, lambda k: k.startswith("rejected.")).items() if n}
        if found:
            reasons[name] = dict(sorted(found.items()))
    cd = custom_data(d.path)
    by_node: dict[str, dict[str, int]] = {}
    totals: list[int] = []
    prefixes = sorted({k.split(".", 1)[0] for k in cd if "." in k})
    if any(_lost_keys({k: v for k, v in cd.items() if k.startswith(pre + ".")})[1] is not None for pre in prefixes):
        source = "metadata.yaml custom_data (the recorder's final accounting)"
        for pre in prefixes:
            found, total = _lost_keys({k[len(pre) + 1:]: v for k, v in cd.items() if k.startswith(pre + ".")})
            if total is not None:
                by_node[pre] = {k: n for k, n in found.items() if n or k.endswith("_total")}
                totals.append(total)
    else:
        source = "/diagnostics (each node's last report)"
        for name, vals in last.items():
            found, total = _lost_keys(vals)
            if total is not None:
                by_node[name] = {k: n for k, n in found.items() if n or k.endswith("_total")}
                totals.append(total)
    out = {"reported": bool(by_node), "source": source if by_node else None, "by_node": by_node,
           "total": sum(totals) if by_node else None, "rejected_inputs": rejected,
           "rejected_by_reason": reasons}
    if not by_node:
        out["note"] = ("no node reported drops on /diagnostics" if d.diagnostics
                       else "the bag has no /diagnostics")
    return out


# -- figures ---------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 10, "axes.titlesize": 11, "legend.fontsize": 8.5})
    return plt


def _shade(ax, spans, label: str, color: str) -> None:
    for i, (a, b) in enumerate(spans):
        ax.axvspan(a, b, color=color, alpha=0.12, lw=0, label=label if i == 0 else None)


def fig9_steering(path: Path, t_K: np.ndarray, K: np.ndarray, t_slider: np.ndarray, slider_x: np.ndarray,
                  q1_spans: list[tuple[float, float]] = (), K_model: np.ndarray | None = None,
                  K_desired: float = paper.K_DESIRED, title: str = "",
                  q2_spans: list[tuple[float, float]] = ()) -> None:
    """K (controller telemetry, and Eq. 8 at the slider) and X slider against time.

    K is a property of the vehicular state: the Eq. 8 line is left out while walking (Q2).
    """
    from udv_model.vehicle import stability_factor

    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    t_slider = np.asarray(t_slider, float)
    if K_model is None and len(t_slider):
        K_model = np.array(stability_factor(np.asarray(slider_x), DEFAULT_VEHICLE), float)
        for a, b in q2_spans:
            K_model[(t_slider >= a) & (t_slider <= b)] = np.nan
    for ax in (a1, a2):
        _shade(ax, q1_spans, "Q1, control on", "tab:green")
        _shade(ax, q2_spans, "Q2, walking", "tab:purple")
    if K_model is not None and len(t_slider):
        a1.plot(t_slider, K_model, color="0.55", lw=1.2, label="K from the slider position (Eq. 8)")
    if len(t_K):
        a1.plot(t_K, K, ".", ms=2, color="tab:blue", label="K, steering controller")
    a1.axhline(K_desired, color="k", ls="--", lw=0.9, label=f"K_d = {K_desired:g}")
    a1.axhline(paper.K_UNCONTROLLED, color="tab:red", ls=":", lw=0.9,
               label=f"uncontrolled, paper {paper.K_UNCONTROLLED:g}")
    a1.set_ylabel("stability factor K [s²/m²]")
    a1.set_title(title or "(a) stability factor")
    a1.legend(loc="center left")
    a1.grid(alpha=0.3)
    a2.plot(t_slider, slider_x, color="tab:blue", lw=1.2, label="X slider (encoder)")
    a2.axhline(paper.SLIDER_X_AT_K_DESIRED, color="k", ls="--", lw=0.9,
               label=f"paper: {paper.SLIDER_X_AT_K_DESIRED} m")
    a2.set_ylabel("X slider position [m]")
    a2.set_xlabel("time [s]")
    a2.set_title("(b) X slider displacement")
    a2.legend(loc="center left")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def fig10_walking(tr: WalkTrace, path: str | Path, title: str | None = None) -> None:
    """Fig. 10 from a :class:`~udv_supervisor.walk_loop.WalkTrace`: ZMP, levels, sliders (X left, Y right)."""
    plt = _plt()
    fig, ax = plt.subplots(3, 2, figsize=(12, 8.5), sharex=True)
    for i, name in enumerate("XY"):
        ax[0, i].plot(tr.t, tr.zmp_d[:, i], "k--", lw=1, label="desired ZMP (gait plan)")
        ax[0, i].plot(tr.t, tr.zmp[:, i], lw=1, color="tab:blue", label="ZMP from the load cells")
        ax[0, i].set_ylabel(f"{name} ZMP [m]")
        ax[0, i].set_title(f"({'ab'[i]}) {name} ZMP")
        ax[0, i].legend(loc="best")
        ax[1, i].step(tr.t, tr.level[:, i], where="post", color="tab:purple", lw=1)
        ax[1, i].set_ylabel(f"{name} stability level")
        ax[1, i].set_yticks([1, 2, 3, 4, 5])
        ax[1, i].set_ylim(0.5, 5.5)
        ax[1, i].set_title(f"({'cd'[i]}) {name} stability level (1 = very stable)")
        ax[2, i].plot(tr.t, tr.slider[:, i], lw=1, color="tab:blue", label="slider (encoder)")
        if not np.all(np.isnan(tr.target[:, i])):
            ax[2, i].plot(tr.t, tr.target[:, i], "k--", lw=0.8, label="desired displacement (TD output)")
        ax[2, i].set_ylabel(f"{name} slider position [m]")
        ax[2, i].set_xlabel("time [s]")
        ax[2, i].set_title(f"({'ef'[i]}) {name} slider displacement")
        ax[2, i].legend(loc="best")
        for r in range(3):
            ax[r, i].grid(alpha=0.3)
    fig.suptitle(title or f"Walking stability, {tr.metrics.get('controller', '')} (paper Fig. 10)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def fig13_zmp(tr: WalkTrace, path: str | Path, title: str | None = None) -> None:
    """Fig. 13: measured ZMP (load-cell COP) against the simulated ZMP, and the levels."""
    plt = _plt()
    fig, ax = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True)
    for i, name in enumerate("XY"):
        ax[0, i].plot(tr.t, tr.zmp_true[:, i], color="tab:orange", lw=3.0, alpha=0.6,
                      label="simulated ZMP (multibody)")
        ax[0, i].plot(tr.t, tr.zmp[:, i], color="tab:blue", lw=0.9, label="measured ZMP (load-cell COP)")
        ax[0, i].plot(tr.t, tr.zmp_d[:, i], "k--", lw=0.8, label="desired ZMP")
        ax[0, i].set_ylabel(f"{name} ZMP [m]")
        ax[0, i].set_title(f"({'ab'[i]}) {name} ZMP")
        ax[0, i].legend(loc="best")
        ax[1, i].step(tr.t, tr.level[:, i], where="post", color="tab:purple", lw=1)
        ax[1, i].set_yticks([1, 2, 3, 4, 5])
        ax[1, i].set_ylim(0.5, 5.5)
        ax[1, i].set_ylabel(f"{name} stability level")
        ax[1, i].set_xlabel("time [s]")
        ax[1, i].set_title(f"({'cd'[i]}) {name} stability level (1 = very stable)")
        for r in range(2):
            ax[r, i].grid(alpha=0.3)
    fig.suptitle(title or "Walking test: measured against simulated ZMP (paper Fig. 13)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def fig12_steady_state(path: str | Path, run_points: list, gain_points: list, K_before: float, K_after: float,
                       K_label: str = "fitted", L: float = DEFAULT_VEHICLE.L) -> None:
    """Fig. 12: (a) alpha1 - alpha2 against a_y (if any run has 2+ points), (b) yaw-rate gain against speed.

    ``run_points``/``gain_points``: :class:`udv_supervisor.circular.CircularPoint` lists; the curves
    of (b) are Eq. 7 with ``K_before``/``K_after`` (skipped where NaN), with the neutral-steer
    line u/L and the characteristic speeds.
    """
    plt = _plt()
    panels = 2 if run_points else 1
    fig, axes = plt.subplots(1, panels, figsize=(5.2 * panels + 2.0, 4.6), squeeze=False)
    axes = axes[0]
    cases = ((False, "without control", "o", "tab:blue", K_before), (True, "with control", "s", "tab:red", K_after))
    if run_points:
        a1 = axes[0]
        for controlled, label, mk, col, _K in cases:
            pts = [p for p in run_points if p.controlled == controlled]
            if pts:
                a1.plot([p.lateral_accel for p in pts], [p.alpha_diff_deg for p in pts], mk, ms=4, color=col,
                        label=label)
        a1.axvline(paper.TYRE_LINEAR_LIMIT_G * paper.GRAVITY, color="grey", ls=":", label="0.3 g")
        a1.set_xlabel("lateral acceleration a_y [m/s²]")
        a1.set_ylabel("α1 − α2 [deg] (Eq. 40)")
        a1.set_title("(a) slip-angle difference")
        a1.legend(loc="best")
        a1.grid(alpha=0.3)
    a2 = axes[-1]
    speeds = [p.speed for p in gain_points]
    u_top = max([45.0] + [s * 1.2 for s in speeds])  # m/s
    u = np.linspace(0.5, u_top, 300)
    for controlled, label, mk, col, K in cases:
        pts = [p for p in gain_points if p.controlled == controlled]
        if pts:
            a2.plot([p.speed * 3.6 for p in pts], [p.yaw_rate / p.delta for p in pts], mk, ms=5, color=col,
                    label=f"{label} (measured)")
        if math.isfinite(K):
            a2.plot(u * 3.6, u / L / (1 + K * u * u), "-", lw=1, color=col,
                    label=f"Eq. 7, {label}:\nK = {K:.5f} s²/m² ({K_label})")
            uch = characteristic_speed(K)
            if uch is not None:
                a2.axvline(uch * 3.6, color=col, ls=":", lw=1, label=f"u_ch = {uch * 3.6:.0f} km/h")
    a2.plot(u * 3.6, u / L, "k--", lw=0.8, label="neutral steer u/L")
    a2.set_xlabel("speed u_x [km/h]")
    a2.set_ylabel("yaw-rate gain ω_r/δ [1/s]")
    a2.set_title("(b) yaw-rate gain" if panels == 2 else "yaw-rate gain")
    a2.set_ylim(0, 25)
    a2.set_xlim(0, u_top * 3.6)
    a2.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


# -- the report ------------------------------------------------------------------------------

def _clean(x):
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):  # 10 significant digits: no 1.8170000000000002
        return float(f"{x:.10g}") if math.isfinite(x) else None
    return x


def build_metrics(d: BagData) -> tuple[dict, dict]:
    """``(metrics, figure_data)`` of a decoded bag (pure: no files)."""
    timeline = mode_timeline(d)
    m: dict = {"bag": str(d.path), "duration_s": d.duration_s, "messages": sum(d.counts.values()),
               "topics": dict(sorted(d.counts.items())), "mode_timeline": timeline,
               "assumptions": ["speed = mean wheel speed x the default wheel radius "
                               f"({DEFAULT_VEHICLE.wheel_radius} m)",
                               "K outside Q1 (Fig. 9, grey) = Eq. 8 at the measured X slider, default vehicle",
                               "times in s from the bag's first message"]}
    m["steering_segments"] = [steering_segment(d, a, b) for a, b in _segments(timeline, 1)]
    run_pts, single_pts, Kb, Ka = steady_points(d, timeline)
    m["steady_state_points"] = {
        "points": [_point_json(p) for p in run_pts + single_pts],
        "K_fit_before": Kb, "K_fit_after": Ka,
        "characteristic_speed_kmh_before": None if characteristic_speed(Kb) is None else characteristic_speed(Kb) * 3.6,
        "characteristic_speed_kmh_after": None if characteristic_speed(Ka) is None else characteristic_speed(Ka) * 3.6,
        "method": "last 1 s of each constant driver command held 2 s or more while turning; Eq. 38-40 per run "
                  "of one fixed angle with rising speed (R0 at its lowest speed); K by the corrected Eq. 41 "
                  "fitted below 0.3 g (needs runs of 2+ points)"}
    figs: dict = {"timeline": timeline, "steady": (run_pts, single_pts, Kb, Ka)}
    walks = []
    tel = walking_telemetry(d) or contract_walking_telemetry(d)
    q2 = _segments(timeline, 2)
    if tel is not None:
        tp, s = tel
        spans = q2 or ([(float(s.t[0]), float(s.t[-1]))] if len(s.t) else [])
        for a, b in spans:
            tr, source = walk_trace(d, s, a, b)
            if len(tr.t) < 10:
                walks.append({"t0_s": a, "t1_s": b, "error": f"only {len(tr.t)} walking samples"})
                continue
            w = walking_segment(tr)
            w.update(t0_s=a, t1_s=b, topic=tp, support_phases_from=source)
            walks.append(w)
            tr.metrics = w
            figs.setdefault("walk", []).append(tr)
    elif q2:
        walks = [{"t0_s": a, "t1_s": b, "error": "no walking telemetry topic in the bag (see udv report's doc)"}
                 for a, b in q2]
    m["walking_segments"] = walks
    m["message_drops"] = message_drops(d)
    m["retuned_while_running"] = live_retunes(d)
    for name, r in m["retuned_while_running"].items():
        m["assumptions"].append(f"{name} was retuned while it ran ({r['count']} time(s); latest "
                                + ", ".join(f"{k} = {v}" for k, v in r["latest"].items())
                                + "): its segments' figures mix the gains before and after")
    m["malformed_messages"] = dict(sorted(d.malformed.items()))  # skipped by the report (wrong shape)
    return m, figs


def write_report(bag: Path, out: Path, progress: bool | None = None) -> dict:
    """Write metrics.json, the figures and index.html of ``bag`` into ``out``; the metrics."""
    from udv_supervisor.progress import Progress

    bag, out = Path(bag), Path(out)
    try:
        inside = out.resolve().is_relative_to(bag.resolve())
    except OSError:
        inside = False
    if bag.is_dir() and inside:
        raise ReportError(f"{out}: inside the bag directory {bag}; a report never changes a bag")
    if out.exists() and not out.is_dir():
        raise ReportError(f"{out}: exists and is not a directory")
    # Made before the bag is read (a long bag takes a while): a place the report cannot be
    # written fails now, not after the reading. Removed again if the bag cannot be read.
    made_out = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"{out}: cannot be created: {exc}") from None
    bar = Progress(1, f"reading {bag.name}", unit=" messages", enabled=progress is not False)
    try:
        with bar:
            d = read_bag(bag, progress=bar)
    except BaseException:
        if made_out and not any(out.iterdir()):
            out.rmdir()
        raise
    metrics, figs = build_metrics(d)
    made: list[str] = []
    skipped: dict[str, str] = {}

    st, sl = d.series.get(T_STEER_STATE), d.series.get(T_SLIDER)
    q1 = _segments(figs["timeline"], 1)
    if sl is not None and (q1 or (st is not None and len(st.t))):
        tK = st.t if st is not None and "K" in st.labels else np.array([])
        K = st.col("K") if len(tK) else np.array([])
        segs = [s for s in metrics["steering_segments"] if "K_after" in s]
        title = "(a) stability factor" + (f": K {segs[0]['K_before']:.5f} → {segs[-1]['K_after']:.5f} s²/m²"
                                          if segs else "")
        fig9_steering(out / FIGURES["fig9"][0], tK, K, sl.t, sl.col("x"), q1, title=title,
                      q2_spans=_segments(figs["timeline"], 2))
        made.append("fig9")
    else:
        skipped["fig9"] = "no steady-state steering (Q1) with slider data in the bag"

    run_pts, single_pts, Kb, Ka = figs["steady"]
    if run_pts or single_pts:
        label = "fitted, Eq. 41"
        if not (math.isfinite(Kb) or math.isfinite(Ka)):
            segs = [s for s in metrics["steering_segments"] if "K_after" in s]
            if segs:
                Kb, Ka, label = segs[0]["K_before"], segs[-1]["K_after"], "steering controller"
        fig12_steady_state(out / FIGURES["fig12"][0], run_pts, run_pts + single_pts, Kb, Ka, label)
        made.append("fig12")
    else:
        skipped["fig12"] = "no steady cornering at a constant driver command (2 s or more) in the bag"

    walks = figs.get("walk", [])
    if walks:
        tr = walks[0]
        n = len(walks)
        fig10_walking(tr, out / FIGURES["fig10"][0],
                      "Walking stability, recorded run (paper Fig. 10)" + (f", first of {n} segments" if n > 1 else ""))
        made.append("fig10")
        if not np.all(np.isnan(tr.zmp_true)):
            fig13_zmp(tr, out / FIGURES["fig13"][0])
            made.append("fig13")
        else:
            skipped["fig13"] = "the walking telemetry has no simulated ZMP (zmp_true_x, zmp_true_y)"
    else:
        skipped["fig10"] = skipped["fig13"] = "no walking telemetry in the bag"
    for k, (name, _caption) in FIGURES.items():  # no stale figure of an earlier report in OUT
        if k not in made and (out / name).is_file():
            (out / name).unlink()
    metrics["figures"] = [FIGURES[k][0] for k in made]
    metrics["figures_skipped"] = {FIGURES[k][0]: why for k, why in skipped.items()}
    metrics = _clean(metrics)
    (out / "metrics.json").write_text(json_out.dumps(metrics, indent=2) + "\n")
    (out / "index.html").write_text(render_html(metrics, made))
    return metrics


# -- HTML ------------------------------------------------------------------------------------

def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.5g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {_fmt(x)}" for k, x in v.items())
    return str(v)


def _table(rows: list[dict], keys: list[str]) -> str:
    head = "".join(f"<th>{html.escape(k)}</th>" for k in keys)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(r.get(k)))}</td>" for k in keys) + "</tr>"
                   for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _kv(d: dict, skip: tuple[str, ...] = ()) -> str:
    return "<table>" + "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(_fmt(v))}</td></tr>"
                               for k, v in d.items() if k not in skip) + "</table>"


def render_html(m: dict, made: list[str]) -> str:
    """index.html: the figures with the metrics (self-contained but for the PNGs beside it)."""
    e = html.escape
    parts = [f"<h1>Run report: {e(Path(m['bag']).name)}</h1>",
             f"<p>Bag <code>{e(m['bag'])}</code>: {m['messages']} messages, {len(m['topics'])} topics, "
             f"{_fmt(m['duration_s'])} s. Raw numbers: <a href='metrics.json'>metrics.json</a>.</p>",
             "<h2>Mode timeline</h2>",
             _table(m["mode_timeline"], ["name", "t0_s", "t1_s", "entered_by"])]
    if "fig9" in made or m["steering_segments"]:
        parts.append("<h2>Steady-state steering (Q1)</h2>")
        if "fig9" in made:
            parts.append(_img(FIGURES["fig9"]))
        t5 = paper.TABLE5
        for i, s in enumerate(m["steering_segments"]):
            parts.append(f"<h3>Segment {i + 1}: {_fmt(s['t0_s'])} – {_fmt(s['t1_s'])} s</h3>")
            parts.append(_kv(s, skip=("paper_table5",)))
        parts.append("<p>Paper, Table 5: " + "; ".join(
            f"{e(k)}: steady-state error {v['steady_state_error_pct']} %, overshoot {v['overshoot_pct']} %, "
            f"rise {v['rise_time_s']} s, settling {v['settling_time_s']} s" for k, v in t5.items()) + "</p>")
    sp = m["steady_state_points"]
    if "fig12" in made:
        parts += ["<h2>Steady-state response (section 6.2)</h2>", _img(FIGURES["fig12"]),
                  _kv(sp, skip=("points",)),
                  _table(sp["points"], ["controlled", "direction", "run", "speed_mps", "yaw_rate_radps",
                                        "radius_m", "lateral_accel_mps2", "alpha_diff_deg", "yaw_rate_gain_per_s"])]
    if m["walking_segments"]:
        parts.append("<h2>Walking (Q2)</h2>")
        for k in ("fig10", "fig13"):
            if k in made:
                parts.append(_img(FIGURES[k]))
        for i, w in enumerate(m["walking_segments"]):
            parts.append(f"<h3>Segment {i + 1}: {_fmt(w['t0_s'])} – {_fmt(w['t1_s'])} s</h3>" + _kv(w))
    if m["retuned_while_running"]:
        parts += ["<h2>Retuned while running</h2>", _kv(m["retuned_while_running"])]
    parts += ["<h2>Messages</h2>", _kv(m["message_drops"])]
    if m["malformed_messages"]:
        parts += ["<p>Messages skipped by this report (wrong shape):</p>", _kv(m["malformed_messages"])]
    parts.append(_table([{"topic": k, "count": v} for k, v in m["topics"].items()], ["topic", "count"]))
    if m["figures_skipped"]:
        parts += ["<h2>Figures not drawn</h2><ul>"] + [f"<li>{e(k)}: {e(v)}</li>"
                                                       for k, v in m["figures_skipped"].items()] + ["</ul>"]
    parts += ["<h2>Assumptions</h2><ul>"] + [f"<li>{e(a)}</li>" for a in m["assumptions"]] + ["</ul>"]
    style = ("body{font-family:sans-serif;max-width:1250px;margin:1em auto;padding:0 1em}"
             "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #ccc;padding:2px 8px;"
             "text-align:left;font-size:90%}img{max-width:100%;border:1px solid #ddd}figcaption{color:#444}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>UDV run report</title>"
            f"<style>{style}</style></head><body>" + "\n".join(parts) + "</body></html>\n")


def _img(fig: tuple[str, str]) -> str:
    name, caption = fig
    return (f"<figure><img src='{html.escape(name)}' alt='{html.escape(caption)}'>"
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def cmd_report(a: argparse.Namespace) -> int:
    """``udv report DIR --out OUT``."""
    import sys

    try:
        m = write_report(Path(a.dir), Path(a.out))
    except (BagError, ReportError) as exc:
        print(f"udv report: {exc}", file=sys.stderr)
        return 2
    out = Path(a.out)
    print(f"udv report: {len(m['figures'])} figures ({', '.join(m['figures']) or 'none'}), metrics.json")
    for s in m["steering_segments"]:
        if "K_after" in s:
            print(f"  Q1 {s['t0_s']:.2f}-{s['t1_s']:.2f} s: K {s['K_before']:.5f} -> {s['K_after']:.5f} s^2/m^2")
    for w in m["walking_segments"]:
        if "zmp_x_max_error_m" in w:
            print(f"  Q2 {w['t0_s']:.2f}-{w['t1_s']:.2f} s: max ZMP error x {w['zmp_x_max_error_m']:.4f} m, "
                  f"y {w['zmp_y_max_error_m']:.4f} m")
    print(f"report: {out / 'index.html'}")
    return 0
