"""Legs per second of the compiled leg simulator and of the plain NumPy reference.

    python benchmarks/bench_legs.py                     # default config, 4000 + 100 legs
    python benchmarks/bench_legs.py --legs 20000 --reference-legs 200 --json bench.json

Both drive the same random legs (the reference a subset); see slampilot.bench.bench_legs.
"""

from __future__ import annotations

import argparse
import json
import sys

from slampilot.bench import bench_legs
from slampilot.config import load_config


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--legs", type=int, default=4000, help="legs for the engine (default 4000)")
    p.add_argument("--reference-legs", type=int, default=100,
                   help="legs for the NumPy reference, the first of the engine's (default 100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random legs (default 0)")
    p.add_argument("--threads", type=int, default=None,
                   help="numba threads for the engine (default: all)")
    p.add_argument("--batch", type=int, default=1000, help="legs per engine call (default 1000)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override, as for slampilot (repeatable)")
    p.add_argument("--json", nargs="?", const="-", default=None, metavar="OUT",
                   help="also write the figures as JSON to OUT (no OUT: stdout)")
    args = p.parse_args(argv)
    if args.legs < 1 or args.reference_legs < 0 or args.batch < 1:
        p.error("--legs and --batch must be >= 1, --reference-legs >= 0")
    cfg = load_config(None, args.overrides)
    r = bench_legs(cfg, args.legs, args.reference_legs, args.seed, threads=args.threads,
                   chunk=args.batch)
    lines = [
        f"engine     {r['legs_per_second']:10.1f} legs/s  ({r['engine_legs']} legs in "
        f"{r['engine_seconds']:.2f} s, batches of {r['batch']}, {r['threads']} threads, "
        f"{r['mean_steps_per_leg']:.1f} steps/leg)",
    ]
    if r["reference_legs"]:
        lines += [
            f"reference  {r['reference_legs_per_second']:10.1f} legs/s  ({r['reference_legs']} "
            f"legs in {r['reference_seconds']:.2f} s, one at a time, "
            f"{r['reference_mean_steps_per_leg']:.1f} steps/leg)",
            f"speedup    {r['speedup_vs_reference']:10.1f} x  (per step: "
            f"{r['speedup_per_step']:.1f} x)",
            f"agreement  {'same steps and outcome' if r['agree'] else 'DIFFERENT'}, max |diff| "
            f"{r['max_abs_diff']:.2g} on the reference's legs",
        ]
    lines.append(f"warm-up    {r['warmup_seconds']:.2f} s (compile or cache load, not timed); "
                 f"{r['cpu_count']} CPUs; numba {r['numba']}, numpy {r['numpy']}")
    if args.json == "-":
        sys.stdout.write(json.dumps(r, indent=2) + "\n")
    else:
        sys.stdout.write("\n".join(lines) + "\n")
        if args.json:
            with open(args.json, "w", encoding="utf-8") as f:
                json.dump(r, f, indent=2)
                f.write("\n")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
