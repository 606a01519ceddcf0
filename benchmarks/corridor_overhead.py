"""What the obstacle and corridor checks cost the engine when they are off.

    python benchmarks/corridor_overhead.py --baseline PATH_TO_OTHER_SRC [--rounds 5] [--legs 3000]

Times the same seeded legs (the default config, no obstacles, random actions among the hand
controller and every spline) with this checkout's engine and with the engine of another
checkout's ``src`` (e.g. the commit before obstacles existed), in separate processes,
alternating baseline and this one for ``--rounds`` rounds so that a load change on the machine
hits both; and, in this checkout, the same legs with the corridor check on (penalty 0).  Each
process prints its legs/s and a SHA-256 of every result (states and rewards): equal hashes mean
the results are the same bit for bit.  Writes ``benchmarks/results/corridor_overhead.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import hashlib, json, sys, time
import numpy as np
from slampilot import BatchState, Config, LegSimulator, Scenarios
legs, corridors = int(sys.argv[1]), sys.argv[2] == "1"
cfg = Config()
sim = LegSimulator(cfg, corridors=True) if corridors else LegSimulator(cfg)
sc = Scenarios.sample(cfg, seed=2024, count=legs, legs=1)
actions = np.random.default_rng(7).integers(-1, 160, legs)
warm = BatchState.fresh(cfg, sc.subset(np.arange(50)))
sim.run(warm, sc.subset(np.arange(50)), 0, actions[:50])
best = float("inf")
for _ in range(3):
    state = BatchState.fresh(cfg, sc)
    t0 = time.perf_counter()
    out = sim.run(state, sc, 0, actions)
    best = min(best, time.perf_counter() - t0)
h = hashlib.sha256()
for a in (state.mu, state.P, state.true_pose, out.reward, out.steps):
    h.update(np.ascontiguousarray(a).tobytes())
print(json.dumps({"legs_per_second": legs / best, "sha256": h.hexdigest()}))
"""


def _run(src: Path, legs: int, corridors: bool) -> dict:
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = subprocess.run([sys.executable, "-c", CHILD, str(legs), "1" if corridors else "0"],
                         env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", required=True, help="the other checkout's src folder")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--legs", type=int, default=3000)
    args = ap.parse_args(argv)
    here = ROOT / "src"
    rounds = []
    for r in range(args.rounds):
        base = _run(Path(args.baseline), args.legs, False)
        this = _run(here, args.legs, False)
        on = _run(here, args.legs, True)
        rounds.append({"baseline": base, "this": this, "corridor_check_on": on})
        sys.stderr.write(f"round {r + 1}: baseline {base['legs_per_second']:.0f}, this "
                         f"{this['legs_per_second']:.0f}, check on {on['legs_per_second']:.0f} "
                         f"legs/s\n")
    ratio = [x["this"]["legs_per_second"] / x["baseline"]["legs_per_second"] for x in rounds]
    ratio_on = [x["corridor_check_on"]["legs_per_second"] / x["baseline"]["legs_per_second"]
                for x in rounds]
    res = {"command": "python benchmarks/corridor_overhead.py --baseline BASELINE_SRC "
                      f"--rounds {args.rounds} --legs {args.legs}",
           "legs": args.legs, "rounds": rounds,
           "ratio_this_over_baseline": {"median": statistics.median(ratio),
                                        "min": min(ratio), "max": max(ratio)},
           "ratio_check_on_over_baseline": {"median": statistics.median(ratio_on),
                                            "min": min(ratio_on), "max": max(ratio_on)},
           "identical_results": all(x["this"]["sha256"] == x["baseline"]["sha256"]
                                    == x["corridor_check_on"]["sha256"] for x in rounds)}
    from slampilot.fileio import atomic_write_json
    atomic_write_json(ROOT / "benchmarks" / "results" / "corridor_overhead.json", res)
    print(json.dumps({k: res[k] for k in ("ratio_this_over_baseline",
                                          "ratio_check_on_over_baseline",
                                          "identical_results")}, indent=1))
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
