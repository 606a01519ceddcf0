"""``slampilot drive``: one trial driven by a controller, its metrics printed (and, on
request, its plot and its animation)."""

from __future__ import annotations

import sys

from ..errors import SlampilotError
from .common import (add_config_args, check_outputs, config_from_args, parse_floats,
                     policy_config, world_inputs, write_json, write_plot)


def run(args) -> int:
    import numpy as np

    from ..controllers import drive, from_spec, make_trial
    from ..sim import LegSimulator
    from .render import drive_report

    policy_path = (args.controller.split(":", 1)[1] if args.controller.startswith("policy:")
                   else None)
    if args.animate and not args.animate.lower().endswith(".gif"):
        raise SlampilotError(f"--animate: {args.animate}: expected a .gif file")
    cfg = config_from_args(args)
    if policy_path and args.config is None:
        from ..learning import load_policy
        cfg = policy_config(args, load_policy(policy_path))
    # One check once the config names its world files; reading the inputs writes nothing.
    check_outputs({"json": args.json, "plot": args.plot, "animate": args.animate},
                   {"the config": args.config, "the policy": policy_path or None,
                    **world_inputs(cfg)})
    controller = from_spec(args.controller, cfg)
    legs = args.legs if args.legs is not None else max(cfg.lookahead, 1)
    if legs < 1:
        raise SlampilotError(f"--legs must be >= 1, got {legs}")
    seed = cfg.seed if args.seed is None else args.seed
    start = None if args.start is None else np.array(parse_floats(args.start, "--start", 3))
    waypoints = None
    if args.waypoints is not None:
        waypoints = np.array([parse_floats(p, "--waypoints", 2)
                              for p in args.waypoints.split(";") if p]).reshape(-1, 2)
    sc = make_trial(cfg, seed, legs, start, waypoints)
    res = drive(LegSimulator(cfg), controller, sc, legs, record=bool(args.plot or args.animate))
    summary = {"controller": controller.name, "seed": seed, "legs": legs, **res.summary(0),
               "actions": res.actions[0].tolist()}
    if args.json:  # the results first: a figure that fails to save does not take them along
        write_json(args.json, summary)
    if args.plot:
        from ..plots import plot_trial
        write_plot(args.plot, lambda: plot_trial(cfg, sc, res, args.plot))
    if args.animate:
        from ..plots import animate_trial
        write_plot(args.animate, lambda: animate_trial(cfg, sc, res, args.animate))
    sys.stdout.write(drive_report(summary))
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("drive", help="drive one trial with a controller and print its metrics")
    add_config_args(p, default="a policy controller's own config, else built-in")
    p.add_argument("--controller", default="hand",
                   help="hand | oracle[:map_trace] | action:K | policy:FILE (default: hand)")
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


