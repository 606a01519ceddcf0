"""Legs per second of legs that start after k hand-driven legs, one numba thread.

    python benchmarks/rolled_in_legs.py [--kind inekf|ekf] [--legs 1000]

PSDP's step t starts from the states the robot reaches after t - 1 legs (``psdp.start_states =
"hand_rollin"``, the default): its filters carry a partly built map, so each update is larger
than a fresh filter's. ``--legs`` random scenarios (``slampilot.bench``'s kind) are driven 0 to 3
legs by the hand controller; from each of those states the same random spline actions are timed
(best of 3), with the mean number of landmarks the filters had mapped when the timed leg began.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from slampilot.bench import random_legs
from slampilot.config import Config
from slampilot.sim import BatchState, LegSimulator, Scenarios


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--kind", choices=("inekf", "ekf"), default="inekf")
    p.add_argument("--legs", type=int, default=1000)
    args = p.parse_args(argv)
    if args.legs < 1:
        p.error("--legs must be >= 1")
    cfg = Config()
    if args.kind == "ekf":
        cfg = cfg.replace(filter={"kind": "ekf", "sense_at_start": False})
    sim = LegSimulator(cfg, threads=1)
    n = args.legs
    rngs, actions = random_legs(cfg, n, 0, sim.n_actions)
    sc = Scenarios.from_generators(cfg, rngs, 4)
    state = BatchState.fresh(cfg, sc)
    sim.run(state.take(np.arange(n)), sc, 0, actions)  # compile or load the kernel: not timed
    for k in range(4):
        best = float("inf")
        for _ in range(3):
            trial = state.take(np.arange(n))
            t0 = time.perf_counter()
            sim.run(trial, sc, k, actions)
            best = min(best, time.perf_counter() - t0)
        print(f"{args.kind}: after {k} hand legs ({state.n_seen.mean():.1f} landmarks mapped): "
              f"{n / best:,.0f} legs/s")
        sim.run(state, sc, k, np.full(n, -1))
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
