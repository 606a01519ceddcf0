"""When a one-step ``slampilot train`` does what (issue 16: where its wall time goes).

    python benchmarks/train_timeline.py [--runs 2] [--start-method spawn|fork [--parallel-first]]
                                        [--set KEY=VALUE ...]

Runs ``slampilot.learning.training.train`` (2 local worker processes, as the command) with a
progress callback that stamps every report, and prints, from this script's start: the imports,
the first report (the workers spawned and scikit-learn imported: nothing has been computed yet),
the first finished chunk, the last one, and the end (the SVM fit and the policy written).

``--start-method fork`` starts the workers by forking this process instead of spawning fresh
interpreters (the package always spawns): an experiment on what the workers' own start-up costs.
It is safe here only because this process has run no parallel numba kernel, whose GNU OpenMP
threads a forked child cannot survive: ``--parallel-first`` runs one leg on the engine here
before training, and the forked workers then die at once (the reason the package spawns).
"""

from __future__ import annotations

import time

T0 = time.perf_counter()

import argparse  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
from concurrent.futures.process import BrokenProcessPool  # noqa: E402
from pathlib import Path  # noqa: E402

from slampilot.config import load_config  # noqa: E402
from slampilot.learning.training import train  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--start-method", choices=("spawn", "fork"), default="spawn")
    ap.add_argument("--parallel-first", action="store_true",
                    help="run one leg on the engine (numba's threads) in this process first")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    if args.parallel_first:
        import numpy as np

        from slampilot.config import Config
        from slampilot.sim import BatchState, LegSimulator, Scenarios

        one = Config()
        sc = Scenarios.sample(one, 0, 1, 1)
        LegSimulator(one).run(BatchState.fresh(one, sc), sc, 0, np.zeros(1, dtype=np.int64))
    if args.start_method == "fork":
        import multiprocessing

        get_context = multiprocessing.get_context  # the executor asks it for "spawn"
        multiprocessing.get_context = lambda method=None: get_context("fork")
    cfg = load_config(None, args.overrides)
    imported = time.perf_counter() - T0
    print(f"imports done at {imported:.2f} s")
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.runs):
            marks = []
            t0 = time.perf_counter()
            try:
                train(cfg, Path(tmp) / f"run{r}.policy",
                      callback=lambda p: marks.append((time.perf_counter() - t0, p.done)))
            except BrokenProcessPool:
                sys.stderr.write(f"train_timeline.py: run {r + 1}: a worker died "
                                 f"({time.perf_counter() - t0:.2f} s after train's call)\n")
                return 1
            end = time.perf_counter() - t0
            first_chunk = next(t for t, done in marks if done > 0)
            last_chunk = min(t for t, done in marks if done == marks[-1][1])
            print(f"run {r + 1}, from train's call: first report {marks[0][0]:.2f} s, first "
                  f"chunk done {first_chunk:.2f} s, last chunk done {last_chunk:.2f} s, end "
                  f"{end:.2f} s ({marks[-1][1]} legs)")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
