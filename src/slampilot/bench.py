"""Benchmarks: the compiled leg simulator against the plain NumPy reference, on the same legs.

``benchmarks/bench_legs.py`` is the command-line front end; ``docs/benchmarks.md`` has figures.
"""

from __future__ import annotations

import os
import time

import numpy as np

from .config import Config, load_config
from .controllers import HAND
from .filter import to_landmark_order
from .geometry import wrap_angle
from .motion import OdometryModel
from .reference import ReferenceEKF, run_leg
from .rollout import BatchState, LegSimulator, Scenarios
from .sensor import RangeBearingSensor


def random_legs(cfg: Config, n: int, seed, n_actions: int):
    """``n`` random first legs: a child seed per leg (so leg ``i`` depends only on ``seed`` and
    ``i``) and an action per leg, uniform over the hand controller (-1) and ``0..n_actions-1``.

    Returns the per-leg generators (draw the :class:`Scenarios` from them in chunks, which keeps
    the noise streams, about 0.1 MB per leg at the default config, from all being in memory at
    once) and the actions.
    """
    ss = np.random.SeedSequence(seed)
    leg_ss, action_ss = ss.spawn(2)
    rngs = [np.random.default_rng(c) for c in leg_ss.spawn(n)]
    actions = np.random.default_rng(action_ss).integers(HAND, n_actions, n)
    return rngs, actions


def bench_legs(cfg: Config | None = None, n_engine_legs: int = 4000, n_reference_legs: int = 100,
               seed: int = 0, threads: int | None = None, chunk: int = 1000) -> dict:
    """Legs per second of the batched engine and of the one-leg NumPy reference, side by side.

    Both drive the same random legs (random scenario, random action among the hand controller and
    every spline, a fresh filter); the reference drives the first ``n_reference_legs`` of them.
    The engine runs in batches of ``chunk`` legs on all numba threads (or ``threads``) after a
    warm-up call, so JIT compilation (or loading it from the cache) is not timed; drawing the
    scenarios is not timed either.  The reference's results are checked against the engine's on
    its legs (``agree``, ``max_abs_diff``).

    Returns
    -------
    dict
        ``legs_per_second``, ``reference_legs_per_second``, ``speedup_vs_reference`` (ratio of
        the two), ``threads``, and the details: seconds, legs, mean steps per leg, steps per
        second and the step-normalised speedup, the warm-up time, the agreement check.
    """
    import numba

    cfg = load_config() if cfg is None else cfg
    n_reference_legs = min(int(n_reference_legs), int(n_engine_legs))
    if n_engine_legs < 1 or n_reference_legs < 0:
        raise ValueError("need at least one engine leg and a non-negative reference count")
    sim = LegSimulator(cfg, threads=threads)
    rngs, actions = random_legs(cfg, n_engine_legs, seed, sim.n_actions)

    # Warm-up on other legs: compiles the kernel (or loads it from numba's cache).
    warm_rngs, warm_actions = random_legs(cfg, 8, [seed, 1], sim.n_actions)
    warm = Scenarios.from_generators(cfg, warm_rngs, 1)
    t0 = time.perf_counter()
    sim.run(BatchState.fresh(cfg, warm), warm, 0, warm_actions)
    warmup_s = time.perf_counter() - t0

    engine_s = 0.0
    steps = np.empty(n_engine_legs, dtype=np.int64)
    failed = np.empty(n_engine_legs, dtype=bool)
    kept: list = []  # the engine's results on the reference's legs
    ref_scenarios: list = []
    for lo in range(0, n_engine_legs, chunk):
        hi = min(lo + chunk, n_engine_legs)
        sc = Scenarios.from_generators(cfg, rngs[lo:hi], 1)
        state = BatchState.fresh(cfg, sc)
        t0 = time.perf_counter()
        out = sim.run(state, sc, 0, actions[lo:hi])
        engine_s += time.perf_counter() - t0
        steps[lo:hi] = out.steps
        failed[lo:hi] = out.failed
        if lo < n_reference_legs:
            k = min(hi, n_reference_legs) - lo
            ref_scenarios.append(sc.subset(np.arange(k)))
            kept += [(state.true_pose[b].copy(), *to_landmark_order(state.mu[b], state.P[b],
                                                                    state.slot_of[b]),
                      int(out.steps[b]), bool(out.failed[b])) for b in range(k)]

    ref_s = 0.0
    ref_steps = 0
    max_diff = 0.0
    agree = True
    motion = OdometryModel.from_config(cfg.noise)
    R = RangeBearingSensor.from_config(cfg.sensor).R
    P0 = np.diag(np.asarray(cfg.mdp.initial_pose_std) ** 2)
    b = 0
    for sc in ref_scenarios:
        for i in range(len(sc)):
            ekf = ReferenceEKF(sc.landmarks.shape[1], motion, R, sc.start[i], P0,
                               cfg.noise.filter_scale)
            t0 = time.perf_counter()
            pose, n, fail, _ = run_leg(cfg, sc.start[i], ekf, sc.landmarks[i], sc.waypoints[i, 0],
                                       int(actions[b]), sim.actions.params, sc.eps_motion[i, 0],
                                       sc.eps_meas[i, 0])
            ref_s += time.perf_counter() - t0
            ref_steps += n
            true_pose, mean, cov, e_steps, e_failed = kept[b]
            agree &= (n == e_steps) and (fail == e_failed)
            d = np.abs(true_pose - pose)
            d[2] = abs(wrap_angle(true_pose[2] - pose[2]))
            seen = ~np.isnan(mean)
            dm = np.abs(mean[seen] - ekf.mu[seen])
            dm[2] = abs(wrap_angle(mean[2] - ekf.mu[2]))
            max_diff = max(max_diff, float(d.max()), float(dm.max()),
                           float(np.abs(cov - ekf.P).max()))
            b += 1

    legs_ps = n_engine_legs / engine_s
    result = {
        "legs_per_second": legs_ps,
        "reference_legs_per_second": n_reference_legs / ref_s if n_reference_legs else None,
        "speedup_vs_reference": legs_ps * ref_s / n_reference_legs if n_reference_legs else None,
        "threads": int(numba.get_num_threads() if threads is None else
                       min(threads, numba.config.NUMBA_NUM_THREADS)),
        "cpu_count": os.cpu_count(),
        "engine_legs": int(n_engine_legs),
        "reference_legs": int(n_reference_legs),
        "batch": int(min(chunk, n_engine_legs)),
        "engine_seconds": engine_s,
        "reference_seconds": ref_s,
        "warmup_seconds": warmup_s,
        "mean_steps_per_leg": float(steps.mean()),
        "reference_mean_steps_per_leg": ref_steps / n_reference_legs if n_reference_legs else None,
        "engine_steps_per_second": float(steps.sum()) / engine_s,
        "reference_steps_per_second": ref_steps / ref_s if n_reference_legs else None,
        "speedup_per_step": (float(steps.sum()) / engine_s) / (ref_steps / ref_s)
        if n_reference_legs else None,
        "failed_fraction": float(failed.mean()),
        "hand_fraction": float(np.mean(actions == HAND)),
        "landmarks": int(cfg.world.landmarks),
        "agree": bool(agree),
        "max_abs_diff": max_diff,
        "seed": seed,
        "numba": numba.__version__,
        "numpy": np.__version__,
    }
    return result
