"""The coverage grid, the planners and the exploration loop: determinism (the same seed, the
same bits), planned corridors that are valid in the map the robot has, the metrics the loop
reports, the comparison, and ``slampilot explore`` with its one-line errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from slampilot import Config
from slampilot.cli import main
from slampilot.controllers import from_spec
from slampilot.errors import ArgumentError, SlampilotError
from slampilot.exploration import (CoverageGrid, FrontierPlanner, InfoGainPlanner, MapView,
                                   explore, planner_from_name)
from slampilot.exploration.compare import compare_explorations, parse_pairs, world_seed
from slampilot.exploration.explore import find_obstacles
from slampilot.exploration.planners import valid_corridors
from slampilot.models.obstacles import segments_clearance

CFG = Config().replace(obstacles={"count": 6, "occlusion": True}, explore={"max_legs": 25})


def _view(grid, pose, known=np.zeros((0, 3))):
    return MapView(np.asarray(pose, dtype=float), grid, known, np.zeros((0, 2)), np.zeros(0))


def test_grid_marks_the_sensor_disc_and_respects_occlusion():
    cfg = Config().replace(obstacles={"occlusion": True})
    disc = np.array([[16.0, 10.0, 1.0]])
    grid = CoverageGrid.for_world(cfg, disc)
    added = grid.mark_seen([[10.0, 10.0, 0.0]], disc)
    d = np.hypot(grid.centres[..., 0] - 10.0, grid.centres[..., 1] - 10.0)
    assert added == int(grid.seen.sum())
    assert not grid.seen[d > cfg.sensor.max_range].any()
    # Everything in range but behind the disc (the ray passes through it) is unseen.
    assert grid.seen[(d <= 9.0) & (np.abs(grid.centres[..., 1] - 10.0) > 2.0)].all()
    i, j = grid.index(np.array([15.8, 10.2]))  # inside the disc: its edge is in view
    assert grid.seen[i, j]
    without = CoverageGrid.for_world(cfg.replace(obstacles={"occlusion": False}), disc)
    without.mark_seen([[10.0, 10.0, 0.0]], disc)
    assert without.seen.sum() > grid.seen.sum()
    assert np.array_equal(without.seen, d <= cfg.sensor.max_range)
    # The frontier is the seen, unoccupied rim next to unseen cells.
    f = grid.frontier()
    assert f.any() and not (f & ~grid.seen).any()
    assert 0.0 < grid.coverage() < 1.0


def test_frontier_planner_goes_to_the_nearest_frontier_with_a_valid_corridor():
    grid = CoverageGrid.for_world(CFG, np.zeros((0, 3)))
    grid.mark_seen([[10.0, 10.0, 0.0]], np.zeros((0, 3)))
    planner = FrontierPlanner(CFG)
    wp = planner.next_waypoint(_view(grid, [10.0, 10.0, 0.0]))
    f = grid.frontier()
    d = np.hypot(*(grid.centres[f] - [10.0, 10.0]).T)
    ok = valid_corridors(_view(grid, [10.0, 10.0, 0.0]), planner.settings, grid.centres[f])
    assert np.hypot(*(wp - [10.0, 10.0])) == pytest.approx(d[ok].min())
    # A known obstacle on the way to the nearest frontier moves the choice.
    known = np.array([[wp[0], wp[1], 1.0]])
    wp2 = planner.next_waypoint(_view(grid, [10.0, 10.0, 0.0], known))
    assert segments_clearance(known, [[10.0, 10.0]], [wp2])[0] > planner.settings.half_width
    # A fully seen world has no frontier left.
    grid.seen[:] = True
    assert planner.next_waypoint(_view(grid, [10.0, 10.0, 0.0])) is None
    assert len(planner.plan(_view(grid, [10.0, 10.0, 0.0]), 3)) == 0


def test_infogain_prefers_unseen_area_and_plans_valid_corridors():
    grid = CoverageGrid.for_world(CFG, np.zeros((0, 3)))
    # Seen: a wide band; the unseen part of the world is toward +y.
    grid.seen[grid.centres[..., 1] < 20.0] = True
    planner = InfoGainPlanner(CFG)
    view = _view(grid, [17.5, 8.0, 0.0], np.array([[10.0, 12.0, 1.0]]))
    cand = planner.candidates(view)
    area, lm_gain, score = planner.scores(view, cand)
    assert np.all(area >= 0) and np.all(lm_gain == 0)
    up = cand[:, 1] > 14.0
    assert area[up].mean() > area[~up].mean()
    plan = planner.plan(view, 3)
    assert 1 <= len(plan) <= 3
    assert plan[0][1] > 8.0  # toward the unseen side
    s = planner.settings
    assert valid_corridors(view, s, plan[:1]).all()
    starts = np.vstack([view.pose[:2], plan[:-1]])
    assert np.all(segments_clearance(view.known_obstacles, starts, plan) > s.half_width)


def test_infogain_scores_new_area_and_mapped_landmarks_per_metre():
    """The score of docs/exploration.md: (new area + explore.landmark_weight x the covariance
    traces of the mapped landmarks within sensor range of the corridor) / (its length +
    explore.travel_offset). In an unseen world, symmetric about the robot, the corridors east
    and west see the same area, so the more uncertain landmark beside the east one decides; a
    landmark-free corridor north scores by its area alone, and a shorter corridor the same way
    pays less travel."""
    cfg = CFG.replace(explore={"landmark_weight": 50.0, "travel_offset": 3.0},
                      sensor={"max_range": 10.0})
    grid = CoverageGrid.for_world(cfg, np.zeros((0, 3)))
    planner = InfoGainPlanner(cfg)
    view = MapView(np.array([17.5, 17.5, 0.0]), grid, np.zeros((0, 3)),
                   np.array([[30.0, 17.5], [5.0, 17.5]]), np.array([2.0, 0.5]))
    targets = np.array([[27.5, 17.5], [7.5, 17.5], [17.5, 27.5], [17.5, 21.5]])
    area, lm_gain, score = planner.scores(view, targets)
    # Each landmark lies 2.5 m beyond its own corridor's end and 12.5 m from the others.
    np.testing.assert_array_equal(lm_gain, [2.0, 0.5, 0.0, 0.0])
    length = np.array([10.0, 10.0, 10.0, 4.0])
    np.testing.assert_allclose(score, (area + 50.0 * lm_gain) / (length + 3.0), rtol=1e-12)
    assert area[0] == pytest.approx(area[1], rel=1e-9) and area[2] == pytest.approx(area[0])
    assert score[0] > score[1] > score[2]
    assert area[3] < area[2] and score[3] == pytest.approx(area[3] / 7.0)


def test_the_step_toward_a_frontier_out_of_sight_is_the_shortest_way_there():
    """No straight corridor reaches the goal through the office floor's walls: the step taken
    is the cleared cell (every other one) with a valid corridor that minimises the hop there
    plus the path distance on to the goal, not the cell nearest the goal by path alone (from
    (20, 10) that one, in the doorway, is 2.6 m longer in all)."""
    from pathlib import Path

    from slampilot.exploration.planners import path_distance
    from slampilot.models.obstacles import read_obstacle_file

    walls = read_obstacle_file(Path(__file__).resolve().parents[2] / "configs" /
                               "office.obstacles", 35.0)
    cfg = Config()
    grid = CoverageGrid.for_world(cfg, walls)
    grid.seen[:] = True
    grid.cleared[:] = True
    planner = FrontierPlanner(cfg)
    for start, goal in (((20.0, 10.0), (10.0, 30.0)), ((10.0, 5.0), (5.0, 30.0))):
        view = MapView(np.array([*start, 0.0]), grid, walls, np.zeros((0, 2)), np.zeros(0))
        wp = planner.route_toward(view, [goal])
        dist = path_distance(grid, walls, np.array([goal]))
        mask = np.isfinite(dist)
        mask[1::2, :] = mask[:, 1::2] = False
        cells, left = grid.centres[mask], dist[mask]
        ok = valid_corridors(view, planner.settings, cells)
        total = np.hypot(*(cells[ok] - start).T) + left[ok]
        chosen = np.flatnonzero(np.all(cells[ok] == wp, axis=1))
        assert len(chosen) == 1 and total[chosen[0]] == total.min()
        assert total[int(np.argmin(left[ok]))] > total.min() + 1.0  # the two rules differ here


def test_find_obstacles_marks_those_in_range_once():
    discs = np.array([[5.0, 0.0, 1.0], [30.0, 0.0, 1.0]])
    found = np.zeros(2, dtype=bool)
    assert find_obstacles(discs, found, [[0.0, 0.0]], 10.0).tolist() == [0]
    assert find_obstacles(discs, found, [[0.0, 0.0], [19.5, 0.0]], 10.0).tolist() == [1]
    assert find_obstacles(discs, found, [[0.0, 0.0]], 10.0).tolist() == []


@pytest.mark.parametrize("planner", ["frontier", "infogain"])
def test_exploration_is_deterministic_and_consistent(planner):
    runs = [explore(CFG, planner_from_name(planner, CFG), from_spec("hand", CFG), 45.0, 11)
            for _ in range(2)]
    a, b = (r.summary() for r in runs)
    for d in (a, b):
        for t in d["timeline"]:
            t.pop("decision_ms")
        d.pop("decision_ms_per_leg")
    assert a == b
    r = runs[0]
    assert r.path_length_m >= 45.0 or r.stop_reason in ("coverage", "no_frontier")
    tl = a["timeline"]
    assert r.collisions == sum(t["collided"] for t in tl)
    assert r.corridor_exits == sum(t["corridor_exit"] for t in tl)
    assert all(t2["coverage"] >= t1["coverage"] for t1, t2 in zip(tl, tl[1:]))
    assert tl[-1]["path_length_m"] == pytest.approx(r.path_length_m)
    assert 0 < r.coverage <= 1 and 0 <= r.landmarks_mapped <= CFG.world.landmarks
    other = explore(CFG, planner_from_name(planner, CFG), from_spec("hand", CFG), 45.0, 12)
    assert other.summary()["timeline"][0]["waypoint"] != tl[0]["waypoint"]


@pytest.mark.parametrize("planner, controller", [("infogain", "hand"), ("frontier", "oracle")])
def test_an_exploration_is_the_same_on_one_numba_thread_and_on_two(planner, controller):
    """The information-gain planner and the oracle simulate their candidates in batches on the
    kernel's threads: each candidate is one thread's, so the run does not depend on how many."""
    from slampilot.sim import LegSimulator

    runs = [explore(CFG, planner_from_name(planner, CFG), from_spec(controller, CFG), 30.0, 7,
                    sim=LegSimulator(CFG, corridors=True, threads=t)).summary() for t in (1, 2)]
    for d in runs:
        for t in d["timeline"]:
            t.pop("decision_ms")
        d.pop("decision_ms_per_leg")
    assert runs[0] == runs[1]
    assert len(runs[0]["timeline"]) >= 2


def test_the_world_does_not_depend_on_the_budget():
    short = explore(CFG, FrontierPlanner(CFG), from_spec("hand", CFG), 12.0, 4)
    long = explore(CFG, FrontierPlanner(CFG), from_spec("hand", CFG), 40.0, 4)
    np.testing.assert_array_equal(short.scenarios.obstacles, long.scenarios.obstacles)
    assert short.timeline[0] | {"decision_ms": 0} == long.timeline[0] | {"decision_ms": 0}


def test_explore_refuses_bad_budgets_and_seeds():
    with pytest.raises(ArgumentError, match="budget_m"):
        explore(CFG, FrontierPlanner(CFG), from_spec("hand", CFG), 0.0, 1)
    with pytest.raises(ArgumentError, match="budget_m"):
        explore(CFG, FrontierPlanner(CFG), from_spec("hand", CFG), float("nan"), 1)
    with pytest.raises(ArgumentError, match="seed"):
        explore(CFG, FrontierPlanner(CFG), from_spec("hand", CFG), 10.0, -1)
    # k * 2**32 + 5 would be world k of seed 5's comparison: refused before any world is run
    for seed in (2**32 + 5, [2**32 + 5, 0]):
        with pytest.raises(ArgumentError, match="seed"):
            explore(CFG, FrontierPlanner(CFG), from_spec("hand", CFG), 10.0, seed)
    with pytest.raises(ArgumentError, match="seed"):
        compare_explorations(CFG, [("frontier", "hand")], 1, 10.0, 2**32 + 5)
    with pytest.raises(SlampilotError, match="planner 'astar'"):
        planner_from_name("astar", CFG)
    with pytest.raises(ArgumentError, match="pairs"):
        parse_pairs("frontier")
    with pytest.raises(ArgumentError, match="pairs"):
        parse_pairs("frontier:hand,frontier:hand")


def test_compare_runs_every_pair_on_the_same_worlds():
    pairs = [("frontier", "hand"), ("infogain", "hand")]
    res = compare_explorations(CFG, pairs, 3, 30.0, seed=5)
    assert set(res["pairs"]) == {"frontier+hand", "infogain+hand"}
    fb = res["fraction_better"]["frontier+hand vs infogain+hand"]
    assert fb["coverage"]["n"] == 3 and 0 <= fb["coverage"]["value"] <= 1
    # World 1 of the comparison is explore() on world_seed(5, 1).
    one = explore(CFG, InfoGainPlanner(CFG), from_spec("hand", CFG), 30.0, world_seed(5, 1))
    assert res["per_world"]["infogain+hand"]["map_sse"][1] == one.map_sse
    p = res["pairs"]["frontier+hand"]
    assert p["coverage"]["ci95"][0] <= p["coverage"]["mean"] <= p["coverage"]["ci95"][1]
    # the truth's consistency and the share consistent filters would predict, beside the trace
    assert res["per_world"]["infogain+hand"]["pose_nees"][1] == one.pose_nees
    assert one.pose_cov.shape == (3, 3) and np.trace(one.pose_cov) == pytest.approx(
        one.pose_trace, rel=1e-12)
    np.testing.assert_array_equal(res["final_pose_cov"]["infogain+hand"][1], one.pose_cov)
    assert np.shape(res["final_pose_cov"]["frontier+hand"]) == (3, 3, 3)
    pred = res["fraction_better_if_consistent"]["frontier+hand vs infogain+hand"]
    assert 0.0 <= pred["pose_error_sq"] <= 1.0
    assert "pose_nees" not in fb  # summarised, but neither lower nor higher is better
    # Each metric counted from the worlds in its own direction: more coverage wins, less error.
    w = res["per_world"]
    for m, higher in (("coverage", True), ("landmarks_mapped", True), ("map_sse", False),
                      ("pose_error_sq", False), ("path_length_m", False)):
        a, b = np.asarray(w["frontier+hand"][m]), np.asarray(w["infogain+hand"][m])
        wins = int(np.sum(a > b) if higher else np.sum(a < b))
        assert fb[m]["wins"] == wins and fb[m]["ties"] == int(np.sum(a == b)), m
        assert fb[m]["value"] == pytest.approx(wins / 3)
    assert sum(fb["coverage"][k] for k in ("wins", "ties")) < 3  # the direction is tested
    assert compare_explorations(CFG, pairs, 3, 30.0, seed=5)[
        "fraction_better_if_consistent"] == res["fraction_better_if_consistent"]


def test_compare_counts_corridor_exits_over_the_legs_driven():
    """A wide spline that leaves its corridor on most legs: the exits are a share of the legs
    of every world together (the Must-show's "<= 1% of legs"), with the Wilson interval over
    them, not a count per world."""
    from slampilot.evaluation.statistics import wilson_interval

    res = compare_explorations(CFG, [("frontier", "action:150")], 2, 30.0, seed=5)
    p, w = res["pairs"]["frontier+action:150"], res["per_world"]["frontier+action:150"]
    exits, legs = int(np.sum(w["corridor_exits"])), int(np.sum(w["legs"]))
    assert 0 < exits < legs and legs != 2  # the per-leg share and a per-world one differ
    assert (p["corridor_exits_total"], p["legs_total"]) == (exits, legs)
    assert p["corridor_exit_fraction"]["value"] == pytest.approx(exits / legs)
    np.testing.assert_allclose(p["corridor_exit_fraction"]["ci95"], wilson_interval(exits, legs))


def test_a_pairs_prediction_does_not_depend_on_the_pairs_beside_it():
    # the Monte-Carlo stream of "a vs b" is keyed by the two names, not by the position of the
    # comparison in the list (it moved when another pair was listed before it)
    two = [("frontier", "hand"), ("infogain", "hand")]
    three = [("frontier", "action:0"), ("frontier", "hand"), ("infogain", "hand")]
    key = "frontier+hand vs infogain+hand"
    a = compare_explorations(CFG, two, 2, 20.0, seed=5)["fraction_better_if_consistent"]
    b = compare_explorations(CFG, three, 2, 20.0, seed=5)["fraction_better_if_consistent"]
    assert list(a).index(key) != list(b).index(key)
    assert a[key] == b[key]


def _cli(capsys, *argv):
    rc = main(["explore", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_compare_prints_the_truth_beside_the_trace(capsys, tmp_path):
    js = tmp_path / "c.json"
    rc, out, err = _cli(capsys, "--compare", "--pairs", "frontier:hand,infogain:hand",
                        "--worlds", 2, "--budget-m", 20, "--set", "explore.max_legs=4",
                        "--seed", 3, "--json", js, "--quiet")
    assert rc == 0, err
    d = json.loads(js.read_text())
    head = next(line for line in out.splitlines() if line.startswith("pair"))
    assert "trace" in head and "NEES" in head
    pred = d["fraction_better_if_consistent"]["frontier+hand vs infogain+hand"]["pose_error_sq"]
    assert f"(consistent filters: {pred:.2f})" in out
    nees = d["pairs"]["frontier+hand"]["pose_nees"]["mean"]
    assert f"{nees:8.2f}" in next(line for line in out.splitlines()
                                  if line.startswith("frontier+hand "))


def test_cli_writes_json_plot_and_animation(capsys, tmp_path):
    js, png, gif = tmp_path / "e.json", tmp_path / "e.png", tmp_path / "e.gif"
    rc, out, err = _cli(capsys, "--set", "obstacles.count=4", "--set", "explore.max_legs=10",
                        "--budget-m", 20, "--seed", 2, "--json", js, "--plot", png,
                        "--animate", gif, "--quiet")
    assert rc == 0, err
    d = json.loads(js.read_text())
    for key in ("coverage", "landmarks_mapped", "map_sse", "pose_error_sq", "pose_trace",
                "collisions", "corridor_exits", "path_length_m", "timeline"):
        assert key in d
    assert d["timeline"] and "coverage" in d["timeline"][0]
    # the truth's consistency beside the trace, per leg and at the end
    assert math.isfinite(d["pose_nees"]) and d["pose_nees"] > 0
    assert d["pose_nees"] == d["timeline"][-1]["pose_nees"]
    assert "pose_nees" in out
    assert png.read_bytes()[:4] == b"\x89PNG" and gif.read_bytes()[:3] == b"GIF"
    assert "coverage" in out


def test_cli_compare_draws_world_0_of_every_pair(capsys, tmp_path, monkeypatch):
    """``--compare --plot/--animate`` draw world 0 of each pair (the world ``explore --seed``
    explores), the comparison's own runs of it recorded: the figures change neither the report
    nor the JSON, world 0's runs are the comparison's, they are the runs drawn, and no world is
    explored twice."""
    from PIL import Image

    import slampilot.exploration as exploration
    from slampilot.config import load_config
    from slampilot.exploration import compare, figures
    from slampilot.exploration.compare import run_metrics

    explored = []  # the seed of every world explored, by the comparison or by the command
    for module in (compare, exploration):
        monkeypatch.setattr(module, "explore", lambda *a, _real=module.explore, **k:
                            explored.append(a[4]) or _real(*a, **k))
    drawn = []
    for name in ("plot_explorations", "animate_explorations"):
        real = getattr(figures, name)
        monkeypatch.setattr(figures, name, lambda cfg, runs, *a, _real=real, **k:
                            drawn.append([run_metrics(r) for r in runs]) or _real(cfg, runs,
                                                                                   *a, **k))

    argv = ("--compare", "--pairs", "frontier:hand,infogain:hand", "--worlds", 2, "--budget-m",
            12, "--set", "explore.max_legs=3", "--seed", 3, "--quiet", "--json")
    plain, other = tmp_path / "a.json", tmp_path / "b.json"
    png, gif = tmp_path / "c.png", tmp_path / "c.gif"
    rc1, out1, err1 = _cli(capsys, *argv, plain)
    rc2, out2, err2 = _cli(capsys, *argv, other, "--plot", png, "--animate", gif)
    assert rc1 == rc2 == 0, err1 + err2
    assert out1 == out2 and plain.read_text() == other.read_text()
    assert explored == [world_seed(3, i) for i in (0, 0, 1, 1)] * 2  # no run again to draw
    d = json.loads(plain.read_text())
    cfg = load_config(None, ["explore.max_legs=3"])
    for planner in ("frontier", "infogain"):
        run = explore(cfg, planner_from_name(planner, cfg), from_spec("hand", cfg), 12.0,
                      world_seed(3, 0), record=True)
        for m, v in run_metrics(run).items():
            want = pytest.approx(v, rel=1e-12) if math.isfinite(v) else None  # JSON: null
            assert d["per_world"][f"{planner}+hand"][m][0] == want, m
        for k, figure in enumerate(drawn):  # the plot's runs, then the animation's
            assert figure[("frontier", "infogain").index(planner)] == run_metrics(run), k
    assert len(drawn) == 2
    assert d["per_world"]["frontier+hand"]["map_sse"][1] != drawn[0][0]["map_sse"]
    assert png.read_bytes()[:4] == b"\x89PNG"
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.size[0] > 1.7 * im.size[1]


def test_animate_explorations_refuses_what_it_cannot_draw(tmp_path):
    from slampilot.errors import InputError
    from slampilot.exploration.figures import animate_explorations

    ctl = from_spec("hand", CFG)
    run = explore(CFG, planner_from_name("frontier", CFG), ctl, 8.0, 1, record=True)
    bare = explore(CFG, planner_from_name("frontier", CFG), ctl, 8.0, 1)
    gif = tmp_path / "e.gif"
    for runs, kw, match in (([], {}, "1 to 4 runs"), ([run] * 5, {}, "1 to 4 runs"),
                            ([run, run], {"titles": ["a"]}, "1 titles for 2 runs"),
                            ([run, bare], {}, "record=True"),
                            ([run, run], {"max_frames": 0}, "max_frames")):
        with pytest.raises((InputError, SlampilotError), match=match):
            animate_explorations(CFG, runs, gif, **kw)
    assert not gif.exists()
    assert animate_explorations(CFG, [run, run], gif, titles=["a", "b"], max_frames=4) <= 4
    assert gif.read_bytes()[:3] == b"GIF"


@pytest.mark.parametrize("argv, message", [
    (["--budget-m", "0"], "--budget-m: must be a finite number of metres > 0"),
    (["--budget-m", "nan"], "--budget-m: must be a finite number of metres > 0"),
    (["--seed", "-3"], "--seed: must be >= 0, got -3"),
    (["--seed", "4294967296"], "--seed: must be at most 4294967295 (2**32 - 1)"),
    (["--compare", "--seed", "-3"], "--seed: must be >= 0, got -3"),
    (["--animate", "x.png"], "--animate: x.png: expected a .gif file"),
    (["--compare", "--pairs", "frontier:hand,infogain:hand,frontier:oracle,infogain:oracle,"
      "frontier:action:3", "--animate", "x.gif"],
     "--animate draws at most 4 pairs side by side, got 5: give fewer --pairs or use --plot"),
    (["--compare", "--pairs", "frontier"], "--pairs: expected PLANNER:CONTROLLER"),
    (["--compare", "--worlds", "0"], "--worlds must be between 1 and 100000, got 0"),
    (["--controller", "policy:/nonexistent.policy"], "nonexistent.policy"),
    (["--set", "obstacles.file=/nonexistent.obstacles"], "obstacles: /nonexistent.obstacles: "
                                                          "no such file"),
    (["--set", "obstacles.corridor_width=-1"], "obstacles.corridor_width must be > 0"),
])
def test_cli_bad_input_is_one_line(capsys, argv, message):
    rc, out, err = _cli(capsys, *argv, "--quiet")
    assert rc != 0
    assert message in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_cli_refuses_an_output_that_is_the_config(capsys, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[obstacles]\ncount = 2\n")
    rc, _, err = _cli(capsys, "--config", cfg, "--json", cfg, "--quiet")
    assert rc != 0 and "c.toml" in err
    assert cfg.read_text() == "[obstacles]\ncount = 2\n"


@pytest.mark.parametrize("argv, named", [
    (["--controller", "policy:{p}"], "is the policy ("),
    (["--compare", "--pairs", "frontier:hand,frontier:policy:{p}"], "is the policy of pair 2 ("),
])
def test_cli_refuses_an_output_that_is_a_policy_and_names_which(capsys, tmp_path, argv, named):
    """Refused before the policy is read, by the name ``drive`` gives its policies (not
    "policy 1" for a pair that was the second)."""
    pol = tmp_path / "p.policy"
    pol.write_bytes(b"not read")
    rc, _, err = _cli(capsys, *[a.format(p=pol) for a in argv], "--json", pol, "--quiet")
    assert rc != 0 and named in err and len(err.strip().splitlines()) == 1, err
    assert pol.read_bytes() == b"not read"


def test_cli_bad_obstacle_file_names_the_line(capsys, tmp_path):
    f = tmp_path / "w.obstacles"
    f.write_text("10 10 1\n10 10\n")
    rc, _, err = _cli(capsys, "--set", f"obstacles.file={f}", "--quiet")
    assert rc != 0 and "line 2: expected three numbers" in err


def test_path_distance_is_the_octile_distance_in_an_open_world():
    from slampilot.exploration.planners import path_distance

    grid = CoverageGrid.for_world(Config(), np.zeros((0, 3)))
    grid.seen[:] = True
    d = path_distance(grid, np.zeros((0, 3)), [[0.25, 0.25]])
    i, j = np.meshgrid(np.arange(70), np.arange(70), indexing="ij")
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    octile = 0.5 * (np.sqrt(2.0) * lo + (hi - lo))
    np.testing.assert_allclose(d, octile, atol=1e-9)
    # A wall of unseen cells with one gap: paths go through the gap or not at all.
    grid.seen[:, 35] = False
    grid.seen[60, 35] = True
    d = path_distance(grid, np.zeros((0, 3)), [[0.25, 0.25]])
    assert np.isinf(d[:, 35][np.arange(70) != 60]).all()
    assert d[0, 36] > 30.0 and np.isfinite(d[0, 69])


def test_found_obstacles_are_mapped_in_the_estimates_frame():
    from slampilot.exploration.explore import map_obstacles

    disc = np.array([[12.0, 10.0, 1.0]])
    true = np.array([[10.0, 10.0, 0.0]])
    # An estimate 1 m east and turned by 90 degrees puts the disc 2 m "ahead" of it, rotated.
    est = np.array([[11.0, 10.0, np.pi / 2]])
    np.testing.assert_allclose(map_obstacles(disc, true, est), [[11.0, 12.0, 1.0]], atol=1e-12)
    # A perfect estimate maps it where it is.
    np.testing.assert_allclose(map_obstacles(disc, true, true), disc, atol=1e-12)


def test_last_sightings_gives_the_last_index_in_range():
    from slampilot.exploration.explore import last_sightings

    discs = np.array([[5.0, 0.0, 1.0], [30.0, 0.0, 1.0], [0.0, 40.0, 1.0]])
    path = np.array([[0.0, 0.0], [10.0, 0.0], [14.0, 0.0], [25.0, 0.0]])
    sensed, last = last_sightings(discs, path, 10.0)
    # edge gaps: disc 0 is 4, 4, 8 and 19 m away (in range up to point 2); disc 1 is 24, 19, 15
    # and 4 m away (point 3 only); disc 2 is never within 10 m
    assert sensed.tolist() == [True, True, False]
    assert last.tolist() == [2, 3, -1]
    s2, l2 = last_sightings(np.zeros((0, 3)), path, 10.0)
    assert s2.shape == (0,) and l2.shape == (0,)


def _sighting_maps(run, max_range, which):
    """Each found obstacle as mapped from its first or last sighting over the whole run."""
    from slampilot.exploration.explore import map_obstacles

    true = np.concatenate([f.true_path for f in run.frames])
    est = np.concatenate([f.est_path for f in run.frames])
    obs = run.scenarios.obstacles[0]
    gap = np.hypot(true[:, None, 0] - obs[None, :, 0], true[:, None, 1] - obs[None, :, 1]) \
        - obs[None, :, 2]
    near = gap <= max_range
    seen = np.flatnonzero(near.any(axis=0))
    idx = (np.argmax(near[:, seen], axis=0) if which == "first"
           else len(true) - 1 - np.argmax(near[::-1, seen], axis=0))
    return map_obstacles(obs[seen], true[idx], est[idx])


def _rows(a):
    a = np.asarray(a).reshape(-1, 3)
    return a[np.lexsort(a.T[::-1])]


@pytest.mark.parametrize("view", ["latest", "first"])
def test_obstacles_are_mapped_from_their_latest_or_first_sighting(view):
    """``explore.obstacle_view``: with "latest" every found obstacle sits where the estimate put
    it when the robot last had it in range; with "first" where it was first found (re-mapped
    only after a bump: this run has none)."""
    cfg = CFG.replace(explore={"obstacle_view": view})
    run = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 60.0, 11,
                  record=True)
    assert run.collisions == 0 and len(run.frames) > 3
    known = run.frames[-1].known_obstacles
    assert len(known) >= 3
    np.testing.assert_allclose(_rows(known), _rows(_sighting_maps(run, cfg.sensor.max_range,
                                                                  view)), atol=1e-12)
    other = "first" if view == "latest" else "latest"
    assert not np.allclose(_rows(known), _rows(_sighting_maps(run, cfg.sensor.max_range,
                                                              other)), atol=1e-6)


@pytest.mark.parametrize("view", ["latest", "first"])
def test_replans_count_the_plans_cut_by_a_newly_found_obstacle(view):
    """A plan of several waypoints is cut when an obstacle found on its first leg lies within
    half a corridor of the rest of it; the count is the number of legs where that happened,
    recomputed here from the recorded legs (the obstacles each leg added to the map)."""
    cfg = Config().replace(obstacles={"count": 20, "occlusion": True},
                           explore={"max_legs": 25, "waypoints": 3, "obstacle_view": view},
                           sensor={"max_range": 4.0})
    run = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 60.0, 2,
                  record=True)
    half_w = cfg.obstacles.corridor_width / 2.0
    cut, before = 0, None
    for f in run.frames:
        # (the first leg's map also holds what the start look found, which the plan avoids:
        # its corridors are free of every obstacle known when it was made)
        added = f.known_obstacles if before is None else f.known_obstacles[len(before):]
        plan = f.plan
        if len(added) and len(plan) > 1 and np.any(
                segments_clearance(added, plan[:-1], plan[1:]) <= half_w):
            cut += 1
        before = f.known_obstacles
    assert run.replans_for_obstacles == cut > 0


def test_collision_legs_reads_the_recorded_legs():
    from pathlib import Path

    from slampilot.config import load_config
    from slampilot.exploration import collision_legs

    root = Path(__file__).resolve().parents[2]
    cfg = load_config(root / "configs" / "explore.toml",
                      ["explore.obstacle_view=first", "explore.stop_jump=0"])
    # Open world 95, obstacles kept where first found and legs never cut: hand collides once
    # (docs/exploration.md).
    run = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 150.0,
                  world_seed(14, 95), record=True)
    legs = collision_legs(run)
    assert len(legs) == run.collisions >= 1
    for c in legs:
        f = run.frames[c["leg"] - 1]
        assert run.timeline[c["leg"] - 1]["collided"] and c["action"] == -1
        err = np.hypot(*(f.est_path[:, :2] - f.true_path[:, :2]).T)
        assert c["error_start_m"] == pytest.approx(err[0]) and c["error_end_m"] == pytest.approx(
            err[-1])
        assert c["largest_step_change_m"] >= abs(err[-1] - err[0]) / len(err) - 1e-12
    quiet = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 20.0, 3)
    with pytest.raises(ArgumentError, match="record=True"):
        collision_legs(quiet)


def test_obstacle_view_is_validated():
    from slampilot.config import load_config
    from slampilot.errors import ConfigError

    with pytest.raises(ConfigError, match=r"explore\.obstacle_view must be one of latest, first"):
        load_config(None, ["explore.obstacle_view=sideways"])
    with pytest.raises(ConfigError, match=r"explore\.stop_jump"):
        load_config(None, ["explore.stop_jump=-1"])
    assert "explore" not in Config().replace(explore={"obstacle_view": "latest",
                                                      "stop_jump": 1.0}).to_dict()


def test_explore_docstring_example_runs():
    import doctest
    import importlib

    module = importlib.import_module("slampilot.exploration.explore")

    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0
