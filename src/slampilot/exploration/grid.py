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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..errors import InputError
from ..models.obstacles import as_discs, inside_any, segments_blocked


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
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        if poses.ndim != 2 or poses.shape[1] != 3:
            raise InputError(f"poses: expected poses (P, 3), got shape {poses.shape}")
        if not np.isfinite(poses).all():
            # A NaN pose would be clipped into a cell and mark nothing, silently.
            raise InputError("poses: every pose must be finite")
        known = as_discs(known_obstacles, "known_obstacles")
        n = self.seen.shape[0]
        reach = int(np.ceil(self.max_range / self.cell)) + 1
        before = int(self.seen.sum())
        for x, y, th in poses:
            ci, cj = self.index(np.array([x, y]))
            i0, i1 = max(int(ci) - reach, 0), min(int(ci) + reach + 1, n)
            j0, j1 = max(int(cj) - reach, 0), min(int(cj) + reach + 1, n)
            c = self.centres[i0:i1, j0:j1]
            dx, dy = c[..., 0] - x, c[..., 1] - y
            ok = dx * dx + dy * dy <= self.max_range ** 2
            self._hide_occluded(known, x, y, c, ok)
            if not self.full_view:
                # Cleared: in range and in line of sight, any direction; seen: also in view.
                self.cleared[i0:i1, j0:j1] |= ok
                bearing = np.angle(np.exp(1j * (np.arctan2(dy, dx) - th)))
                ok &= np.abs(bearing) <= self.half_fov
            self.seen[i0:i1, j0:j1] |= ok
        return int(self.seen.sum()) - before

    def _hide_occluded(self, known, x, y, c, ok) -> None:
        """Unmark the cells of ``ok`` (over the centres ``c``) that the known obstacles hide
        from ``(x, y)``, when the grid occludes."""
        if self.occlusion and len(known) and ok.any():
            ii, jj = np.nonzero(ok)
            ends = c[ii, jj]
            blocked = segments_blocked(known, np.broadcast_to([x, y], ends.shape), ends)
            # A cell inside an obstacle is seen when its edge is: the ray to its centre
            # passes through that obstacle only.
            blocked &= ~inside_any(known, ends)
            ok[ii[blocked], jj[blocked]] = False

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
