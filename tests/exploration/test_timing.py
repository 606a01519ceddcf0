"""The exploration timings of ``slampilot bench`` (no timing is asserted, only that they are
measured and reported)."""

from __future__ import annotations

import math

from slampilot.cli.render import exploration_report
from slampilot.exploration.timing import bench_exploration


def test_bench_exploration_times_a_leg_and_a_decision_per_planner():
    r = bench_exploration(budget_m=20.0)
    for name in ("frontier", "infogain"):
        p = r[name]
        assert p["legs"] >= 1
        for key in ("leg_ms", "engine_ms", "decision_ms"):
            assert math.isfinite(p[key]) and p[key] > 0, (name, key)
        assert p["engine_ms"] < p["leg_ms"]


def test_exploration_report_of_one_run():
    r = {"planner": "frontier", "controller": "hand", "seed": 1, "stop_reason": "budget",
         "coverage": 0.5, "path_length_m": 30.0, "budget_m": 30.0, "legs": 3,
         "landmarks_mapped": 4, "map_sse": 1.0, "pose_error_sq": 0.1, "pose_trace": 0.2,
         "collisions": 0, "corridor_exits": 1, "replans_for_obstacles": 0,
         "decision_ms_per_leg": 2.0}
    text = exploration_report(r)
    assert "coverage           0.500" in text and "corridor_exits     1" in text
