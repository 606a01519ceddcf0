"""The picture of docs/controllers.md: a leg that needs a big turn, under high turn noise and low
translation noise, driven by the hand controller and by the best of the spline actions.

    python benchmarks/turn_picture.py --results benchmarks/results/turn_picture.json
    python benchmarks/turn_picture.py --config defaults --no-plot \
        --results benchmarks/results/turn_picture_defaults.json

    python benchmarks/turn_picture.py --no-plot --animate docs/images/turn_vs_hand.gif

The first writes docs/images/turn_vs_hand.png under the paper's protocol
(``configs/kollar-roy-2006.toml``: the textbook EKF, no measurement before the first command, so
the hand controller's turn in place has nothing to anchor its heading); the second measures the
same leg with the project's defaults (the invariant filter and its first look).

The leg is the first of ``--seed``'s scenarios whose waypoint is more than ``--min-turn`` degrees
off the start heading.  All 160 actions and the hand controller drive it from the same start,
with the same landmarks and noise (one batch); the best action is the one that arrives with the
smallest final pose uncertainty (trace of the filter's pose covariance).  Both are then driven
again with recording on and drawn on one axes by slampilot.plots.plot_trial_comparison;
``--animate`` writes them side by side in lockstep (slampilot.plots.animate_comparison).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from slampilot.config import load_config
from slampilot.fileio import atomic_write_json, check_outputs
from slampilot.models.follower import HAND, heading_error
from slampilot.plots import animate_comparison, check_animation_path, plot_trial_comparison
from slampilot.controllers import FixedAction, HandController, drive
from slampilot.sim import BatchState, LegSimulator, Scenarios

ROOT = Path(__file__).resolve().parents[1]
TURN_NOISE = ["noise.rot=0.4", "noise.trans=0.01"]
PAPER_PROTOCOL = ROOT / "configs" / "kollar-roy-2006.toml"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=7, help="scenario seed (default 7)")
    p.add_argument("--min-turn", type=float, default=90.0,
                   help="turn the leg must need, degrees (default 90)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help=f"config override, after {' '.join(TURN_NOISE)} (repeatable)")
    p.add_argument("--config", default=str(PAPER_PROTOCOL),
                   help="config (default: the paper's protocol, configs/kollar-roy-2006.toml; "
                        "'defaults' for the built-in defaults)")
    p.add_argument("--out", default=str(ROOT / "docs" / "images" / "turn_vs_hand.png"))
    p.add_argument("--no-plot", action="store_true", help="measure only; draw no picture")
    p.add_argument("--animate", default=None, metavar="OUT.gif",
                   help="also write the two drives as an animation, side by side")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--results", default=None, metavar="FILE", help="write the figures as JSON")
    args = p.parse_args(argv)

    path = None if args.config == "defaults" else args.config
    check_outputs({"results": args.results, "out": None if args.no_plot else args.out,
                   "animate": args.animate},
                  {"the config": path})  # before any work: no output over the input
    if args.animate:
        check_animation_path(args.animate)
    cfg = load_config(path, TURN_NOISE + args.overrides)
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, args.seed, 50, 1)
    turn = np.array([abs(heading_error(*sc.start[i], *sc.waypoints[i, 0])) for i in range(len(sc))])
    big = np.nonzero(turn > np.deg2rad(args.min_turn))[0]
    if len(big) == 0:
        p.error(f"no leg of seed {args.seed} needs a turn over {args.min_turn:g} degrees")
    i = int(big[0])
    one = sc.subset([i])

    # Every controller on this leg, in one batch.
    A = sim.n_actions
    state = BatchState.fresh(cfg, one, np.zeros(A + 1, dtype=np.int64))
    out = sim.run(state, one, 0, np.arange(HAND, A))
    trace = np.einsum("bii->b", state.pose_cov)
    spline = np.where(out.failed[1:], np.inf, trace[1:])
    best = int(np.argmin(spline))

    hand = drive(sim, HandController(), one, 1, record=True)
    spl = drive(sim, FixedAction(best), one, 1, record=True)
    # The recorded runs are the batch's runs (same scenario, same noise).
    assert hand.pose_uncertainty[0] == trace[0] and spl.pose_uncertainty[0] == trace[1 + best]
    h, s = hand.summary(0), spl.summary(0)
    title = (f"{np.rad2deg(turn[i]):.0f} deg turn, noise.rot={cfg.noise.rot:g}, "
             f"noise.trans={cfg.noise.trans:g}: pose uncertainty hand {h['pose_uncertainty']:.4f}"
             f", action {best} {s['pose_uncertainty']:.4f}")
    if not args.no_plot:
        plot_trial_comparison(cfg, one, [hand, spl], args.out, title=title)
    if args.animate:
        animate_comparison(cfg, one, [hand, spl], args.animate)
    figures = {
        "config": "defaults" if path is None else Path(path).resolve().relative_to(ROOT).as_posix()
        if Path(path).resolve().is_relative_to(ROOT) else str(path),
        "overrides": TURN_NOISE + args.overrides, "filter": cfg.filter.kind,
        "sense_at_start": cfg.filter.sense_at_start,
        "seed": args.seed, "scenario": i, "turn_deg": float(np.rad2deg(turn[i])),
        "hand": h, "best_action": best, "best_action_description": sim.actions.describe(best),
        "best": s, "spline_actions_beating_hand": int(np.sum(spline < trace[0])),
        "spline_actions_failed": int(out.failed[1:].sum()),
        "out": None if args.no_plot else Path(args.out).name,
    }
    if args.results:
        atomic_write_json(args.results, figures)
    if args.json:
        sys.stdout.write(json.dumps(figures, indent=2) + "\n")
    else:
        sys.stdout.write(
            f"leg: seed {args.seed}, scenario {i}, turn {figures['turn_deg']:.1f} deg\n"
            f"hand controller  pose uncertainty {h['pose_uncertainty']:.5f}, path "
            f"{h['path_length_m']:.2f} m, {h['steps']} steps\n"
            f"best action      pose uncertainty {s['pose_uncertainty']:.5f}, path "
            f"{s['path_length_m']:.2f} m, {s['steps']} steps "
            f"({figures['best_action_description']})\n"
            f"{figures['spline_actions_beating_hand']} of {A} actions beat the hand controller "
            f"({figures['spline_actions_failed']} failed)\n"
            + ("" if args.no_plot else f"wrote {args.out}\n")
            + (f"wrote {args.animate}\n" if args.animate else ""))
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
