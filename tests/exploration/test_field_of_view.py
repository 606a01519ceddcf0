"""Exploration with a camera's field of view: the coverage grid's cleared cells (in range in any
direction, where no unknown obstacle can be) beside its seen ones, and planners that route
through them, so that a robot starting with a narrow view of little free space still explores.
With a 360-degree sensor nothing changes: the cleared cells are the seen ones."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot.config import Config
from slampilot.controllers import from_spec
from slampilot.exploration import explore, planner_from_name
from slampilot.exploration.grid import CoverageGrid
from slampilot.models.obstacles import inside_any, segments_blocked

CAMERA = {"world": {"size": 12.0}, "sensor": {"fov_deg": 65.0, "max_range": 6.8},
          "mdp": {"min_leg": 3.0, "max_leg": 6.0}}


def test_full_view_clears_what_it_sees():
    grid = CoverageGrid.for_world(Config(), np.zeros((0, 3)))
    assert grid.cleared is grid.seen
    grid.mark_seen([[10.0, 10.0, 0.3]], np.zeros((0, 3)))
    copy = grid.copy()
    assert copy.cleared is copy.seen and copy.seen is not grid.seen
    np.testing.assert_array_equal(copy.seen, grid.seen)


@pytest.mark.parametrize("occlusion", [False, True])
def test_camera_clears_the_disc_and_sees_the_wedge(occlusion):
    cfg = Config().replace(sensor={"fov_deg": 60.0, "max_range": 5.0},
                           obstacles={"occlusion": occlusion})
    grid = CoverageGrid.for_world(cfg, np.zeros((0, 3)))
    x, y, th = 17.25, 17.25, 0.0  # a cell centre's row: cells straight ahead and behind
    disc = np.array([[20.25, 17.25, 0.8]])  # ahead of the robot, in view
    grid.mark_seen([[x, y, th]], disc)
    c = grid.centres
    dx, dy = c[..., 0] - x, c[..., 1] - y
    in_range = dx * dx + dy * dy <= 25.0
    in_view = np.abs(np.arctan2(dy, dx)) <= np.deg2rad(30.0)
    # Cells straight behind the disc, outside it.
    behind = in_range & (np.abs(dy) < 0.2) & (dx > 3.9)
    assert behind.any()
    flat = c.reshape(-1, 2)
    hidden = (segments_blocked(disc, np.broadcast_to([x, y], flat.shape), flat)
              & ~inside_any(disc, flat)).reshape(c.shape[:2])
    assert hidden[behind].all()
    if occlusion:
        assert not grid.seen[behind].any() and not grid.cleared[behind].any()
    else:
        hidden = np.zeros_like(behind)
    np.testing.assert_array_equal(grid.cleared, in_range & ~hidden)
    np.testing.assert_array_equal(grid.seen, in_range & in_view & ~hidden)
    assert grid.cleared.sum() > 4 * grid.seen.sum()
    assert grid.is_cleared([[x - 4.0, y]])[0] and not grid.is_seen([[x - 4.0, y]])[0]
    copy = grid.copy()
    assert copy.cleared is not grid.cleared
    np.testing.assert_array_equal(copy.cleared, grid.cleared)


@pytest.mark.parametrize("planner", ["frontier", "infogain"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_camera_robot_explores(planner, seed):
    """Seeds 0-2 of this small world start facing its edge: through the seen wedge alone no
    corridor led anywhere, and the exploration stopped before its first leg (coverage 0.014 to
    0.108).  Through the cleared disc it covers the world."""
    cfg = Config().replace(**CAMERA)
    res = explore(cfg, planner_from_name(planner, cfg), from_spec("hand", cfg), 60.0, seed)
    assert res.legs > 0
    assert res.coverage >= 0.9, (res.stop_reason, res.coverage)
    assert res.collisions == 0


def test_camera_with_obstacles():
    cfg = Config().replace(**CAMERA, obstacles={"count": 3, "min_radius": 0.3,
                                                 "max_radius": 0.6, "occlusion": True})
    res = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 60.0, 0)
    assert res.legs > 0 and res.coverage > 0.5


def test_a_camera_robot_that_has_seen_nothing_turns_and_looks():
    """Seed 18 starts 0.2% covered: facing out of the world, its camera sees almost nothing.
    A frontier of seen cells alone would be empty (the exploration stopped before any leg);
    the frontier of known-free (cleared) cells next to unseen ones gives it somewhere to go."""
    cfg = Config().replace(**CAMERA)
    res = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 60.0, 18)
    assert res.initial_coverage < 0.005
    assert res.legs > 0 and res.coverage >= 0.9, (res.stop_reason, res.coverage)
    grid = CoverageGrid.for_world(cfg, np.zeros((0, 3)))
    assert not grid.frontier().any()  # nothing cleared, nothing seen: no frontier
    grid.mark_seen([[6.0, 0.3, -np.pi / 2]], np.zeros((0, 3)))  # facing the edge
    assert grid.seen.sum() <= 2 and grid.frontier().sum() > 50
