"""The README's quick start, timed: ``slampilot reproduce`` from an empty kernel cache, then warm.

    python benchmarks/quick_start.py [--warm 2] [--json OUT]

Runs the README's first command exactly as a user does (``slampilot reproduce``: the quick
scale, the default worker processes), each run in a fresh process writing to a temporary
folder. The first run has an empty ``NUMBA_CACHE_DIR`` (a temporary folder), so it compiles
every kernel, as a fresh install's first command does; the ``--warm`` runs after it share that
cache, as a user's later commands do. For each run: the wall time, the CPU seconds of the
command and its worker processes, and the load average before and after.

The figures move by tens of seconds between runs on a shared 2-core machine; run it when
nothing else is running, and quote the load beside them.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Seconds one run may take (a cold quick reproduction on 2 cores: about 3 to 4 minutes).
RUN_TIMEOUT_S = 3600


def timed_run(cache: str, out: Path) -> dict:
    """One ``slampilot reproduce`` in a fresh process with kernel cache ``cache``."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "slampilot", "reproduce", "--out", str(out), "--quiet"],
                   env=env, check=True, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "load_before": load, "load_after": os.getloadavg()[0],
            "claims_hold": (out / "report.md").read_text().count("| yes |")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--warm", type=int, default=2, help="runs after the cold one (default 2)")
    p.add_argument("--json", default=None, metavar="OUT")
    args = p.parse_args(argv)
    if args.warm < 0:
        p.error("--warm must be >= 0")
    from slampilot.fileio import check_outputs

    check_outputs({"json": args.json})  # before minutes of running, not after
    from compare_engines import finish

    result = {"command": "slampilot reproduce", "cpus": os.cpu_count(),
              "load_before": os.getloadavg()[0], "runs": []}
    try:
        with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as tmp:
            for i in range(1 + args.warm):
                rec = timed_run(cache, Path(tmp) / f"run{i}")
                rec["cache"] = "empty" if i == 0 else "warm"
                result["runs"].append(rec)
                print(f"run {i + 1} ({rec['cache']} cache): {rec['wall_s']:.1f} s wall, "
                      f"{rec['cpu_s']:.1f} CPU-s, load {rec['load_before']:.2f} -> "
                      f"{rec['load_after']:.2f}, {rec['claims_hold']} claims hold")
    except (subprocess.TimeoutExpired, subprocess.CalledProcessError) as e:
        from _script import child_failed

        child_failed("quick_start", e, "slampilot reproduce")
    return finish(result, args.json)


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
