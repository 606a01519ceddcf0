"""What a leg's first look and plan cost against the whole leg (issue 16: is sharing the first
look among a start state's 160 actions worth building?)

    python benchmarks/first_look_share.py [--rounds 3]

PSDP's first step starts each of 1,000 start states' 160 legs from the same fresh filter, so the
first look from the start pose (and nothing else of a leg) is the same for all 160.  This times,
on one numba thread and alternately, one chunk's 4,000 legs (25 start states x 160 actions, as
``slampilot train`` runs them) and the same legs with each waypoint moved onto the start
estimate, which end after their first look and plan: the second over the first is the most a
shared first look could save.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from slampilot.config import Config
from slampilot.learning.psdp import sample_start_states
from slampilot.sim import BatchState, LegSimulator


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    cfg = Config()
    n = cfg.psdp.chunk
    sc = sample_start_states(cfg, 1, 0, n)
    sim = LegSimulator(cfg, threads=1)
    A = sim.n_actions
    start = BatchState.fresh(cfg, sc, np.arange(n))
    arrived = dataclasses.replace(sc, waypoints=sc.waypoints.copy())
    arrived.waypoints[:, 0] = start.estimate[:, :2]
    rows, actions = np.repeat(np.arange(n), A), np.tile(np.arange(A), n)

    def run(s):
        st = start.take(rows)
        st.scenario = np.repeat(np.arange(n), A)
        t0 = time.perf_counter()
        out = sim.run(st, s, 0, actions)
        return time.perf_counter() - t0, out

    run(sc), run(arrived)  # load the kernel
    best_full = best_look = np.inf
    for r in range(args.rounds):
        (full, out), (look, out0) = run(sc), run(arrived)
        best_full, best_look = min(best_full, full), min(best_look, look)
        print(f"round {r + 1}: {len(rows)} legs {full * 1e3:.1f} ms ({out.steps.mean():.1f} "
              f"steps a leg); first look and plan only {look * 1e3:.1f} ms "
              f"({out0.steps.mean():.1f} steps): {look / full:.3f}")
    print(f"best of {args.rounds}: {best_look / best_full:.3f} of a leg's time")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
