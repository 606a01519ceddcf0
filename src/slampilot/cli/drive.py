"""``slampilot drive``: one trial driven by a controller, its metrics printed (and, on
request, its plot and its animation); with ``--versus``, other controllers on the same trial
beside it."""

from __future__ import annotations

import sys

from ..config import MAX_PANELS
from ..errors import SlampilotError
from .common import (add_config_args, check_outputs, config_from_args, parse_floats,
                     policy_config, world_inputs, write_json, write_plot)


def _policy_path(spec: str) -> str | None:
    return spec.split(":", 1)[1] or None if spec.startswith("policy:") else None


def _controllers(specs, cfg) -> list:
    """The controllers of ``specs``, each named so that no two share a name (a repeated name,
    such as two policies' "learned", becomes the spec)."""
    from ..controllers import from_spec

    controllers = [from_spec(s, cfg) for s in specs]
    names = [c.name for c in controllers]
    for c, spec in zip(controllers, specs):
        if names.count(c.name) > 1:
            c.name = spec
    return controllers


def run(args) -> int:
    import numpy as np

    from ..controllers import drive, make_trial
    from ..controllers.policy import decision_lookahead
    from ..sim import LegSimulator
    from .render import drive_comparison_report, drive_report

    specs = [args.controller, *(args.versus or [])]
    if len(specs) > MAX_PANELS:
        raise SlampilotError(f"--versus: at most {MAX_PANELS - 1} controllers beside "
                             f"--controller, got {len(specs) - 1}")
    for spec in specs[1:]:
        if specs.count(spec) > 1:
            raise SlampilotError(f"--versus {spec}: named twice (with --controller or --versus)")
    policy_path = _policy_path(args.controller)
    cfg = config_from_args(args)
    if policy_path and args.config is None:
        from ..learning import load_policy
        cfg = policy_config(args, load_policy(policy_path))
    policies = {f"the policy of --versus {k}" if k else "the policy": _policy_path(s)
                for k, s in enumerate(specs)}
    # One check once the config names its world files; reading the inputs writes nothing.
    check_outputs({"json": args.json, "plot": args.plot, "animate": args.animate},
                  {"the config": args.config, **policies, **world_inputs(cfg)})
    controllers = _controllers(specs, cfg)
    legs = args.legs if args.legs is not None else max(cfg.lookahead, 1)
    if legs < 1:
        raise SlampilotError(f"--legs must be >= 1, got {legs}")
    seed = cfg.seed if args.seed is None else args.seed
    start = None if args.start is None else np.array(parse_floats(args.start, "--start", 3))
    waypoints = None
    if args.waypoints is not None:
        waypoints = np.array([parse_floats(p, "--waypoints", 2)
                              for p in args.waypoints.split(";") if p]).reshape(-1, 2)
    # A rival that looks further ahead needs its waypoints in the trial; one controller alone
    # drives the trial of its config, as always.
    look = None
    if len(controllers) > 1:
        look = max([max(cfg.lookahead, 1)] + [decision_lookahead(c) for c in controllers])
    sc = make_trial(cfg, seed, legs, start, waypoints, lookahead=look)
    sim = LegSimulator(cfg)
    record = bool(args.plot or args.animate)
    results = [drive(sim, c, sc, legs, record=record) for c in controllers]
    summaries = [{"controller": c.name, **r.summary(0), "actions": r.actions[0].tolist()}
                 for c, r in zip(controllers, results)]
    summary = {"controller": summaries[0]["controller"], "seed": seed, "legs": legs,
               **summaries[0]}
    if len(results) > 1:
        summary["versus"] = summaries[1:]
    if args.json:  # the results first: a figure that fails to save does not take them along
        write_json(args.json, summary)
    if args.plot:
        from ..plots import plot_trial, plot_trial_comparison
        if len(results) > 1:
            write_plot(args.plot, lambda: plot_trial_comparison(cfg, sc, results, args.plot))
        else:
            write_plot(args.plot, lambda: plot_trial(cfg, sc, results[0], args.plot))
    if args.animate:
        from ..plots import animate_comparison, animate_trial
        if len(results) > 1:
            write_plot(args.animate, lambda: animate_comparison(cfg, sc, results, args.animate))
        else:
            write_plot(args.animate, lambda: animate_trial(cfg, sc, results[0], args.animate))
    sys.stdout.write(drive_comparison_report(summary) if len(results) > 1
                     else drive_report(summary))
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("drive", help="drive one trial with a controller and print its metrics")
    add_config_args(p, default="a policy controller's own config, else built-in")
    p.add_argument("--controller", default="hand",
                   help="hand | oracle[:map_trace] | action:K | policy:FILE (default: hand)")
    p.add_argument("--versus", action="append", default=None, metavar="CONTROLLER",
                   help="another controller (same forms) driven on the same trial, world and "
                        f"noise; repeat for more (at most {MAX_PANELS - 1}): the report "
                        "is a table, --plot draws them on one map, --animate side by side")
    p.add_argument("--legs", type=int, default=None,
                   help="legs to drive (default: the config's lookahead)")
    p.add_argument("--seed", type=int, default=None, help="trial seed (default: config seed)")
    p.add_argument("--start", default=None, metavar="X,Y,THETA", help="start pose")
    p.add_argument("--waypoints", default=None, metavar="X,Y;X,Y;...", help="waypoints")
    p.add_argument("--plot", default=None, metavar="PNG", help="write a trajectory plot")
    p.add_argument("--json", default=None, metavar="OUT", help="write the metrics as JSON")
    p.add_argument("--animate", default=None, metavar="OUT.gif",
                   help="write an animation of the trial (GIF): the true and estimated robot, "
                        "the landmarks measured at each step, the final map")
    p.set_defaults(func=run)
