"""The exploration timings of ``slampilot bench``: no speed is asserted, only that they are
measured, reported, and per leg (the figures' arithmetic against the runs and the test's own
clock around each)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from slampilot.cli.render import exploration_report
from slampilot.exploration.timing import bench_exploration


def test_bench_exploration_times_a_leg_and_a_decision_per_planner(monkeypatch):
    from slampilot.exploration import timing

    calls = []  # each exploration: its world's obstacles, its run, its wall time

    def timed(cfg, *a, _real=timing.explore, **k):
        t0 = time.perf_counter()
        run = _real(cfg, *a, **k)
        calls.append(((cfg.obstacles.count, cfg.obstacles.occlusion), run,
                      1e3 * (time.perf_counter() - t0)))
        return run

    monkeypatch.setattr(timing, "explore", timed)
    r = bench_exploration(budget_m=20.0)
    assert [c[0] for c in calls] == [(8, True)] * 3  # the warm-up, then one per planner
    assert r["obstacles"] == 8  # configs/explore.toml's world
    for name, (_, run, wall_ms) in zip(("frontier", "infogain"), calls[1:]):
        p = r[name]
        assert p["legs"] == run.legs >= 2  # so that a total is not mistaken for a time per leg
        for key in ("leg_ms", "engine_ms", "decision_ms"):
            assert math.isfinite(p[key]) and p[key] > 0, (name, key)
        assert p["engine_ms"] < p["leg_ms"]
        # per leg: the exploration's time (which the bench's clock holds, and a little more),
        # the engine's part of it, and the median decision
        assert wall_ms <= p["leg_ms"] * run.legs <= 1.5 * wall_ms + 20.0
        assert p["engine_ms"] == pytest.approx(1e3 * run.leg_s / run.legs, rel=1e-12)
        assert p["decision_ms"] == np.median([t["decision_ms"] for t in run.timeline])


def test_exploration_report_of_one_run():
    r = {"planner": "frontier", "controller": "hand", "seed": 1, "stop_reason": "budget",
         "coverage": 0.5, "path_length_m": 30.0, "budget_m": 30.0, "legs": 3,
         "landmarks_mapped": 4, "map_sse": 1.0, "pose_error_sq": 0.1, "pose_trace": 0.2,
         "collisions": 0, "corridor_exits": 1, "replans_for_obstacles": 0,
         "decision_ms_per_leg": 2.0}
    text = exploration_report(r)
    assert "coverage           0.500" in text and "corridor_exits     1" in text
