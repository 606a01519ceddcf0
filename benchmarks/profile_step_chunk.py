"""Where one PSDP step's chunks spend their time: cProfile of ``psdp.step_chunk`` on one thread
(issue 16: is the four-step protocol the engine's, the decisions' or Python's?).

    python benchmarks/profile_step_chunk.py T4.policy [--step 1] [--chunks 3]

``T4.policy`` is a trained multi-step policy (``slampilot train --set psdp.horizon=4 --out
T4.policy``): its config is the run's, and its steps after ``--step`` are the later policies
the step's roll-outs follow.  One chunk is run first (the kernels load); then ``--chunks``
chunks are profiled, and the functions with the most time of their own are printed.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

from slampilot.learning.policy import Policy
from slampilot.learning.psdp import step_chunk


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy")
    ap.add_argument("--step", type=int, default=1)
    ap.add_argument("--chunks", type=int, default=3)
    args = ap.parse_args()
    pol = Policy.load(args.policy)
    cfg, t = pol.config, args.step
    if not 1 <= t <= pol.horizon:
        raise SystemExit(f"--step must be between 1 and the policy's horizon {pol.horizon}")
    later = list(pol.steps[t:])
    step_chunk(cfg, t, 0, later, 1)
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    legs = sum(step_chunk(cfg, t, c, later, 1).legs for c in range(1, 1 + args.chunks))
    prof.disable()
    wall = time.perf_counter() - t0
    print(f"PSDP step {t} of {pol.horizon}: {args.chunks} chunks, {legs} legs in {wall:.2f} s "
          f"({legs / wall:.0f} legs/s on one thread)")
    pstats.Stats(prof).sort_stats("tottime").print_stats(12)
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
