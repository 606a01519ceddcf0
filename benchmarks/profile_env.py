"""Where the vector environment's time goes: a cProfile of ``LegVectorEnv.step``.

``python benchmarks/profile_env.py [--envs 256] [--steps 40] [--horizon 1]
[--streams tables|counter] [--top 20]``

Steps the vector environment ``--steps`` times with random spline actions (one untimed step
first, to compile or load the kernels) under cProfile, and prints the functions by cumulative
time: the kernel (``run_legs_kernel``), the info's metrics (``BatchState.metrics``), the
episodes' making (``EpisodeBatch.begin``) and the rest.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats

import numpy as np

from slampilot.config import Config


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=256)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--horizon", type=int, default=1)
    ap.add_argument("--streams", choices=("tables", "counter"), default="counter")
    ap.add_argument("--top", type=int, default=20)
    args = ap.parse_args(argv)
    from slampilot.envs import LegVectorEnv

    cfg = Config().with_overrides([f"psdp.horizon={args.horizon}",
                                   f"noise.streams={args.streams}"])
    vec = LegVectorEnv(args.envs, config=cfg)
    acts = np.random.default_rng(0).integers(0, vec.batch.n_actions,
                                             size=(args.steps, args.envs))
    vec.reset(seed=0)
    vec.step(acts[0])
    prof = cProfile.Profile()
    prof.enable()
    vec.reset(seed=0)
    for a in acts:
        vec.step(a)
    prof.disable()
    print(f"{args.steps} steps of {args.envs} sub-environments, T = {args.horizon}, "
          f"{args.streams} noise")
    pstats.Stats(prof).sort_stats("cumulative").print_stats(args.top)


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
