"""``slampilot evaluate POLICY``: the learned policy against hand, the planning oracle and the
chained one-step policy on the same trials."""

from __future__ import annotations

import sys

from ..errors import SlampilotError
from .common import (TqdmProgress, add_config_args, check_outputs, parse_counts, policy_config,
                     world_inputs, write_json)


def run(args) -> int:
    import dataclasses
    from pathlib import Path

    from ..evaluation import evaluate
    from ..learning import load_policy
    from .render import evaluation_report

    plot_paths = None
    if args.plots:
        from ..plots import evaluation_plot_paths

        if Path(args.plots).exists() and not Path(args.plots).is_dir():
            raise SlampilotError(f"--plots: {args.plots} exists and is not a folder")
        plot_paths = evaluation_plot_paths(args.plots)
    policy = load_policy(args.policy)
    chained = load_policy(args.chained) if args.chained else None
    cfg = policy_config(args, policy)
    # One check once the config names its world files; reading the inputs writes nothing.
    check_outputs({"json": args.json, "plots": plot_paths},
                   {"the policy": args.policy, "the chained policy": args.chained,
                    "the config": args.config, **world_inputs(cfg)})
    trials = cfg.eval.trials if args.trials is None else args.trials
    # Name where a count came from: the flag, or the config key it defaults to.
    trials_from = "eval.trials" if args.trials is None else "--trials"
    if trials < 1:
        raise SlampilotError(f"{trials_from} must be >= 1, got {trials}")
    legs = (cfg.eval.legs or policy.horizon) if args.legs is None else args.legs
    if legs < 1:
        raise SlampilotError(f"--legs must be >= 1, got {legs}")
    if args.landmarks is not None:
        counts = parse_counts(args.landmarks)
    elif cfg.world.landmark_file:  # one layout: its own count, whatever eval.landmarks says
        counts = [cfg.world.landmarks]
    else:
        counts = list(cfg.eval.landmarks)
    if trials < len(counts):
        raise SlampilotError(f"{trials_from} {trials}: need at least one trial per landmark "
                             f"count ({len(counts)} counts)")
    seed = cfg.seed if args.seed is None else args.seed
    if args.plots:
        from ..drawing import figure_format
        figure_format("x.png")  # loads matplotlib before the long part
        try:
            Path(args.plots).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SlampilotError(f"{args.plots}: cannot create plot folder "
                                 f"({exc.strerror or exc})") from None
    bars = TqdmProgress(enabled=not args.quiet, leave=False)
    try:
        rep, comp = evaluate(policy, cfg, trials, legs, counts, seed, callback=bars,
                             chained_policy=chained, return_comparison=True)
    finally:
        bars.close()
    rep = dataclasses.replace(rep, policy=str(args.policy))
    if args.plots:
        from ..plots import write_evaluation_plots
        try:
            plots = write_evaluation_plots(rep, comp, cfg, policy, args.plots)
        except OSError as exc:
            raise SlampilotError(f"{args.plots}: cannot write plots ({exc.strerror or exc})") \
                from None
        rep = dataclasses.replace(rep, plots=tuple(plots))
    d = rep.to_dict()
    if args.json:
        write_json(args.json, d)
    sys.stdout.write(evaluation_report(d))
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("evaluate", help="judge a policy against hand and a planning oracle",
                       description="Drive the learned policy, the hand controller, the planning "
                                   "oracle (and, for a multi-step policy, the chained one-step "
                                   "policy) on the same trials and compare them.")
    p.add_argument("policy", metavar="POLICY", help="policy file from slampilot train")
    add_config_args(p, default="the policy's own config")
    p.add_argument("--trials", type=int, default=None, help="trials (default: eval.trials)")
    p.add_argument("--legs", type=int, default=None,
                   help="legs per trial (default: eval.legs, 0 meaning the policy horizon)")
    p.add_argument("--landmarks", default=None, metavar="N,N,...",
                   help="landmark counts to split the trials over (default: eval.landmarks; "
                        "world.landmarks with world.landmark_file)")
    p.add_argument("--seed", type=int, default=None, help="trial seed (default: config seed)")
    p.add_argument("--chained", default=None, metavar="POLICY",
                   help="a separately trained one-step policy to chain on every leg (default: "
                        "pi_1 of POLICY, and only when POLICY has more than one step)")
    p.add_argument("--json", default=None, metavar="OUT", help="write the report as JSON")
    p.add_argument("--plots", default=None, metavar="DIR",
                   help="write metrics.png, fraction_better.png and trajectory.png into DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


