"""What exploration's library calls refuse: obstacle arrays that are not discs, NaN poses and
landmark arrays that do not match in a planner's view, impossible sampling arguments, figure
arguments that draw nothing, and the world values the leg kernel would drive without a word.

Before these checks a (K, 2) array of points became other discs (``reshape(-1, 3)``), a NaN
pose made the planners return no waypoint (read by ``explore`` as "no frontier"), a NaN disc
was no obstacle at all, and ``sample_discs`` drew discs of negative radius."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from slampilot import Config  # noqa: E402
from slampilot.config import MAX_OBSTACLES, MAX_WORLDS  # noqa: E402
from slampilot.controllers import from_spec  # noqa: E402
from slampilot.controllers.oracle import OracleController  # noqa: E402
from slampilot.errors import ArgumentError, InputError, SlampilotError  # noqa: E402
from slampilot.exploration import (CoverageGrid, MapView, explore,  # noqa: E402
                                   planner_from_name)
from slampilot.exploration.compare import compare_explorations  # noqa: E402
from slampilot.exploration.figures import (animate_exploration, draw_exploration,  # noqa: E402
                                           plot_explorations)
from slampilot.models.obstacles import (as_discs, inside_any, polylines_clearance,  # noqa: E402
                                        sample_discs, segments_blocked, segments_gaps)
from slampilot.drawing import subplots  # noqa: E402
from slampilot.sim import BatchState, LegSimulator, Scenarios  # noqa: E402

CFG = Config()
NONE = np.zeros((0, 3))
POINTS = np.array([[10.0, 10.0], [20.0, 20.0], [5.0, 5.0]])  # (3, 2): points, not discs


def _grid():
    grid = CoverageGrid.for_world(CFG, NONE)
    grid.mark_seen([[17.5, 17.5, 0.0]], NONE)
    return grid


@pytest.mark.parametrize("call", [
    lambda d: inside_any(d, np.zeros((4, 2))),
    lambda d: segments_gaps(d, np.zeros((1, 2)), np.ones((1, 2))),
    lambda d: segments_blocked(d, np.zeros((1, 2)), np.ones((1, 2))),
    lambda d: polylines_clearance(d, np.zeros((1, 2, 2)), [2]),
    lambda d: CoverageGrid.for_world(CFG, d),
    lambda d: _grid().mark_occupied(d),
    lambda d: _grid().mark_seen([[17.5, 17.5, 0.0]], d),
    lambda d: MapView(np.array([17.5, 17.5, 0.0]), _grid(), d, np.zeros((0, 2)), np.zeros(0)),
], ids=["inside_any", "segments_gaps", "segments_blocked", "polylines_clearance", "for_world",
        "mark_occupied", "mark_seen", "MapView"])
@pytest.mark.parametrize("discs, needle", [
    (POINTS, r"expected an array \(K, 3\) of discs x, y, r, got shape \(3, 2\)"),
    (np.array([[np.nan, 10.0, 3.0]]), "every x, y and r must be finite"),
    (np.array([[10.0, 10.0, -1.0]]), "every radius must be > 0, got -1"),
    (np.array([[10.0, 10.0, 0.0]]), "every radius must be > 0, got 0"),
    (np.zeros((2, 2, 3)), r"got shape \(2, 2, 3\)"),
], ids=["points", "nan", "negative-radius", "zero-radius", "3d"])
def test_arrays_that_are_not_discs_are_refused_everywhere(call, discs, needle):
    with pytest.raises(InputError, match=needle) as err:
        call(discs)
    assert "\n" not in str(err.value)


def test_no_discs_and_one_disc_are_still_read():
    assert as_discs([]).shape == (0, 3)
    assert as_discs(np.zeros(0)).shape == (0, 3)
    np.testing.assert_array_equal(as_discs([1.0, 2.0, 3.0]), [[1.0, 2.0, 3.0]])
    assert inside_any([10.0, 10.0, 1.0], np.array([[10.0, 10.5], [12.0, 10.0]])).tolist() \
        == [True, False]


@pytest.mark.parametrize("poses, needle", [
    (np.array([[np.nan, np.nan, 0.0]]), "every pose must be finite"),
    (np.array([[17.5, 17.5]]), r"expected poses \(P, 3\), got shape \(1, 2\)"),
], ids=["nan", "points"])
def test_the_grid_refuses_poses_it_would_silently_drop(poses, needle):
    grid = CoverageGrid.for_world(CFG, NONE)
    with pytest.raises(InputError, match=needle):
        grid.mark_seen(poses, NONE)
    assert not grid.seen.any()


@pytest.mark.parametrize("planner", ["frontier", "infogain"])
def test_a_nan_pose_is_not_read_as_nothing_left_to_explore(planner):
    """Before: both planners returned no waypoint, and ``explore`` stopped with "no_frontier"."""
    with pytest.raises(InputError, match="pose: every value must be finite"):
        planner_from_name(planner, CFG).plan(
            MapView(np.array([np.nan, 17.5, 0.0]), _grid(), NONE, np.zeros((0, 2)),
                    np.zeros(0)), 3)


@pytest.mark.parametrize("kw, needle", [
    (dict(landmarks=np.array([[18.0, 18.0], [19.0, 19.0]]), landmark_traces=np.zeros(5)),
     "landmark_traces: 5 traces for 2 landmarks"),
    (dict(landmarks=np.zeros((2, 3)), landmark_traces=np.zeros(2)),
     r"landmarks: expected an array \(n, 2\)"),
    (dict(landmarks=np.array([[18.0, np.inf]]), landmark_traces=np.zeros(1)),
     "landmarks: every value must be finite"),
    (dict(pose=np.zeros(2)), r"pose: expected an array \(3,\), got shape \(2,\)"),
    (dict(grid="grid"), "grid: expected a CoverageGrid, got str"),
    (dict(dead_ends=np.array([[np.nan, 1.0]])), "dead_ends: every value must be finite"),
], ids=["traces", "landmark-shape", "landmark-inf", "pose-shape", "grid", "dead-end-nan"])
def test_a_view_whose_arrays_do_not_match_is_refused(kw, needle):
    """Before: an ``IndexError`` deep in the information-gain planner's scores."""
    args = dict(pose=np.array([17.5, 17.5, 0.0]), grid=_grid(), known_obstacles=NONE,
                landmarks=np.zeros((0, 2)), landmark_traces=np.zeros(0))
    args.update(kw)
    with pytest.raises(InputError, match=needle):
        MapView(**args)


@pytest.mark.parametrize("args, needle", [
    ((-1, 35.0, 0.5, 2.0, [], 1.0), "count: must be a whole number from 0 to 1000, got -1"),
    ((2.5, 35.0, 0.5, 2.0, [], 1.0), "got 2.5"),
    ((True, 35.0, 0.5, 2.0, [], 1.0), "got True"),
    ((10**12, 35.0, 0.5, 2.0, [], 1.0), "got 1000000000000"),
    ((3, float("nan"), 0.5, 2.0, [], 1.0), "size: must be finite and > 0, got nan"),
    ((3, -35.0, 0.5, 2.0, [], 1.0), "size: must be finite and > 0"),
    ((3, 35.0, -2.0, -1.0, [], 1.0), "radii: need finite 0 < min_radius <= max_radius"),
    ((3, 35.0, 2.0, 0.5, [], 1.0), "radii: need finite"),
    ((3, 35.0, float("nan"), 2.0, [], 1.0), "radii: need finite"),
    ((3, 35.0, 0.5, 2.0, np.ones((2, 2)), float("nan")), "clearance: must be finite and >= 0"),
    ((3, 35.0, 0.5, 2.0, np.ones((2, 3)), 1.0), r"keep_clear: expected finite points \(P, 2\)"),
    ((3, 35.0, 0.5, 2.0, [[np.nan, 1.0]], 1.0), "keep_clear: expected finite points"),
    ((3, "wide", 0.5, 2.0, [], 1.0), "must be numbers"),
    ((3, None, 0.5, 2.0, [], 1.0), "must be numbers"),
], ids=["count-neg", "count-float", "count-bool", "count-huge", "size-nan", "size-neg",
        "radii-neg", "radii-swapped", "radius-nan", "clearance-nan", "keep-shape", "keep-nan",
        "size-word", "size-none"])
def test_sample_discs_refuses_what_it_would_draw_nonsense_from(args, needle):
    with pytest.raises(InputError, match=needle):
        sample_discs(np.random.default_rng(0), *args)


def test_sample_discs_still_draws_the_counts_it_allows():
    rng = np.random.default_rng(0)
    assert sample_discs(rng, 0, 35.0, 0.5, 2.0, [], 1.0).shape == (0, 3)
    d = sample_discs(rng, np.int64(4), 35.0, 1.0, 1.0, np.zeros((0, 2)), 0.0)
    assert d.shape == (4, 3) and np.all(d[:, 2] == 1.0)
    assert MAX_OBSTACLES == 1000


def test_names_and_objectives_of_other_types_are_one_line_errors():
    with pytest.raises(SlampilotError, match=r"planner \['frontier'\]: expected one of"):
        planner_from_name(["frontier"], CFG)
    for bad in ("x", ["trace"], None):
        with pytest.raises(InputError, match="oracle objective .*: expected one of"):
            OracleController(objective=bad)


def test_compare_refuses_more_worlds_than_it_can_keep_before_any_work():
    with pytest.raises(ArgumentError, match=f"worlds: must be an integer from 1 to "
                                            f"{MAX_WORLDS}, got {MAX_WORLDS + 1}"):
        compare_explorations(CFG, [("frontier", "hand")], MAX_WORLDS + 1, 10.0, 0)


@pytest.mark.parametrize("bad", [(2,), (-1,), (0.5,), ("0",), (True,), 0, [[0]]])
def test_compare_refuses_to_record_a_world_it_does_not_explore(bad):
    """Unchecked, world 2 of 2 would silently never be recorded, and True would record world 1."""
    with pytest.raises(ArgumentError, match="record_worlds: must be world numbers from 0 to 1"):
        compare_explorations(CFG, [("frontier", "hand")], 2, 10.0, 0, record_worlds=bad)


@pytest.fixture(scope="module")
def run():
    cfg = CFG.replace(obstacles={"count": 3}, explore={"max_legs": 3})
    return explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 20.0, 3,
                   record=True)


@pytest.mark.parametrize("legs", [0, -2, 99, 1.5, True])
def test_draw_refuses_legs_the_run_does_not_have(run, legs):
    """Before: 0 and -2 drew the last leg's map under the first legs' label, 99 an IndexError."""
    fig, ax = subplots()
    with pytest.raises(InputError, match=f"legs: must be a whole number from 1 to the run's "
                                         f"{len(run.frames)} legs"):
        draw_exploration(ax, CFG, run, legs=legs)


def test_figures_refuse_no_runs_and_frames_every_zero_steps(run, tmp_path):
    with pytest.raises(InputError, match="runs: no exploration to plot"):
        plot_explorations(CFG, [], tmp_path / "e.png")
    with pytest.raises(InputError, match="titles: 2 titles for 1 runs"):
        plot_explorations(CFG, [run], tmp_path / "e.png", titles=["a", "b"])
    for kw, needle in ((dict(every=0), "every: must be a whole number >= 1, got 0"),
                       (dict(every=1000, fps=0), "fps: must be a whole number >= 1, got 0")):
        with pytest.raises(InputError, match=needle):
            animate_exploration(CFG, run, tmp_path / "a.gif", **kw)
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("edit, needle", [
    (lambda sc: sc.landmarks.__setitem__((0, 0, 0), np.nan), "landmarks holds values that are"),
    (lambda sc: sc.start.__setitem__((1, 2), np.inf), "start holds values that are not finite"),
    (lambda sc: sc.waypoints.__setitem__((0, 1, 0), np.nan), "waypoints holds values"),
    (lambda sc: setattr(sc, "obstacles", np.array([[[5.0, 5.0, np.nan]]] * 2)),
     "obstacles holds values that are not finite"),
    (lambda sc: setattr(sc, "obstacles", np.array([[[5.0, 5.0, -1.0]]] * 2)),
     "every obstacle's radius must be > 0"),
], ids=["landmark", "start", "waypoint", "disc-nan", "disc-radius"])
def test_the_kernel_is_not_given_a_world_of_nan(edit, needle):
    """Before: a NaN disc was no obstacle and a NaN landmark never seen, without a word."""
    sc = Scenarios.sample(CFG, seed=0, count=2, legs=2)
    st = BatchState.fresh(CFG, sc)
    edit(sc)
    with pytest.raises(SlampilotError, match=f"scenarios: {needle}"):
        LegSimulator(CFG, threads=1).run(st, sc, 0, -1)
