"""What LegSimulator.run's input checks cost against the legs they guard.

    python benchmarks/input_checks.py [--rounds 3]

``run`` checks its scenarios (``Scenarios.check``: shapes, dtypes, and the world's values --
starts, landmarks, waypoints, obstacles -- finite) and its state against them (``BatchState.check``: shapes, dtypes and index ranges, O(pairs x landmarks)) before the
compiled kernel, which does no bounds checks.  This times both checks on one PSDP chunk of the
default config (25 start states x 161 controllers, as ``slampilot train`` runs them) and the
chunk's legs on one numba thread, best of ``--rounds``.
"""

from __future__ import annotations

import argparse
import time
import timeit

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
    A = sim.n_actions + 1  # the hand controller too
    rows, actions = np.repeat(np.arange(n), A), np.tile(np.arange(-1, A - 1), n)
    start = BatchState.fresh(cfg, sc, rows)
    checks = min(timeit.repeat(lambda: (sc.check(), start.check(sc)), number=200,
                               repeat=args.rounds)) / 200
    sim.run(start.take(np.arange(len(rows))), sc, 0, actions)  # load the kernel
    legs = np.inf
    for _ in range(args.rounds):
        st = start.take(np.arange(len(rows)))
        t0 = time.perf_counter()
        sim.run(st, sc, 0, actions)
        legs = min(legs, time.perf_counter() - t0)
    print(f"{len(rows)} legs: {legs * 1e3:.1f} ms on one thread; the checks {checks * 1e6:.1f} "
          f"us, {100 * checks / legs:.3f} % of it")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
