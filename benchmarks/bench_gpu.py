"""Legs per second of the PyTorch backend (on its device) and of the Numba engine, same legs.

    python benchmarks/bench_gpu.py                          # batches of 1000, 4000, 16000 legs
    python benchmarks/bench_gpu.py --sizes 1000,4000 --json out.json
    python benchmarks/bench_gpu.py --device cpu --torch-threads 0 --json   # JSON on stdout

Each batch is a set of random first legs (random scenario; random action among the hand
controller and every spline; a fresh filter) drawn as in ``benchmarks/bench_legs.py``.  Both
engines drive the same batch in one call each, after a warm-up on other legs, so compilation,
CUDA start-up and drawing the scenarios are not timed; the PyTorch time includes copying the
state to the device and back.  All PyTorch runs come before any Numba run: with Numba's OpenMP
threading layer the two share one OpenMP runtime, and Numba's threads would compete with a CPU
PyTorch run that follows.
The agreement of the two engines (same steps and outcome, largest difference of the state) is
reported for every batch.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

from slampilot.bench import random_legs
from slampilot.config import load_config
from slampilot.sim import BatchState, LegSimulator, Scenarios


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "cpu"


def _batch(cfg, n, seed, n_actions):
    rngs, actions = random_legs(cfg, n, [seed, n], n_actions)
    sc = Scenarios.from_generators(cfg, rngs, 1)
    return sc, actions


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="1000,4000,16000",
                   help="comma-separated batch sizes (default 1000,4000,16000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the random legs (default 0)")
    p.add_argument("--device", default=None,
                   help="torch device (default: cuda when available, else cpu)")
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64",
                   help="PyTorch floating type (default float64, the one that matches Numba)")
    p.add_argument("--torch-threads", type=int, default=1,
                   help="torch intra-op threads for a CPU device (default 1: the per-step "
                        "tensors are small and more threads mostly contend; 0: torch's default)")
    p.add_argument("--threads", type=int, default=None,
                   help="numba threads (default: all)")
    p.add_argument("--no-numba", action="store_true", help="time the PyTorch backend only")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override, as for slampilot (repeatable)")
    p.add_argument("--json", nargs="?", const="-", default=None, metavar="OUT",
                   help="also write the figures as JSON to OUT (no OUT: stdout only)")
    args = p.parse_args(argv)
    try:
        sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    except ValueError:
        p.error("--sizes must be comma-separated integers")
    if not sizes or min(sizes) < 1:
        p.error("--sizes must be positive")

    import torch

    from slampilot.sim.torch_backend import TorchLegSimulator, default_device, device_name

    cfg = load_config(None, args.overrides)
    device = args.device or default_device()
    tsim = TorchLegSimulator(cfg, device=device, dtype=getattr(torch, args.dtype),
                             threads=args.torch_threads or None)
    is_cuda = tsim.device.type == "cuda"
    torch_threads = args.torch_threads or torch.get_num_threads()
    log = sys.stderr if args.json == "-" else sys.stdout

    # warm-up on other legs (CUDA context, allocator, first-call costs)
    wsc, wact = _batch(cfg, 64, args.seed + 1, tsim.n_actions)
    t0 = time.perf_counter()
    tsim.run(BatchState.fresh(cfg, wsc), wsc, 0, wact)
    torch_warm = time.perf_counter() - t0

    rows = []
    kept = {}
    for n in sizes:
        sc, actions = _batch(cfg, n, args.seed, tsim.n_actions)
        state = BatchState.fresh(cfg, sc)
        if is_cuda:
            torch.cuda.synchronize()
        t0 = time.perf_counter()
        out = tsim.run(state, sc, 0, actions)
        dt = time.perf_counter() - t0
        row = {"legs": n, "torch_seconds": dt, "torch_legs_per_second": n / dt,
               "mean_steps_per_leg": float(out.steps.mean()), "max_steps": int(out.steps.max()),
               "failed_fraction": float(out.failed.mean())}
        rows.append(row)
        kept[n] = (out.steps.copy(), out.failed.copy(), state)
        print(f"torch  {tsim.device.type:>5}  {n:6d} legs  {dt:8.2f} s  {n / dt:10.1f} legs/s  "
              f"({row['mean_steps_per_leg']:.1f} steps/leg, longest {row['max_steps']})",
              file=log, flush=True)
        del sc

    numba_info = {}
    if not args.no_numba:
        import numba

        sim = LegSimulator(cfg, threads=args.threads)
        t0 = time.perf_counter()
        sim.run(BatchState.fresh(cfg, wsc), wsc, 0, wact)
        numba_info = {"numba_warmup_seconds": time.perf_counter() - t0,
                      "numba_threads": int(numba.get_num_threads() if args.threads is None else
                                           min(args.threads, numba.config.NUMBA_NUM_THREADS)),
                      "numba": numba.__version__}
        for row in rows:
            n = row["legs"]
            sc, actions = _batch(cfg, n, args.seed, tsim.n_actions)
            state = BatchState.fresh(cfg, sc)
            t0 = time.perf_counter()
            out = sim.run(state, sc, 0, actions)
            dt = time.perf_counter() - t0
            steps, failed, tstate = kept[n]
            diff = max(float(np.abs(getattr(state, k) - getattr(tstate, k)).max())
                       for k in ("true_pose", "mu", "P"))
            row.update({"numba_seconds": dt, "numba_legs_per_second": n / dt,
                        "torch_over_numba": row["torch_legs_per_second"] / (n / dt),
                        "same_steps_and_outcome": bool(np.array_equal(steps, out.steps)
                                                       and np.array_equal(failed, out.failed)),
                        "legs_with_other_steps": int(np.sum(steps != out.steps)),
                        "max_abs_diff": diff})
            print(f"numba  {numba_info['numba_threads']:2d} thr  {n:6d} legs  {dt:8.2f} s  "
                  f"{n / dt:10.1f} legs/s  torch/numba {row['torch_over_numba']:.3g}x  "
                  f"agreement: {'same steps' if row['same_steps_and_outcome'] else 'DIFFERENT'}"
                  f", max |diff| {diff:.2g}", file=log, flush=True)
            del sc

    result = {
        "device": str(tsim.device),
        "device_name": device_name(tsim.device) if is_cuda else _cpu_name(),
        "dtype": args.dtype,
        "torch": torch.__version__,
        "torch_threads": torch_threads if not is_cuda else None,
        "torch_warmup_seconds": torch_warm,
        "cpu_count": os.cpu_count(),
        "landmarks": int(cfg.world.landmarks),
        "seed": args.seed,
        **numba_info,
        "batches": rows,
    }
    print(f"device {result['device']} ({result['device_name']}), torch {torch.__version__}"
          + ("" if is_cuda else f", {torch_threads} torch threads")
          + f", {os.cpu_count()} CPUs", file=log)
    if args.json == "-":
        sys.stdout.write(json.dumps(result, indent=2) + "\n")
    elif args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(result, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
