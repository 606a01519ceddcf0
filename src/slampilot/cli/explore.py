"""``slampilot explore``: explore one seeded world with a planner and a controller, or compare
(planner, controller) pairs over many worlds (``--compare``)."""

from __future__ import annotations

import sys

from ..config import MAX_PANELS, MAX_WORLDS
from ..errors import SlampilotError
from .common import (TqdmProgress, add_config_args, check_outputs, config_from_args,
                     world_inputs, write_json, write_plot)

DEFAULT_PAIRS = "frontier:hand,infogain:hand"
DEFAULT_WORLDS = 50


def add_parser(sub) -> None:
    """Register ``explore`` on the subparsers ``sub``."""
    p = sub.add_parser(
        "explore", help="explore a world with obstacles: a planner chooses waypoints, a "
                        "controller drives between them",
        description="Plan waypoints with free corridors (nearest frontier or information gain), "
                    "drive each leg with a controller on the engine, until the budget in metres "
                    "or full coverage.  Obstacles come from the [obstacles] config keys (e.g. "
                    "--set obstacles.count=8).  With --compare, run several (planner, "
                    "controller) pairs on the same seeded worlds and compare them.")
    add_config_args(p)
    p.add_argument("--planner", default="frontier", choices=["frontier", "infogain"],
                   help="high-level planner (default: frontier)")
    p.add_argument("--controller", default="hand",
                   help="hand | oracle[:map_trace] | action:K | policy:FILE (default: hand)")
    p.add_argument("--budget-m", dest="budget_m", type=float, default=150.0, metavar="METRES",
                   help="metres to drive at most (default 150)")
    p.add_argument("--seed", type=int, default=None, help="world seed (default: config seed)")
    p.add_argument("--json", default=None, metavar="OUT", help="write the result as JSON")
    p.add_argument("--plot", default=None, metavar="PNG",
                   help="write the final map (with --compare: world 0's, a panel per pair)")
    p.add_argument("--animate", default=None, metavar="OUT.gif",
                   help="write an animation of the run (GIF; with --compare: world 0 of up "
                        f"to {MAX_PANELS} pairs side by side)")
    p.add_argument("--compare", action="store_true",
                   help="compare --pairs over --worlds seeded worlds instead of one run")
    p.add_argument("--pairs", default=None, metavar="PLANNER:CONTROLLER,...",
                   help=f"pairs for --compare (default {DEFAULT_PAIRS})")
    p.add_argument("--worlds", type=int, default=None,
                   help=f"worlds for --compare (default {DEFAULT_WORLDS}, at most {MAX_WORLDS})")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..controllers import from_spec
    from ..exploration import explore, planner_from_name
    from .render import exploration_report

    specs = [args.controller]
    if not args.compare:
        for flag, value in (("--worlds", args.worlds), ("--pairs", args.pairs)):
            if value is not None:
                raise SlampilotError(f"{flag} applies only with --compare")
    else:
        from ..exploration.compare import parse_pairs
        args.pairs = DEFAULT_PAIRS if args.pairs is None else args.pairs
        args.worlds = DEFAULT_WORLDS if args.worlds is None else args.worlds
        pairs = parse_pairs(args.pairs)
        specs = [c for _, c in pairs]
        if args.animate and len(pairs) > MAX_PANELS:
            raise SlampilotError(f"--animate draws at most {MAX_PANELS} pairs side by "
                                 f"side, got {len(pairs)}: give fewer --pairs or use --plot")
        if not 1 <= args.worlds <= MAX_WORLDS:
            raise SlampilotError(f"--worlds must be between 1 and {MAX_WORLDS}, got "
                                 f"{args.worlds}")
    # Named as drive names its policies: "the policy", or the pair's (numbered from 1 as given).
    inputs = {"the config": args.config}
    for i, spec in enumerate(specs):
        if spec.startswith("policy:"):
            inputs[f"the policy of pair {i + 1}" if args.compare else "the policy"] = \
                spec.split(":", 1)[1]
    cfg = config_from_args(args)
    # One check once the config names its world files; reading the inputs writes nothing.
    check_outputs({"json": args.json, "plot": args.plot, "animate": args.animate},
                  {**inputs, **world_inputs(cfg)})
    # explore and compare_explorations check it (check_seed) before any work.
    seed = cfg.seed if args.seed is None else args.seed
    bars = TqdmProgress(enabled=not args.quiet, leave=False)
    figures = bool(args.plot or args.animate)
    first_world: dict = {}
    try:
        if args.compare:
            from ..exploration.compare import compare_explorations
            # world 0's runs, recorded for the figures, by pair name
            keep = (lambda i, key, run: first_world.setdefault(key, run) if i == 0 else None)
            res = compare_explorations(
                cfg, pairs, args.worlds, args.budget_m, seed, callback=bars,
                record_worlds=(0,) if figures else (), on_run=keep if figures else None)
        else:
            run = explore(cfg, planner_from_name(args.planner, cfg),
                          from_spec(args.controller, cfg), args.budget_m, seed,
                          record=bool(args.plot or args.animate), callback=bars)
            res = run.summary()
    finally:
        bars.close()
    if args.json:  # the results first: a figure that fails to save does not take them along
        write_json(args.json, res)
    if args.compare and figures:
        _draw_first_world(cfg, list(first_world.values()), list(first_world), args)
    if not args.compare:
        if args.plot:
            from ..exploration.figures import plot_explorations
            write_plot(args.plot, lambda: plot_explorations(cfg, [run], args.plot))
        if args.animate:
            from ..exploration.figures import animate_exploration
            write_plot(args.animate, lambda: animate_exploration(cfg, run, args.animate))
    sys.stdout.write(exploration_report(res))
    return 0


def _draw_first_world(cfg, runs, titles, args) -> None:
    """``--compare``'s figures: world 0 of every pair (the world ``explore --seed`` explores),
    the comparison's own runs of it, recorded."""
    from ..exploration.figures import animate_explorations, plot_explorations

    if args.plot:
        write_plot(args.plot, lambda: plot_explorations(cfg, runs, args.plot, titles=titles))
    if args.animate:
        write_plot(args.animate, lambda: animate_explorations(cfg, runs, args.animate,
                                                              titles=titles))
