"""The coverage grid: which cells of the world the sensor has seen, which are known obstacle.

A cell is *seen* when its centre has been within sensor range and field of view of a pose the
robot passed (the filter's estimate: the grid is the robot's belief), and, with
``obstacles.occlusion``, in line of sight past the obstacles found so far.  A cell is
*occupied* when its centre lies inside a found obstacle.  Coverage is the fraction of the
world's free cells (centres outside every true obstacle) that are seen.

A cell is *cleared* when its centre has been within sensor range of a passed pose in any
direction (in line of sight, as for seen): obstacles are found by range alone, whatever the
field of view, so no unknown obstacle lies in a cleared cell, and the planners' corridors run
through cleared cells.  With a 360-degree sensor the cleared cells are the seen ones (one
array); with a camera's field of view they are more, and a robot that starts facing a wall
still has room to plan its first leg in.

Marking the view and counting what corridors would add are one compiled pass over the cells
near each pose (:func:`_sight_nb`, behind :meth:`CoverageGrid.mark_seen` and
:meth:`CoverageGrid.count_new`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jitcache import njit
from ..config import Config
from ..errors import InputError
from ..models.obstacles import as_discs, gap_blocked_nb, inside_any, inside_any_nb


@dataclass
class CoverageGrid:
    """A square grid over the world.

    Attributes
    ----------
    cell : float
        Side of a cell, m.
    centres : (H, H, 2)
        Cell centres; cell ``[i, j]`` spans ``x in [j c, (j+1) c)``, ``y in [i c, (i+1) c)``.
    seen : (H, H) bool
    occupied : (H, H) bool
        Inside a found obstacle.
    free : (H, H) bool
        Outside every true obstacle (the denominator of :meth:`coverage`; the planners never
        read it).
    cleared : (H, H) bool
        Within range of a passed pose in any direction (see the module's docstring): ``seen``
        itself, the same array, when the field of view is 360 degrees.
    """

    cell: float
    size: float
    max_range: float
    half_fov: float
    occlusion: bool
    centres: np.ndarray
    seen: np.ndarray
    occupied: np.ndarray
    free: np.ndarray
    cleared: np.ndarray | None = None

    def __post_init__(self):
        if self.cleared is None:
            self.cleared = self.seen if self.full_view else np.zeros_like(self.seen)

    @property
    def full_view(self) -> bool:
        """Whether the field of view is 360 degrees (the cleared cells are the seen ones)."""
        return self.half_fov >= np.pi

    @classmethod
    def for_world(cls, cfg: Config, true_obstacles) -> "CoverageGrid":
        """An empty grid over the world of ``cfg``, whose true obstacles are ``true_obstacles``
        (K, 3)."""
        W, c = cfg.world.size, cfg.explore.cell
        n = int(np.ceil(W / c - 1e-9))
        ax = (np.arange(n) + 0.5) * c
        xx, yy = np.meshgrid(ax, ax)
        centres = np.stack([xx, yy], axis=-1)
        return cls(float(c), float(W), float(cfg.sensor.max_range),
                   float(np.deg2rad(cfg.sensor.fov_deg) / 2.0), bool(cfg.obstacles.occlusion),
                   centres, np.zeros((n, n), dtype=bool), np.zeros((n, n), dtype=bool),
                   ~inside_any(as_discs(true_obstacles, "true_obstacles"), centres))

    @property
    def shape(self) -> tuple[int, int]:
        return self.seen.shape

    def copy(self) -> "CoverageGrid":
        return CoverageGrid(self.cell, self.size, self.max_range, self.half_fov, self.occlusion,
                            self.centres, self.seen.copy(), self.occupied.copy(), self.free,
                            None if self.full_view else self.cleared.copy())

    def index(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Row and column of the cells holding ``points`` (..., 2), clipped to the grid."""
        p = np.asarray(points, dtype=float)
        n = self.seen.shape[0]
        j = np.clip(np.floor(p[..., 0] / self.cell).astype(np.int64), 0, n - 1)
        i = np.clip(np.floor(p[..., 1] / self.cell).astype(np.int64), 0, n - 1)
        return i, j

    def is_seen(self, points) -> np.ndarray:
        """Mask (...) of ``points`` (..., 2) in seen cells (points outside the world: False)."""
        return self._lookup(self.seen, points)

    def is_cleared(self, points) -> np.ndarray:
        """Mask (...) of ``points`` (..., 2) in cleared cells (points outside the world:
        False)."""
        return self._lookup(self.cleared, points)

    def _lookup(self, mask, points) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        i, j = self.index(p)
        inside = np.all((p >= 0.0) & (p <= self.size), axis=-1)
        return mask[i, j] & inside

    def mark_seen(self, poses, known_obstacles) -> int:
        """Mark the cells seen (and cleared) from each pose of ``poses`` (P, 3); returns how
        many cells were newly seen.  ``known_obstacles`` (K, 3) block the view when the grid
        occludes."""
        poses = self._checked_poses(poses)
        return int(self._sight(poses, np.array([0, len(poses)]), known_obstacles, True)[0])

    def count_new(self, poses, groups, known_obstacles) -> np.ndarray:
        """How many cells each group of poses would newly see, the grid left as it is: group
        ``g`` is ``poses[groups[g]:groups[g + 1]]`` ((P, 3), ``groups`` (G + 1,) increasing from
        0 to P).  Entry ``g`` is what :meth:`mark_seen` of that group alone would return on a
        copy of the grid (the planners score hundreds of corridors at every decision with it,
        without a copy each)."""
        poses = self._checked_poses(poses)
        groups = np.require(groups, np.int64, "CW")
        if (groups.ndim != 1 or len(groups) < 1 or groups[0] != 0 or groups[-1] != len(poses)
                or np.any(np.diff(groups) < 0)):
            raise InputError(f"groups: expected offsets increasing from 0 to {len(poses)}")
        return self._sight(poses, groups, known_obstacles, False)

    @staticmethod
    def _checked_poses(poses) -> np.ndarray:
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise InputError(f"poses: expected poses (P, 3), got shape {poses.shape}")
        if not np.isfinite(poses).all():
            # A NaN pose would be clipped into a cell and mark nothing, silently.
            raise InputError("poses: every pose must be finite")
        # Writable as well: the kernel's one signature (a caller's frozen poses would be another).
        return np.require(poses, np.float64, "CW")

    def _sight(self, poses, groups, known_obstacles, mark: bool) -> np.ndarray:
        known = np.require(as_discs(known_obstacles, "known_obstacles"), np.float64, "CW")
        counts = np.zeros(len(groups) - 1, dtype=np.int64)
        reach = int(np.ceil(self.max_range / self.cell)) + 1
        # The stamp of the group that saw a cell last: a cell counts once per group.
        stamp = np.zeros(self.seen.shape, dtype=np.int64)
        _sight_nb(self.seen, self.cleared, self.centres, float(self.cell),
                  float(self.max_range), reach, float(self.half_fov), self.full_view,
                  bool(self.occlusion and len(known)), known, poses, groups, stamp, counts,
                  mark)
        return counts

    def mark_occupied(self, discs) -> None:
        """Mark the cells inside ``discs`` (K, 3) (newly found obstacles) as occupied."""
        d = as_discs(discs)
        if len(d):
            self.occupied |= inside_any(d, self.centres)

    def frontier(self) -> np.ndarray:
        """Mask of frontier cells (Yamauchi 1997): known free (cleared, not occupied), with an
        unseen 4-neighbour inside the world.  With a 360-degree sensor the cleared cells are the
        seen ones; with a camera a robot that has seen nothing yet (it started facing out of
        the world) still has a frontier around it, toward which it turns and looks."""
        unseen = ~self.seen
        nb = np.zeros_like(unseen)
        nb[1:, :] |= unseen[:-1, :]
        nb[:-1, :] |= unseen[1:, :]
        nb[:, 1:] |= unseen[:, :-1]
        nb[:, :-1] |= unseen[:, 1:]
        return self.cleared & ~self.occupied & nb

    def coverage(self) -> float:
        """Fraction of the free cells that are seen."""
        free = int(self.free.sum())
        return float((self.seen & self.free).sum() / free) if free else 1.0

    def seen_area(self) -> float:
        """Seen area, m^2 (free or not)."""
        return float(self.seen.sum() * self.cell ** 2)


@njit(cache=True)
def _sight_nb(seen, cleared, centres, cell, max_range, reach, half_fov, full_view, occlude, known,
              poses, groups, stamp, counts, mark):
    """The sensor's view from every pose of every group: ``counts[g]``, the cells group ``g``
    newly sees; with ``mark``, ``seen`` and ``cleared`` (H, H) marked too.

    A cell is in view of a pose ``(x, y, th)`` when its centre is within ``max_range`` (by
    squared distance), in line of sight past ``known`` (K, 3) when ``occlude`` (a centre inside
    an obstacle is seen when its edge is: the ray to it passes through that obstacle only)
    and, unless ``full_view``, within ``half_fov`` of the heading; cleared cells ask for the
    first two.  Only the window of ``reach`` cells around a pose is tested, and the
    line of sight, the costly test, only for cells whose answer could change what is marked or
    counted, against the obstacles that can reach a ray of the pose (the answer is the same).
    """
    n = seen.shape[0]
    near = np.empty_like(known)
    range2 = max_range * max_range  # as NumPy's max_range ** 2: both round the exact square
    for g in range(groups.shape[0] - 1):
        tag = g + 1
        added = 0
        for p in range(groups[g], groups[g + 1]):
            x = poses[p, 0]
            y = poses[p, 1]
            th = poses[p, 2]
            # A ray of at most max_range from (x, y) passes through a disc only when the disc's
            # centre is nearer than max_range + r: the others cannot block it (1 m to spare
            # against rounding; more discs than needed never change the answer).
            n_near = 0
            if occlude:
                for k in range(known.shape[0]):
                    reach_k = max_range + known[k, 2] + 1.0
                    ddx = known[k, 0] - x
                    ddy = known[k, 1] - y
                    if ddx * ddx + ddy * ddy < reach_k * reach_k:
                        near[n_near, 0] = known[k, 0]
                        near[n_near, 1] = known[k, 1]
                        near[n_near, 2] = known[k, 2]
                        n_near += 1
            discs = near[:n_near]
            ci = min(max(math.floor(y / cell), 0), n - 1)
            cj = min(max(math.floor(x / cell), 0), n - 1)
            for i in range(max(ci - reach, 0), min(ci + reach + 1, n)):
                for j in range(max(cj - reach, 0), min(cj + reach + 1, n)):
                    cx = centres[i, j, 0]
                    cy = centres[i, j, 1]
                    dx = cx - x
                    dy = cy - y
                    if not dx * dx + dy * dy <= range2:
                        continue
                    new_seen = not seen[i, j] and stamp[i, j] != tag
                    new_cleared = mark and not full_view and not cleared[i, j]
                    if not (new_seen or new_cleared):
                        continue
                    if new_seen and not full_view:
                        # The bearing wrapped as the angle of exp(i a), as NumPy's
                        # np.angle(np.exp(1j * a)) computes it.
                        a = math.atan2(dy, dx) - th
                        new_seen = abs(math.atan2(math.sin(a), math.cos(a))) <= half_fov
                        if not (new_seen or new_cleared):
                            continue
                    if (n_near > 0 and gap_blocked_nb(discs, x, y, cx, cy)
                            and not inside_any_nb(discs, cx, cy)):
                        continue
                    if new_cleared:
                        cleared[i, j] = True
                    if new_seen:
                        stamp[i, j] = tag
                        added += 1
                        if mark:
                            seen[i, j] = True
        counts[g] = added
