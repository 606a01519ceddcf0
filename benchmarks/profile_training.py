"""Where the time of a training run goes: cProfile of ``psdp.train_in_process``.

    python benchmarks/profile_training.py                    # horizon 2, m1 = 100, one thread
    python benchmarks/profile_training.py --set psdp.m1=200 --json profile.json

The run is warmed up first (a tiny training run: compiling or loading the kernels is not in the
profile), then profiled on one numba thread, the share of one worker of ``train --workers``.
Cumulative times are grouped into:

* leg kernel: ``LegSimulator._call`` (the compiled ``run_legs_kernel``);
* policy decisions: ``OneStepClassifier.predict`` between the legs of a rollout;
* SVM fit: ``psdp.fit_step`` (scikit-learn's ``SVC.fit`` and freezing it);
* scenarios and noise: ``psdp.sample_start_states`` (landmarks, starts, waypoints, noise
  streams);
* batch state: ``BatchState.fresh`` (the filters of every rollout, D x D covariance each);
* rewards: ``LegSimulator._uncertainty`` (trace of the pose covariance before and after legs);
* features: ``mdp.features``;
* other: the rest (array copies in ``run``, the labels, Python overhead).

``--pstats FILE`` also keeps the raw profile.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import time

import numpy as np

from slampilot.config import load_config
from slampilot.learning.svm import OneStepClassifier
from slampilot.learning.psdp import train_in_process

GROUPS = [
    ("leg kernel", "rollout.py", "_call"),
    ("policy decisions", "policy.py", "predict"),
    ("SVM fit", "psdp.py", "fit_step"),
    ("scenarios and noise", "psdp.py", "sample_start_states"),
    ("batch state", "rollout.py", "fresh"),
    ("rewards", "rollout.py", "_uncertainty"),
    ("features", "mdp.py", "features"),
]


def grouped(stats: pstats.Stats, total: float) -> dict:
    """Cumulative seconds of each group's function (they do not nest inside one another)."""
    out = {}
    for name, file, func in GROUPS:
        cum = 0.0
        calls = 0
        for (fname, _line, fn), (_cc, nc, _tt, ct, _callers) in stats.stats.items():
            if fname.endswith(file) and fn == func:
                cum += ct
                calls += nc
        out[name] = {"seconds": cum, "calls": calls}
    rest = total - sum(v["seconds"] for v in out.values())
    out["other"] = {"seconds": rest, "calls": None}
    for v in out.values():
        v["fraction"] = v["seconds"] / total
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="config override (repeatable); defaults psdp.horizon=2, psdp.m1=100")
    p.add_argument("--threads", type=int, default=1, help="numba threads (default 1)")
    p.add_argument("--json", default=None, metavar="OUT", help="write the split as JSON")
    p.add_argument("--pstats", default=None, metavar="FILE", help="keep the raw profile")
    p.add_argument("--top", type=int, default=15, help="functions to list by own time")
    args = p.parse_args(argv)
    cfg = load_config(None, ["psdp.horizon=2", "psdp.m1=100"] + args.overrides)

    # Warm-up: the leg kernel (a tiny run) and the SVM kernel (a two-class classifier).
    train_in_process(cfg.replace(psdp={"m1": 2, "chunk": 2}), threads=args.threads)
    rng = np.random.default_rng(0)
    X = rng.standard_normal((20, 3 * cfg.lookahead))
    OneStepClassifier.fit(X, (X[:, 0] > 0).astype(np.int64), 1.0, 0.2).predict(X)
    load0 = os.getloadavg()
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    policy = train_in_process(cfg, threads=args.threads)
    prof.disable()
    total = time.perf_counter() - t0
    st = pstats.Stats(prof)
    groups = grouped(st, total)
    legs = policy.training["legs"]
    res = {"command": "python benchmarks/profile_training.py"
                      + "".join(f" --set {o}" for o in args.overrides),
           "config": {"horizon": cfg.psdp.horizon, "m1": cfg.psdp.m1, "chunk": cfg.psdp.chunk,
                      "landmarks": cfg.world.landmarks, "actions": cfg.n_actions},
           "threads": args.threads, "seconds": total, "legs": legs,
           "legs_per_second": legs / total, "groups": groups,
           "load_average_before": list(load0), "load_average_after": list(os.getloadavg())}
    print(f"train_in_process: horizon {cfg.psdp.horizon}, m1 {cfg.psdp.m1}, "
          f"{cfg.n_actions} actions, {args.threads} numba thread(s): {total:.2f} s, {legs} legs "
          f"({legs / total:.0f} legs/s); load {load0[0]:.2f} -> {os.getloadavg()[0]:.2f}")
    for name, v in groups.items():
        calls = "" if v["calls"] is None else f"  ({v['calls']} calls)"
        print(f"  {name:<20} {v['seconds']:8.2f} s  {v['fraction']:6.1%}{calls}")
    if args.top:
        print(f"\ntop {args.top} by own time:")
        st.sort_stats("tottime").print_stats(args.top)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(res, f, indent=2)
            f.write("\n")
    if args.pstats:
        st.dump_stats(args.pstats)
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
