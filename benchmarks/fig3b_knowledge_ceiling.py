"""How figure 3(b)'s knowledge ceilings move with the draws that choose the spline.

``python benchmarks/fig3b_knowledge_ceiling.py [--knowledge first_look] [--draws 32,128]
[--judge 16] [--config C] [--json OUT]``

``slampilot reproduce --scale paper`` reports the ceilings at 32 choosing draws per trial
(``slampilot.evaluation.ceilings.knowledge_ceiling``): what a policy reaches over figure 3's 300 trials
when it knows the first look's landmarks (or every landmark) but not the noise.  A choice from
finitely many draws is a little worse than the best choice, so each figure is an estimate from
below; this script reruns the same trials and seeds with more draws to show whether the
estimate has settled.  The choosing draws of a run with K draws are the first K of a run with
more (the same per-trial generators), and the judging draws follow them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from slampilot.config import load_config
from slampilot.errors import SlampilotError
from slampilot.evaluation.comparison import evaluation_scenarios
from slampilot.evaluation.ceilings import KNOWLEDGE, best_rule, knowledge_ceiling
from slampilot.reproduce import SCALES
from slampilot.sim import LegSimulator

SEED = 20060515  # figure 3's trials in `slampilot reproduce`


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knowledge", choices=KNOWLEDGE, default="first_look")
    ap.add_argument("--draws", default="32,128", help="choosing draws per trial, comma list")
    ap.add_argument("--judge", type=int, default=16, help="judging draws per trial")
    ap.add_argument("--config", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    try:
        draws = [int(d) for d in args.draws.split(",")]
    except ValueError:
        ap.error(f"--draws: expected integers separated by commas, got {args.draws!r}")
    if args.json and args.config and Path(args.json).resolve() == Path(args.config).resolve():
        ap.error("--json would overwrite the --config it reads")
    cfg = load_config(args.config)
    sim = LegSimulator(cfg)
    sets = evaluation_scenarios(cfg, SCALES["paper"].trials, 1, list(cfg.eval.landmarks), SEED)
    # the seed reproduce gives this kind of ceiling
    seed = SEED + 7 + KNOWLEDGE.index(args.knowledge)
    out = {"knowledge": args.knowledge, "judge_draws": args.judge, "runs": {}}
    for k in draws:
        t0 = time.perf_counter()
        r = knowledge_ceiling(sim, sets, seed, k, args.judge, knowledge=args.knowledge)
        r["seconds"] = time.perf_counter() - t0
        out["runs"][str(k)] = r
        name, best = best_rule(r)
        print(f"{args.knowledge}, {k} choosing draws ({r['seconds']:.0f} s): best rule {name}: "
              f"pose {100 * best['pose']:.1f}%, map {100 * best['map']:.1f}%; hand's pose NEES "
              f"{r['hand_pose_nees']:.2f}")
        for rule, v in r["rules"].items():
            print(f"  {rule:7s} pose {100 * v['pose']:5.1f}%  map {100 * v['map']:5.1f}%  "
                  f"both {100 * v['both']:5.1f}%  true error {100 * v['true_error']:5.1f}%  "
                  f"NEES {v['pose_nees']:.2f}")
        sys.stdout.flush()
    if args.json:
        from slampilot.fileio import atomic_write_json

        try:
            atomic_write_json(args.json, out)
        except OSError as e:
            sys.exit(f"error: cannot write {args.json}: {e.strerror or e}")
    return out


if __name__ == "__main__":
    try:
        main()
    except SlampilotError as e:
        sys.exit(f"error: {e}")
