"""The coverage grid's compiled view (``CoverageGrid.mark_seen`` and ``count_new``) against the
NumPy formulation it replaced, cell for cell, and the planners' batched corridor gains against
one copied grid per corridor."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slampilot.config import Config
from slampilot.errors import InputError
from slampilot.exploration.grid import CoverageGrid
from slampilot.exploration.planners import expected_gains, expected_sight
from slampilot.models.obstacles import (inside_any, read_obstacle_file, sample_discs,
                                        segments_blocked)

OFFICE = Path(__file__).resolve().parents[2] / "configs" / "office.obstacles"


def _mark_seen_numpy(grid: CoverageGrid, poses, known) -> int:
    """The grid's view as it was computed before it was compiled (one NumPy pass per pose)."""
    n = grid.seen.shape[0]
    reach = int(np.ceil(grid.max_range / grid.cell)) + 1
    before = int(grid.seen.sum())
    for x, y, th in np.atleast_2d(poses):
        ci, cj = grid.index(np.array([x, y]))
        i0, i1 = max(int(ci) - reach, 0), min(int(ci) + reach + 1, n)
        j0, j1 = max(int(cj) - reach, 0), min(int(cj) + reach + 1, n)
        c = grid.centres[i0:i1, j0:j1]
        dx, dy = c[..., 0] - x, c[..., 1] - y
        ok = dx * dx + dy * dy <= grid.max_range ** 2
        if grid.occlusion and len(known) and ok.any():
            ii, jj = np.nonzero(ok)
            ends = c[ii, jj]
            blocked = segments_blocked(known, np.broadcast_to([x, y], ends.shape), ends)
            blocked &= ~inside_any(known, ends)
            ok[ii[blocked], jj[blocked]] = False
        if not grid.full_view:
            grid.cleared[i0:i1, j0:j1] |= ok
            bearing = np.angle(np.exp(1j * (np.arctan2(dy, dx) - th)))
            ok &= np.abs(bearing) <= grid.half_fov
        grid.seen[i0:i1, j0:j1] |= ok
    return int(grid.seen.sum()) - before


def _world(seed, fov, occlusion, cell=0.5):
    cfg = Config().replace(sensor={"fov_deg": fov}, obstacles={"occlusion": occlusion},
                           explore={"cell": cell})
    rng = np.random.default_rng(seed)
    W = cfg.world.size
    discs = sample_discs(rng, 10, W, 0.3, 2.0, np.zeros((0, 2)), 0.0)
    grid = CoverageGrid.for_world(cfg, discs)
    # Poses inside the world and a few outside it (estimates can stray), any heading.
    poses = np.column_stack([rng.uniform(-3, W + 3, 12), rng.uniform(-3, W + 3, 12),
                             rng.uniform(-4, 4, 12)])
    return grid, discs, poses, rng


@pytest.mark.parametrize("fov", [360.0, 120.0, 45.0])
@pytest.mark.parametrize("occlusion", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_compiled_view_marks_the_cells_numpy_marked(seed, fov, occlusion):
    grid, discs, poses, _ = _world(seed, fov, occlusion, cell=[0.5, 0.37, 1.0, 0.25][seed])
    ref = grid.copy()
    for chunk in np.array_split(poses, 4):  # a grid marked leg after leg
        assert grid.mark_seen(chunk, discs[:7]) == _mark_seen_numpy(ref, chunk, discs[:7])
        np.testing.assert_array_equal(grid.seen, ref.seen)
        np.testing.assert_array_equal(grid.cleared, ref.cleared)
    assert grid.seen.any() and not grid.seen.all()


@pytest.mark.parametrize("fov", [360.0, 90.0])
def test_compiled_view_marks_the_cells_numpy_marked_on_an_office_floor(fov):
    """Hundreds of wall discs, most of them out of reach of a pose (the compiled view tests a
    ray only against the discs that can reach it)."""
    if not OFFICE.is_file():
        pytest.skip("configs/ is not beside the tests (not a repository checkout)")
    cfg = Config().replace(world={"size": 35.0}, sensor={"fov_deg": fov},
                           obstacles={"occlusion": True})
    walls = read_obstacle_file(OFFICE, 35.0)
    assert len(walls) > 200
    grid = CoverageGrid.for_world(cfg, walls)
    ref = grid.copy()
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(0, 35, 40), rng.uniform(0, 35, 40),
                             rng.uniform(-4, 4, 40)])
    for chunk in np.array_split(poses, 5):
        assert grid.mark_seen(chunk, walls) == _mark_seen_numpy(ref, chunk, walls)
        np.testing.assert_array_equal(grid.seen, ref.seen)
        np.testing.assert_array_equal(grid.cleared, ref.cleared)
    start = poses[-1, :2]
    targets = rng.uniform(0, 35, (30, 2))
    np.testing.assert_array_equal(expected_gains(grid, start, targets, walls),
                                  [expected_sight(grid, start, t, walls)[1] for t in targets])


@pytest.mark.parametrize("fov, occlusion", [(360.0, False), (90.0, True)])
def test_count_new_is_each_corridor_on_its_own_copy(fov, occlusion):
    grid, discs, poses, rng = _world(5, fov, occlusion)
    grid.mark_seen(poses[:3], discs)
    before = (grid.seen.copy(), grid.cleared.copy())
    start = np.array([9.0, 11.0])
    targets = np.vstack([rng.uniform(0, 20, (40, 2)), start[None], [[9.5, 11.0]]])
    gains = expected_gains(grid, start, targets, discs)
    want = [expected_sight(grid, start, t, discs)[1] for t in targets]
    np.testing.assert_array_equal(gains, want)
    assert gains.max() > 0
    # The grid itself is untouched.
    np.testing.assert_array_equal(grid.seen, before[0])
    np.testing.assert_array_equal(grid.cleared, before[1])
    assert expected_gains(grid, start, np.zeros((0, 2)), discs).shape == (0,)


@pytest.mark.parametrize("groups", [[1, 2], [0, 3], [0, 2, 1], [[0, 2]], []])
def test_count_new_refuses_groups_that_do_not_cover_the_poses(groups):
    grid = CoverageGrid.for_world(Config(), np.zeros((0, 3)))
    with pytest.raises(InputError, match="groups"):
        grid.count_new(np.zeros((2, 3)) + 5.0, groups, np.zeros((0, 3)))
