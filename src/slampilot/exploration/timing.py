"""Timings of exploration for ``slampilot bench``: one exploration leg (plan, decide, drive,
update the map) and one planner decision, per planner."""

from __future__ import annotations

import time

import numpy as np

from ..config import Config
from ..controllers.hand import HandController
from ..sim.simulator import LegSimulator
from .explore import explore
from .planners import PLANNERS

BENCH_OBSTACLES = {"count": 8, "occlusion": True}
"""The world of the timings: ``configs/explore.toml``'s obstacles."""


def bench_exploration(cfg: Config | None = None, budget_m: float = 100.0, seed: int = 0) -> dict:
    """Explore one seeded world with each planner and the hand controller (after a warm-up run,
    so compilation is not timed) and time its legs.

    Returns
    -------
    dict
        Per planner: ``leg_ms`` (wall time of one whole exploration leg, the mean over the
        run), ``engine_ms`` (of it, the compiled leg), ``decision_ms`` (median of the planner's
        decisions, k waypoints each) and ``legs``; and the world's ``obstacles`` and
        ``budget_m``.
    """
    base = Config() if cfg is None else cfg
    cfg = base.replace(obstacles={**base.obstacles.__dict__, **BENCH_OBSTACLES})
    sim = LegSimulator(cfg, corridors=True)
    hand = HandController()
    explore(cfg, PLANNERS["frontier"](cfg), hand, 10.0, seed, sim=sim)  # warm-up
    out: dict = {"obstacles": BENCH_OBSTACLES["count"], "budget_m": budget_m}
    for name, cls in PLANNERS.items():
        t0 = time.perf_counter()
        run = explore(cfg, cls(cfg), hand, budget_m, seed, sim=sim)
        wall = time.perf_counter() - t0
        out[name] = {"legs": run.legs, "leg_ms": 1e3 * wall / max(run.legs, 1),
                     "engine_ms": 1e3 * run.leg_s / max(run.legs, 1),
                     "decision_ms": float(np.median([t["decision_ms"] for t in run.timeline]))
                     if run.timeline else float("nan")}
    return out
