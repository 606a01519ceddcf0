"""The real-log replay of this checkout against that of an earlier commit, side by side.

    python benchmarks/compare_replay.py --base REV [--rounds 3] [--evals 10] [--fit]
                                        [--json OUT]

The earlier commit is checked out into a temporary git worktree (removed afterwards).  Then, in
alternating processes (``--rounds`` times each, the best kept, so a load that comes and goes
hits both alike), both trees run what ``slampilot fit-noise`` runs hundreds of times per robot:
the innovation record of the fitted part (``realdata.noisefit.innovations``, the first 70% of
the log, SPEC's default noise per 0.2 s step, with the latency of 0.2 s the fits find), on each
of the five MRCLAM robots of ``../shared/data/mrclam/MRCLAM_Dataset1``, ``--evals`` times each;
and one whole ``slampilot replay`` per robot (``realdata.replay.replay_log``); with ``--fit``,
also one whole fit of robot 1 (``realdata.noisefit.fit_noise``, no bootstrap, the latency
searched).  Reported: each figure's best round in each tree and their ratio, and whether every
innovation record, final path, landmark estimate and covariance, aligned map and its errors (and
the fit's values) are the same bit for bit in every round of both trees.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _script import child_failed, run_script
from compare_engines import base_worktree

from slampilot.fileio import atomic_write_json, check_outputs

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / ".." / "shared" / "data" / "mrclam" / "MRCLAM_Dataset1"

CHILD = r"""
import hashlib, json, sys, time
import numpy as np
from slampilot.realdata.mrclam import load_robot
from slampilot.realdata.noisefit import SPEC_DEFAULTS, innovations
from slampilot.realdata.replay import replay_log
from slampilot.realdata.noisefit import fit_noise
data, evals, out, fit = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4] == "1"
digest = hashlib.sha256()
logs = {r: load_robot(data, r) for r in (1, 2, 3, 4, 5)}
innovations(logs[1], SPEC_DEFAULTS, 0.2)  # compile or load the kernel's two signatures
replay_log(logs[1])
fit_s, replay_s = 0.0, 0.0
for r, log in logs.items():
    until = log.odometry[0, 0] + 0.7 * (log.odometry[-1, 0] - log.odometry[0, 0])
    for _ in range(evals):
        t0 = time.perf_counter()
        rec = innovations(log, SPEC_DEFAULTS, 0.2, until, latency=0.2)
        fit_s += time.perf_counter() - t0
    digest.update(rec.tobytes())
    t0 = time.perf_counter()
    res = replay_log(log)
    replay_s += time.perf_counter() - t0
    for a in (res.landmarks, res.landmark_covs, res.path, res.landmarks_aligned, res.errors,
              np.array([res.mean_nis, res.updates, res.gated])):
        digest.update(np.ascontiguousarray(a, dtype=float).tobytes())
whole_fit_s = None
if fit:
    t0 = time.perf_counter()
    f = fit_noise(logs[1], bootstrap=0)
    whole_fit_s = time.perf_counter() - t0
    digest.update(json.dumps([f.values, f.latency, f.loglik], sort_keys=True).encode())
json.dump({"fit_eval_s": fit_s / (5 * evals), "replay_s": replay_s / 5,
           "whole_fit_s": whole_fit_s, "digest": digest.hexdigest()}, open(out, "w"))
"""


def child(tree: Path, evals: int, out: Path, fit: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree / "src"))
    subprocess.run([sys.executable, "-c", CHILD, str(DATA), str(evals), str(out),
                    "1" if fit else "0"], env=env, capture_output=True, text=True, check=True,
                   timeout=3600)
    return json.loads(out.read_text())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the earlier commit")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--evals", type=int, default=10, help="fit evaluations per robot and round")
    ap.add_argument("--fit", action="store_true", help="also time one whole fit of robot 1")
    ap.add_argument("--json", help="write the figures here")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.evals < 1:
        sys.exit("compare_replay.py: --rounds and --evals must be >= 1")
    if not (DATA / "Barcodes.dat").exists():
        sys.exit("compare_replay.py: MRCLAM data not found at "
                 "../shared/data/mrclam/MRCLAM_Dataset1 (beside the repo)")
    check_outputs({"json": args.json}, {})
    out = {"base": args.base, "rounds": args.rounds, "evals": args.evals, "fit": args.fit,
           "load_before": os.getloadavg()[0]}
    best = {"base": {}, "this": {}}
    metrics = ("fit_eval_s", "replay_s") + (("whole_fit_s",) if args.fit else ())
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        with base_worktree(args.base, tmp / "base") as base:
            for _ in range(args.rounds):
                for name, tree in (("base", base), ("this", REPO)):
                    try:
                        res = child(tree, args.evals, tmp / f"{name}.json", args.fit)
                    except (subprocess.CalledProcessError, subprocess.TimeoutExpired) as exc:
                        child_failed("compare_replay.py", exc, f"the {name} tree's replay")
                    # each figure's best round on its own; the digests must all agree
                    for m in metrics:
                        best[name][m] = min(best[name].get(m, np.inf), res[m])
                    best[name].setdefault("digests", set()).add(res["digest"])
    b, t = best["base"], best["this"]
    out.update(base_figures=b, this_figures=t, fit_eval_ratio=b["fit_eval_s"] / t["fit_eval_s"],
               replay_ratio=b["replay_s"] / t["replay_s"],
               identical=len(b.pop("digests") | t.pop("digests")) == 1,
               load_after=os.getloadavg()[0])
    if args.fit:
        out["whole_fit_ratio"] = b["whole_fit_s"] / t["whole_fit_s"]
        print(f"whole fit of robot 1 {b['whole_fit_s']:.1f} -> {t['whole_fit_s']:.1f} s "
              f"({out['whole_fit_ratio']:.2f}x)")
    print(f"fit evaluation {1e3 * b['fit_eval_s']:.2f} -> {1e3 * t['fit_eval_s']:.2f} ms "
          f"({out['fit_eval_ratio']:.2f}x); whole replay {1e3 * b['replay_s']:.1f} -> "
          f"{1e3 * t['replay_s']:.1f} ms ({out['replay_ratio']:.2f}x); results "
          f"{'identical bit for bit' if out['identical'] else 'DIFFER'}")
    if args.json:
        atomic_write_json(args.json, out)
    return 0


if __name__ == "__main__":
    run_script(main)
