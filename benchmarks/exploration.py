"""Exploration with obstacles: planners and controllers compared on the same seeded worlds.

    python benchmarks/exploration.py [--worlds 50] [--budget 150] [--policies DIR]
    python benchmarks/exploration.py --office | --oracle | --views | --rolled-in | --doc-only

Trains (or reuses, from ``--policies``, when their configs match) two one-step policies with
the paper's protocol (m1 = 1000, 160 actions, m2 = 1) and smoothed labels: one with the
corridor penalty of sec. IV-D (``obstacles.corridor_penalty = 10``, corridor width 3 m) and the
same one without it.  Then, in ``configs/explore.toml``'s worlds (eight disc obstacles, line of
sight), explores ``--worlds`` seeded worlds with every (planner, controller) pair on the same
worlds and noise, budget ``--budget`` m, and measures each policy's corridor exits on 1000
random legs of its training distribution; explores the two policies again with
``explore.screen_actions`` off; drives every leg of the hand controller's frontier explorations
again from the same state with hand, the two corridor policies and the one-step oracle (leg by
leg); explores the office floor (``--office`` alone); explores with the planning oracle as
the controller, with what winning most worlds on the truth would take (``--oracle`` alone);
compares where the map keeps an obstacle (``explore.obstacle_view``, ``--views`` alone); and
explores with the corridor policy's settings trained on rolled-in start states, the last step
of a four-step policy (``--rolled-in`` alone).
Writes ``docs/exploration.md``, the figures ``docs/images/exploration.png`` (one exploration
per pair on world 0) and ``docs/images/exploration_office.png``, and
``benchmarks/results/exploration*.json``; ``--doc-only`` rewrites the page from the saved
results.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from slampilot.config import Config, load_config
from slampilot.controllers import PolicyController, from_spec
from slampilot.controllers.base import Controller
from slampilot.models.follower import HAND
from slampilot.exploration import collision_legs, explore, planner_from_name
from slampilot.exploration.compare import compare_explorations, world_seed
from slampilot.evaluation.statistics import win_probability_if_consistent, wilson_interval
from slampilot.exploration.figures import plot_explorations
from slampilot.fileio import atomic_write_json, atomic_write_text
from slampilot.learning.policy_file import load_policy
from slampilot.learning.training import train
from slampilot.sim import BatchState, LegSimulator, Scenarios

ROOT = Path(__file__).resolve().parents[1]
SEED = 14
POLICIES = {"corridor": {"psdp": {"labels": "smoothed"},
                         "obstacles": {"corridor_penalty": 10.0}},
            "plain": {"psdp": {"labels": "smoothed"}},
            # The paper's argmax labels with the penalty: measured on training legs only.
            "corridor_argmax": {"obstacles": {"corridor_penalty": 10.0}}}
PAIRS = [("frontier", "hand"), ("frontier", "corridor"), ("frontier", "plain"),
         ("infogain", "hand"), ("infogain", "corridor")]


def _policy(name: str, folder: Path, log: dict, overrides: dict | None = None):
    cfg = Config().replace(**(POLICIES[name] if overrides is None else overrides))
    path = folder / f"{name}.policy"
    if path.exists() and load_policy(path).config == cfg:
        return path
    t0 = time.perf_counter()
    train(cfg, path, workers=2)
    log[name] = time.perf_counter() - t0
    sys.stderr.write(f"trained {name} in {log[name]:.0f} s\n")
    return path


def training_exits(path: Path, n: int = 1000) -> dict:
    """Corridor exits of a policy on ``n`` random first legs of its training distribution."""
    cfg = Config().replace(obstacles={"corridor_penalty": 1.0})  # checked, width as trained
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed=[SEED, 99], count=n, legs=1)
    state = BatchState.fresh(cfg, sc)
    policy = load_policy(path)
    actions = PolicyController(policy).choose(sim, state, sc, 0, 1)
    out = sim.run(state, sc, 0, actions)
    hand = sim.run(BatchState.fresh(cfg, sc), sc, 0, -1)
    return {"legs": n, "exits": int(out.corridor_exit.sum()),
            "hand_exits": int(hand.corridor_exit.sum()),
            "classes": int(policy.steps[0].n_classes)}


LEG_METRICS = ("pose_uncertainty", "pose_error_sq", "map_sse")
PROBE_NOISE = 6
"""Noise streams each probed leg is driven on (legs l .. l + 5 of its world)."""


class _LegProbe(Controller):
    """Drives the hand controller, and at the start of every leg first drives that leg from the
    same state with hand and with each of ``rivals`` on :data:`PROBE_NOISE` noise streams, and
    records each one's mean of :data:`LEG_METRICS` after it."""

    name = "hand"

    def __init__(self, cfg, rivals: dict, rows: list):
        self.cfg, self.rivals, self.rows = cfg, rivals, rows

    def choose(self, sim, state, scenarios, leg, legs_total):
        K = PROBE_NOISE
        legs = (leg + np.arange(K)) % self.cfg.explore.max_legs
        wps = np.repeat(scenarios.waypoints[:, leg], K, axis=0)
        row = {"leg": int(leg)}
        for name, c in [("hand", None), *self.rivals.items()]:
            a = HAND if c is None else int(c.choose(sim, state, scenarios, leg, legs_total)[0])
            copy = state.take(np.zeros(K, dtype=int))
            sim.run(copy, scenarios, legs, np.full(K, a), waypoints=wps)
            m = copy.metrics(scenarios, self.cfg.world.size)
            row[name] = [float(np.mean(m[k])) for k in LEG_METRICS]
        self.rows.append(row)
        return np.full(len(state), HAND, dtype=np.int64)


def leg_by_leg(cfg, rivals: dict, worlds: int, budget: float) -> dict:
    """How often each of ``rivals`` (name -> controller spec) beats hand leg by leg in the hand
    controller's frontier explorations of ``worlds`` worlds, from the same state and on the same
    noise streams, on the first leg (a fresh filter: the training distribution) and the later
    ones."""
    rows: list = []
    probe = _LegProbe(cfg, {n: from_spec(c, cfg) for n, c in rivals.items()}, rows)
    for i in range(worlds):
        explore(cfg, planner_from_name("frontier", cfg), probe, budget, world_seed(SEED, i))
    first = np.array([r["leg"] == 0 for r in rows])
    hand = np.array([r["hand"] for r in rows])
    out = {"legs": len(rows), "first_legs": int(first.sum()), "noise_streams": PROBE_NOISE,
           "rivals": {}}
    for name in rivals:
        x = np.array([r[name] for r in rows])
        out["rivals"][name] = {
            part: {k: {"better": float(np.mean(x[mask, j] < hand[mask, j])),
                       "ci95": list(wilson_interval(int(np.sum(x[mask, j] < hand[mask, j])),
                                                    int(mask.sum()))),
                       "mean": float(np.mean(x[mask, j])), "hand_mean": float(np.mean(hand[mask, j]))}
                   for j, k in enumerate(LEG_METRICS)}
            for part, mask in (("first", first), ("later", ~first))}
    return out


def _fmt(s: dict, digits: int = 3) -> str:
    lo, hi = s["ci95"]
    return f"{s['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _frac(d: dict) -> str:
    lo, hi = d["ci95"]
    return f"{d['value']:.2f} [{lo:.2f}, {hi:.2f}]"


def _better(fb: dict, a: str, b: str, metric: str) -> dict:
    """How often ``a`` beats ``b`` on ``metric`` (value, Wilson interval), whichever order the
    report holds the pair in."""
    if f"{a} vs {b}" in fb:
        return fb[f"{a} vs {b}"][metric]
    v = fb[f"{b} vs {a}"][metric]
    wins = v["n"] - v["wins"] - v["ties"]
    lo, hi = wilson_interval(wins, v["n"])
    return {"value": wins / v["n"], "ci95": [lo, hi]}


def _predicted(res: dict, a: str, b: str) -> float | None:
    """The share of worlds in which ``a``'s true pose error would be below ``b``'s if both
    filters were consistent, whichever order the report holds the pair in (None if absent)."""
    pred = res.get("fraction_better_if_consistent", {})
    if f"{a} vs {b}" in pred:
        return (pred[f"{a} vs {b}"] or {}).get("pose_error_sq")
    p = (pred.get(f"{b} vs {a}") or {}).get("pose_error_sq")
    return None if p is None else 1.0 - p


def findings(res: dict, exits: dict, unscreened: dict | None = None) -> list[str]:
    """The claims of the issue, each stated with its numbers and whether it holds."""
    fb, pairs = res["fraction_better"], res["pairs"]
    out = []
    for planner in ("frontier", "infogain"):
        a, b = f"{planner}+policy:corridor", f"{planner}+hand"
        pe, sse = _better(fb, a, b, "pose_error_sq"), _better(fb, a, b, "map_sse")
        holds = pe["value"] > 0.5 and sse["value"] > 0.5
        tr = _better(fb, a, b, "pose_trace")
        pred = _predicted(res, a, b)
        why = ("" if pred is None else
               f" Its final pose trace is the lower in only {_frac(tr)} of the worlds, and "
               f"consistent filters with the two final covariances would give it the lower true "
               f"pose error in {pred:.2f} of them: the truth cannot be expected to favour it "
               f"while its own covariance does not.")
        out.append(f"- Learned (corridor policy) against hand with {planner}: lower true pose "
                   f"error in {_frac(pe)} of the worlds, lower map SSE in {_frac(sse)}; "
                   f"coverage {pairs[a]['coverage']['mean']:.3f} against "
                   f"{pairs[b]['coverage']['mean']:.3f}. "
                   + ("**Holds**: better in most worlds." if holds else
                      "**Does not hold**: the learned controller is not better in most worlds.")
                   + ("" if holds else why))
    ig, fr = pairs["infogain+hand"], pairs["frontier+hand"]
    half = _better(fb, "infogain+hand", "frontier+hand", "coverage_half_budget")
    per_m = _better(fb, "infogain+hand", "frontier+hand", "coverage_per_metre")
    out.append(f"- Information gain against nearest frontier (hand): coverage after half the "
               f"budget {ig['coverage_half_budget']['mean']:.3f} against "
               f"{fr['coverage_half_budget']['mean']:.3f} (infogain higher in {_frac(half)} of "
               f"the worlds); coverage per metre over the whole run "
               f"{100 * ig['coverage_per_metre']['mean']:.3f} against "
               f"{100 * fr['coverage_per_metre']['mean']:.3f} per 100 m (infogain higher in "
               f"{_frac(per_m)})"
               + (": infogain sees more in the first half, frontier finishes the last pockets "
                  "in fewer metres." if half["value"] > 0.5 > per_m["value"] else
                  (": infogain covers more per metre." if half["value"] > 0.5
                   and per_m["value"] > 0.5 else ": infogain does not cover more per metre.")))
    for planner in ("frontier", "infogain"):
        p = pairs[f"{planner}+policy:corridor"]
        ef = p["corridor_exit_fraction"]
        ok = (ef["value"] or 0) <= 0.01 and p["collisions_total"] == 0
        out.append(f"- Corridor policy with {planner}: corridor exits {p['corridor_exits_total']} "
                   f"of {p['legs_total']} legs ({100 * (ef['value'] or 0):.2f}%), collisions "
                   f"{p['collisions_total']}. " + ("**Holds** (<= 1%, none)." if ok else
                                                   "**Does not hold** in full."))
    pl = pairs["frontier+policy:plain"]
    out.append(f"- The same policy trained without the penalty leaves its corridor on "
               f"{pl['corridor_exits_total']} of {pl['legs_total']} legs and collides "
               f"{pl['collisions_total']} times in {pl['worlds_with_collision']} worlds "
               "(frontier"
               + (f"; {unscreened['pairs']['frontier+policy:plain']['collisions_total']} times "
                  f"in {unscreened['pairs']['frontier+policy:plain']['worlds_with_collision']}"
                  " worlds without screening" if unscreened else "")
               + f"); on training legs, {exits['plain']['exits']} of "
               f"{exits['plain']['legs']} exits against {exits['corridor']['exits']} for the "
               "corridor policy.")
    return out


def unscreened_sentence(unscreened: dict | None) -> str:
    """Where the corridor policy collides without screening (the comparison's worlds), and the
    first leg of world 20, which shows why a screen is needed at all."""
    if not unscreened:
        return ""
    pair = "frontier+policy:corridor"
    worlds = [i for i, c in enumerate(unscreened["per_world"][pair]["collisions"]) if c]
    text = (f" Without screening the corridor policy collides in {len(worlds)} of the "
            f"{unscreened['worlds']} worlds of the comparison"
            + (f" ({', '.join(map(str, worlds))}; "
               f"{unscreened['pairs'][pair]['collisions_total']} times, as it drives into what "
               "it hit again: below)" if worlds else ""))
    if 20 in worlds:
        text += (". In world 20, on the first leg, the start pose lies 1.1 m from a disc "
                 "(`obstacles.clearance`) and faces it, the waypoint is 95 degrees to its "
                 "right, and the chosen spline runs through the mapped disc, as a curve and as "
                 "driven, while the estimate is 0.04 m from the truth (`python benchmarks/"
                 "exploration_collision.py out/exploration/corridor.policy --world 20 "
                 "--no-screen` prints that leg)")
    return text + "."


def _pct(d: dict) -> str:
    lo, hi = d["ci95"]
    return f"{d['better']:.2f} [{lo:.2f}, {hi:.2f}]"


def why_findings(legs: dict) -> list[str]:
    """What the leg-by-leg probe says about the learned controller's explorations."""
    r = legs["rivals"]
    a, c, o = r["corridor_argmax"], r["corridor"], r["oracle"]
    return [
        f"- Why not, leg by leg ({legs['legs']} legs of the hand controller's frontier "
        f"explorations, each driven again from the same state by hand and by each rival on "
        f"{legs['noise_streams']} noise streams): on the first leg, a fresh filter as in "
        f"training, the argmax-label corridor policy beats hand on the pose trace in "
        f"{_pct(a['first']['pose_uncertainty'])} of the legs and on true pose error in "
        f"{_pct(a['first']['pose_error_sq'])}; on the later legs, whose filters hold a map "
        f"and a grown covariance, in {_pct(a['later']['pose_uncertainty'])} and "
        f"{_pct(a['later']['pose_error_sq'])} (the smoothed corridor policy: "
        f"{_pct(c['later']['pose_uncertainty'])} and {_pct(c['later']['pose_error_sq'])}). "
        "The policies' features are the waypoints' range and bearing alone: they carry a "
        "shape that sees more of an unknown world, not where the mapped landmarks are. The "
        "one-step oracle, which tries every spline in its own noiseless model of the map, "
        f"beats hand on the later legs' trace in {_pct(o['later']['pose_uncertainty'])}, on "
        f"true pose error in {_pct(o['later']['pose_error_sq'])} and on map SSE in "
        f"{_pct(o['later']['map_sse'])}: mid-exploration the better spline depends on the "
        "map, which a policy over these features cannot read.",
    ]


def leg_table(legs: dict) -> list[str]:
    """The leg-by-leg table: per rival, first and later legs, how often it beats hand."""
    lines = ["| rival | legs | pose trace | true pose error | map SSE | mean trace | mean true "
             "error |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, r in legs["rivals"].items():
        for part in ("first", "later"):
            d = r[part]
            lines.append(
                f"| {name} | {part} | {_pct(d['pose_uncertainty'])} | "
                f"{_pct(d['pose_error_sq'])} | {_pct(d['map_sse'])} | "
                f"{d['pose_uncertainty']['mean']:.3f} / "
                f"{d['pose_uncertainty']['hand_mean']:.3f} | "
                f"{d['pose_error_sq']['mean']:.3f} / {d['pose_error_sq']['hand_mean']:.3f} |")
    return lines


def write_doc(res: dict, exits: dict, cmd: str, wall: float, unscreened: dict | None = None,
              legs: dict | None = None, office: dict | None = None,
              oracle: dict | None = None, views: dict | None = None,
              rolled_in: dict | None = None) -> str:
    pairs = res["pairs"]
    fb = res["fraction_better"]
    W = res["worlds"]
    lines = [
        "# Exploration with obstacles: planners and learned trajectories",
        "",
        f"Generated by `{cmd}` ({wall:.0f} s); every number below comes from that run "
        "(`benchmarks/results/exploration.json` holds them all, per world) unless the section "
        "names another command beside it (the oracle, rolled-in, office and views runs of the "
        "same script, named where they are used). A few sentences say what happened before a "
        "mend (\"before ...\"): those figures are from the command named beside them on the code "
        "of that time, kept as the record of why the mend was made, and are not regenerated.",
        "",
        "The paper learns how to drive between waypoints that \"some high-level exploration "
        "planner\" chooses, and proposes (sec. IV-D) corridors and obstacle penalties without "
        "building them. `slampilot explore` builds the whole loop: a planner chooses the next "
        "k waypoints in the robot's map, a controller drives each leg on the engine among the "
        "true obstacles, the map is updated, and the plan is made again.",
        "",
        "## What the parts do",
        "",
        "- **World.** `configs/explore.toml`: the paper's 35 m world, robot, sensor and 15 "
        "landmarks, with eight disc obstacles (radius 0.5 to 2 m, at least 1 m from every "
        "landmark and the start) that hide the landmarks behind them (`obstacles.occlusion`). "
        "A true step into an obstacle is a collision: the robot stays put and the leg fails. "
        "An obstacle file (`obstacles.file`, format in `models/obstacles.py`) gives every "
        "world the same discs and walls (a wall is a row of overlapping discs; the office "
        "floor below), and `world.landmark_file` the same landmarks (one `x y` per line, "
        "`models/world.py`), with each world's start, waypoints and noise drawn as before "
        "(`docs/real-robot.md`, section 4, explores the MRCLAM room's own landmarks).",
        "- **Map.** A 0.5 m coverage grid of the cells the sensor has seen from the estimated "
        "poses (range 10 m, line of sight past the obstacles found); an obstacle is found when "
        "its edge comes within sensor range of the true path, and enters the map at its exact "
        "range and bearing from the estimated pose of that step: the map shares the "
        "estimate's frame, as a real robot's does, and carries its pose error.",
        "- **Corridors.** Every planned leg has a corridor of width 3 m "
        "(`obstacles.corridor_width`) around the straight segment from the start estimate to "
        "the waypoint: clear of the found obstacles by 1.5 m, and with its centre line through "
        "cleared cells (within sensor range of a passed pose, in any direction), so no unknown "
        "obstacle can lie on it (obstacles are found by range, whatever the field of view). "
        "With this world's 360-degree sensor the cleared cells are the seen ones. With a "
        "camera's field of view (`sensor.fov_deg`) they are more: before they were told "
        "apart, a robot that started facing the edge of a small world (12 m, 65 degrees, "
        "6.8 m range, legs of 3-6 m: the MRCLAM room of `docs/real-robot.md`) found no "
        "corridor through its seen wedge and stopped before its first leg in 3 of 4 seeds "
        "(coverage 0.014 to 0.108; `slampilot explore --set world.size=12 --set "
        "sensor.fov_deg=65 --set sensor.max_range=6.8 --set mdp.min_leg=3 --set "
        "mdp.max_leg=6 --seed S`); now every seed covers the world. Frontiers likewise are "
        "the known-free (cleared) cells next to unseen ones, so a camera that starts facing "
        "out of the world (seed 18 of that world starts 0.2% covered) turns toward one and "
        "looks (`tests/exploration/test_field_of_view.py`). Explorations with a 360-degree "
        "sensor are unchanged by both (the JSON of `slampilot explore --config "
        "configs/explore.toml --seed 3 --planner infogain --budget-m 80` and `--seed 5 "
        "--planner frontier` is the same before and after, timings aside). "
        "The engine records the estimated path's largest distance from the "
        "line (the corridor is a line in the robot's map, and what a controller can keep to; "
        "its localisation error, which grows over an exploration, is judged by the "
        "collisions of the true path); more than half the width is a corridor exit. Planned "
        "legs are at most 15 m (`mdp.max_leg`, the legs the policies are trained on).",
        "- **Screening.** The policies were trained in empty worlds and choose their spline "
        "from the estimate and the waypoints alone; every spline leaves along the robot's "
        "heading. Before a leg, the path the follower drives along the chosen spline in the "
        "filter's noiseless model (from the start estimate, its turn-rate limit included; "
        "`explore.screen_path`) is checked against the mapped obstacles: one that comes nearer "
        "to one than 0.3 m + 1 sigma of the start estimate's position "
        "(`explore.action_clearance`, `explore.clearance_sigmas`; at most the hand action's "
        "own driven gap) is replaced by the policy's allowed action with the most one-vs-one "
        "votes whose driven path keeps to the corridor, the hand action when there is none "
        "(`explore.screen_actions`; the JSON counts `actions_screened`). Screening the spline "
        "curve instead (`explore.screen_path = \"nominal\"`, the behaviour before) misses "
        "the legs whose waypoint lies behind the robot: the spline doubles back in a hairpin "
        "that the follower drives as a loop about 1 m wide (below)." + unscreened_sentence(
            unscreened),
        "- **Nearest frontier** (Yamauchi 1997, as ROS `explore_lite`): frontier cells (seen, "
        "free, next to unseen) grouped into 8-connected regions; the nearest frontier cell with "
        "a valid corridor.",
        "- **Information gain**: candidates on four rings from 7 to 15 m (the legs the "
        "policies were trained on) in 24 directions, plus the nearest cell of each frontier "
        "region; each scored by the area it expects to see along its corridor (the grid's own "
        "sensor model, occlusion included) plus 100 x the covariance trace of the mapped "
        "landmarks within range of it (what re-observing them can remove), divided by its "
        "length + 2 m. Corridors that show less than 10 m^2 are not candidates.",
        "- Both plan k waypoints ahead by chaining their choice on the map they expect, and "
        "when nothing is reachable by one straight corridor they take the straight hop that "
        "minimises its length plus the grid path distance (Dijkstra through seen cells) to the "
        "frontier. The plan is made again after every leg (the map has changed); a plan whose "
        "corridors a newly found obstacle blocks is counted as a replan.",
        "",
        "## One exploration per pair, world 0",
        "",
        "![one exploration per pair](images/exploration.png)",
        "",
        "Grey: unseen; hatched: true obstacles; dark: the obstacles as the robot mapped them "
        "(offset from the truth by its pose error when it found them); x: true landmarks, red: "
        "their estimates with 2-sigma ellipses; black: true path; blue: estimated path; green: "
        "the corridors. `slampilot explore --config configs/explore.toml --seed S --animate "
        "OUT.gif` animates one run; `slampilot explore --config configs/explore.toml --compare "
        "--pairs frontier:hand,frontier:policy:FILE --seed S --plot OUT.png --animate OUT.gif` "
        "draws world 0 of each pair (the world `--seed S` explores alone), a panel per pair, "
        "the animation side by side in lockstep by time step "
        "(`slampilot.exploration.figures.animate_explorations`; at most 4 pairs).",
        "",
        "## What it shows",
        "",
        *findings(res, exits, unscreened),
        *(why_findings(legs) if legs else []),
        *(oracle_finding(oracle) if oracle else []),
        *(rolled_in_finding(rolled_in) if rolled_in else []),
        *(views_finding(views) if views else []),
        "",
        f"## {W} seeded worlds, budget {res['budget_m']:g} m",
        "",
        "Every pair explores the same worlds with the same noise streams (leg l of world i "
        "drives on noise stream l of world i). Means with Student-t 95% intervals; an "
        "exploration stops at the budget (finishing its leg), at 99% coverage, or when no "
        "frontier is left.",
        "",
        "| pair | coverage | coverage at half budget | map SSE (m^2) | true pose error | "
        "pose trace | pose NEES (3 when honest) | metres | legs | collisions | "
        "corridor exits (of legs) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, p in pairs.items():
        ef = p["corridor_exit_fraction"]
        lines.append(
            f"| {name} | {_fmt(p['coverage'])} | {_fmt(p['coverage_half_budget'])} | "
            f"{_fmt(p['map_sse'], 2)} | {_fmt(p['pose_error_sq'], 4)} | "
            f"{_fmt(p['pose_trace'], 4)} | {_fmt(p['pose_nees'], 3)} | "
            f"{p['path_length_m']['mean']:.1f} | "
            f"{p['legs']['mean']:.1f} | {p['collisions_total']} in "
            f"{p['worlds_with_collision']} worlds | {p['corridor_exits_total']} of "
            f"{p['legs_total']} ({100 * (ef['value'] or 0):.1f}%, "
            f"[{100 * ef['ci95'][0]:.1f}, {100 * ef['ci95'][1]:.1f}]) |")
    lines += [
        "",
        "### Learned against hand (same planner, same budget)",
        "",
        "Fraction of worlds in which the learned controller ends with the lower value (Wilson "
        "95% interval). The predicted column is the share of worlds in which its true pose "
        "error would be the lower if both filters were consistent, from the two final pose "
        "covariances (Monte Carlo; `fraction_better_if_consistent` in the JSON): a world's "
        "error is one draw around its covariance, so this is what the traces allow on the "
        "truth:",
        "",
        "| comparison | true pose error | ... predicted by consistent filters | map SSE | "
        "pose trace | coverage higher |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    def row(a, b, label):
        def f(m):
            return _frac(_better(fb, a, b, m))
        p = _predicted(res, a, b)
        p = "-" if p is None else f"{p:.2f}"
        return (f"| {label} | {f('pose_error_sq')} | {p} | {f('map_sse')} | "
                f"{f('pose_trace')} | {f('coverage')} |")

    lines += [row("frontier+policy:corridor", "frontier+hand", "corridor policy vs hand, frontier"),
              row("frontier+policy:plain", "frontier+hand", "unpenalised policy vs hand, frontier"),
              row("infogain+policy:corridor", "infogain+hand",
                  "corridor policy vs hand, infogain"),
              row("frontier+policy:corridor", "frontier+policy:plain",
                  "corridor vs unpenalised policy, frontier")]
    ig, fr = pairs["infogain+hand"], pairs["frontier+hand"]
    d = fb["frontier+hand vs infogain+hand"]
    lines += [
        "",
        "### Information gain against nearest frontier (hand controller)",
        "",
        f"- Coverage after half the budget ({res['budget_m'] / 2:g} m): infogain "
        f"{_fmt(ig['coverage_half_budget'])}, frontier {_fmt(fr['coverage_half_budget'])}; "
        f"frontier higher in {_frac(d['coverage_half_budget'])} of the worlds.",
        f"- Coverage per metre over the whole run (coverage / metres driven, x100): infogain "
        f"{100 * ig['coverage_per_metre']['mean']:.3f}, frontier "
        f"{100 * fr['coverage_per_metre']['mean']:.3f}; frontier higher in "
        f"{_frac(d['coverage_per_metre'])} of the worlds. Runs that reach 99% coverage stop "
        "early, so this ratio also rewards finishing; the half-budget coverage compares them "
        "at equal metres.",
        f"- Final coverage: infogain {_fmt(ig['coverage'])} in "
        f"{ig['path_length_m']['mean']:.1f} m, frontier {_fmt(fr['coverage'])} in "
        f"{fr['path_length_m']['mean']:.1f} m.",
        "",
        "### Corridor-aware learning (sec. IV-D)",
        "",
        "Both explored policies: one step, m1 = 1000, m2 = 1, 160 actions, labels smoothed "
        "over the 50 nearest start states (`psdp.labels = \"smoothed\"`). The corridor "
        "policy's leg reward subtracts 10 for a leg whose estimate leaves the 3 m corridor "
        "(`obstacles.corridor_penalty = 10`). The same penalty with the paper's argmax labels "
        f"({exits['corridor_argmax']['classes']} classes for the SVM, against "
        f"{exits['corridor']['classes']} smoothed) is in the last row, measured on training "
        "legs only.",
        "",
        "| policy | exits on 1000 random training-distribution legs | exits in the "
        "explorations (frontier) | collisions in the explorations (frontier) |",
        "| --- | --- | --- | --- |",
    ]
    for name in ("corridor", "plain"):
        p = pairs[f"frontier+policy:{name}"]
        e = exits[name]
        lines.append(f"| {name} | {e['exits']} of {e['legs']} "
                     f"({100 * e['exits'] / e['legs']:.1f}%) | {p['corridor_exits_total']} of "
                     f"{p['legs_total']} | {p['collisions_total']} |")
    e = exits["corridor_argmax"]
    lines += [f"| hand (for scale) | {exits['corridor']['hand_exits']} of "
              f"{exits['corridor']['legs']} | {fr['corridor_exits_total']} of "
              f"{fr['legs_total']} | {fr['collisions_total']} |",
              f"| corridor, argmax labels | {e['exits']} of {e['legs']} "
              f"({100 * e['exits'] / e['legs']:.1f}%) | - | - |", ""]
    if unscreened:
        lines += [
            "### Without screening (`explore.screen_actions = false`)",
            "",
            "The same worlds and noise with the policies' own choices driven whatever the map "
            "holds. A collision ends the leg with the robot where it stopped, facing what it "
            "hit; unscreened, a policy whose splines leave along the heading drives into it "
            "again on the next leg, leg after leg, so the collision counts include those "
            "repeats and the worlds with a collision are the figure to compare. (Before the "
            "robot mapped the obstacles around it again after a bump, such an exploration "
            "ended at its first collision: its estimate lay inside the disc as first mapped "
            "(world 25 of the plain policy: 0.055 m inside it, the true pose 0.088 m outside "
            "the true disc), no corridor left it and the planner stopped; then 38 collisions "
            "in 30 worlds for the plain policy.)",
            "",
            "| pair | collisions, screened | collisions, unscreened | corridor exits, screened "
            "| corridor exits, unscreened |",
            "| --- | --- | --- | --- | --- |",
        ]
        for name, u in unscreened["pairs"].items():
            p = pairs[name]
            lines.append(f"| {name} | {p['collisions_total']} in {p['worlds_with_collision']} "
                         f"worlds | {u['collisions_total']} in {u['worlds_with_collision']} "
                         f"worlds | {p['corridor_exits_total']} of {p['legs_total']} | "
                         f"{u['corridor_exits_total']} of {u['legs_total']} |")
        lines.append("")
    if legs:
        lines += [
            "### Leg by leg from the same state",
            "",
            f"Every leg of the hand controller's frontier explorations ({legs['legs']} legs, "
            f"{legs['first_legs']} of them first legs) driven again from its start state by "
            f"hand and by each rival on {legs['noise_streams']} noise streams; the fraction of "
            "legs in which the rival's mean after the leg is the lower (Wilson 95%), and the "
            "means (rival / hand).",
            "",
            *leg_table(legs),
            "",
        ]
    if oracle:
        lines += oracle_section(oracle)
    if rolled_in:
        lines += rolled_in_section(rolled_in)
    if office:
        lines += office_section(office)
    if views:
        lines += views_section(views)
    return "\n".join(lines) + "\n"


OFFICE = ROOT / "configs" / "office.obstacles"
OFFICE_RESULTS = ROOT / "benchmarks" / "results" / "exploration_office.json"
#: Worlds of the office comparison (at the default --worlds): twice the open world's, as a
#: first run of 50 put the two controllers within its intervals of each other.
OFFICE_WORLDS = 100


def pairs_table(pairs: dict) -> list[str]:
    """The per-pair table of the office and oracle sections."""
    lines = ["| pair | coverage | map SSE (m^2) | true pose error | pose trace | pose NEES | "
             "metres | collisions | corridor exits (of legs) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, p in pairs.items():
        lines.append(f"| {name} | {_fmt(p['coverage'])} | {_fmt(p['map_sse'], 2)} | "
                     f"{_fmt(p['pose_error_sq'])} | {_fmt(p['pose_trace'])} | "
                     f"{_fmt(p['pose_nees'], 3)} | {p['path_length_m']['mean']:.1f} | "
                     f"{p['collisions_total']} in {p['worlds_with_collision']} worlds | "
                     f"{p['corridor_exits_total']} of {p['legs_total']} |")
    return lines


def office_section(off: dict) -> list[str]:
    """The office floor: walls with doorways, hand against the corridor policy."""
    res = off["comparison"]
    pairs, fb = res["pairs"], res["fraction_better"]
    lines = [
        "## An office floor with walls",
        "",
        f"`{off['command']}` ({off['wall_s']:.0f} s; `{OFFICE_RESULTS.relative_to(ROOT)}`): "
        "the same robot and sensor in `configs/office.obstacles`, a 35 m floor split by a "
        "0.3 m wall with two 5 m doorways, its upper half split again with one, and three "
        f"pillars; {res['worlds']} seeded worlds (the floor is the same in each; landmarks, "
        f"start and noise are drawn per world), nearest frontier, {res['budget_m']:g} m.",
        "",
        "![an office floor, frontier and hand](images/exploration_office.png)",
        "",
    ]
    lines += pairs_table(pairs)
    a, b = "frontier+policy:corridor", "frontier+hand"
    pe, sse = _better(fb, a, b, "pose_error_sq"), _better(fb, a, b, "map_sse")
    pred = _predicted(res, a, b)
    holds = pe["value"] > 0.5 and sse["value"] > 0.5
    firm = pe["ci95"][0] > 0.5 and sse["ci95"][0] > 0.5
    verdict = ("**holds here, and its intervals are above one half**" if firm else
               "**holds here on the point estimates, but an interval reaches below one half**"
               if holds else "**does not hold here**")
    lines += [
        "",
        f"The corridor policy ends with the lower true pose error than hand in "
        f"{_frac(pe)} of the worlds (consistent filters with the final covariances: "
        f"{pred:.2f}) and the lower map SSE in {_frac(sse)}. Learned better than hand in most "
        f"worlds on both: {verdict}.",
        "",
    ]
    if off.get("collisions"):
        lines += ["Where the collisions come from: the first colliding world of each pair, "
                  "explored again with its timeline (after a bump the robot maps the obstacles "
                  "around it again from where it stopped, so one bump is rarely followed by "
                  "another):", ""]
    for c in off.get("collisions", []):
        corrected = c["error_sq_at"] < 0.2 * c["max_error_sq_before"]
        lines.append(
            f"- {c['pair']}, world {c['world']}: {c['collisions']} collision(s), the first on "
            f"leg {c['first_leg']}. Before it the estimate's true squared error reached "
            f"{c['max_error_sq_before']:.2f} m^2 (leg {c['max_error_leg']}); at the collision "
            f"it was {c['error_sq_at']:.2f} m^2. "
            + ("The obstacles near the path were mapped with the drifted estimate, and the "
               "re-observation that corrected the pose did not move them." if corrected else
               "The robot was still that far from where it believed it was."))
    lines.append("")
    return lines


ORACLE_RESULTS = ROOT / "benchmarks" / "results" / "exploration_oracle.json"
#: Worlds of the oracle comparison (at the default --worlds).
ORACLE_WORLDS = 100
#: Scales r of hand's final pose covariance at which the share of worlds a controller with
#: covariance r x hand's would win on the truth (consistent filters) is tabulated.
SCALES = (1.0, 0.9, 0.75, 0.6, 0.5, 0.4, 0.25)


def win_share_at_scale(covs: np.ndarray, r: float, seed: int) -> float:
    """The share of worlds in which a controller whose final pose covariance were ``r`` times
    hand's (``covs``, (W, 3, 3)) would end with the lower true pose error, both filters
    consistent: the mean of :func:`win_probability_if_consistent` over the worlds (the same
    draws for every ``r``, so the share is monotone in ``r``)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5CA1E]))
    return float(np.nanmean(win_probability_if_consistent(r * covs, covs, rng)))


def needed_share(worlds: int) -> float:
    """The least share of ``worlds`` wins whose Wilson 95% interval lies above one half."""
    for k in range(worlds + 1):
        if wilson_interval(k, worlds)[0] > 0.5:
            return k / worlds
    return float("nan")


def needed_scale(covs: np.ndarray, share: float, seed: int) -> float:
    """The largest scale r of hand's covariance that still wins ``share`` of the worlds on the
    truth (bisection on the monotone :func:`win_share_at_scale`)."""
    lo, hi = 1e-3, 1.0
    if win_share_at_scale(covs, hi, seed) >= share:
        return hi
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if win_share_at_scale(covs, mid, seed) >= share:
            lo = mid
        else:
            hi = mid
    return lo


#: The planners the oracle explores with, each against hand with the same planner.
ORACLE_PLANNERS = ("frontier", "infogain")
ORACLE_RIVALS = ("oracle", "oracle:map_trace")


def run_oracle(args) -> dict:
    """Hand against the planning oracle (pose trace, and whole-covariance trace) in the open
    world's exploration, with each planner, and what a controller would need to win most
    worlds on the truth."""
    t0 = time.perf_counter()
    cfg = load_config(ROOT / "configs" / "explore.toml")
    pairs = [(p, c) for p in ORACLE_PLANNERS for c in ("hand", *ORACLE_RIVALS)]
    worlds = ORACLE_WORLDS if args.worlds == 50 else args.worlds
    res = compare_explorations(cfg, pairs, worlds, args.budget, SEED)
    share = needed_share(worlds)
    scales, needed, ratios = {}, {}, {}
    for planner in ORACLE_PLANNERS:
        hand = np.asarray(res["final_pose_cov"][f"{planner}+hand"])
        needed[planner] = needed_scale(hand, share, SEED)
        scales[planner] = {f"{r:g}": win_share_at_scale(hand, r, SEED) for r in SCALES}
        for rival in ORACLE_RIVALS:
            r = (np.asarray(res["per_world"][f"{planner}+{rival}"]["pose_trace"])
                 / np.asarray(res["per_world"][f"{planner}+hand"]["pose_trace"]))
            ratios[f"{planner}+{rival}"] = {
                "median": float(np.median(r)), "below_1": float(np.mean(r < 1.0)),
                "at_or_below_needed": float(np.mean(r <= needed[planner])),
                "quartiles": [float(q) for q in np.quantile(r, [0.25, 0.75])]}
    cmd = "python benchmarks/exploration.py --oracle" + (
        f" --worlds {args.worlds}" if args.worlds != 50 else "") + (
        f" --budget {args.budget:g}" if args.budget != 150.0 else "")
    out = {"command": cmd, "wall_s": time.perf_counter() - t0, "comparison": res,
           "scales": scales, "needed_share": share, "needed_scale": needed,
           "trace_ratios": ratios}
    atomic_write_json(ORACLE_RESULTS, out)
    return out


def _oracle_wins(fb: dict, planner: str, rival: str) -> tuple[dict, dict]:
    """How often ``rival`` beats hand with ``planner``: on true pose error, on map SSE."""
    return tuple(_better(fb, f"{planner}+{rival}", f"{planner}+hand", m)
                 for m in ("pose_error_sq", "map_sse"))


def oracle_finding(orc: dict) -> list[str]:
    """The oracle's whole explorations, one line per planner for the findings."""
    res = orc["comparison"]
    out = []
    for planner in ORACLE_PLANNERS:
        pe, sse = _oracle_wins(res["fraction_better"], planner, "oracle")
        out.append(
            f"- The planning oracle as the controller ({res['worlds']} worlds, {planner}; "
            f"below): lower true pose error than hand in {_frac(pe)} of the worlds, lower map "
            f"SSE in {_frac(sse)}, with its final pose trace "
            f"{orc['trace_ratios'][planner + '+oracle']['median']:.2f} times hand's at the "
            "median; winning most worlds on the truth would take about "
            f"{orc['needed_scale'][planner]:.2f} times hand's in every world.")
    return out


def oracle_section(orc: dict) -> list[str]:
    """What the best leg planner at hand does in a whole exploration, with each planner, and
    what winning most worlds on the truth would take."""
    res = orc["comparison"]
    pairs, fb, W = res["pairs"], res["fraction_better"], res["worlds"]
    lines = [
        "## The planning oracle as the controller",
        "",
        f"`{orc['command']}` ({orc['wall_s']:.0f} s; `{ORACLE_RESULTS.relative_to(ROOT)}`): "
        f"the same worlds and noise ({W} of them, each planner, {res['budget_m']:g} m), "
        "driven by hand and by the one-step planning oracle, which tries every spline and hand "
        "in its own noiseless model of its map at every waypoint and takes the one with the "
        "least predicted pose trace (`oracle`), or the least trace of the whole covariance, "
        "pose and mapped landmarks (`oracle:map_trace`, which also pays for tightening the "
        "map). No policy over the waypoints' range and bearing can choose better legs by its "
        "own filter's measure than a planner that reads the map, so this asks whether better "
        "legs, as the filter judges them, make a better exploration.",
        "",
    ]
    lines += pairs_table(pairs)
    lines += ["", "Fraction of worlds in which the oracle ends with the lower value than hand "
              "with the same planner (Wilson 95%), and its final pose trace over hand's per "
              "world:", "",
              "| planner | oracle | true pose error | ... predicted by consistent filters | "
              "map SSE | pose trace | trace ratio, median [quartiles] |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for planner in ORACLE_PLANNERS:
        for rival in ORACLE_RIVALS:
            name = f"{planner}+{rival}"
            tr = orc["trace_ratios"][name]
            q = tr["quartiles"]
            pe, sse = _oracle_wins(fb, planner, rival)
            lines.append(
                f"| {planner} | {rival} | {_frac(pe)} | "
                f"{_predicted(res, name, planner + '+hand'):.2f} | {_frac(sse)} | "
                f"{_frac(_better(fb, name, planner + '+hand', 'pose_trace'))} | "
                f"{tr['median']:.2f} [{q[0]:.2f}, {q[1]:.2f}] |")
    share = orc["needed_share"]
    lines += [
        "",
        "What winning most worlds on the truth takes: if a controller's final pose covariance "
        "were r times hand's in every world and both filters were consistent, it would end "
        "with the lower true pose error in this share of the worlds (Monte Carlo over hand's "
        "final covariances of this run with each planner; a world's error is one draw around "
        "its covariance):",
        "",
        "| r | " + " | ".join(orc["scales"][ORACLE_PLANNERS[0]]) + " |",
        "| --- | " + " | ".join("---" for _ in orc["scales"][ORACLE_PLANNERS[0]]) + " |",
        *(f"| share of worlds won, {planner} | "
          + " | ".join(f"{v:.2f}" for v in orc["scales"][planner].values()) + " |"
          for planner in ORACLE_PLANNERS),
        "",
    ]
    for planner in ORACLE_PLANNERS:
        scale, t = orc["needed_scale"][planner], orc["trace_ratios"][planner + "+oracle"]
        lines.append(
            f"With {planner}, over {W} worlds the Wilson interval clears one half from a share "
            f"of {share:.2f} on, which takes r <= {scale:.2f} in every world. The oracle's "
            f"final trace is below hand's in {t['below_1']:.2f} of the worlds and at or below "
            f"{scale:.2f} times hand's in {t['at_or_below_needed']:.2f}.")
    lines.append("")
    wins = {(p, r): _oracle_wins(fb, p, r) for p in ORACLE_PLANNERS for r in ORACLE_RIVALS}
    firm = [k for k, (pe, sse) in wins.items() if min(pe["ci95"][0], sse["ci95"][0]) > 0.5]
    if firm:
        lines.append("So a controller that reads the map wins most worlds on both measures of "
                     "the truth with " + ", ".join(f"{p} ({r})" for p, r in firm)
                     + ", with intervals above one half: the policies' features, which cannot "
                       "read it, are what falls short there.")
    else:
        told = "; ".join(
            f"with {p}, {_frac(wins[(p, 'oracle')][0])} and {_frac(wins[(p, 'oracle')][1])} "
            f"({_frac(wins[(p, 'oracle:map_trace')][0])} and "
            f"{_frac(wins[(p, 'oracle:map_trace')][1])} when it asks for the map too)"
            for p in ORACLE_PLANNERS)
        t = orc["trace_ratios"]
        lines.append(
            "Even the oracle, which chooses each leg with the map that the policies cannot "
            "read, ends with the lower true pose error and the lower map SSE than hand in "
            f"these shares of the worlds: {told}. For neither objective and neither planner do "
            "both intervals lie above one half. Choosing each leg for the least uncertainty "
            "at its waypoint, which is what the paper's reward asks, moves the final pose "
            "covariance by a factor of "
            + " and ".join(f"{t[p + '+oracle']['median']:.2f} ({p})" for p in ORACLE_PLANNERS)
            + " at the median, and a world's final error is one draw around that covariance; "
            "winning most worlds takes a factor near "
            + " and ".join(f"{orc['needed_scale'][p]:.2f}" for p in ORACLE_PLANNERS)
            + " in every world. A policy learned over the waypoints' range and bearing chooses "
            "with less than the oracle knows, so this claim of issue 14 is out of reach of "
            "leg-by-leg choices for the paper's reward in this setting, with either planner; "
            "the paper's own comparisons are of short trials from a fresh filter, where the "
            "learned legs' share is larger (the leg-by-leg table above).")
    lines.append("")
    return lines


ROLLED_IN_RESULTS = ROOT / "benchmarks" / "results" / "exploration_rolled_in.json"
#: The corridor policy's settings, as a four-step policy whose steps see one waypoint each:
#: PSDP trains its last step, pi_4, on the states the hand controller reaches after three legs
#: (``psdp.start_states = "hand_rollin"``, the default), filters that hold a map and a grown
#: covariance, as an exploration's later legs do.  An exploration plans one waypoint ahead, so
#: the controller drives every leg with the policy's step for one leg left: pi_4.
ROLLED_IN = {"psdp": {"labels": "smoothed", "horizon": 4}, "mdp": {"lookahead": 1},
             "obstacles": {"corridor_penalty": 10.0}}


def run_rolled_in(args) -> dict:
    """The corridor policy against the same settings trained on rolled-in start states (the
    last step of a four-step policy), whole explorations with both planners and leg by leg."""
    t0 = time.perf_counter()
    folder = Path(args.policies)
    folder.mkdir(parents=True, exist_ok=True)
    log: dict = {}
    paths = {"corridor": _policy("corridor", folder, log),
             "rolled_in": _policy("corridor_rolled_in", folder, log, ROLLED_IN)}
    cfg = load_config(ROOT / "configs" / "explore.toml")
    specs = {n: f"policy:{p}" for n, p in paths.items()}
    names = {f"policy:{p}": f"policy:{n}" for n, p in paths.items()}
    pairs = [(planner, c) for planner in ("frontier", "infogain")
             for c in ("hand", specs["corridor"], specs["rolled_in"])]
    res = compare_explorations(cfg, pairs, args.worlds, args.budget, SEED, names=names)
    legs = leg_by_leg(cfg, specs, args.worlds, args.budget)
    cmd = "python benchmarks/exploration.py --rolled-in" + (
        f" --worlds {args.worlds}" if args.worlds != 50 else "") + (
        f" --budget {args.budget:g}" if args.budget != 150.0 else "")
    out = {"command": cmd, "wall_s": time.perf_counter() - t0, "training_s": log,
           "comparison": res, "leg_by_leg": legs}
    atomic_write_json(ROLLED_IN_RESULTS, out)
    return out


def _rolled_in_wins(fb: dict, planner: str) -> tuple[dict, dict]:
    """How often the rolled-in policy beats hand on true pose error and on map SSE."""
    a, b = f"{planner}+policy:rolled_in", f"{planner}+hand"
    return _better(fb, a, b, "pose_error_sq"), _better(fb, a, b, "map_sse")


def rolled_in_finding(rin: dict) -> list[str]:
    """The rolled-in policy's explorations, in one line for the findings."""
    fb = rin["comparison"]["fraction_better"]
    r = rin["leg_by_leg"]["rivals"]["rolled_in"]["later"]
    wins = {p: _rolled_in_wins(fb, p) for p in ("frontier", "infogain")}
    parts = [f"{p}: true pose error {_frac(pe)}, map SSE {_frac(sse)}"
             for p, (pe, sse) in wins.items()]
    firm = [p for p, (pe, sse) in wins.items() if min(pe["ci95"][0], sse["ci95"][0]) > 0.5]
    verdict = (f"Better than hand in most worlds on both, with intervals above one half, with "
               f"{' and '.join(firm)}." if firm else
               "Not better than hand in most worlds on both with either planner.")
    return [f"- Trained on the states an exploration meets (the corridor policy's settings, "
            "its start states after three hand legs; below): the fraction of the worlds in "
            f"which it ends lower than hand, {'; '.join(parts)}; on the later legs, leg by leg, "
            f"it beats hand on the pose trace in {_pct(r['pose_uncertainty'])}. {verdict}"]


def rolled_in_section(rin: dict) -> list[str]:
    """Whether the learned controller's later legs improve when it is trained on states like
    theirs."""
    res, legs = rin["comparison"], rin["leg_by_leg"]
    fb, W = res["fraction_better"], res["worlds"]
    lines = [
        "## Trained on the states an exploration meets",
        "",
        f"`{rin['command']}` ({rin['wall_s']:.0f} s with its training; "
        f"`{ROLLED_IN_RESULTS.relative_to(ROOT)}`): the corridor policy beats hand on the pose "
        "trace of the later legs, whose filters hold a map and a grown covariance, in "
        f"{_pct(legs['rivals']['corridor']['later']['pose_uncertainty'])} of them (leg by "
        "leg, below), while it was trained on fresh filters. The rival has the corridor "
        "policy's settings (smoothed labels, the corridor penalty, one waypoint in its "
        "features) but is the last "
        "step, pi_4, of a four-step policy (`psdp.horizon = 4`, `mdp.lookahead = 1`): PSDP "
        "trains pi_4 on the states the hand controller reaches after three legs, whose "
        "filters hold a partly built map; planning one waypoint ahead, an exploration drives "
        f"every leg with it. The same {W} worlds and noise as above, both planners, "
        f"{res['budget_m']:g} m:",
        "",
    ]
    lines += pairs_table(res["pairs"])
    lines += ["", "Fraction of worlds in which each policy ends with the lower value than hand "
              "with the same planner (Wilson 95%):", "",
              "| policy | planner | true pose error | ... predicted by consistent filters | "
              "map SSE | pose trace | coverage higher |",
              "| --- | --- | --- | --- | --- | --- | --- |"]
    for name in ("corridor", "rolled_in"):
        for p in ("frontier", "infogain"):
            a, b = f"{p}+policy:{name}", f"{p}+hand"
            lines.append(
                f"| {name} | {p} | {_frac(_better(fb, a, b, 'pose_error_sq'))} | "
                f"{_predicted(res, a, b):.2f} | {_frac(_better(fb, a, b, 'map_sse'))} | "
                f"{_frac(_better(fb, a, b, 'pose_trace'))} | "
                f"{_frac(_better(fb, a, b, 'coverage'))} |")
    lines += ["", f"Leg by leg ({legs['legs']} legs of hand's frontier explorations, "
              f"{legs['noise_streams']} noise streams each, as above):", "",
              *leg_table(legs)]
    c, ri = legs["rivals"]["corridor"]["later"], legs["rivals"]["rolled_in"]["later"]
    lines += ["", "On the later legs the rolled-in policy beats hand on the pose trace in "
              f"{_pct(ri['pose_uncertainty'])} of the legs against the corridor policy's "
              f"{_pct(c['pose_uncertainty'])}, and on true pose error in "
              f"{_pct(ri['pose_error_sq'])} against {_pct(c['pose_error_sq'])}."]
    if ri["pose_uncertainty"]["ci95"][0] > 0.5:
        lines[-1] += (" Trained on such states it wins most later legs by its own filter's "
                      "measure, where the corridor policy does not.")
    else:
        lines[-1] += (" Matching the training states to the exploration's does not give the "
                      "policy what its features lack: where the mapped landmarks lie, on which "
                      "the better spline of a later leg depends (the oracle's rows of the "
                      "leg-by-leg table).")
    lines.append("")
    return lines


def collision_diagnosis(cfg, pairs, names, res, budget) -> list[dict]:
    """For each pair that collides, its first colliding world explored again with its
    timeline: the largest true squared pose error before the first collision and the error at
    it (is a collision a mapping error made earlier, or a wrong pose now?)."""
    out = []
    for planner, spec in pairs:
        name = f"{planner}+{names.get(spec, spec)}"
        col = np.array(res["per_world"][name]["collisions"])
        if not (col > 0).any():
            continue
        w = int(np.flatnonzero(col > 0)[0])
        run = explore(cfg, planner_from_name(planner, cfg), from_spec(spec, cfg), budget,
                      world_seed(SEED, w))
        tl = run.timeline
        first = next(i for i, row in enumerate(tl) if row["collided"])
        before = [row["pose_error_sq"] for row in tl[:first]] or [0.0]
        k = int(np.argmax(before))
        out.append({"pair": name, "world": w, "collisions": int(col[w]),
                    "first_leg": tl[first]["leg"], "max_error_sq_before": float(before[k]),
                    "max_error_leg": tl[k]["leg"] if first else 0,
                    "error_sq_at": float(tl[first]["pose_error_sq"])})
    return out


VIEWS_RESULTS = ROOT / "benchmarks" / "results" / "exploration_views.json"
#: Worlds of the obstacle-view comparison (at the default --worlds), per floor.
VIEWS_WORLDS = 100


def leg_collisions(cfg, planner: str, spec: str, budget: float, world: int) -> list[dict]:
    """Every collision of one exploration, explored again with recording:
    :func:`slampilot.exploration.collision_legs` with the world's number."""
    run = explore(cfg, planner_from_name(planner, cfg), from_spec(spec, cfg), budget,
                  world_seed(SEED, world), record=True)
    return [{"world": world, **c} for c in collision_legs(run)]


#: The obstacle-map variants compared: (name, obstacle view, stop_jump m, screened path).  The
#: last is the default of ``[explore]``; the one before it screens the nominal spline instead
#: of the driven path (``explore.screen_path``, the behaviour before).
VARIANTS = (("first view", "first", 0.0, "driven"),
            ("first view, legs cut", "first", 1.0, "driven"),
            ("latest view", "latest", 0.0, "driven"),
            ("latest view, legs cut, nominal screen", "latest", 1.0, "nominal"),
            ("latest view, legs cut", "latest", 1.0, "driven"))


def run_views(args, paths: dict) -> dict:
    """Where the map keeps an obstacle (``explore.obstacle_view``) and whether a leg stops when
    its estimate jumps (``explore.stop_jump``), on both floors, hand and the corridor policy;
    every collision of the default (the last variant) and of the first view diagnosed."""
    t0 = time.perf_counter()
    worlds = VIEWS_WORLDS if args.worlds == 50 else args.worlds
    spec = f"policy:{paths['corridor']}"
    pairs = [("frontier", "hand"), ("frontier", spec)]
    names = {spec: "policy:corridor"}
    floors = {"open": [], "office": [f"obstacles.file={OFFICE}"]}
    out = {"worlds": worlds, "budget_m": args.budget, "floors": {},
           "variants": [list(v) for v in VARIANTS]}
    for floor, sets in floors.items():
        out["floors"][floor] = {}
        for name, view, jump, screen in VARIANTS:
            cfg = load_config(ROOT / "configs" / "explore.toml",
                              sets + [f"explore.obstacle_view={view}",
                                      f"explore.stop_jump={jump}",
                                      f"explore.screen_path={screen}"])
            res = compare_explorations(cfg, pairs, worlds, args.budget, SEED, names=names)
            row = {"pairs": {k: {"collisions": v["collisions_total"],
                                 "worlds_with_collision": v["worlds_with_collision"],
                                 "legs": v["legs_total"],
                                 "pose_error_sq_median": v["pose_error_sq"]["median"],
                                 "map_sse_median": v["map_sse"]["median"],
                                 "coverage": v["coverage"]["mean"],
                                 "collision_worlds": [int(w) for w in np.flatnonzero(
                                     res["per_world"][k]["collisions"])]}
                             for k, v in res["pairs"].items()}}
            if name in (VARIANTS[0][0], VARIANTS[-2][0], VARIANTS[-1][0]):
                row["collisions"] = [
                    {"pair": key, **c}
                    for (planner, sp), key in zip(pairs, res["pairs"])
                    for w in np.flatnonzero(res["per_world"][key]["collisions"])
                    for c in leg_collisions(cfg, planner, sp, args.budget, int(w))]
            out["floors"][floor][name] = row
    out["command"] = "python benchmarks/exploration.py --views" + (
        f" --worlds {args.worlds}" if args.worlds != 50 else "") + (
        f" --budget {args.budget:g}" if args.budget != 150.0 else "")
    out["wall_s"] = time.perf_counter() - t0
    atomic_write_json(VIEWS_RESULTS, out)
    return out


def _totals(v: dict) -> dict:
    return {name: sum(p["collisions"] for fl in v["floors"].values()
                      for p in fl[name]["pairs"].values()) for name, *_ in VARIANTS}


def views_finding(v: dict) -> list[str]:
    """The obstacle-map variants in one line for the findings."""
    tot = _totals(v)
    first, default = VARIANTS[0][0], VARIANTS[-1][0]
    cor = v["floors"]["open"][default]["pairs"].get("frontier+policy:corridor")
    extra = ""
    if cor is not None and cor["collision_worlds"]:
        extra = (f" The corridor policy still collides {cor['collisions']} times over "
                 f"{v['worlds']} open worlds (worlds "
                 f"{', '.join(map(str, cor['collision_worlds']))}).")
    nominal = VARIANTS[-2][0]
    ncor = v["floors"]["open"][nominal]["pairs"].get("frontier+policy:corridor")
    if ncor is not None:
        extra += (f" Screening the spline curve instead of the driven path: {tot[nominal]} "
                  f"collisions, the corridor policy's {ncor['collisions']} of them in open "
                  "worlds " + (", ".join(map(str, ncor["collision_worlds"])) or "-") + ".")
    return [f"- Where the map keeps an obstacle, and legs cut when the estimate jumps (below; "
            f"the default): {tot[default]} collisions over {v['worlds']} worlds of each floor "
            f"for hand and the corridor policy, against {tot[first]} with obstacles kept where "
            "first found." + extra]


def views_section(v: dict) -> list[str]:
    """The obstacle-map variants: where an obstacle is kept, and legs cut on a jump."""
    first, default = VARIANTS[0][0], VARIANTS[-1][0]
    lines = [
        "## Where the map keeps an obstacle, and legs cut when the estimate jumps",
        "",
        f"`{v['command']}` ({v['wall_s']:.0f} s; `{VIEWS_RESULTS.relative_to(ROOT)}`): "
        "`explore.obstacle_view = \"first\"` maps an obstacle where the estimate put it when "
        "first found (and again after a bump); `\"latest\"` maps every obstacle the robot "
        "passes again at the end of each leg, where the estimate put it when the robot last "
        "had it in range, so the map of the obstacles follows the estimate as "
        "re-observations correct it. `explore.stop_jump = 1` cuts a leg after a step whose "
        "estimate moved more than 1 m beyond the robot's own step (a re-observation that "
        "corrected a drifted estimate: the spline planned in the old estimate's frame would "
        "be driven on), and the plan is made again from the corrected estimate; the leg is "
        "found by driving it on a copy of the filter first (the same noise, the same steps). "
        "The 1 m was set before these runs, not tuned on them. Every variant but one "
        "screens the driven path (above); the nominal screen's column screens the spline "
        "curve, as before the driven screen, with the default's view and cuts. The same "
        f"{v['worlds']} worlds and noise per floor (nearest frontier, {v['budget_m']:g} m). "
        "Collisions (worlds with one):",
        "",
        "| floor | pair | " + " | ".join(n for n, *_ in VARIANTS) + " |",
        "| --- | --- |" + " --- |" * len(VARIANTS),
    ]
    for floor, rows in v["floors"].items():
        for pair in rows[first]["pairs"]:
            cells = [f"{rows[n]['pairs'][pair]['collisions']} "
                     f"({rows[n]['pairs'][pair]['worlds_with_collision']})"
                     for n, *_ in VARIANTS]
            lines.append(f"| {floor} | {pair} | " + " | ".join(cells) + " |")
    tot = _totals(v)
    lines += ["| all | | " + " | ".join(str(tot[n]) for n, *_ in VARIANTS) + " |", ""]

    def diagnose(cols):
        far = [c for c in cols if c["error_start_m"] >= 0.9]
        jumps = [c for c in far if c["largest_step_change_m"] >= 1.0]
        near = [c for c in cols if c["error_start_m"] < 0.9]
        return far, jumps, near

    fcols = [c for fl in v["floors"].values() for c in fl[first]["collisions"]]
    far, jumps, near = diagnose(fcols)
    lines.append(
        f"Where the first view's {len(fcols)} collisions come from (each colliding world "
        f"explored again with its legs recorded): {len(far)} happen on legs that start with "
        "the estimate "
        + (f"{min(c['error_start_m'] for c in far):.2f} to "
           f"{max(c['error_start_m'] for c in far):.2f} m from the truth" if far else "-")
        + (f", {len(jumps)} of those with a re-observation that moves the estimate by "
           f"{min(c['largest_step_change_m'] for c in jumps):.1f} to "
           f"{max(c['largest_step_change_m'] for c in jumps):.1f} m in one step during the "
           "colliding leg" if jumps else "")
        + f"; {len(near)} start within 0.9 m of it.")
    names = [n for n, *_ in VARIANTS]
    alone = [tot[n] for n in names[1:3]]
    if tot[default] < min(tot[first], *alone):
        lines[-1] += (
            f" Cutting legs alone gives {tot[names[1]]} collisions and the latest view alone "
            f"{tot[names[2]]}, against {tot[first]}: a cut leg replanned among obstacles "
            "drawn where a drifted estimate put them, or obstacles redrawn while the leg "
            "planned in the old frame is driven on, still meets them; together "
            f"{tot[default]}.")
    dcols = [c for fl in v["floors"].values() for c in fl[default]["collisions"]]
    far, jumps, near = diagnose(dcols)
    lines += ["", (
        f"The default's {len(dcols)} collisions: "
        + "; ".join(f"{c['pair']}, {floor} world {c['world']}, leg {c['leg']}: the estimate "
                    f"{c['error_start_m']:.2f} m from the truth at the leg's start, "
                    f"{c['error_end_m']:.2f} m at the collision, largest one-step change "
                    f"{c['largest_step_change_m']:.2f} m"
                    for floor, fl in v["floors"].items() for c in fl[default]["collisions"])
        + "." if dcols else "The default has no collision."), ""]
    ncols = [c for fl in v["floors"].values() for c in fl[VARIANTS[-2][0]]["collisions"]
             if c["pair"] != "frontier+hand"]
    if ncols:
        lines += [(
            f"With the nominal screen the corridor policy collides {len(ncols)} times: "
            + "; ".join(f"{floor} world {c['world']}, leg {c['leg']} (action {c['action']}, "
                        f"the estimate {c['error_start_m']:.2f} m from the truth at the leg's "
                        f"start, {c['error_end_m']:.2f} m at the collision)"
                        for floor, fl in v["floors"].items()
                        for c in fl[VARIANTS[-2][0]]["collisions"]
                        if c["pair"] != "frontier+hand")
            + ". `python benchmarks/exploration_collision.py out/exploration/corridor.policy "
            "--screen-path nominal --world W` prints each such leg with the chosen spline's gap "
            "as a curve and as driven. The hand action is never screened, so its rows of the "
            "two columns agree."), ""]
        if any(c["world"] == 38 and c["leg"] == 11
               for c in v["floors"]["open"][VARIANTS[-2][0]]["collisions"]):
            lines += [
                "In open world 38 (leg 11) the robot's start estimate stood 0.83 m from a mapped "
                "disc with its waypoint 160 degrees off its heading; the spline kept 0.58 m "
                "from the disc as a curve, and its driven loop entered it (-0.11 m; "
                "`tests/exploration/test_screening.py` replays the leg, and `python "
                "benchmarks/exploration_collision.py out/exploration/corridor.policy --world "
                "38 --screen-path nominal --plot docs/images/screening_loop.png` draws it):",
                "", "![a spline's hairpin driven as a loop](images/screening_loop.png)", "",
                "Hatched: the true disc; dashed circle: the disc as mapped; green: the chosen "
                "spline as a curve; orange: the path the follower drives along it in the "
                "filter's noiseless model (the default screen's path); black and blue: the true "
                "and the estimated path of the leg, which collided.", ""]
    cor = v["floors"]["open"][first]["pairs"].get("frontier+policy:corridor")
    if cor is not None and v["worlds"] > 50:
        first50 = [w for w in cor["collision_worlds"] if w < 50]
        later = [w for w in cor["collision_worlds"] if w >= 50]
        if not first50 and later:
            lines += [
                "The open floor's rows are the comparison's 50 worlds above and "
                f"{v['worlds'] - 50} more: with the first view the corridor policy, which "
                f"never collides in the first 50, collides {cor['collisions']} times in worlds "
                f"{', '.join(map(str, later))}.", ""]
    return lines


def run_office(args, paths: dict) -> dict:
    """The office floor's comparison, its figure and its results file."""
    t0 = time.perf_counter()
    cfg = load_config(ROOT / "configs" / "explore.toml", [f"obstacles.file={OFFICE}"])
    pairs = [("frontier", "hand"), ("frontier", f"policy:{paths['corridor']}")]
    names = {f"policy:{paths['corridor']}": "policy:corridor"}
    worlds = OFFICE_WORLDS if args.worlds == 50 else args.worlds
    res = compare_explorations(cfg, pairs, worlds, args.budget, SEED, names=names)
    run = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), args.budget,
                  world_seed(SEED, 1), record=True)
    plot_explorations(cfg, [run], ROOT / "docs" / "images" / "exploration_office.png",
                      titles=["frontier + hand, world 1"])
    diagnosis = collision_diagnosis(cfg, pairs, names, res, args.budget)
    cmd = "python benchmarks/exploration.py --office" + (
        f" --worlds {args.worlds}" if args.worlds != 50 else "") + (
        f" --budget {args.budget:g}" if args.budget != 150.0 else "")
    out = {"command": cmd, "wall_s": time.perf_counter() - t0, "comparison": res,
           "collisions": diagnosis}
    atomic_write_json(OFFICE_RESULTS, out)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", type=int, default=50)
    ap.add_argument("--budget", type=float, default=150.0)
    ap.add_argument("--policies", default=str(ROOT / "out" / "exploration"),
                    help="folder of the two policies (trained there when missing)")
    ap.add_argument("--doc-only", action="store_true",
                    help="rewrite docs/exploration.md from benchmarks/results/exploration.json")
    ap.add_argument("--office", action="store_true",
                    help="run only the office floor (configs/office.obstacles) and rewrite the "
                         "doc with it")
    ap.add_argument("--views", action="store_true",
                    help="run only the obstacle-map variants (first or latest view, legs cut or "
                         "not, both floors) and rewrite the doc with them")
    ap.add_argument("--oracle", action="store_true",
                    help="run only hand against the planning oracle in the open world, with "
                         "each planner, and rewrite the doc with it")
    ap.add_argument("--rolled-in", action="store_true",
                    help="run only the corridor policy against the same settings trained on "
                         "rolled-in start states, and rewrite the doc with it")
    args = ap.parse_args(argv)
    office = (json.loads(OFFICE_RESULTS.read_text()) if OFFICE_RESULTS.exists() else None)
    oracle = (json.loads(ORACLE_RESULTS.read_text()) if ORACLE_RESULTS.exists() else None)
    views = (json.loads(VIEWS_RESULTS.read_text()) if VIEWS_RESULTS.exists() else None)
    rolled_in = (json.loads(ROLLED_IN_RESULTS.read_text()) if ROLLED_IN_RESULTS.exists()
                 else None)
    def corridor_only():
        folder = Path(args.policies)
        folder.mkdir(parents=True, exist_ok=True)
        return {"corridor": _policy("corridor", folder, {})}

    if args.views:
        views = run_views(args, corridor_only())
        args.doc_only = True
    if args.oracle:
        oracle = run_oracle(args)
        args.doc_only = True
    if args.rolled_in:
        rolled_in = run_rolled_in(args)
        args.doc_only = True
    if args.office:
        office = run_office(args, corridor_only())
        args.doc_only = True
    if args.doc_only:
        d = json.loads((ROOT / "benchmarks" / "results" / "exploration.json").read_text())
        atomic_write_text(ROOT / "docs" / "exploration.md",
                          write_doc(d["comparison"], d["training_exits"], d["command"],
                                    d["wall_s"], d.get("unscreened"), d.get("leg_by_leg"),
                                    office, oracle, views, rolled_in))
        return 0
    t0 = time.perf_counter()
    folder = Path(args.policies)
    folder.mkdir(parents=True, exist_ok=True)
    log: dict = {}
    paths = {name: _policy(name, folder, log) for name in POLICIES}
    cfg = load_config(ROOT / "configs" / "explore.toml")
    specs = {"hand": "hand", **{n: f"policy:{p}" for n, p in paths.items()}}
    pairs = [(p, specs[c]) for p, c in PAIRS]
    names = {f"policy:{p}": f"policy:{n}" for n, p in paths.items()}
    exits = {n: training_exits(p) for n, p in paths.items()}

    def bar(p):
        if p.done % 25 == 0 or p.finished:
            sys.stderr.write(f"{p.task}: {p.done}/{p.total}\n")

    res = compare_explorations(cfg, pairs, args.worlds, args.budget, SEED, names=names,
                               callback=bar)
    off = cfg.replace(explore={"screen_actions": False})
    unscreened = compare_explorations(
        off, [("frontier", specs["corridor"]), ("frontier", specs["plain"])], args.worlds,
        args.budget, SEED, names=names)
    legs = leg_by_leg(cfg, {"corridor": specs["corridor"],
                            "corridor_argmax": specs["corridor_argmax"], "oracle": "oracle"},
                      args.worlds, args.budget)
    runs = [explore(cfg, planner_from_name(p, cfg), from_spec(c, cfg), args.budget,
                    world_seed(SEED, 0), record=True) for p, c in pairs]
    titles = [f"{p} + {names.get(c, c)}" for p, c in pairs]
    plot_explorations(cfg, runs, ROOT / "docs" / "images" / "exploration.png", titles=titles)
    wall = time.perf_counter() - t0
    cmd = "python benchmarks/exploration.py" + (
        f" --worlds {args.worlds}" if args.worlds != 50 else "") + (
        f" --budget {args.budget:g}" if args.budget != 150.0 else "")
    atomic_write_json(ROOT / "benchmarks" / "results" / "exploration.json",
                      {"command": cmd, "wall_s": wall, "training_s": log,
                       "training_exits": exits, "comparison": res,
                       "unscreened": unscreened, "leg_by_leg": legs})
    office = run_office(args, paths)
    oracle = run_oracle(args)
    views = run_views(args, paths)
    rolled_in = run_rolled_in(args)
    atomic_write_text(ROOT / "docs" / "exploration.md",
                      write_doc(res, exits, cmd, wall, unscreened, legs, office, oracle, views,
                                rolled_in))
    sys.stdout.write(f"wrote docs/exploration.md ({wall:.0f} s)\n")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
