"""The cost model of the leg engine: floating-point operations per leg counted from the
kernel's code, the engine's achieved rate, and the machine's measured rate on the same kind of
work.

* :func:`leg_flops` recomputes, from a leg's true path, what the filter did at every step (one
  predict, then every visible landmark initialised or updated) and counts its flops with the
  formulas below; :func:`count_batch` does it for a recorded batch and checks the recomputed map
  against the engine's.
* :func:`machine_rates` measures GFLOP/s per core on the engine's own covariance passes
  (:func:`~slampilot.models.ekf.textbook_upper`, :func:`~slampilot.models.ekf.invariant_upper`,
  called as the engine calls them), on the same update over whole contiguous rows (the layout a
  compiler vectorises best: the practical peak for this operation), and on NumPy's dgemm.
* :func:`bench_cost_model` times real legs on one thread and divides.

``slampilot bench`` reports a quick run of it; ``benchmarks/engine.py`` the full one.
"""

from __future__ import annotations

import time

import numpy as np

from ._jitcache import njit
from .bench import PAPER_T, random_legs
from .checks import check_count
from .config import Config
from .errors import InputError
from .models.ekf import invariant_upper, textbook_upper
from .models.geometry import wrap_angle
from .sim import BatchState, LegSimulator, Scenarios

# The flop counts, counted from the code of models.ekf.ekf_predict_upper and
# models.ekf.ekf_observe_upper (the leg kernel keeps the covariance's upper triangle only;
# mirroring is no flop): one flop per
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
    return PREDICT_FLOPS[0] * _active_dimension(n) + PREDICT_FLOPS[1]


def flops_init(n):
    """Flops of one landmark initialisation when the active dimension is ``n`` before it."""
    return INIT_FLOPS[0] * _active_dimension(n) + INIT_FLOPS[1]


def flops_update(n, invariant: bool = False):
    """Flops of one landmark update at active dimension ``n`` (``invariant``: plus the
    right-invariant update's re-anchoring, fused into the update's pass in
    ``models.ekf.ekf_observe_upper``)."""
    n = _active_dimension(n)
    base = UPDATE_FLOPS[0] * n * n + UPDATE_FLOPS[1] * n + UPDATE_FLOPS[2]
    if not invariant:
        return base
    a, b, c = INVARIANT_FLOPS
    return base + (a * n * n + b * n) // 2 + c


def _active_dimension(n) -> np.ndarray:
    """``n`` as whole active dimensions >= 3 (the pose); a string was a ``TypeError`` of
    NumPy's, a float a fractional flop count."""
    arr = np.asarray(n)
    if arr.dtype.kind not in "iu" or (arr.size and arr.min() < 3):
        raise InputError(f"flops: the active dimension must be whole and >= 3, got {n!r}")
    return arr


# The invariant correction at n: phi and its series or sin/cos terms ~8; per position (n - 1) / 2
# positions: 2 differences, 2 + 2 for e, 2 x (4 mul + 3 add) for the new position, 2 + 1 for
# the anchor ~ 21 per position, so ~10.5 n; the re-anchoring triangle, n (n + 1) / 2 entries
# of 6 flops (P + c p2 + p2 c + p22 c c with c p22 shared) ~ 3 n^2 + 3 n.  Since the fused
# pass of models.ekf.ekf_observe_upper: the textbook row 2 computed ahead of the pass (4 per
# entry, ~4 n, then recomputed in the pass) and c p22 once per row (n) add 5 n.  Halved form:
# (a n^2 + b n) / 2 + c.
INVARIANT_FLOPS = (6, 37, 8)


def leg_flops(path, landmarks, seen0, max_range: float, half_fov: float,
              first_look: bool = False, invariant: bool = False, min_range: float = 0.0) -> dict:
    """Flops of one leg, recomputed from its true path.

    At step ``s`` (1-based) the kernel moves the true pose to ``path[s]``, predicts at the
    active dimension of that moment, then goes through the landmarks in index order: each one
    within ``min_range`` to ``max_range`` and ``half_fov`` of ``path[s]`` is initialised if
    unseen (the active dimension grows by 2) or updated. This repeats that bookkeeping.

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
    seen0 = np.asarray(seen0)
    if path.ndim != 2 or path.shape[1] != 3 or path.shape[0] < 1 or lm.ndim != 2 \
            or lm.shape[1] != 2 or seen0.shape != lm.shape[:1] or seen0.dtype != bool:
        # A 1-D path was an IndexError in the indexing below; seen flags of another length
        # broadcast over every landmark.
        raise InputError(f"leg_flops: expected a path (steps + 1, 3), landmarks (N, 2) and "
                         f"boolean seen flags (N,), got {path.shape}, {lm.shape} and "
                         f"{seen0.shape} {seen0.dtype}")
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
    inrange = ~(rng > max_range) & ~(rng < min_range)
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


def sum_counts(rows) -> dict:
    keys = ("flops", "predict", "init", "update", "sense", "motion", "steps", "inits", "updates",
            "sum_n_update")
    return {k: int(sum(r[k] for r in rows)) for k in keys}


def count_batch(sim, state, sc, out, seen0, check=True, first_look=None):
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
                      sim.cfg.sensor.max_range, half_fov, bool(first_look[b]), invariant,
                      sim.cfg.sensor.min_range)
        if check and not np.array_equal(r["seen"], state.slot_of[b] >= 0):
            mismatched += 1
        rows.append(r)
    return rows, mismatched, truncated


@njit(cache=True)
def engine_update_loop(P, mu, work, i00, i01, i11, nu0, nu1, reps, invariant):
    """The engine's landmark update after ``P H^T``, ``reps`` times on ``P`` (n, n): the gain
    and the mean as in :func:`~slampilot.models.ekf.ekf_observe_upper`, then the engine's own
    covariance pass on the upper triangle, :func:`~slampilot.models.ekf.textbook_upper` or, with
    ``invariant``, :func:`~slampilot.models.ekf.invariant_upper`.  ``work`` (7, n) holds
    ``P H^T`` in rows 0 and 1 (and, for the invariant pass, its rows 5 and 6).  Flops per rep:
    ``2 n^2 + 12 n`` (textbook), ``5 n^2 + 16 n`` (invariant)."""
    n = P.shape[0]
    for _ in range(reps):
        for k in range(n):
            k0 = work[0, k] * i00 + work[1, k] * i01
            k1 = work[0, k] * i01 + work[1, k] * i11
            work[2, k] = k0
            work[3, k] = k1
            mu[k] += k0 * nu0 + k1 * nu1
        if invariant:
            invariant_upper(P, work, n, 1e-3)
        else:
            textbook_upper(P, work, n)
        nu0 = -nu0
        nu1 = -nu1


def update_flops(n: int, invariant: bool) -> int:
    """Flops of one :func:`engine_update_loop` rep at ``n``."""
    return 5 * n * n + 16 * n if invariant else 2 * n * n + 12 * n


@njit(cache=True)
def full_rows_update_loop(P, mu, ph0, ph1, i00, i01, i11, nu0, nu1, reps):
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


def best_rate(fn, flops: float, repeats: int) -> float:
    """``flops`` over the best of ``repeats`` timed calls of ``fn``, flop/s."""
    check_count("repeats", repeats, 1)  # 0 gave a rate of 0.0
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

    check_count("n_small", n_small, 1)
    check_count("n_large", n_large, 1)
    rng = np.random.default_rng(1)
    n = n_small
    reps = 20_000 if quick else 200_000
    repeats = 2 if quick else 3
    A = rng.standard_normal((n, n))
    P = A @ A.T
    mu = np.zeros(n)
    work = 1e-4 * rng.standard_normal((7, n))

    def update_rate(m, invariant):
        Pm, mum, wm = P[:m, :m].copy(), mu[:m].copy(), work[:, :m].copy()
        engine_update_loop(Pm.copy(), mum.copy(), wm.copy(), 1.0, 0.1, 1.0, 0.1, 0.1, 1,
                           invariant)  # compile / load
        r = max(1, int(reps * (2 * n * n) / (2 * m * m)))
        return best_rate(lambda: engine_update_loop(Pm, mum, wm, 1.0, 0.1, 1.0, 0.1, 0.1, r,
                                                    invariant),
                         update_flops(m, invariant) * r, repeats) / 1e9

    numba_gf = update_rate(n, False)
    invariant_gf = update_rate(n, True)
    ph0, ph1 = work[0].copy(), work[1].copy()
    full_rows_update_loop(P.copy(), mu.copy(), ph0, ph1, 1.0, 0.1, 1.0, 0.1, 0.1, 1)
    Pw = P.copy()
    full_reps = reps // 2
    full_gf = best_rate(lambda: full_rows_update_loop(Pw, mu, ph0, ph1, 1.0, 0.1, 1.0, 0.1, 0.1,
                                                      full_reps),
                        (4 * n * n + 10 * n) * full_reps, repeats) / 1e9
    full_us = (4 * n * n + 10 * n) / (full_gf * 1e3)
    # The same passes at the active dimensions the engine actually meets.
    by_n = {str(m): update_rate(m, False) for m in loop_ns}
    by_n_invariant = {str(m): update_rate(m, True) for m in loop_ns}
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
        small_gf = best_rate(small_loop, 2.0 * n**3 * calls, repeats) / 1e9
        stack_gf = best_rate(lambda: np.matmul(As, Bs, out=Cs), 2.0 * n**3 * stack,
                              repeats) / 1e9
        large_gf = best_rate(lambda: np.matmul(L1, L2, out=L3), big_flops,
                              1 if quick else 2) / 1e9
    large_all_gf = best_rate(lambda: np.matmul(L1, L2, out=L3), big_flops,
                              1 if quick else 2) / 1e9
    blas = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    return {
        "numba_rank2_update_gflops": numba_gf,
        "numba_rank2_update_n": n,
        "numba_rank2_update_by_n_gflops": by_n,
        "numba_rank2_update_us": update_flops(n, False) / (numba_gf * 1e3),
        "numba_invariant_update_gflops": invariant_gf,
        "numba_invariant_update_by_n_gflops": by_n_invariant,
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
    check_count("n_legs", n_legs, 1)  # 0 divided by zero, -2 overflowed
    check_count("later_legs", later_legs, 0)
    check_count("repeats", repeats, 1)
    cfg = Config() if cfg is None else cfg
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
        r, m, t = count_batch(sim, st, sc, out,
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
    tot = sum_counts(rows)
    L = n_legs
    per_leg = {k: tot[k] / L for k in ("flops", "predict", "init", "update", "sense", "motion")}
    steps = tot["steps"]
    achieved = tot["flops"] / secs / 1e9
    achieved_all = (tot["flops"] + tot["sense"] + tot["motion"]) / secs / 1e9
    rates = machine_rates(quick=quick) if rates is None else rates
    rate_keys = ("numba_rank2_update_gflops", "numba_invariant_update_gflops",
                 "numba_full_rows_update_gflops", "dgemm_small_loop_gflops",
                 "dgemm_small_stacked_gflops", "dgemm_large_gflops")
    # The practical peak for this kind of work on one core: the best of the same update over
    # whole contiguous rows and dgemm on matrices of the filter's size.
    peak = max(rates["numba_full_rows_update_gflops"], rates["dgemm_small_loop_gflops"],
               rates["dgemm_small_stacked_gflops"])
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
        "formulas": {"predict": "4 n + 37", "init": "4 n + 33", "update": "2 n^2 + 21 n + 50",
                     "sense": "6 per landmark per step + 9 per measured landmark",
                     "true_motion": "22 per step"},
        "seen_check": {"legs": L, "mismatched": mism, "past_recording": trunc},
        "engine_seconds": secs,
        "engine_legs_per_second": L / secs,
        "achieved_gflops": achieved,
        "achieved_gflops_with_sensing_and_motion": achieved_all,
        "machine": rates,
        "fraction_of": {k.replace("_gflops", ""): achieved / rates[k] for k in rate_keys},
        "peak_gflops_per_core": peak,
        "fraction_of_peak": achieved / peak,
    }
    for m, gf in rates.get("numba_rank2_update_by_n_gflops", {}).items():
        res["fraction_of"][f"numba_rank2_update_n{m}"] = achieved / gf
    if later_legs:
        res["later_legs"] = later_leg_counts(cfg, sim, later_legs, seed)
    return res


def later_leg_counts(cfg: Config, sim: LegSimulator, trials: int, seed: int) -> dict:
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
        rows, mism, _ = count_batch(sim, st, sc, o, seen0, first_look=looks)
        t0 = time.perf_counter()
        sim.run(timed, sc, leg, a)
        s = time.perf_counter() - t0
        tot = sum_counts(rows)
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
