"""(planner, controller) pairs explored on the same seeded worlds and noise, summarised in the
JSON style of ``slampilot evaluate``: means with Student-t intervals, and for every two pairs the
fraction of worlds in which one beats the other, with Wilson intervals."""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Collection
from itertools import combinations

import numpy as np

from ..checks import is_integer
from ..config import MAX_WORLDS, Config
from ..controllers.registry import from_spec
from ..errors import ArgumentError
from ..evaluation.report import FractionBetter, MetricSummary, finite_or_none
from ..evaluation.statistics import win_probability_if_consistent, wilson_interval
from ..progress import ProgressCallback, report
from ..sim.scenarios import check_seed
from ..sim.simulator import LegSimulator
from .explore import Exploration, check_budget, check_discrete, explore
from .planners import planner_from_name

METRICS = ("coverage", "coverage_per_metre", "coverage_half_budget", "landmarks_mapped",
           "map_sse", "pose_error_sq", "pose_trace", "pose_nees", "collisions", "corridor_exits",
           "path_length_m", "legs")
"""Per-world metrics summarised."""

HIGHER_IS_BETTER = ("coverage", "coverage_per_metre", "coverage_half_budget",
                    "landmarks_mapped")
"""Metrics where a larger value wins; for the rest the smaller one does."""

NOT_RANKED = ("pose_nees",)
"""Metrics summarised but not in ``fraction_better``: a consistent filter's NEES is 3, and
neither a lower nor a higher one is better."""

INTERVALS = {"mean": "Student t, 95% (two-sided)", "fraction_better": "Wilson score, 95%",
             "corridor_exit_fraction": "Wilson score, 95%, over legs"}


def pair_name(planner: str, controller: str) -> str:
    """``"frontier+hand"``."""
    return f"{planner}+{controller}"


def parse_pairs(text: str) -> list[tuple[str, str]]:
    """``"frontier:hand,infogain:policy:FILE"`` -> ``[("frontier", "hand"), ("infogain",
    "policy:FILE")]`` (each item ``PLANNER:CONTROLLER``).

    Raises
    ------
    ArgumentError
        For the parameter ``pairs``: an item without a planner and a controller, or the same
        pair twice.
    """
    out = []
    for item in (p.strip() for p in text.split(",")):
        planner, sep, controller = item.partition(":")
        if not sep or not planner or not controller:
            raise ArgumentError("pairs", f"expected PLANNER:CONTROLLER items separated by "
                                         f"commas, got {item!r}")
        out.append((planner, controller))
    if len(set(out)) != len(out):
        raise ArgumentError("pairs", f"a pair is given twice in {text!r}")
    return out


def controller_label(spec: str) -> str:
    """A controller's name in a report: its spec, a policy by its file's stem
    (``policy:corridor``)."""
    from pathlib import Path

    kind, _, arg = spec.partition(":")
    return f"policy:{Path(arg).stem}" if kind == "policy" else spec


def comparison_stream(seed: int, a: str, b: str) -> np.random.Generator:
    """The Monte-Carlo stream of the prediction for ``"a vs b"`` if the filters were consistent.

    A stream of its own (the prediction changes none of the measured numbers), keyed by the two
    pairs' names: the same pair's prediction whatever other pairs are compared beside it and in
    whatever order (keyed by its position in the list, it moved with them).
    """
    words = np.frombuffer(hashlib.sha256(f"{a} vs {b}".encode()).digest()[:16], dtype="<u4")
    return np.random.default_rng(np.random.SeedSequence([int(seed), 0x1F_C0_45,
                                                         *(int(w) for w in words)]))


def world_seed(seed: int, i: int) -> list[int]:
    """The seed of world ``i`` of a comparison (the same for every pair). World 0 is the
    world ``explore`` draws from ``seed`` alone (``SeedSequence`` pads with zero words); seeds
    are one word each (:func:`slampilot.sim.scenarios.check_seed`), so no two (seed, i) share
    a world."""
    return [int(seed), int(i)]


def run_metrics(run: Exploration) -> dict[str, float]:
    """The per-world values of :data:`METRICS`."""
    return {"coverage": run.coverage, "coverage_per_metre": run.coverage_per_metre,
            "coverage_half_budget": run.coverage_at(run.budget_m / 2.0),
            "landmarks_mapped": float(run.landmarks_mapped), "map_sse": run.map_sse,
            "pose_error_sq": run.pose_error_sq, "pose_trace": run.pose_trace,
            "pose_nees": run.pose_nees, "collisions": float(run.collisions),
            "corridor_exits": float(run.corridor_exits),
            "path_length_m": run.path_length_m, "legs": float(run.legs)}


def compare_explorations(cfg: Config, pairs, worlds: int, budget_m: float, seed: int,
                         names: dict[str, str] | None = None,
                         callback: ProgressCallback | None = None,
                         record_worlds: Collection[int] = (),
                         on_run: Callable[[int, str, Exploration], None] | None = None) -> dict:
    """Explore ``worlds`` seeded worlds with every (planner name, controller spec) pair.

    Parameters
    ----------
    pairs : list of (str, str)
        E.g. ``[("frontier", "hand"), ("frontier", "policy:one.policy")]``.
    names : dict, optional
        Short names for controller specs in the report (default: the controller's name).
    callback : ProgressCallback, optional
        Progress in runs.
    record_worlds : collection of int
        Worlds (numbered from 0) explored with ``record=True``, so that their runs can be
        drawn; recording changes none of the numbers.
    on_run : callable, optional
        ``on_run(world, pair_name, run)`` after each run, e.g. to keep world 0's runs for the
        figures without exploring them again.

    Returns
    -------
    dict
        ``worlds``, ``budget_m``, ``seed``, ``intervals``, ``pairs`` (per pair: each metric's
        mean/ci95/median/n, the total collisions, legs, corridor exits with the fraction of legs
        and its interval, worlds with a collision), ``fraction_better`` (``"A vs B"``: per
        metric, how often A beats B), ``fraction_better_if_consistent`` (``"A vs B"``: the
        share of worlds in which A's true pose error would be below B's if both filters were
        consistent, from the final pose covariances, to read beside the share measured),
        ``per_world`` (every value), ``final_pose_cov`` (per pair, each world's final 3 x 3
        pose covariance).
    """
    if not is_integer(worlds) or not 1 <= worlds <= MAX_WORLDS:
        raise ArgumentError("worlds", f"must be an integer from 1 to {MAX_WORLDS}, got "
                                      f"{worlds!r}")
    budget = check_budget(budget_m)
    pairs = [(str(p), str(c)) for p, c in pairs]
    if not pairs:
        raise ArgumentError("pairs", "no (planner, controller) pair to compare")
    planners = {p: planner_from_name(p, cfg) for p, _ in pairs}
    controllers = {c: from_spec(c, cfg) for _, c in pairs}
    for spec, ctl in controllers.items():
        check_discrete(ctl, spec)  # before any world is explored
    label = {c: (names or {}).get(c, controller_label(c)) for c in controllers}
    keys = [pair_name(p, label[c]) for p, c in pairs]
    if len(set(keys)) != len(keys):
        raise ArgumentError("pairs", f"two pairs share the name {keys}: name the controllers")
    check_seed(seed)  # one word, so that world i of this seed is no other seed's world
    try:
        recorded = frozenset(record_worlds)
    except TypeError:  # not a collection, or one of lists
        recorded = None
    if recorded is None or not all(is_integer(w) and 0 <= w < worlds for w in recorded):
        raise ArgumentError("record_worlds", f"must be world numbers from 0 to {worlds - 1}, "
                                             f"got {record_worlds!r}")
    sim = LegSimulator(cfg, corridors=True)
    per_world: dict[str, dict[str, list]] = {k: {m: [] for m in METRICS} for k in keys}
    legs = {k: 0 for k in keys}
    covs: dict[str, list] = {k: [] for k in keys}
    total = worlds * len(pairs)
    for i in range(worlds):
        for (p, c), key in zip(pairs, keys):
            run = explore(cfg, planners[p], controllers[c], budget, world_seed(seed, i),
                          record=i in recorded, sim=sim)
            if on_run is not None:
                on_run(i, key, run)
            for m, v in run_metrics(run).items():
                per_world[key][m].append(v)
            legs[key] += run.legs
            covs[key].append(run.pose_cov)
            report(callback, "explore worlds", i * len(pairs) + keys.index(key) + 1, total,
                   "run")
    report(callback, "explore worlds", total, total, "run", finished=True)
    out_pairs = {}
    for key in keys:
        vals = per_world[key]
        exits = int(np.sum(vals["corridor_exits"]))
        lo, hi = wilson_interval(exits, legs[key]) if legs[key] else (float("nan"),) * 2
        out_pairs[key] = {
            **{m: MetricSummary.of(np.asarray(vals[m])).to_dict() for m in METRICS},
            "collisions_total": int(np.sum(vals["collisions"])),
            "worlds_with_collision": int(np.count_nonzero(vals["collisions"])),
            "legs_total": legs[key], "corridor_exits_total": exits,
            "corridor_exit_fraction": {"value": exits / legs[key] if legs[key] else None,
                                       "ci95": [lo, hi]}}
    better, consistent = {}, {}
    for a, b in combinations(keys, 2):
        p = win_probability_if_consistent(np.array(covs[a]), np.array(covs[b]),
                                          comparison_stream(seed, a, b))
        consistent[f"{a} vs {b}"] = {"pose_error_sq": float(np.nanmean(p))
                                     if np.isfinite(p).any() else None}
        d = {}
        for m in (m for m in METRICS if m not in NOT_RANKED):
            x, y = np.asarray(per_world[a][m]), np.asarray(per_world[b][m])
            if m in HIGHER_IS_BETTER:
                x, y = -x, -y
            d[m] = FractionBetter.of(x, y).to_dict()
        better[f"{a} vs {b}"] = d
    return finite_or_none({"worlds": int(worlds), "budget_m": budget, "seed": int(seed),
                           "intervals": INTERVALS, "higher_is_better": list(HIGHER_IS_BETTER),
                           "pairs": out_pairs, "fraction_better": better,
                           "fraction_better_if_consistent": consistent,
                           "per_world": per_world,
                           "final_pose_cov": {k: np.asarray(covs[k]).tolist() for k in keys}})
