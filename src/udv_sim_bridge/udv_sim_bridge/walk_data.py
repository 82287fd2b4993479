"""Stability-grading training data, the way section 4.2-1 builds it.

The paper walks its model 10,000 steps in ADAMS, samples each step 10 times
and takes the deviation of the actual ZMP from the gait's ideal ZMP and its
rate (Eq. 17). Here the walkers are the humanoid plant's model
(``humanoid_plant``: gait plan, servo latency, smooth joint tracking error,
pushes, touch-down impacts, torso COM offset, drift force), without slider control, each with its own
randomised disturbance level, simulated side by side as numpy arrays so that
100,000 samples take seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from udv_model import gait, humanoid, paper
from udv_sim_bridge.humanoid_plant import TORSO, WalkDisturbances, slow_disturbances


def training_data(n_steps: int = paper.KMEANS_STEPS, samples_per_step: int = paper.KMEANS_SAMPLES_PER_STEP,
                  seed: int = 0, dt: float = 0.005, steps_per_walker: int = 20,
                  disturbances: WalkDisturbances = WalkDisturbances(),
                  scale_range: tuple[float, float] = (0.3, 2.0), chunk: int = 50,
                  progress: Callable[[int, int], None] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(e, ec)``, each ``(n_steps * samples_per_step, 2)`` (columns X, Y) [m,
    m per sampling interval ``step / samples_per_step``]."""
    if n_steps < 1 or samples_per_step < 1:
        raise ValueError("n_steps and samples_per_step must be >= 1")
    rng = np.random.default_rng(seed)
    step_s = paper.WALK_SINGLE_SUPPORT_S + paper.WALK_DOUBLE_SUPPORT_S
    walkers = math.ceil(n_steps / steps_per_walker)
    dur = steps_per_walker * step_s
    delay = int(round(disturbances.servo_delay_s / dt))
    plan = gait.plan(dur + (delay + 4) * dt, dt)
    hp = plan.params
    m = humanoid.link_masses(hp)
    t = plan.t
    n = len(t)
    idx_j = np.maximum(np.arange(n) - delay, 0)
    base = np.concatenate([plan.joints_right, plan.joints_left], axis=1)[idx_j]  # (n, 12)
    td = np.nonzero((plan.support[1:] == "double") & (plan.support[:-1] != "double"))[0] + 1
    per_step = np.linspace(0.0, step_s, samples_per_step, endpoint=False)
    # Ten samples per step, at evenly spaced times within each step; ZMP_ec
    # is the change of ZMP_e since the previous sample (m per interval).
    ts = (np.arange(steps_per_walker)[:, None] * step_s + per_step[None]).ravel() + (delay + 2) * dt
    si = np.minimum(np.round(ts / dt).astype(int), n - 1)
    lag = round(step_s / samples_per_step / dt)
    si_prev = np.maximum(si - lag, 0)
    # The ZMP is needed only at the sampled instants; the kinematics (the
    # costly part) is evaluated there and at the neighbours of the central
    # second difference, not on the whole time grid (4x fewer points; the
    # values are the same as on the whole grid, to the bit).
    need = np.unique(np.concatenate([si, si_prev]))
    mid = np.clip(need, 1, n - 2)
    pts = np.unique(np.concatenate([need, mid - 1, mid, mid + 1]))
    at = {int(j): k for k, j in enumerate(pts)}
    i_need = np.array([at[int(j)] for j in need])
    i_lo, i_mid, i_hi = (np.array([at[int(j)] for j in mid + o]) for o in (-1, 0, 1))
    col = {int(j): k for k, j in enumerate(need)}
    c_now = np.array([col[int(j)] for j in si])
    c_prev = np.array([col[int(j)] for j in si_prev])
    tp = t[pts]
    es, ecs = [], []
    done = 0
    for c0 in range(0, walkers, chunk):
        b = min(chunk, walkers - c0)
        k = rng.uniform(*scale_range, b)
        d = disturbances
        # Joint tracking error: three sinusoids per joint and walker.
        f = rng.uniform(0.2, d.joint_error_max_hz, (b, 1, 12, 3))
        ph = rng.uniform(0, 2 * math.pi, (b, 1, 12, 3))
        amp = (d.joint_error_rad * k / math.sqrt(1.5))[:, None, None]
        q = base[pts][None] + amp * np.sin(2 * math.pi * f * tp[None, :, None, None] + ph).sum(-1)
        pos_p = humanoid.link_com_positions(plan.hip[pts][None], q[..., :6], q[..., 6:], hp)  # (b, P, 9, 3)
        pos = pos_p[:, i_need]  # (b, N, 9, 3) at the needed instants
        acc = (pos_p[:, i_hi] - 2 * pos_p[:, i_mid] + pos_p[:, i_lo]) / (dt * dt)
        # Touch-down impacts and pushes, as in the plant.
        impact = np.zeros((b, n))
        T = d.impact_duration_s
        for i in td:
            h = rng.uniform(-1, 1, b) * d.ground_step_m * k
            sel = (t >= t[i]) & (t < t[i] + T)
            impact[:, sel] += (2 * math.pi**2 * h / T**2)[:, None] * np.cos(2 * math.pi * (t[sel] - t[i]) / T)[None]
        np.maximum(impact, -0.5 * hp.g, out=impact)  # as the plant: feet stay on the ground
        push = np.zeros((b, n, 2))
        for w in range(b):
            for _ in range(rng.poisson(d.push_rate_hz * dur)):
                t0 = rng.uniform(0.0, dur)
                ang = rng.uniform(0, 2 * math.pi)
                fmag = d.push_force_n * k[w] * rng.uniform(0.3, 1.0)
                sel = (t >= t0) & (t < t0 + d.push_duration_s)
                shape = np.sin(math.pi * (t[sel] - t0) / d.push_duration_s)
                push[w, sel] += np.outer(shape, [fmag * math.cos(ang), fmag * math.sin(ang)])
        # The quasi-static ones (torso COM offset, drift force), as in the plant.
        off = np.zeros((b, 2))
        for w in range(b):
            off[w], drift = slow_disturbances(d.scaled(k[w]), rng, t)
            push[w] += drift
        impact, push = impact[:, need], push[:, need]
        acc[..., 2] += impact[..., None]
        wgt = m * (acc[..., 2] + hp.g)
        den = wgt.sum(-1)
        mz = m * pos[..., 2]
        zx = ((wgt * pos[..., 0]).sum(-1) - (mz * acc[..., 0]).sum(-1) + push[..., 0] * d.push_height_m
              + wgt[..., TORSO] * off[:, None, 0]) / den
        zy = ((wgt * pos[..., 1]).sum(-1) - (mz * acc[..., 1]).sum(-1) + push[..., 1] * d.push_height_m
              + wgt[..., TORSO] * off[:, None, 1]) / den
        e = np.stack([zx, zy], -1) - plan.zmp_desired[need][None]
        es.append(e[:, c_now].reshape(-1, 2))
        ecs.append((e[:, c_now] - e[:, c_prev]).reshape(-1, 2))
        done += b
        if progress is not None:
            progress(done, walkers)
    e_all = np.concatenate(es)[: n_steps * samples_per_step]
    ec_all = np.concatenate(ecs)[: n_steps * samples_per_step]
    return e_all, ec_all
