"""The collisions of one (planner, controller) pair in the exploration benchmark's worlds, leg by
leg: where the leg started (estimate and truth), the localisation error and its sigma, the
nearest true obstacle and where the robot had mapped it, and the chosen spline's nominal gap.

    python benchmarks/exploration_collision.py POLICY_OR_hand [--planner frontier]
        [--worlds 50 | --world W ...] [--no-screen | --screen-path nominal] [--plot PNG]

``--worlds N``: the first N worlds; ``--world W`` (repeatable): those worlds only.
``--no-screen`` turns ``explore.screen_actions`` off: the behaviour before action screening;
``--screen-path nominal`` screens the spline curve instead of the driven path.  ``--plot``
draws the first four colliding legs: the true and the mapped discs, the chosen spline as a
curve and as the follower drives it in the filter's noiseless model, and the true and
estimated paths.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import importlib

import numpy as np

from slampilot.config import load_config
from slampilot.controllers import from_spec
from slampilot.exploration import explore, planner_from_name
from slampilot.exploration.compare import world_seed
from slampilot.exploration.screening import driven_paths, screen_action, spline_gaps
from slampilot.fileio import check_outputs
from slampilot.drawing import figure_format
from slampilot.models.obstacles import polylines_clearance, segments_clearance
from slampilot.models.splines import ActionSet

ROOT = Path(__file__).resolve().parents[1]
# The module, not the function that the package re-exports under the same name.
explore_module = importlib.import_module("slampilot.exploration.explore")
SEED = 14  # benchmarks/exploration.py's


def describe(cfg, run, leg: int, driven: dict) -> str:
    """One colliding leg in words; ``driven`` maps a leg number to the chosen action's driven
    path (positions, points) as screening saw it."""
    f, t = run.frames[leg], run.timeline[leg]
    a, b = f.start_estimate, np.array(t["waypoint"])
    tp, ep = f.true_path, f.est_path
    err = np.hypot(*(tp[:, :2] - ep[:, :2]).T)
    sig = np.sqrt(np.linalg.eigvalsh(f.pose_covs[:, :2, :2])[:, -1])
    true_obs, mapped = run.scenarios.obstacles[0], f.known_obstacles
    gaps = np.hypot(tp[:, None, 0] - true_obs[:, 0], tp[:, None, 1] - true_obs[:, 1]) \
        - true_obs[:, 2]
    k, i = np.unravel_index(np.argmin(gaps), gaps.shape)
    j = int(np.argmin(np.hypot(*(mapped[:, :2] - true_obs[i, :2]).T))) if len(mapped) else -1
    turn = np.degrees(np.angle(np.exp(1j * (np.arctan2(b[1] - a[1], b[0] - a[0]) - a[2]))))
    lines = [f"leg {leg + 1}: action {t['action']} (screened {t['action_screened']}), "
             f"{t['steps']} steps, estimate {t['corridor_deviation_m']:.2f} m from the line",
             f"  start estimate {np.round(a, 2).tolist()}, true {np.round(tp[0], 2).tolist()}; "
             f"waypoint {np.round(b, 2).tolist()} at bearing "
             f"{turn:+.0f} deg from the "
             "heading",
             f"  position error {err[0]:.2f} m at the start (sigma {sig[0]:.2f}), {err[k]:.2f} m "
             f"at the collision (sigma {sig[k]:.2f})",
             f"  true obstacle {np.round(true_obs[i], 2).tolist()}: "
             f"{float(segments_clearance(true_obs[i:i + 1], a[None, :2], b[None])[0]):.2f} m "
             "from the corridor line"]
    if j >= 0:
        nominal = spline_gaps(a, b, ActionSet.from_config(cfg.actions).params[[t["action"]]],
                              mapped[j:j + 1])[0] if t["action"] >= 0 else float("nan")
        path = driven.get(leg)
        drove = (float(polylines_clearance(mapped[j:j + 1], path[0][None], [path[1]])[0])
                 if path is not None else float("nan"))
        start_gap = float(np.hypot(*(a[:2] - mapped[j, :2])) - mapped[j, 2])
        lines.append(f"  mapped at {np.round(mapped[j], 2).tolist()} (offset "
                     f"{np.hypot(*(mapped[j, :2] - true_obs[i, :2])):.2f} m; the start "
                     f"estimate {start_gap:.2f} m from its edge); the chosen "
                     f"spline's gap to it {nominal:.2f} m as a curve, {drove:.2f} m as driven "
                     "in the filter's noiseless model (negative: through it)")
    return "\n".join(lines)


def plot_legs(cfg, legs: list, path) -> None:
    """The colliding legs ``legs`` ((world, run, leg, driven path) each), side by side."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    from slampilot.exploration.screening import nominal_splines
    from slampilot.drawing import save_figure

    params = ActionSet.from_config(cfg.actions).params
    fig, axes = plt.subplots(1, len(legs), figsize=(5.0 * len(legs), 5.0), squeeze=False)
    for ax, (w, run, leg, drove) in zip(axes[0], legs):
        f, t = run.frames[leg], run.timeline[leg]
        a, b = f.start_estimate, np.array(t["waypoint"])
        centre = f.true_path[0, :2]
        for x, y, r in run.scenarios.obstacles[0]:
            ax.add_patch(Circle((x, y), r, facecolor="0.8", edgecolor="0.4", hatch="//"))
        for x, y, r in f.known_obstacles:
            ax.add_patch(Circle((x, y), r, fill=False, edgecolor="k", linestyle="--"))
        if t["action"] >= 0:
            curve = nominal_splines(a, b, params[[t["action"]]])[0]
            ax.plot(*curve.T, color="tab:green", label=f"spline {t['action']} as a curve")
        ax.plot(*drove[0].T, color="tab:orange", linewidth=4, alpha=0.6,
                label="as driven in the filter's model")
        ax.plot(*f.true_path[:, :2].T, color="k", label="true path")
        ax.plot(*f.est_path[:, :2].T, color="tab:blue", linestyle="--", label="estimated path")
        ax.plot(*b, "r*", markersize=10, label="waypoint")
        ax.set_xlim(centre[0] - 4.0, centre[0] + 4.0)
        ax.set_ylim(centre[1] - 4.0, centre[1] + 4.0)
        ax.set_aspect("equal")
        ax.set_title(f"world {w}, leg {leg + 1}")
        ax.legend(loc="lower left", fontsize=7)
    save_figure(fig, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("controller", help="hand, or a policy file")
    ap.add_argument("--planner", default="frontier")
    ap.add_argument("--worlds", type=int, default=50)
    ap.add_argument("--world", type=int, action="append", help="only this world (repeatable)")
    ap.add_argument("--budget", type=float, default=150.0)
    ap.add_argument("--no-screen", action="store_true")
    ap.add_argument("--screen-path", choices=("driven", "nominal"), default="driven")
    ap.add_argument("--plot", help="draw the first four colliding legs here")
    args = ap.parse_args(argv)
    if args.plot:  # before the explorations: the figure must not land on the policy read
        figure_format(args.plot)
        check_outputs({"plot": args.plot},
                      {"the policy": None if args.controller == "hand" else args.controller})
    cfg = load_config(ROOT / "configs" / "explore.toml")
    cfg = cfg.replace(explore={"screen_actions": not args.no_screen,
                               "screen_path": args.screen_path})
    spec = args.controller if args.controller == "hand" else f"policy:{args.controller}"
    worlds = args.world or range(args.worlds)
    total = legs = 0
    drawn = []
    for w in worlds:
        driven = {}

        def spy(s, controller, sim, state, sc, leg, *rest):
            # The driven path of the action each leg drives, from the leg's start state.
            action, screened = screen_action(s, controller, sim, state, sc, leg, *rest)
            a = int(np.asarray(action).reshape(-1)[0])
            paths, n = driven_paths(sim, state, sc.waypoints[0, leg], [a])
            driven[leg] = (paths[0, :n[0]], int(n[0]))
            return action, screened

        explore_module.screen_action = spy
        try:
            run = explore(cfg, planner_from_name(args.planner, cfg), from_spec(spec, cfg),
                          args.budget, world_seed(SEED, w), record=True)
        finally:
            explore_module.screen_action = screen_action
        legs += run.legs
        for leg, t in enumerate(run.timeline):
            if t["collided"]:
                total += 1
                sys.stdout.write(f"world {w}, {describe(cfg, run, leg, driven)}\n")
                if len(drawn) < 4:
                    drawn.append((w, run, leg, driven[leg]))
    sys.stdout.write(f"{total} collisions in {legs} legs\n")
    if args.plot and drawn:
        plot_legs(cfg, drawn, args.plot)
        sys.stdout.write(f"wrote {args.plot}\n")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
