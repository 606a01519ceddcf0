"""Legs per second of the Gymnasium vector environment against the raw engine, side by side.

``python benchmarks/env_speed.py [--envs 256] [--legs 20000] [--horizon 1]
[--streams tables|counter] [--json OUT]``

In one run, on the same episodes (sub-environment ``i`` seeded ``seed + i``, random spline
actions from one seeded Generator), these loops drive ``--legs`` legs:

* ``engine_kernel``: ``LegSimulator.run`` alone on tables-layout scenarios drawn beforehand
  (what ``slampilot bench`` times: drawing the noise is not timed);
* ``engine_kernel_counter`` (with ``--streams counter``): the same on counter-noise scenarios
  drawn beforehand (the kernel computes the normals it reads);
* ``engine``: the raw engine doing the environment's work without its interface, with the
  environment's noise layout: draw each episode's scenarios (``Scenarios.from_generators``),
  fresh filters, ``run`` per leg, the features of the next observation;
* ``vector_env``: ``LegVectorEnv.step`` with autoreset, info metrics and all, with
  ``noise.streams`` set to ``--streams``.

Each loop runs once untimed first (compilation, caches), then they alternate ``--repeats``
times and the best time of each is kept.  The figure of merit is
``vector_env / engine_kernel`` (the issue asks >= 0.5) and ``vector_env / engine``.  Another
timing draws only the standard normals of the same legs' tables on one thread; spread over the
kernel's threads and added to the kernel's time, it bounds what any environment whose episodes
are the tables layout's trials can reach against the kernel alone.
"""

from __future__ import annotations

import argparse
import os
import time

import numba
import numpy as np

from slampilot.config import Config
from slampilot.sim.scenarios import trial_seed
from slampilot.models.features import features
from slampilot.sim import BatchState, LegSimulator, Scenarios


def episode_rngs(seed: int, n_envs: int, episode: int, n: int):
    return [np.random.default_rng(trial_seed(seed + i, n, episode)) for i in range(n_envs)]


def actions_for(rng, rounds: int, n_envs: int, A: int) -> np.ndarray:
    return rng.integers(0, A, size=(rounds, n_envs))


def run_kernel(cfg, sim, pre, acts, T):
    t0 = time.perf_counter()
    for e, sc in enumerate(pre):
        state = BatchState.fresh(cfg, sc)
        for leg in range(T):
            sim.run(state, sc, leg, acts[e * T + leg])
    return time.perf_counter() - t0


def run_engine(cfg, sim, seed, n_envs, episodes, acts, T, n):
    k = cfg.lookahead
    t0 = time.perf_counter()
    for e in range(episodes):
        sc = Scenarios.from_generators(cfg, episode_rngs(seed, n_envs, e, n), T,
                                       extra_waypoints=k - 1, n_landmarks=n)
        state = BatchState.fresh(cfg, sc)
        features(state.estimate, sc.waypoints[:, 0:k])
        for leg in range(T):
            sim.run(state, sc, leg, acts[e * T + leg])
            last = min(leg + 1, sc.waypoints.shape[1] - k)
            features(state.estimate, sc.waypoints[:, last:last + k])
    return time.perf_counter() - t0


def run_normals(sc, legs: int, T: int) -> float:
    """Seconds to draw only the standard normals of ``legs`` legs' noise streams (the sizes of
    ``sc``'s, one Generator on one thread): the floor under any episode that must be one of
    ``evaluate``'s trials, whose streams are drawn whole whatever the leg's length."""
    per_episode = sc.eps_meas[0].size + sc.eps_motion[0].size
    out = np.empty(per_episode)
    g = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(-(-legs // T)):
        g.standard_normal(out=out)
    return time.perf_counter() - t0


def run_env(vec, seed, acts):
    t0 = time.perf_counter()
    vec.reset(seed=seed)
    for a in acts:
        vec.step(a)
    return time.perf_counter() - t0


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=256)
    ap.add_argument("--legs", type=int, default=20000)
    ap.add_argument("--horizon", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--streams", choices=("tables", "counter"), default="tables",
                    help="the environment's noise layout (noise.streams)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    from slampilot.envs import LegVectorEnv

    cfg = Config().with_overrides([f"psdp.horizon={args.horizon}"])
    env_cfg = cfg.with_overrides([f"noise.streams={args.streams}"])
    T, B, n = args.horizon, args.envs, cfg.world.landmarks
    episodes = max(1, args.legs // (B * T))
    legs = episodes * B * T
    sim = LegSimulator(cfg)
    acts = actions_for(np.random.default_rng(args.seed), episodes * T, B, sim.n_actions)

    def predraw(c):
        return [Scenarios.from_generators(c, episode_rngs(args.seed, B, e, n), T,
                                          extra_waypoints=c.lookahead - 1, n_landmarks=n)
                for e in range(episodes)]

    pre = predraw(cfg)
    counter = args.streams == "counter"
    pre_counter = predraw(env_cfg) if counter else None
    vec = LegVectorEnv(B, config=env_cfg)
    # Warm-up: compile / load every kernel outside the timings.
    run_kernel(cfg, sim, pre[:1], acts, T)
    if counter:
        run_kernel(env_cfg, sim, pre_counter[:1], acts, T)
    run_engine(env_cfg, sim, args.seed, B, 1, acts, T, n)
    run_env(vec, args.seed, acts[:T])
    load_before = os.getloadavg()[0]
    best = {"engine_kernel": np.inf, "engine": np.inf, "vector_env": np.inf,
            "normals_only_one_thread": np.inf}
    if counter:
        best["engine_kernel_counter"] = np.inf
    for _ in range(args.repeats):
        best["normals_only_one_thread"] = min(best["normals_only_one_thread"],
                                              run_normals(pre[0], legs, T))
        best["engine_kernel"] = min(best["engine_kernel"], run_kernel(cfg, sim, pre, acts, T))
        if counter:
            best["engine_kernel_counter"] = min(best["engine_kernel_counter"],
                                                run_kernel(env_cfg, sim, pre_counter, acts, T))
        best["engine"] = min(best["engine"], run_engine(env_cfg, sim, args.seed, B, episodes,
                                                        acts, T, n))
        best["vector_env"] = min(best["vector_env"], run_env(vec, args.seed, acts))
    rates = {k: legs / v for k, v in best.items()}
    res = {"config": {"horizon": T, "num_envs": B, "landmarks": n, "streams": args.streams},
           "legs": legs,
           "repeats": args.repeats, "seconds": best, "legs_per_second": rates,
           "vector_env_over_engine_kernel": rates["vector_env"] / rates["engine_kernel"],
           "vector_env_over_engine": rates["vector_env"] / rates["engine"],
           # The best an environment can do that draws evaluate's streams: the draws spread
           # perfectly over the kernel's threads and then the kernel, one after the other.
           "draw_bound_over_engine_kernel": (1.0 / (1.0 + rates["engine_kernel"] / (
               rates["normals_only_one_thread"] * numba.get_num_threads()))),
           "load_before": load_before, "load_after": os.getloadavg()[0]}
    print(f"T={T}, {B} sub-environments, {legs} legs, best of {args.repeats} "
          f"(load {load_before:.1f} -> {res['load_after']:.1f})")
    for k, v in rates.items():
        print(f"  {k:14s} {v:10,.0f} legs/s")
    print(f"  vector env / engine kernel: {res['vector_env_over_engine_kernel']:.2f}")
    print(f"  vector env / engine:        {res['vector_env_over_engine']:.2f}")
    if counter:
        res["vector_env_over_engine_kernel_counter"] = (rates["vector_env"]
                                                        / rates["engine_kernel_counter"])
        res["engine_kernel_counter_over_engine_kernel"] = (rates["engine_kernel_counter"]
                                                           / rates["engine_kernel"])
        print(f"  vector env / engine kernel on counter noise: "
              f"{res['vector_env_over_engine_kernel_counter']:.2f}")
        print(f"  engine kernel, counter noise / tables: "
              f"{res['engine_kernel_counter_over_engine_kernel']:.2f}")
    print(f"  bound from the draws alone / engine kernel: "
          f"{res['draw_bound_over_engine_kernel']:.2f}")
    if args.json:
        from slampilot.errors import SlampilotError
        from slampilot.fileio import atomic_write_json, describe_os_error

        try:
            atomic_write_json(args.json, res)  # whole or not at all
        except OSError as exc:
            raise SystemExit(f"env_speed: cannot write {args.json}: {describe_os_error(exc)}")
        except SlampilotError as exc:
            raise SystemExit(f"env_speed: {exc}")
    return res


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
