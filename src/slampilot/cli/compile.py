"""``slampilot compile``: every compiled kernel built into the cache now, so that the commands
after it (and the worker processes they start) begin warm."""

from __future__ import annotations

import os
import sys
import time


def run(args) -> int:
    from ..precompile import GROUPS, cache_folder, precompile

    def say(p) -> None:
        if not args.quiet:
            sys.stderr.write(f"compile: {p.note} done ({p.done}/{p.total})\n")

    workers = min(os.cpu_count() or 1, len(GROUPS)) if args.workers is None else args.workers
    processes = min(workers, len(GROUPS))  # what precompile starts (one per group at most)
    t0 = time.perf_counter()
    rows = precompile(callback=say, workers=workers)
    wall = time.perf_counter() - t0
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        sys.stdout.write(f"{r['name']:<{width}}  {r['seconds']:7.1f} s  "
                         f"{len(r['compiled'])} compiled\n")
    total = sum(r["seconds"] for r in rows)
    n = sum(len(r["compiled"]) for r in rows)
    folder = cache_folder() or "numba's own cache folder"
    sys.stdout.write(f"{'total':<{width}}  {total:7.1f} s  {n} compiled "
                     f"(the others loaded from the cache), in {folder}\n")
    sys.stdout.write(f"{'wall':<{width}}  {wall:7.1f} s  in {processes} "
                     f"process{'es' if processes > 1 else ''}\n")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("compile", help="compile every kernel into the cache now",
                       description="Compile (or load from the cache) every compiled kernel of "
                                   "the package by running a tiny workload through each path "
                                   "that calls one, and print the seconds each took: on a "
                                   "fresh machine, in a container image or before timing, so "
                                   "that later commands and their worker processes start "
                                   "warm (the first leg otherwise compiles for about a "
                                   "minute).")
    p.add_argument("--workers", type=int, default=None,
                   help="processes to compile in, one per group of workloads that share no "
                        "kernel (default: as many as there are cores, at most 2; 1: in this "
                        "process, one workload after another)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=run)
