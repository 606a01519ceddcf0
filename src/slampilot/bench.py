"""``slampilot bench``: a short probe of the engine's speed, measured side by side in one run.

* legs per second of the compiled engine and of the plain NumPy reference on the same random
  legs, their ratio, and a check that the two agree, for the default filter and the textbook
  EKF;
* the cost model (:mod:`slampilot.costmodel`): filter flops per leg counted from the kernel,
  the engine's GFLOP/s on one thread and the machine's measured rate on the same operation;
* decisions per second of a four-step policy, one state at a time and batched;
* the projected wall time of the paper's four-step training from those rates.

The full harness (cost model with flops counted from the kernel, the machine's measured peak,
chunk timings of every PSDP step, concurrency) is ``benchmarks/engine.py`` in the repository;
``docs/benchmarks.md`` has the figures and the commands behind them.
"""

from __future__ import annotations

import os
import time

import numpy as np

from .checks import check_count
from .config import Config
from .errors import ArgumentError
from .learning.policy import Policy
from .learning.psdp import fit_step, legs_per_step, n_chunks, step_chunk
from .models.ekf import to_landmark_order
from .models.follower import HAND
from .models.geometry import wrap_angle
from .models.motion import OdometryModel
from .models.reference import ReferenceEKF, run_leg
from .models.sensor import RangeBearingSensor
from .models.world import sample_pose, sample_waypoints
from .sim import BatchState, LegSimulator, Scenarios, memory
from .sim.threads import numba_threads


def random_legs(cfg: Config, n: int, seed, n_actions: int):
    """``n`` random first legs: a child seed per leg (so leg ``i`` depends only on ``seed`` and
    ``i``) and an action per leg, uniform over the hand controller (-1) and ``0..n_actions-1``.

    Returns the per-leg generators (draw the :class:`Scenarios` from them in chunks, which keeps
    the noise streams, about 0.1 MB per leg at the default config, from all being in memory at
    once) and the actions.
    """
    n = check_count("n", n, 0)
    check_count("n_actions", n_actions, 1)
    ss = np.random.SeedSequence(seed)
    leg_ss, action_ss = ss.spawn(2)
    rngs = [np.random.default_rng(c) for c in leg_ss.spawn(n)]
    actions = np.random.default_rng(action_ss).integers(HAND, n_actions, n)
    return rngs, actions


LEG_BOOKKEEPING_BYTES = 2048
"""Bytes :func:`bench_legs` holds per leg before it runs (its generator and action), rounded
up from a measured 1.1 kB."""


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

    cfg = Config() if cfg is None else cfg
    check_count("n_engine_legs", n_engine_legs, 1)
    check_count("n_reference_legs", n_reference_legs, 0)
    check_count("chunk", chunk, 1)
    n_reference_legs = min(int(n_reference_legs), int(n_engine_legs))
    # A generator per leg is drawn up front (about 1.1 kB each), so the count is bounded by the
    # memory limit like every other allocation of a run.
    memory.check(LEG_BOOKKEEPING_BYTES * int(n_engine_legs),
                 f"the bookkeeping of {int(n_engine_legs)} benchmark legs", "--legs")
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
            ref_scenarios.append(sc.subset(np.arange(k)).as_tables(cfg))  # what it reads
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
                               cfg.noise.filter_scale, kind=cfg.filter.kind)
            t0 = time.perf_counter()
            pose, n, fail, _ = run_leg(cfg, sc.start_true[i], ekf, sc.landmarks[i],
                                       sc.waypoints[i, 0],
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
        "threads": int(numba_threads() if threads is None else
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


def decision_states(cfg: Config, n: int, seed) -> tuple[np.ndarray, np.ndarray]:
    """``n`` decision states as the policy meets them at a leg's start: a uniform pose and the
    next ``cfg.lookahead`` waypoints drawn like the scenarios' (no noise streams are drawn, so
    10,000 states cost nothing). Returns poses (n, 3) and waypoints (n, k, 2)."""
    rng = np.random.default_rng(seed)
    k, W = cfg.lookahead, cfg.world.size
    poses = np.empty((n, 3))
    wps = np.empty((n, k, 2))
    for i in range(n):
        poses[i] = sample_pose(rng, W)
        wps[i] = sample_waypoints(rng, poses[i], k, cfg.mdp.min_leg, cfg.mdp.max_leg, W)
    return poses, wps


def bench_decisions(policy, n_single: int = 2000, n_batch: int = 10000, seed: int = 0,
                    repeats: int = 3) -> dict:
    """Decisions per second of ``policy``: ``Policy.act`` one state at a time (every call timed
    alone; the median is ``decision_ms``) and ``Policy.act_batch`` on ``n_batch`` states at once
    (best of ``repeats``; ``batched_decisions_per_second``). Both decide with ``pi_1``; the
    compiled SVM kernel runs on one core. Its first call (compilation or cache load) is not
    timed."""
    for name, v in (("n_single", n_single), ("n_batch", n_batch), ("repeats", repeats)):
        check_count(name, v, 1)
    poses, wps = decision_states(policy.config, max(n_single, n_batch), [seed, 7])
    policy.act(poses[0], wps[0])  # warm-up: compile or load the SVM kernel
    policy.act_batch(poses[:8], wps[:8])
    single = np.empty(n_single)
    for i in range(n_single):
        t0 = time.perf_counter()
        policy.act(poses[i], wps[i])
        single[i] = time.perf_counter() - t0
    batch = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        policy.act_batch(poses[:n_batch], wps[:n_batch])
        batch.append(time.perf_counter() - t0)
    step = policy.steps[0]
    best = min(batch)
    return {
        "decision_ms": float(np.median(single)) * 1e3,
        "decision_ms_p10_p90": [float(np.percentile(single, 10)) * 1e3,
                                float(np.percentile(single, 90)) * 1e3],
        "single_decisions": int(n_single),
        "batched_decisions_per_second": n_batch / best,
        "batch_states": int(n_batch),
        "batch_seconds": batch,
        "batched_us_per_decision": best / n_batch * 1e6,
        "support_vectors": step.n_support_vectors,
        "classes": step.n_classes,
        "features": step.n_features,
    }


PAPER_T = 4


def paper_config(cfg: Config | None = None, m1: int | None = None,
                 chunk: int | None = None) -> Config:
    """The paper's four-step training config (``configs/paper.toml`` = the defaults, with
    ``psdp.horizon = 4``), optionally with another ``m1`` or ``psdp.chunk``."""
    cfg = Config() if cfg is None else cfg
    psdp = {"horizon": PAPER_T}
    # Passed as given: the config refuses 2.7 or True, which int() would make 2 or 1.
    if m1 is not None:
        psdp["m1"] = m1
    if chunk is not None:
        psdp["chunk"] = chunk
    return cfg.replace(psdp=psdp)


def protocol_counts(cfg4: Config) -> dict:
    """Legs, batched decisions and SVM fits of PSDP on ``cfg4``:
    legs = sum_t m1 A m2 (T - t + 1), decisions = sum_t m1 A m2 (T - t), T fits."""
    T, m1, m2, A = cfg4.psdp.horizon, cfg4.psdp.m1, cfg4.psdp.m2, cfg4.n_actions
    return {"T": T, "m1": m1, "m2": m2, "actions": A,
            "legs": int(sum(legs_per_step(cfg4, t) for t in range(1, T + 1))),
            "legs_per_step": {str(t): int(legs_per_step(cfg4, t)) for t in range(1, T + 1)},
            "decisions": int(sum(m1 * A * m2 * (T - t) for t in range(1, T + 1))),
            "fits": T}


def representative_policy(cfg: Config | None = None, m1: int = 1000, threads: int | None = 1,
                          progress=None):
    """A representative four-step policy: PSDP's last step ``t = T = 4`` of the paper's config
    (1-leg rollouts of all actions from ``m1`` start states, 12 features), trained with
    ``psdp.step_chunk`` and ``psdp.fit_step``, its classifier used for all four steps.

    The chunks run one after another on ``threads`` numba threads (default 1), so their times
    are also the single-thread chunk rate of step ``t = 4``.

    Returns
    -------
    (Policy, dict)
        The policy and the figures: seconds for the rollouts and for the SVM fit, per-chunk
        seconds, support vectors and classes.
    """
    cfg4 = paper_config(cfg, m1=m1)
    T = cfg4.psdp.horizon
    results, chunk_s = [], []
    t_all = time.perf_counter()
    for c in range(n_chunks(cfg4)):
        t0 = time.perf_counter()
        results.append(step_chunk(cfg4, T, c, [], threads))
        chunk_s.append(time.perf_counter() - t0)
        if progress is not None and ((c + 1) % 10 == 0 or c + 1 == n_chunks(cfg4)):
            progress(f"representative policy: chunk {c + 1}/{n_chunks(cfg4)}")
    import_sklearn()
    t0 = time.perf_counter()
    clf, labels = fit_step(cfg4, results)
    fit_s = time.perf_counter() - t0
    total_s = time.perf_counter() - t_all
    legs = sum(r.legs for r in results)
    info = {
        "source": f"trained: PSDP step t={T} of the T={T} paper config, m1={m1}",
        "m1": int(m1),
        "threads": threads,
        "seconds": total_s,
        "rollout_seconds": float(sum(chunk_s)),
        "fit_seconds": fit_s,
        "legs": int(legs),
        "chunks": len(chunk_s),
        "chunk_states": int(cfg4.psdp.chunk),
        "chunk_seconds": chunk_s,
        "support_vectors": clf.n_support_vectors,
        "classes": clf.n_classes,
        "distinct_labels": int(np.unique(labels).size),
    }
    return Policy(cfg4, [clf] * T), info


def import_sklearn() -> None:
    """Import scikit-learn's SVC before a fit is timed (about a second, once per process)."""
    from sklearn.svm import SVC  # noqa: F401


def projected_from_rates(cfg4: Config, legs_ps: float, decisions_ps: float, fit_s: float,
                         cores: int) -> dict:
    """Projected wall time of PSDP on ``cfg4``: its legs at ``legs_ps`` (all threads), its
    batched decisions at ``decisions_ps`` per core over ``cores`` cores, and ``T`` SVM fits of
    ``fit_s`` each.  Leaves out drawing the start states and noise, and the slower later legs
    (``benchmarks/engine.py`` also projects from real chunk times)."""
    for name, v in (("legs_ps", legs_ps), ("decisions_ps", decisions_ps)):
        if not (isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
                and np.isfinite(v) and v > 0):
            raise ArgumentError(name, f"must be a finite rate > 0, got {v!r}")
    if not (isinstance(fit_s, (int, float, np.integer, np.floating)) and np.isfinite(fit_s)
            and fit_s >= 0):
        raise ArgumentError("fit_s", f"must be finite seconds >= 0, got {fit_s!r}")
    check_count("cores", cores, 1)
    c = protocol_counts(cfg4)
    parts = {"legs": c["legs"] / legs_ps, "decisions": c["decisions"] / (decisions_ps * cores),
             "fits": c["T"] * fit_s}
    return {"counts": c, "cores": cores, "fit_seconds_each": fit_s,
            "seconds": float(sum(parts.values())), "parts_s": parts}


def run_bench(cfg: Config | None = None, policy=None, legs: int = 4000,
              reference_legs: int = 100, quick: bool = False, seed: int = 0,
              progress=None) -> dict:
    """Everything ``slampilot bench`` measures, in one run (see the module's text).

    Parameters
    ----------
    policy : Policy, optional
        The policy whose decisions are timed (default: :func:`representative_policy`, m1 = 1000,
        or 200 with ``quick``).
    legs, reference_legs : int
        Legs of the engine, and how many of the same ones the reference drives.
    progress : callable, optional
        ``progress(message)`` before each stage.
    """
    import numba

    say = progress or (lambda msg: None)
    cfg = Config() if cfg is None else cfg
    cores = os.cpu_count() or 1
    t_start = time.perf_counter()
    say("legs: engine and reference")
    legs_r = bench_legs(cfg, legs, reference_legs, seed)
    say("legs: the textbook filter on the same legs, engine and reference")
    old = cfg.replace(filter={"kind": "ekf", "sense_at_start": False})
    textbook_r = bench_legs(old, legs, reference_legs, seed)
    textbook = textbook_r["legs_per_second"]
    default_again = bench_legs(cfg, legs, 0, seed)["legs_per_second"]
    filters = {"default": {"kind": cfg.filter.kind, "sense_at_start": cfg.filter.sense_at_start,
                           "legs_per_second": default_again},
               "textbook": {"kind": "ekf", "sense_at_start": False,
                            "legs_per_second": textbook,
                            "reference_legs_per_second": textbook_r["reference_legs_per_second"],
                            "speedup_vs_reference": textbook_r["speedup_vs_reference"],
                            "agree": textbook_r["agree"],
                            "max_abs_diff": textbook_r["max_abs_diff"]},
               "cost_ratio": textbook / default_again}
    say("cost model: flops per leg against the machine's rate, one thread")
    from .costmodel import bench_cost_model, machine_rates  # it imports this module

    rates = machine_rates(quick=True)
    cost = {}
    for name, c in (("default", cfg), ("textbook", old)):
        cm = bench_cost_model(c, n_legs=300 if quick else 1000, seed=seed, later_legs=0,
                              rates=rates, repeats=2)
        cost[name] = {k: cm[k] for k in ("flops_per_leg", "achieved_gflops",
                                         "engine_legs_per_second", "mean_n_at_update",
                                         "updates_per_step", "peak_gflops_per_core",
                                         "fraction_of_peak", "fraction_of", "seen_check")}
    cost["machine"] = rates
    if policy is None:
        say("training the representative four-step policy")
        policy, pol_info = representative_policy(cfg, m1=200 if quick else 1000, threads=1,
                                                 progress=say)
        fit_s = pol_info["fit_seconds"] * (1000 / pol_info["m1"]) ** 2
    else:
        pol_info = {"source": "file", "horizon": policy.horizon}
        fit_s = float("nan")
    say("decisions")
    dec = bench_decisions(policy, n_single=300 if quick else 2000, n_batch=10000)
    say("exploration: one leg and one planner decision")
    from .exploration.timing import bench_exploration
    exploration = bench_exploration(cfg, budget_m=40.0 if quick else 100.0)
    proj = projected_from_rates(paper_config(cfg), legs_r["legs_per_second"],
                                dec["batched_decisions_per_second"],
                                0.0 if not np.isfinite(fit_s) else fit_s, cores)
    return {
        "legs_per_second": legs_r["legs_per_second"],
        "reference_legs_per_second": legs_r["reference_legs_per_second"],
        "speedup_vs_reference": legs_r["speedup_vs_reference"],
        "decision_ms": dec["decision_ms"],
        "batched_decisions_per_second": dec["batched_decisions_per_second"],
        "projected_paper_T4_s": proj["seconds"],
        "legs": legs_r,
        "filters": filters,
        "cost_model": cost,
        "decisions": dec,
        "policy": pol_info,
        "policy_horizon": policy.horizon,
        "protocol": proj,
        "exploration": exploration,
        "quick": bool(quick),
        "cpu_count": cores,
        "numba_threads": int(numba_threads()),
        "wall_seconds": time.perf_counter() - t_start,
    }
