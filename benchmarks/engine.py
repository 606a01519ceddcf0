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

from slampilot.bench import (PAPER_T, import_sklearn, bench_decisions, bench_legs,
                             paper_config, protocol_counts, representative_policy)
from slampilot.cli.render import legs_lines
from slampilot.costmodel import bench_cost_model
from slampilot.config import Config, load_config
from slampilot.learning.psdp import fit_step, n_chunks, step_chunk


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
    from _script import run_script

    run_script(main)
