"""``slampilot bench``: the engine against the NumPy reference, the decisions and the projected
training time, in one run."""

from __future__ import annotations

import sys

from ..errors import ArgumentError, SlampilotError
from .common import (check_outputs, write_json)


def run(args) -> int:
    from ..bench import run_bench
    from .render import bench_report

    if args.legs < 1 or args.reference_legs < 0:
        raise SlampilotError("--legs must be >= 1 and --reference-legs >= 0")
    check_outputs({"json": args.json}, {"the policy": args.policy})
    policy = None
    if args.policy:
        from ..learning import Policy, load_policy
        policy = load_policy(args.policy)
        if not isinstance(policy, Policy):  # bench times the SVM vote the engine's PSDP runs
            raise ArgumentError("policy", f"{args.policy}: a network policy "
                                          f"({policy.algo or 'deep RL'}); bench times the "
                                          f"decisions of PSDP's SVM policies")

    def say(msg: str) -> None:
        if not args.quiet:
            sys.stderr.write(f"bench: {msg}\n")

    res = run_bench(policy=policy, legs=args.legs, reference_legs=args.reference_legs,
                    quick=args.quick, progress=say)
    if args.policy:
        res["policy"]["file"] = str(args.policy)
    if args.json:
        write_json(args.json, res)
    sys.stdout.write(bench_report(res))
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("bench", help="measure the engine, the decisions and the projected "
                                     "training time",
                       description="In one run: legs/s of the compiled engine and of the NumPy "
                                   "reference on the default config and their ratio; decisions "
                                   "per second of a four-step policy; the projected wall time "
                                   "of the paper's four-step training.  The full harness with "
                                   "the cost model is benchmarks/engine.py in the repository.")
    p.add_argument("--json", default=None, metavar="OUT", help="write the figures as JSON")
    p.add_argument("--policy", default=None, metavar="FILE",
                   help="time the decisions of this policy (default: train a representative "
                        "four-step one, the last PSDP step of the paper's config)")
    p.add_argument("--legs", type=int, default=4000, help="engine legs (default 4000)")
    p.add_argument("--reference-legs", type=int, default=100,
                   help="NumPy reference legs, the first of the engine's (default 100)")
    p.add_argument("--quick", action="store_true",
                   help="smaller samples: representative policy on m1 = 200 (about 15 s)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=run)
