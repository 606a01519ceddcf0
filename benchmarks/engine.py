"""Benchmarks: the compiled leg simulator against the plain NumPy reference, on the same legs;
decisions per second of a policy; the projected wall time of the paper's four-step training; and
a cost model (floating-point operations per leg, counted from the kernel's code) against the
machine's double-precision rate.

``python benchmarks/engine.py [--quick] [--json OUT]`` runs it all (:func:`run_bench`,
:func:`format_bench`); ``slampilot bench`` is the short probe of the same legs and decisions
(:mod:`slampilot.bench`); ``docs/benchmarks.md`` has the figures.
"""

from __future__ import annotations

import os
import time

import numpy as np
from numba import njit

from slampilot.bench import (PAPER_T, import_sklearn, bench_decisions, bench_legs,
                             paper_config, protocol_counts, random_legs,
                             representative_policy)
from slampilot.cli.render import legs_lines
from slampilot.config import Config, load_config
from slampilot.learning.psdp import fit_step, n_chunks, step_chunk
from slampilot.models.geometry import wrap_angle
from slampilot.sim import BatchState, LegSimulator, Scenarios


# ================================================================================================
# Decisions per second of a policy
# ================================================================================================

# ================================================================================================
# The paper's four-step protocol: a representative policy and the projected wall time
# ================================================================================================

def time_protocol_chunks(cfg4: Config, classifiers, steps, chunks=(0,), threads: int | None = 1,
                         chunk_states: int | None = None) -> dict:
    """Seconds of ``psdp.step_chunk`` for chunks of the PSDP steps ``steps`` of ``cfg4``, on
    ``threads`` numba threads. ``classifiers[t - 1]`` is ``pi_t`` (the later policies step
    ``t`` follows). A chunk includes everything a worker does: drawing the start states and
    noise, all the legs, and the batched decisions between them.

    Returns ``{str(t): {"states", "legs", "decisions", "seconds", "legs_per_second",
    "seconds_per_state"}}`` summed over the chunks timed.
    """

    cfg = cfg4 if chunk_states is None else cfg4.replace(psdp={"chunk": int(chunk_states)})
    T, A, m2, size = cfg.psdp.horizon, cfg.n_actions, cfg.psdp.m2, cfg.psdp.chunk
    # Warm-up on a one-state chunk: compiling or loading the kernels is not timed.
    step_chunk(cfg.replace(psdp={"chunk": 1}), 1, cfg.psdp.m1 - 1, list(classifiers[1:]),
               threads)
    out = {}
    for t in steps:
        later = list(classifiers[t:])
        secs, legs, states = [], 0, 0
        for c in chunks:
            t0 = time.perf_counter()
            r = step_chunk(cfg, t, c, later, threads)
            secs.append(time.perf_counter() - t0)
            legs += r.legs
            states += len(r.labels)
        s = float(sum(secs))
        out[str(t)] = {"states": states, "legs": legs, "decisions": states * A * m2 * (T - t),
                       "seconds": s, "chunk_seconds": secs, "legs_per_second": legs / s,
                       "seconds_per_state": s / states, "chunk_states": size}
    return out


def _chunk_worker(cfg4, t, c, later, chunk_states, barrier):
    import numba

    numba.set_num_threads(1)
    cfg = cfg4.replace(psdp={"chunk": int(chunk_states)})

    step_chunk(cfg, t, c, later, 1)  # warm-up: compile or load the kernels
    barrier.wait()  # every worker starts its timed chunk at the same moment
    t0 = time.perf_counter()
    w0 = time.time()
    step_chunk(cfg, t, c + 1, later, 1)
    return time.perf_counter() - t0, w0, time.time()


def concurrent_chunks(cfg4: Config, classifiers, t: int, workers: int,
                      chunk_states: int) -> dict:
    """Run one chunk of step ``t`` on each of ``workers`` spawned processes (one numba thread
    each, as ``train --workers`` does) at the same time, after a warm-up chunk in each and a
    barrier; returns the per-worker seconds, to compare with the same chunk size run alone."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    later = list(classifiers[t:])
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager:
        barrier = manager.Barrier(workers)
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futs = [pool.submit(_chunk_worker, cfg4, t, 2 * i, later, chunk_states, barrier)
                    for i in range(workers)]
            res = [f.result() for f in futs]
    secs = [r[0] for r in res]
    wall = max(r[2] for r in res) - min(r[1] for r in res)
    return {"t": t, "workers": workers, "chunk_states": chunk_states, "seconds": secs,
            "wall_seconds": wall}


def project_protocol(cfg4: Config, legs_ps: float, decisions_ps: float, fit_s: float,
                     chunk_times: dict, cores: int, efficiency: float | None = None) -> dict:
    """Projected wall time of PSDP on ``cfg4`` (the paper's four-step protocol).

    ``from_rates_s``: the protocol's legs at ``legs_ps`` (first legs from fresh filters, all
    threads), its batched decisions at ``decisions_ps`` per core over ``cores`` cores, plus
    ``T`` SVM fits of ``fit_s`` each (serial, in the main process). Leaves out drawing the start
    states and noise, and the slower later legs.

    ``from_chunks_s``: per PSDP step, the single-thread seconds per start state of real chunks
    (``chunk_times``, which include scenarios, legs of every position and decisions) times
    ``m1``, divided over ``cores`` worker processes, plus the fits. ``efficiency`` (a chunk's
    seconds alone over its seconds while ``cores`` chunks run at once), if given, also gives
    ``from_chunks_measured_concurrency_s``.
    """
    c = protocol_counts(cfg4)
    T, m1 = c["T"], c["m1"]
    fits = T * fit_s
    from_rates = c["legs"] / legs_ps + c["decisions"] / (decisions_ps * cores) + fits
    per_step = {str(t): m1 * chunk_times[str(t)]["seconds_per_state"] / cores
                for t in range(1, T + 1)}
    rollouts = float(sum(per_step.values()))
    mix_legs_ps = c["legs"] / (rollouts * cores)  # single-thread legs/s over the whole mix
    out = {
        "counts": c,
        "cores": cores,
        "fit_seconds_each": fit_s,
        "from_rates_s": from_rates,
        "from_rates_parts_s": {"legs": c["legs"] / legs_ps,
                               "decisions": c["decisions"] / (decisions_ps * cores),
                               "fits": fits},
        "from_chunks_s": rollouts + fits,
        "from_chunks_step_s": per_step,
        "from_chunks_parts_s": {"rollouts": rollouts, "fits": fits},
        "protocol_mix_legs_per_second_per_core": mix_legs_ps,
    }
    if efficiency:
        out["concurrency_efficiency"] = efficiency
        out["from_chunks_measured_concurrency_s"] = rollouts / efficiency + fits
    return out


# ================================================================================================
# Cost model: floating-point operations per leg, and the machine's rate
# ================================================================================================
#
# Counted from the code of models.ekf.ekf_predict_upper and models.ekf.ekf_observe_upper (the
# leg kernel keeps the covariance's upper triangle only; mirroring is no flop): one flop per
# +, -, *, / and sqrt (negations, abs and comparisons are free); sin, cos, atan2 and the fmod in
# geometry.wrap are counted apart, as special functions (wrap itself is 2 flops: + pi, - pi).
# n is the active dimension 3 + 2 n_seen when the call is made.
#
# ekf_predict_upper(n): motion_mean_std 10, noise scale 2, mean update 2 + 2 + (1 + wrap 2),
#   the two Jacobian entries 2; rows 0-1 of G P beyond column 2: 2 FMAs x (n - 3); the upper
#   (0..2) block of G P G^T: entries (0,2), (1,2) 4, the row pass on (0,0), (0,1), (1,1) 6 and
#   the column pass 6, V M V^T on (0,0), (0,1), (1,1), (2,2): 1 + 3 + 3 + 3 + 2
#   -> 4 n + 37 (8 n + 33 before the upper-triangle kernel, which also ran the column pass over
#   all n rows); cos, sin, fmod.
# initialisation at n (the landmark takes rows n, n+1): bearing 1, mean 2 + 2, Gx entries 2,
#   cross rows P[i, :n] = Gx P[0:3, :n]: 2 FMAs x n, Gx Prr Gx^T 3 x 2, r^2 var_b 2, Gz R Gz^T
#   3 x 6                                                          -> 4 n + 33; cos, sin.
# update at n: dx, dy 2, q 3, sqrt 1, H entries 4; P H^T rows: 2 differences (shared by the two
#   columns) + 3 + 4 per row = 9 n; S 6 + 5 + 7, det 3, S^-1 3; innovation 1 + (2 + wrap 2);
#   NIS 9; K rows 3 + 3 and mean 4 per row = 10 n; P -= K (P H^T)^T on the upper triangle,
#   4 per entry = 2 n (n + 1); wrap of the heading 2               -> 2 n^2 + 21 n + 50;
#   atan2, 2 fmod.
# Sensing, per landmark and step: dx, dy, range 2 + 3 + 1 = 6; per measured landmark: bearing
#   1 + wrap 2, noisy range 2, noisy bearing 2 + wrap 2 = 9; atan2, 2 fmod.
# True motion, per step: motion_mean_std 10, noise 4, pose 4 + (1 + wrap 2), distance 1 = 22.
# Not counted: the controller (the closest-point search along the spline's 256-point polyline,
# about 5 flops per vertex searched, and the polyline itself at the start of a spline leg),
# so the engine's achieved rate below is a lower bound.

PREDICT_FLOPS = (4, 37)          # a n + b
INIT_FLOPS = (4, 33)             # a n + b
UPDATE_FLOPS = (2, 21, 50)       # a n^2 + b n + c
SENSE_CHECK_FLOPS = 6            # per landmark per step
SENSE_MEASURE_FLOPS = 9          # per measured landmark per step
TRUE_MOTION_FLOPS = 22           # per step


def flops_predict(n):
    """Flops of one ``ekf_predict`` at active dimension ``n`` (scalar or array)."""
    return PREDICT_FLOPS[0] * np.asarray(n) + PREDICT_FLOPS[1]


def flops_init(n):
    """Flops of one landmark initialisation when the active dimension is ``n`` before it."""
    return INIT_FLOPS[0] * np.asarray(n) + INIT_FLOPS[1]


def flops_update(n, invariant: bool = False):
    """Flops of one landmark update at active dimension ``n`` (``invariant``: plus the
    right-invariant update's re-anchoring, fused into the update's pass in
    ``models.ekf.ekf_observe_upper``)."""
    n = np.asarray(n)
    base = UPDATE_FLOPS[0] * n * n + UPDATE_FLOPS[1] * n + UPDATE_FLOPS[2]
    if not invariant:
        return base
    a, b, c = INVARIANT_FLOPS
    return base + (a * n * n + b * n) // 2 + c


# The invariant correction at n: phi and its series or sin/cos terms ~8; per position (n - 1) / 2
# positions: 2 differences, 2 + 2 for e, 2 x (4 mul + 3 add) for the new position, 2 + 1 for
# the anchor ~ 21 per position, so ~10.5 n; the re-anchoring triangle, n (n + 1) / 2 entries
# of 6 flops (P + c p2 + p2 c + p22 c c with c p22 shared) ~ 3 n^2 + 3 n.  Since the fused
# pass of models.ekf.ekf_observe_upper: the textbook row 2 computed ahead of the pass (4 per
# entry, ~4 n, then recomputed in the pass) and c p22 once per row (n) add 5 n.  Halved form:
# (a n^2 + b n) / 2 + c.
INVARIANT_FLOPS = (6, 37, 8)


def leg_flops(path, landmarks, seen0, max_range: float, half_fov: float,
              first_look: bool = False, invariant: bool = False) -> dict:
    """Flops of one leg, recomputed from its true path.

    At step ``s`` (1-based) the kernel moves the true pose to ``path[s]``, predicts at the
    active dimension of that moment, then goes through the landmarks in index order: each one
    within ``max_range`` and ``half_fov`` of ``path[s]`` is initialised if unseen (the active
    dimension grows by 2) or updated. This repeats that bookkeeping.

    Parameters
    ----------
    path : (steps + 1, 3)
        True poses, ``path[0]`` the start (``LegOutcome.path(b)``).
    landmarks : (N, 2)
    seen0 : (N,) bool
        Landmarks already in the map at the start of the leg.
    first_look : bool
        The filter senses from ``path[0]`` before the first command (a fresh filter with
        ``filter.sense_at_start``): one sensing round with no prediction.
    invariant : bool
        Updates are the right-invariant ones (``filter.kind = "inekf"``).

    Returns
    -------
    dict
        ``flops`` (filter: predict + init + update), ``predict``, ``init``, ``update``,
        ``sense`` and ``motion`` flops; ``steps``, ``inits``, ``updates``, ``sum_n_update``
        (for the mean active dimension of an update) and ``seen`` (the final (N,) mask).
    """

    path = np.asarray(path, dtype=np.float64)
    lm = np.asarray(landmarks, dtype=np.float64)
    seen0 = np.asarray(seen0, dtype=bool)
    S = path.shape[0] - 1
    N = lm.shape[0]
    if S <= 0 and not first_look:
        return {"flops": 0, "predict": 0, "init": 0, "update": 0, "sense": 0, "motion": 0,
                "steps": 0, "inits": 0, "updates": 0, "sum_n_update": 0, "seen": seen0.copy()}
    # Sensing rounds: the first look at path[0] (no prediction before it), then every step.
    p = path if first_look else path[1:]
    R = p.shape[0]
    predicted = np.ones(R, dtype=bool)
    if first_look:
        predicted[0] = False
    dx = lm[None, :, 0] - p[:, 0:1]
    dy = lm[None, :, 1] - p[:, 1:2]
    rng = np.sqrt(dx * dx + dy * dy)
    inrange = ~(rng > max_range)
    brg = wrap_angle(np.arctan2(dy, dx) - p[:, 2:3])
    vis = inrange & ~(np.abs(brg) > half_fov)                       # (S, N)
    # Seen before step s: at the start, or visible at an earlier step.
    first = np.where(vis.any(axis=0), vis.argmax(axis=0), R)        # first visible round
    steps_idx = np.arange(R)[:, None]
    seen_before = seen0[None, :] | (first[None, :] < steps_idx)     # (S, N)
    new = vis & ~seen_before
    upd = vis & seen_before
    n_step = 3 + 2 * seen_before.sum(axis=1)                        # at the predict
    # Within a step, the active dimension at landmark j counts the inits of landmarks < j.
    n_at = n_step[:, None] + 2 * (np.cumsum(new, axis=1) - new)
    f_pred = int(flops_predict(n_step[predicted]).sum())
    f_init = int(flops_init(n_at[new]).sum())
    f_upd = int(flops_update(n_at[upd], invariant).sum())
    f_sense = int(SENSE_CHECK_FLOPS * R * N + SENSE_MEASURE_FLOPS * vis.sum())
    return {"flops": f_pred + f_init + f_upd, "predict": f_pred, "init": f_init,
            "update": f_upd, "sense": f_sense, "motion": TRUE_MOTION_FLOPS * S, "steps": S,
            "inits": int(new.sum()), "updates": int(upd.sum()),
            "sum_n_update": int(n_at[upd].sum()), "seen": seen0 | vis.any(axis=0)}


def _sum_counts(rows) -> dict:
    keys = ("flops", "predict", "init", "update", "sense", "motion", "steps", "inits", "updates",
            "sum_n_update")
    return {k: int(sum(r[k] for r in rows)) for k in keys}


def _count_batch(sim, state, sc, out, seen0, check=True, first_look=None):
    """Per-leg flop counts of a recorded batch; checks the recomputed map against the engine's.

    ``first_look`` (B,) bool: which legs began with the first look of a fresh filter (default:
    those with nothing in the map, when the config senses at the start)."""
    half_fov = np.deg2rad(sim.cfg.sensor.fov_deg) / 2.0
    if first_look is None:
        first_look = np.full(len(state), sim.cfg.filter.sense_at_start) & ~seen0.any(axis=1)
    invariant = sim.cfg.filter.kind == "inekf"
    rows, mismatched, truncated = [], 0, 0
    for b in range(len(state)):
        if int(out.steps[b]) >= out.true_path.shape[1]:
            truncated += 1  # past the recording (never at the default config)
        r = leg_flops(out.path(b), sc.landmarks[state.scenario[b]], seen0[b],
                      sim.cfg.sensor.max_range, half_fov, bool(first_look[b]), invariant)
        if check and not np.array_equal(r["seen"], state.slot_of[b] >= 0):
            mismatched += 1
        rows.append(r)
    return rows, mismatched, truncated


@njit(cache=True)
def _rank2_loop(P, mu, pht, i00, i01, i11, nu0, nu1, reps):
    """The engine's update loop (``models.ekf.ekf_observe_upper``: K = P H^T S^-1 into two rows
    of scratch, the mean, then P -= K (P H^T)^T on the upper triangle, row by row with
    contiguous inner loops, nothing mirrored), ``reps`` times on ``P`` (n, n); ``pht`` (2, n)
    is ``(P H^T)^T``.  2 n^2 + 12 n flops per rep."""
    n = P.shape[0]
    K = np.empty((2, n))
    for _ in range(reps):
        for k in range(n):
            k0 = pht[0, k] * i00 + pht[1, k] * i01
            k1 = pht[0, k] * i01 + pht[1, k] * i11
            K[0, k] = k0
            K[1, k] = k1
            mu[k] += k0 * nu0 + k1 * nu1
        for k in range(n):
            k0 = K[0, k]
            k1 = K[1, k]
            for m in range(k, n):
                P[k, m] = P[k, m] - (k0 * pht[0, m] + k1 * pht[1, m])
        nu0 = -nu0
        nu1 = -nu1


@njit(cache=True)
def _full_rows_loop(P, mu, ph0, ph1, i00, i01, i11, nu0, nu1, reps):
    """The same update done on the whole square with contiguous rows and ``P H^T`` as two
    separate vectors, nothing mirrored: the layout that lets the compiler use SIMD lanes.
    ``4 n^2 + 10 n`` flops per rep (twice the triangle's), and ``P`` is then symmetric only to
    rounding; a comparison point for the engine's loop, not a drop-in replacement."""
    n = P.shape[0]
    for _ in range(reps):
        for k in range(n):
            k0 = ph0[k] * i00 + ph1[k] * i01
            k1 = ph0[k] * i01 + ph1[k] * i11
            mu[k] += k0 * nu0 + k1 * nu1
            for m in range(n):
                P[k, m] = P[k, m] - (k0 * ph0[m] + k1 * ph1[m])
        nu0 = -nu0
        nu1 = -nu1


def _best_rate(fn, flops: float, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return flops / best


def machine_rates(n_small: int = 33, n_large: int = 2000, quick: bool = False,
                  loop_ns=(9, 13, 21)) -> dict:
    """The machine's double-precision rate, GFLOP/s, per core (one thread): the engine's own
    update loop compiled by numba on an ``n_small`` matrix; NumPy ``dgemm`` (``A @ B``) on
    ``n_small`` matrices one call at a time and as a stack of 1,000 (one ``matmul`` call); and
    ``dgemm`` on ``n_large`` matrices, on one thread and on all BLAS threads. Best of a few
    repeats each."""
    from threadpoolctl import threadpool_info, threadpool_limits

    rng = np.random.default_rng(1)
    n = n_small
    reps = 20_000 if quick else 200_000
    repeats = 2 if quick else 3
    A = rng.standard_normal((n, n))
    P = A @ A.T
    mu = np.zeros(n)
    pht = np.ascontiguousarray((1e-4 * rng.standard_normal((n, 2))).T)  # (2, n)
    _rank2_loop(P.copy(), mu.copy(), pht, 1.0, 0.1, 1.0, 0.1, 0.1, 1)  # compile / load
    Pw = P.copy()
    numba_gf = _best_rate(lambda: _rank2_loop(Pw, mu, pht, 1.0, 0.1, 1.0, 0.1, 0.1, reps),
                          (2 * n * n + 12 * n) * reps, repeats) / 1e9
    ph0, ph1 = pht[0].copy(), pht[1].copy()
    _full_rows_loop(P.copy(), mu.copy(), ph0, ph1, 1.0, 0.1, 1.0, 0.1, 0.1, 1)
    full_reps = reps // 2
    full_gf = _best_rate(lambda: _full_rows_loop(Pw, mu, ph0, ph1, 1.0, 0.1, 1.0, 0.1, 0.1,
                                                 full_reps),
                         (4 * n * n + 10 * n) * full_reps, repeats) / 1e9
    full_us = (4 * n * n + 10 * n) / (full_gf * 1e3)
    by_n = {}
    for m in loop_ns:  # the same loop at the active dimensions the engine actually meets
        Pm, mum, phtm = P[:m, :m].copy(), mu[:m].copy(), pht[:, :m].copy()
        r = max(1, int(reps * (2 * n * n) / (2 * m * m)))
        by_n[str(m)] = _best_rate(
            lambda Pm=Pm, mum=mum, phtm=phtm, r=r: _rank2_loop(Pm, mum, phtm, 1.0, 0.1, 1.0,
                                                               0.1, 0.1, r),
            (2 * m * m + 12 * m) * r, repeats) / 1e9
    B = rng.standard_normal((n, n))
    C = np.empty((n, n))
    calls = 5_000 if quick else 50_000

    def small_loop():
        for _ in range(calls):
            np.matmul(A, B, out=C)

    stack = 1000
    As = rng.standard_normal((stack, n, n))
    Bs = rng.standard_normal((stack, n, n))
    Cs = np.empty((stack, n, n))
    L1 = rng.standard_normal((n_large, n_large))
    L2 = rng.standard_normal((n_large, n_large))
    L3 = np.empty((n_large, n_large))
    big_flops = 2.0 * n_large**3
    with threadpool_limits(limits=1, user_api="blas"):
        small_gf = _best_rate(small_loop, 2.0 * n**3 * calls, repeats) / 1e9
        stack_gf = _best_rate(lambda: np.matmul(As, Bs, out=Cs), 2.0 * n**3 * stack,
                              repeats) / 1e9
        large_gf = _best_rate(lambda: np.matmul(L1, L2, out=L3), big_flops,
                              1 if quick else 2) / 1e9
    large_all_gf = _best_rate(lambda: np.matmul(L1, L2, out=L3), big_flops,
                              1 if quick else 2) / 1e9
    blas = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    return {
        "numba_rank2_update_gflops": numba_gf,
        "numba_rank2_update_n": n,
        "numba_rank2_update_by_n_gflops": by_n,
        "numba_rank2_update_us": (2 * n * n + 12 * n) / (numba_gf * 1e3),
        "numba_full_rows_update_gflops": full_gf,
        "numba_full_rows_update_us": full_us,
        "dgemm_small_loop_gflops": small_gf,
        "dgemm_small_stacked_gflops": stack_gf,
        "dgemm_small_n": n,
        "dgemm_large_gflops": large_gf,
        "dgemm_large_all_threads_gflops": large_all_gf,
        "dgemm_large_n": n_large,
        "blas": (f"{blas[0].get('internal_api')} {blas[0].get('version')} "
                 f"({blas[0].get('architecture')}), {blas[0].get('num_threads')} threads")
        if blas else None,
    }


def bench_cost_model(cfg: Config | None = None, n_legs: int = 2000, seed: int = 0,
                     later_legs: int = 500, quick: bool = False, rates: dict | None = None,
                     threads: int = 1, repeats: int = 1) -> dict:
    """Flops per leg at ``cfg``, the engine's achieved GFLOP/s and its fraction of the machine's
    double-precision rate (:func:`machine_rates`).

    The legs are :func:`bench_legs`' (random scenario, random action, fresh filter). They are
    run once with ``record=True`` to get every true pose, from which :func:`leg_flops`
    recomputes what the filter did at each step (checked: the recomputed set of seen landmarks
    equals the engine's on every leg), then run again, fresh and unrecorded, on ``threads``
    numba threads (default 1, so the rate compares with the per-core machine rates) and timed.

    ``later_legs`` > 0 also counts legs 2 to 4 of that many four-leg trials (random actions,
    the map carried over): the legs later in a PSDP rollout, which start with landmarks in the
    map. ``repeats`` > 1 times every batch that often (fresh each time) and keeps the best.
    ``rates`` (a :func:`machine_rates` result) saves measuring the machine again.
    """
    cfg = load_config() if cfg is None else cfg
    sim = LegSimulator(cfg, threads=threads)
    rngs, actions = random_legs(cfg, n_legs, seed, sim.n_actions)
    warm_rngs, warm_actions = random_legs(cfg, 8, [seed, 1], sim.n_actions)
    warm = Scenarios.from_generators(cfg, warm_rngs, 1)
    sim.run(BatchState.fresh(cfg, warm), warm, 0, warm_actions)
    chunk = 500
    rows, mism, trunc, secs = [], 0, 0, 0.0
    for lo in range(0, n_legs, chunk):
        hi = min(lo + chunk, n_legs)
        sc = Scenarios.from_generators(cfg, rngs[lo:hi], 1)
        st = BatchState.fresh(cfg, sc)
        out = sim.run(st, sc, 0, actions[lo:hi], record=True)
        r, m, t = _count_batch(sim, st, sc, out,
                               np.zeros((hi - lo, cfg.world.landmarks), dtype=bool))
        rows += r
        mism += m
        trunc += t
        best = np.inf
        for _ in range(max(1, repeats)):
            st = BatchState.fresh(cfg, sc)
            t0 = time.perf_counter()
            sim.run(st, sc, 0, actions[lo:hi])
            best = min(best, time.perf_counter() - t0)
        secs += best
    tot = _sum_counts(rows)
    L = n_legs
    per_leg = {k: tot[k] / L for k in ("flops", "predict", "init", "update", "sense", "motion")}
    steps = tot["steps"]
    achieved = tot["flops"] / secs / 1e9
    achieved_all = (tot["flops"] + tot["sense"] + tot["motion"]) / secs / 1e9
    rates = machine_rates(quick=quick) if rates is None else rates
    rate_keys = ("numba_rank2_update_gflops", "dgemm_small_loop_gflops",
                 "dgemm_small_stacked_gflops", "dgemm_large_gflops")
    res = {
        "legs": L,
        "threads": threads,
        "flops_per_leg": per_leg["flops"],
        "flops_per_leg_parts": per_leg,
        "flops_per_step": tot["flops"] / steps,
        "steps_per_leg": steps / L,
        "inits_per_leg": tot["inits"] / L,
        "updates_per_leg": tot["updates"] / L,
        "updates_per_step": tot["updates"] / steps,
        "mean_n_at_update": tot["sum_n_update"] / max(tot["updates"], 1),
        "formulas": {"predict": "8 n + 33", "init": "4 n + 33", "update": "2 n^2 + 21 n + 50",
                     "sense": "6 per landmark per step + 9 per measured landmark",
                     "true_motion": "22 per step"},
        "seen_check": {"legs": L, "mismatched": mism, "past_recording": trunc},
        "engine_seconds": secs,
        "engine_legs_per_second": L / secs,
        "achieved_gflops": achieved,
        "achieved_gflops_with_sensing_and_motion": achieved_all,
        "machine": rates,
        "fraction_of": {k.replace("_gflops", ""): achieved / rates[k] for k in rate_keys},
    }
    for m, gf in rates.get("numba_rank2_update_by_n_gflops", {}).items():
        res["fraction_of"][f"numba_rank2_update_n{m}"] = achieved / gf
    if later_legs:
        res["later_legs"] = _later_leg_counts(cfg, sim, later_legs, seed)
    return res


def _later_leg_counts(cfg: Config, sim: LegSimulator, trials: int, seed: int) -> dict:
    """Flop counts of legs 1..4 of ``trials`` four-leg trials with random actions (the map is
    carried from leg to leg, as in a PSDP rollout), and their single-thread legs/s."""
    sc = Scenarios.sample(cfg, [seed, 2], trials, PAPER_T)
    rng = np.random.default_rng([seed, 3])
    st = BatchState.fresh(cfg, sc)
    timed = BatchState.fresh(cfg, sc)
    out = {}
    for leg in range(PAPER_T):
        a = rng.integers(0, sim.n_actions, trials)
        seen0 = st.slot_of >= 0
        looks = np.full(len(st), sim.cfg.filter.sense_at_start) & ~st.sensed
        o = sim.run(st, sc, leg, a, record=True)
        rows, mism, _ = _count_batch(sim, st, sc, o, seen0, first_look=looks)
        t0 = time.perf_counter()
        sim.run(timed, sc, leg, a)
        s = time.perf_counter() - t0
        tot = _sum_counts(rows)
        out[str(leg + 1)] = {
            "flops_per_leg": tot["flops"] / trials,
            "steps_per_leg": tot["steps"] / trials,
            "mean_n_at_update": tot["sum_n_update"] / max(tot["updates"], 1),
            "seen_at_start": float(seen0.sum(axis=1).mean()),
            "legs_per_second": trials / s,
            "achieved_gflops": tot["flops"] / s / 1e9,
            "seen_mismatched": mism,
        }
    return out


# ================================================================================================
# slampilot bench
# ================================================================================================

def run_bench(cfg: Config | None = None, policy=None, legs: int = 4000,
              reference_legs: int = 100, quick: bool = False, seed: int = 0,
              concurrent: bool | None = None, progress=None) -> dict:
    """Everything ``slampilot bench`` measures, in one run.

    1. ``bench_legs`` on ``cfg`` (default config): engine and reference legs/s and their ratio.
    2. A four-step policy (``policy``, or :func:`representative_policy` with m1 = 1000, 200 with
       ``quick``): ``Policy.act`` ms per decision and ``act_batch`` decisions/s on 10,000
       states.
    3. The projected wall time of the paper's four-step protocol (:func:`project_protocol`):
       from the rates above, and from single-thread chunk times of every PSDP step divided
       over all cores; unless ``quick`` (or ``concurrent=False``), also a concurrent run of one
       chunk per core, for the parallel efficiency.
    4. :func:`bench_cost_model`.
    """
    import numba

    say = progress or (lambda msg: None)
    cfg = load_config() if cfg is None else cfg
    cores = os.cpu_count() or 1
    concurrent = (not quick and cores > 1) if concurrent is None else concurrent
    t_start = time.perf_counter()
    load_before = os.getloadavg()

    say("legs: engine and reference")
    legs_r = bench_legs(cfg, legs, reference_legs, seed)

    if policy is None:
        say("training the representative four-step policy")
        policy, pol_info = representative_policy(cfg, m1=200 if quick else 1000, threads=1,
                                                 progress=say)
    else:
        pol_info = {"source": "file", "horizon": policy.horizon}
    say("decisions")
    dec = bench_decisions(policy, n_single=300 if quick else 2000, n_batch=10000)

    cfg4 = paper_config(cfg)
    clfs = list(policy.steps)
    usable = (policy.horizon == PAPER_T and clfs[0].n_features == 3 * cfg4.lookahead
              and policy.n_actions == cfg4.n_actions)
    if not usable:  # decisions come from the given policy; the protocol needs a 4-step one
        say("the policy is not four-step on the paper's actions: training one for the protocol")
        p4, info4 = representative_policy(cfg, m1=200 if quick else 1000, threads=1)
        clfs = list(p4.steps)
        pol_info["protocol_policy"] = info4
    say("protocol chunks, one thread")
    chunk_states = 5 if quick else cfg4.psdp.chunk
    chunks = (0,) if quick else (0, 1)
    times = time_protocol_chunks(cfg4, clfs, range(1, PAPER_T), chunks, threads=1,
                                 chunk_states=chunk_states)
    if "chunk_seconds" in pol_info and pol_info.get("m1", 0) >= cfg4.psdp.chunk and usable:
        cs = pol_info["chunk_seconds"]
        states = pol_info["m1"]
        times[str(PAPER_T)] = {"states": states, "legs": pol_info["legs"], "decisions": 0,
                               "seconds": float(sum(cs)), "chunk_seconds": cs,
                               "legs_per_second": pol_info["legs"] / sum(cs),
                               "seconds_per_state": sum(cs) / states,
                               "chunk_states": pol_info["chunk_states"],
                               "from": "the representative policy's training"}
    else:
        times.update(time_protocol_chunks(cfg4, clfs, [PAPER_T], chunks, threads=1,
                                          chunk_states=chunk_states))
    # One SVM fit per step, timed at m1 = 1000 where possible; a fit at a smaller m1 is scaled
    # by (1000 / m1)^2 (a rough estimate: with 69 classes one-vs-one the fit is small anyway).
    src = pol_info if "fit_seconds" in pol_info else pol_info.get("protocol_policy")
    if src is not None:
        fit_s, m1_fit, what = src["fit_seconds"], src["m1"], "the representative policy's fit"
    else:
        m1_fit = 200 if quick else cfg4.psdp.m1
        fit_s, what = _time_fit(cfg4, m1_fit), "a fit on step-4 labels"
    fit_note = f"{what}, m1 = {m1_fit}"
    if m1_fit != cfg4.psdp.m1:
        fit_note += f", {fit_s:.3f} s scaled by ({cfg4.psdp.m1} / {m1_fit})^2"
        fit_s = fit_s * (cfg4.psdp.m1 / m1_fit) ** 2
    eff = None
    conc = None
    if concurrent:
        say(f"protocol chunks, {cores} processes at once")
        conc = concurrent_chunks(cfg4, clfs, 1, cores, chunk_states)
        # The same chunks as the workers' timed ones, one after another on one thread.
        alone = time_protocol_chunks(cfg4, clfs, [1], [2 * i + 1 for i in range(cores)],
                                     threads=1, chunk_states=chunk_states)["1"]
        single = alone["seconds"] / cores
        conc["single_seconds"] = single
        conc["alone_chunk_seconds"] = alone["chunk_seconds"]
        # Per chunk: its time alone over its time with the others running (the chunks differ
        # in work, so the wall time of the slowest would mix imbalance into the figure).
        eff = float(np.mean(np.array(alone["chunk_seconds"]) / np.array(conc["seconds"])))
        conc["throughput_vs_one_process"] = cores * single / conc["wall_seconds"]
        conc["efficiency"] = eff
    proj = project_protocol(cfg4, legs_r["legs_per_second"], dec["batched_decisions_per_second"],
                            fit_s, times, cores, eff)
    proj["fit_note"] = fit_note
    proj["chunk_times"] = times
    if conc is not None:
        proj["concurrent"] = conc
    say("cost model")
    cost = bench_cost_model(cfg, n_legs=500 if quick else 2000, seed=seed,
                            later_legs=100 if quick else 500, quick=quick)
    cost["achieved_gflops_engine_all_threads"] = (legs_r["legs_per_second"]
                                                  * cost["flops_per_leg"] / 1e9)
    return {
        "legs_per_second": legs_r["legs_per_second"],
        "reference_legs_per_second": legs_r["reference_legs_per_second"],
        "speedup_vs_reference": legs_r["speedup_vs_reference"],
        "decision_ms": dec["decision_ms"],
        "batched_decisions_per_second": dec["batched_decisions_per_second"],
        "projected_paper_T4_s": proj["from_chunks_s"],
        "projected_paper_T4_from_rates_s": proj["from_rates_s"],
        "legs": legs_r,
        "decisions": dec,
        "policy": pol_info,
        "policy_horizon": policy.horizon,
        "protocol": proj,
        "cost_model": cost,
        "quick": bool(quick),
        "cpu_count": cores,
        "numba_threads": int(numba.get_num_threads()),
        "load_average_before": list(load_before),
        "load_average_after": list(os.getloadavg()),
        "wall_seconds": time.perf_counter() - t_start,
    }


def _time_fit(cfg4: Config, m1: int) -> float:
    """Seconds of one SVM fit on ``m1`` start states of step ``T`` (labels from real chunks)."""

    c = cfg4.replace(psdp={"m1": int(m1)})
    results = [step_chunk(c, c.psdp.horizon, i, [], None) for i in range(n_chunks(c))]
    import_sklearn()
    t0 = time.perf_counter()
    fit_step(c, results)
    return time.perf_counter() - t0


def format_bench(r: dict) -> str:
    """The readable summary of :func:`run_bench`'s result."""
    d, p, c, pol = r["decisions"], r["protocol"], r["cost_model"], r["policy"]
    m = c["machine"]
    lines = legs_lines(r)
    src = pol.get("source", "")
    if "seconds" in pol:
        src += (f": {pol['seconds']:.1f} s ({pol['rollout_seconds']:.1f} s of rollouts on "
                f"{pol['threads']} thread, {pol['fit_seconds']:.2f} s SVM fit)")
    lines += [
        f"{r['policy_horizon']}-step policy ({src}; {d['support_vectors']} support vectors, "
        f"{d['classes']} classes, {d['features']} features)",
        f"  single     {r['decision_ms']:10.3f} ms/decision (median of "
        f"{d['single_decisions']} Policy.act calls)",
        f"  batched    {r['batched_decisions_per_second']:10.0f} decisions/s "
        f"(act_batch on {d['batch_states']} states, one core)",
    ]
    cnt = p["counts"]
    lines += [
        f"paper protocol (T = {cnt['T']}, m1 = {cnt['m1']}, A = {cnt['actions']}): "
        f"{cnt['legs']:,} legs, {cnt['decisions']:,} batched decisions, {cnt['fits']} SVM "
        f"fits of {p['fit_seconds_each']:.2f} s ({p['fit_note']})",
    ]
    for t in sorted(p["chunk_times"], key=int):
        ct = p["chunk_times"][t]
        lines.append(f"  step t={t}: {ct['seconds_per_state'] * 1e3:8.1f} ms per start state "
                     f"on one thread ({ct['legs_per_second']:.0f} legs/s over {ct['states']} "
                     f"states) -> {p['from_chunks_step_s'][t]:.1f} s on {p['cores']} cores")
    lines += [
        f"  projected  {r['projected_paper_T4_s']:10.1f} s  from the chunk times of every step "
        f"(the protocol's own mix of legs, decisions and scenarios; {p['cores']} worker "
        f"processes, ideal scaling)",
        f"             {r['projected_paper_T4_from_rates_s']:10.1f} s  from the first-leg "
        f"legs/s and the batched decision rate",
    ]
    if "from_chunks_measured_concurrency_s" in p:
        cc = p["concurrent"]
        lines.append(f"             {p['from_chunks_measured_concurrency_s']:10.1f} s  with the "
                     f"measured concurrency: {cc['workers']} chunks at once ran at "
                     f"{p['concurrency_efficiency']:.2f} of the single-chunk speed each")
    parts = c["flops_per_leg_parts"]
    lines += [
        f"cost model ({c['legs']} first legs; filter flops counted from the code)",
        f"  {c['flops_per_leg']:,.0f} flops/leg = predict {parts['predict']:,.0f} + init "
        f"{parts['init']:,.0f} + update {parts['update']:,.0f}; {c['updates_per_step']:.2f} "
        f"updates/step at mean n = {c['mean_n_at_update']:.1f}",
        f"  engine achieved {c['achieved_gflops']:.2f} GFLOP/s on {c['threads']} thread "
        f"({c['engine_legs_per_second']:.0f} legs/s); "
        f"{c['achieved_gflops_engine_all_threads']:.2f} GFLOP/s at the bench_legs rate",
        f"  machine per core: numba update loop n={m['numba_rank2_update_n']} "
        f"{m['numba_rank2_update_gflops']:.2f}, dgemm {m['dgemm_small_n']}x{m['dgemm_small_n']} "
        f"{m['dgemm_small_loop_gflops']:.2f} (one call at a time) / "
        f"{m['dgemm_small_stacked_gflops']:.2f} (stacked), dgemm {m['dgemm_large_n']}: "
        f"{m['dgemm_large_gflops']:.2f} GFLOP/s",
        f"  (the update as whole contiguous rows, unmirrored: {m['numba_full_rows_update_us']:.2f}"
        f" us per update against the engine loop's {m['numba_rank2_update_us']:.2f} us at "
        f"n={m['numba_rank2_update_n']})",
        "  engine fraction: " + ", ".join(f"{k} {v:.1%}" for k, v in c["fraction_of"].items()),
        f"load average {r['load_average_before'][0]:.2f} -> {r['load_average_after'][0]:.2f} "
        f"on {r['cpu_count']} CPUs; {r['wall_seconds']:.0f} s",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """``python benchmarks/engine.py [--quick] [--json OUT] [--policy FILE]``: the full harness."""
    import argparse
    import sys

    from slampilot.fileio import atomic_write_json
    from slampilot.learning.policy_file import load_policy

    p = argparse.ArgumentParser(description="The full engine benchmark: legs, decisions, the "
                                            "projected protocol and the cost model, in one run.")
    p.add_argument("--json", default=None, metavar="OUT", help="write the figures as JSON")
    p.add_argument("--policy", default=None, metavar="FILE", help="time this policy's decisions")
    p.add_argument("--legs", type=int, default=4000, help="engine legs (default 4000)")
    p.add_argument("--reference-legs", type=int, default=100, help="reference legs (default 100)")
    p.add_argument("--quick", action="store_true", help="smaller samples (about 20 s)")
    args = p.parse_args(argv)
    policy = load_policy(args.policy) if args.policy else None
    res = run_bench(policy=policy, legs=args.legs, reference_legs=args.reference_legs,
                    quick=args.quick, progress=lambda m: sys.stderr.write(f"bench: {m}\n"))
    if args.json:
        atomic_write_json(args.json, res)
    sys.stdout.write(format_bench(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
