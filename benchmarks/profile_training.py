"""Where the time of a training run goes: cProfile of ``psdp.train_in_process``.

    python benchmarks/profile_training.py                    # horizon 2, m1 = 100, one thread
    python benchmarks/profile_training.py --set psdp.m1=200 --json profile.json

The run is warmed up first (a tiny training run: compiling or loading the kernels is not in the
profile), then profiled on one numba thread, the share of one worker of ``train --workers``.
Cumulative times are grouped into:

* leg kernel: the compiled ``run_legs_kernel`` (called by ``LegSimulator.run``);
* policy decisions: ``OneStepClassifier.predict_index_into`` (the later steps' policies
  between the legs of a rollout);
* SVM fit: ``psdp.fit_step`` (scikit-learn's ``SVC.fit`` and freezing it);
* scenarios and noise: ``psdp.sample_start_states`` (landmarks, starts, waypoints, noise
  streams; the roll-in legs of ``psdp.start_states = "hand_rollin"`` are driven later, in
  ``step_chunk``, and count as the leg kernel's);
* batch state: ``BatchState.fresh`` and ``BatchState.take`` (the filters of every rollout,
  D x D covariance each, copied once per action);
* rewards: ``LegSimulator.uncertainty`` (the reward's measure before and after legs);
* features: ``features`` (:mod:`slampilot.models.features`);
* other: the rest (array copies in ``run``, the labels, Python overhead).

Each group is the cumulative time of functions that do not call one another, so no second is
counted twice; "other" is the total less the groups.  A group whose functions were never called
(a rename) stops the script rather than moving its time into "other".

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
    ("leg kernel", [("sim/kernel.py", "run_legs_kernel")]),
    ("policy decisions", [("learning/svm.py", "predict_index_into")]),
    ("SVM fit", [("learning/psdp.py", "fit_step")]),
    ("scenarios and noise", [("learning/psdp.py", "sample_start_states")]),
    ("batch state", [("sim/state.py", "fresh"), ("sim/state.py", "take")]),
    ("rewards", [("sim/simulator.py", "uncertainty")]),
    ("features", [("models/features.py", "features")]),
]


def _cumulative(stats: pstats.Stats, file: str, func: str) -> tuple[float, int]:
    """Cumulative seconds and calls of ``func`` in a file whose path ends with ``file``."""
    cum, calls = 0.0, 0
    for (fname, _line, fn), (_cc, nc, _tt, ct, _callers) in stats.stats.items():
        if fname.replace("\\", "/").endswith(file) and fn == func:
            cum += ct
            calls += nc
    return cum, calls


def grouped(stats: pstats.Stats, total: float) -> dict:
    """Seconds and calls of each group, and "other": the rest of ``total``."""
    out = {}
    for name, funcs in GROUPS:
        cum, calls = 0.0, 0
        for file, func in funcs:
            c, n = _cumulative(stats, file, func)
            cum += c
            calls += n
        out[name] = {"seconds": cum, "calls": calls}
    # Horizon 1 decides nothing; every other group runs in any training.
    missing = [name for name, v in out.items() if v["calls"] == 0 and name != "policy decisions"]
    if missing:
        raise SystemExit(f"profile_training: no calls of {', '.join(missing)}; update GROUPS")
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
