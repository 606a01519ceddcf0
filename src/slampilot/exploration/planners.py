"""High-level exploration planners: where to drive next, as the next k waypoints.

Every planner implements :meth:`Planner.next_waypoint` on a :class:`MapView` (the robot's
estimate, its coverage grid, the obstacles found so far, its landmark estimates);
:meth:`Planner.plan` chains it ``k`` times, each time on a copy of the grid in which the
waypoint just chosen has been "seen" (the sensor disc swept along the corridor), which is what
a planner expects to know when it gets there.  Every planned corridor -- the strip of width
``obstacles.corridor_width`` around the straight segment between consecutive waypoints -- is
clear of the found obstacles, and its centre line runs through cleared cells only (within
sensor range of a passed pose in any direction; the seen cells when the field of view is 360
degrees), so no unknown obstacle can lie on it either (an obstacle is found as soon as it is
within sensor range, whatever the field of view).

* :class:`FrontierPlanner` -- nearest frontier (Yamauchi 1997; the strategy of ROS
  ``explore_lite``): frontier cells grouped into 8-connected regions, regions smaller than
  ``explore.min_frontier`` cells dropped, the nearest frontier cell with a valid corridor.

When no target is reachable by one straight corridor, both planners step through cleared space
toward the frontier (:meth:`Planner.route_toward`: the straight hop that minimises its length
plus the grid path distance from its end to the frontier).
* :class:`InfoGainPlanner` -- information gain against travel: candidates on rings around the
  robot and the nearest cell of each frontier region, scored by the unseen area expected in view
  along the corridor plus ``explore.landmark_weight`` times the covariance trace of the mapped
  landmarks in range of it (what re-observing them can remove), divided by the corridor's
  length plus ``explore.travel_offset``; only corridors that see at least
  ``explore.min_gain`` m^2 of new area are chosen.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..config import Config
from ..errors import InputError, SlampilotError
from ..models.obstacles import as_discs, segment_distance, segments_gaps
from .grid import CoverageGrid


@dataclass
class MapView:
    """What a planner may read: the robot's belief.

    Attributes
    ----------
    pose : (3,)
        The estimated pose.
    grid : CoverageGrid
    known_obstacles : (K, 3)
        Obstacles found so far.
    landmarks : (n, 2)
        Estimates of the mapped landmarks.
    landmark_traces : (n,)
        Trace of each mapped landmark's 2x2 covariance.
    dead_ends : (D, 2)
        Waypoints reached that showed nothing new (cells hidden from every pose the planner
        expects, e.g. behind obstacles): targets within ``explore.min_step`` of one are not
        chosen again.
    """

    pose: np.ndarray
    grid: CoverageGrid
    known_obstacles: np.ndarray
    landmarks: np.ndarray
    landmark_traces: np.ndarray
    dead_ends: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))

    def __post_init__(self):
        # Checked once here, so that a NaN pose is not read as "nothing left to explore" and
        # landmark arrays that do not match are not an IndexError deep in a planner.
        self.pose = _finite_rows(self.pose, 3, "pose", single=True)
        if not isinstance(self.grid, CoverageGrid):
            raise InputError(f"grid: expected a CoverageGrid, got {type(self.grid).__name__}")
        self.known_obstacles = as_discs(self.known_obstacles, "known_obstacles")
        self.landmarks = _finite_rows(self.landmarks, 2, "landmarks")
        self.landmark_traces = _finite_rows(self.landmark_traces, 0, "landmark_traces")
        if len(self.landmark_traces) != len(self.landmarks):
            raise InputError(f"landmark_traces: {len(self.landmark_traces)} traces for "
                             f"{len(self.landmarks)} landmarks")
        self.dead_ends = _finite_rows(self.dead_ends, 2, "dead_ends")


def _finite_rows(values, width: int, what: str, single: bool = False) -> np.ndarray:
    """``values`` as finite floats: rows (n, width), an (n,) vector for ``width`` 0, or one row
    (width,) when ``single``; an empty sequence is no rows."""
    try:
        a = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected numbers") from None
    if single:
        want, ok = f"({width},)", a.shape == (width,)
    elif width == 0:
        want, ok = "(n,)", a.ndim == 1
    else:
        if a.size == 0:
            a = np.zeros((0, width))
        want, ok = f"(n, {width})", a.ndim == 2 and a.shape[1] == width
    if not ok:
        raise InputError(f"{what}: expected an array {want}, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise InputError(f"{what}: every value must be finite")
    return a


@dataclass(frozen=True)
class PlannerSettings:
    """The config values the planners read."""

    half_width: float
    min_step: float
    min_leg: float
    max_leg: float
    max_range: float
    margin: float
    landmark_weight: float
    travel_offset: float
    min_gain: float
    rings: int
    directions: int
    min_frontier: int

    @classmethod
    def from_config(cls, cfg: Config) -> "PlannerSettings":
        x = cfg.explore
        return cls(cfg.obstacles.corridor_width / 2.0, x.min_step,
                   max(cfg.mdp.min_leg, x.min_step), max(cfg.mdp.max_leg, x.min_step),
                   cfg.sensor.max_range,
                   cfg.controller.arrival_radius, x.landmark_weight, x.travel_offset,
                   x.min_gain, x.rings, x.directions, x.min_frontier)


def valid_corridors(view: MapView, s: PlannerSettings, targets) -> np.ndarray:
    """Mask (C,) of the targets (C, 2) reachable from ``view.pose`` by a valid corridor: at least
    ``min_step`` and at most ``mdp.max_leg`` away (no longer than the legs a policy is trained
    on), inside the world by the arrival radius, clear of the found obstacles by
    half the corridor width (one the robot is already nearer to than that, by half its gap),
    centre line through cleared cells (but for its last two cells; see
    :mod:`~slampilot.exploration.grid`), not near a dead end."""
    t = np.asarray(targets, dtype=float).reshape(-1, 2)
    if not len(t):
        return np.zeros(0, dtype=bool)
    start = view.pose[:2]
    W = view.grid.size
    dist = np.hypot(*(t - start).T)
    ok = (dist >= s.min_step) & (dist <= s.max_leg)
    ok &= np.all((t >= s.margin) & (t <= W - s.margin), axis=1)
    # A robot that stands nearer than half a corridor to an obstacle (it arrived within the
    # arrival radius of a waypoint, or started there) may pass it at half its gap now: the
    # corridor is free but for the obstacle the robot is already beside.
    known = view.known_obstacles
    if len(known):
        here = segments_gaps(known, start[None], start[None])[0]
        need = np.where(here >= s.half_width, s.half_width, 0.5 * here)
        ok &= np.all(segments_gaps(known, start[None], t) > need, axis=1)
    dead = np.asarray(view.dead_ends, dtype=float).reshape(-1, 2)
    if len(dead):
        ok &= np.min(np.hypot(t[:, None, 0] - dead[:, 0], t[:, None, 1] - dead[:, 1]),
                     axis=1) >= s.min_step
    if ok.any():
        step = view.grid.cell / 2.0
        n = int(np.ceil(dist[ok].max() / step)) + 1
        frac = np.linspace(0.0, 1.0, n)
        pts = start + frac[None, :, None] * (t[ok] - start)[:, None, :]
        # The last cells before a target on a frontier may be unseen where the boundary of
        # what is seen runs in steps across the line: within two cells of the end, allowed.
        near_end = (1.0 - frac)[None, :] * dist[ok][:, None] <= 2.0 * view.grid.cell
        sub = (view.grid.is_cleared(pts) | near_end).all(axis=1)
        ok[np.flatnonzero(ok)[~sub]] = False
    return ok


def frontier_targets(grid: CoverageGrid, min_cells: int, position) -> np.ndarray:
    """The frontier cells of the regions of at least ``min_cells`` cells, nearest first from
    ``position``, and each region's nearest cell marked: returns ``(cells (F, 2),
    region_nearest (F,) bool)``."""
    from scipy import ndimage

    mask = grid.frontier()
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=int))
    if n == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=bool)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    keep = sizes >= min_cells
    keep[0] = False
    ii, jj = np.nonzero(keep[labels])
    cells = grid.centres[ii, jj]
    lab = labels[ii, jj]
    d = np.hypot(*(cells - np.asarray(position)[:2]).T)
    order = np.lexsort((ii, jj, d))  # distance first; ties by cell, so the order is exact
    cells, lab = cells[order], lab[order]
    first = np.zeros(len(lab), dtype=bool)
    _, idx = np.unique(lab, return_index=True)
    first[idx] = True
    return cells, first


def path_distance(grid: CoverageGrid, known_obstacles, goals) -> np.ndarray:
    """Distance (H, H) from every cell to the nearest of ``goals`` (G, 2) along 8-connected
    paths through cleared cells whose centres lie outside the known obstacles (Dijkstra);
    ``inf`` where no such path exists."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    n = grid.seen.shape[0]
    free = grid.cleared & ~grid.occupied
    known = as_discs(known_obstacles, "known_obstacles")
    if len(known):
        from ..models.obstacles import inside_any
        free &= ~inside_any(known, grid.centres)
    idx = np.arange(n * n).reshape(n, n)
    rows, cols, w = [], [], []
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = free[max(0, -di):n - max(0, di), max(0, -dj):n - max(0, dj)]
        b = free[max(0, di):n - max(0, -di) or None, max(0, dj):n - max(0, -dj) or None]
        ia = idx[max(0, -di):n - max(0, di), max(0, -dj):n - max(0, dj)]
        ib = idx[max(0, di):n - max(0, -di) or None, max(0, dj):n - max(0, -dj) or None]
        both = a & b
        rows.append(ia[both])
        cols.append(ib[both])
        w.append(np.full(int(both.sum()), grid.cell * np.hypot(di, dj)))
    gi, gj = grid.index(np.asarray(goals, dtype=float).reshape(-1, 2))
    src = np.unique(idx[gi, gj][free[gi, gj]])
    if not len(src):
        return np.full((n, n), np.inf)
    # One virtual source (node n*n) joined to every goal at no cost.
    rows.append(np.full(len(src), n * n))
    cols.append(src)
    w.append(np.full(len(src), 1e-12))
    r, c, ww = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
    graph = coo_matrix((ww, (r, c)), shape=(n * n + 1, n * n + 1)).tocsr()
    d = dijkstra(graph, directed=False, indices=n * n)
    return d[:n * n].reshape(n, n)


SIGHT_SPACING = 2.0
"""Metres between the poses along a corridor from which a planner expects to look."""


def corridor_poses(start, end) -> np.ndarray:
    """The poses (n, 3) along the segment ``start -> end`` from which a planner expects to look:
    every :data:`SIGHT_SPACING` m and at its end, heading along it."""
    a, b = np.asarray(start, dtype=float)[:2], np.asarray(end, dtype=float)[:2]
    length = float(np.hypot(*(b - a)))
    n = max(int(np.ceil(length / SIGHT_SPACING)), 1)
    frac = np.arange(1, n + 1) / n
    heading = float(np.arctan2(b[1] - a[1], b[0] - a[0]))
    return np.column_stack([a[0] + frac * (b[0] - a[0]), a[1] + frac * (b[1] - a[1]),
                            np.full(n, heading)])


def expected_sight(grid: CoverageGrid, start, end, known_obstacles) -> tuple[CoverageGrid, int]:
    """A copy of ``grid`` with the cells marked that the sensor would see from the
    :func:`corridor_poses` of ``start -> end`` (occluded by the known obstacles as the grid
    occludes), and how many cells that adds: what a planner expects to know once there."""
    out = grid.copy()
    added = out.mark_seen(corridor_poses(start, end), known_obstacles)
    return out, added


def expected_gains(grid: CoverageGrid, start, targets, known_obstacles) -> np.ndarray:
    """``expected_sight(grid, start, t, known_obstacles)[1]`` for every row ``t`` of
    ``targets`` (C, 2), in one compiled pass over the grid (:meth:`CoverageGrid.count_new`):
    (C,) cells."""
    poses = [corridor_poses(start, t) for t in np.asarray(targets, dtype=float).reshape(-1, 2)]
    groups = np.concatenate([[0], np.cumsum([len(q) for q in poses])])
    flat = np.concatenate(poses) if poses else np.zeros((0, 3))
    return grid.count_new(flat, groups, known_obstacles)


class Planner:
    """Chooses the next waypoints of an exploration.  Subclasses implement
    :meth:`next_waypoint`; ``name`` labels results."""

    name = "planner"

    def __init__(self, cfg: Config):
        self.settings = PlannerSettings.from_config(cfg)

    def next_waypoint(self, view: MapView) -> np.ndarray | None:
        """The next waypoint (2,), or None when nothing is left to explore from ``view``."""
        raise NotImplementedError

    def route_toward(self, view: MapView, goals) -> np.ndarray | None:
        """A waypoint toward ``goals`` (G, 2) when none is reachable by a straight valid
        corridor: among the cleared free cells (every other one) that are, the one that minimises
        the distance there plus the path distance from it to the nearest goal through cleared free
        cells (:func:`path_distance`); None when no such cell leads to a goal."""
        grid = view.grid
        g = np.asarray(goals, dtype=float).reshape(-1, 2)
        if not len(g):
            return None
        dist = path_distance(grid, view.known_obstacles, g)
        mask = np.isfinite(dist)
        mask[1::2, :] = False
        mask[:, 1::2] = False
        cells, left = grid.centres[mask], dist[mask]
        ok = valid_corridors(view, self.settings, cells)
        if not ok.any():
            return None
        cost = np.hypot(*(cells[ok] - view.pose[:2]).T) + left[ok]
        return cells[ok][int(np.argmin(cost))].copy()

    def plan(self, view: MapView, k: int) -> np.ndarray:
        """The next ``k`` waypoints (k', 2), ``k' <= k`` (0: nothing left to explore)."""
        out = []
        for _ in range(int(k)):
            wp = self.next_waypoint(view)
            if wp is None:
                break
            out.append(wp)
            grid, _ = expected_sight(view.grid, view.pose, wp, view.known_obstacles)
            heading = float(np.arctan2(wp[1] - view.pose[1], wp[0] - view.pose[0]))
            view = replace(view, pose=np.array([wp[0], wp[1], heading]), grid=grid)
        return np.array(out, dtype=float).reshape(-1, 2)


class FrontierPlanner(Planner):
    """Nearest frontier (Yamauchi 1997): the closest frontier cell with a valid corridor."""

    name = "frontier"

    def next_waypoint(self, view):
        s = self.settings
        cells, _ = frontier_targets(view.grid, s.min_frontier, view.pose)
        if not len(cells):
            return None
        # Nearest first: test in blocks so that a near valid frontier costs little.
        for i in range(0, len(cells), 256):
            ok = valid_corridors(view, s, cells[i:i + 256])
            if ok.any():
                return cells[i + int(np.argmax(ok))].copy()
        # No frontier in straight sight: a step through cleared space toward one.
        return self.route_toward(view, cells)


class InfoGainPlanner(Planner):
    """Expected coverage gain plus landmark-uncertainty reduction, per metre of travel."""

    name = "infogain"

    def candidates(self, view: MapView) -> np.ndarray:
        """Ring samples around the robot (``explore.rings`` radii from ``mdp.min_leg`` to
        ``mdp.max_leg``: the legs a policy is trained on; ``explore.directions`` bearings from
        its heading) and the nearest cell of each frontier region; (C, 2)."""
        s = self.settings
        radii = np.linspace(s.min_leg, s.max_leg, s.rings)
        angles = view.pose[2] + np.arange(s.directions) * (2.0 * np.pi / s.directions)
        ring = view.pose[:2] + radii[:, None, None] * np.stack(
            [np.cos(angles), np.sin(angles)], axis=-1)[None]
        cells, first = frontier_targets(view.grid, s.min_frontier, view.pose)
        return np.concatenate([ring.reshape(-1, 2), cells[first]])

    def scores(self, view: MapView, targets) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Coverage gain (C,) in m^2 (cells :func:`expected_sight` adds), landmark gain (C,) in
        m^2 of variance (the covariance traces of the mapped landmarks within sensor range of
        the corridor), and score (C,) of the corridors from the robot to ``targets`` (C, 2)."""
        s = self.settings
        g = view.grid
        start = view.pose[:2]
        t = np.asarray(targets, dtype=float).reshape(-1, 2)
        lm = np.asarray(view.landmarks, dtype=float).reshape(-1, 2)
        area = g.cell ** 2 * expected_gains(g, start, t, view.known_obstacles)
        lm_gain = np.zeros(len(t))
        if len(lm):
            for c, target in enumerate(t):
                near = segment_distance(lm, start, target) <= s.max_range
                lm_gain[c] = float(np.sum(view.landmark_traces[near]))
        length = np.hypot(*(t - start).T)
        return area, lm_gain, (area + s.landmark_weight * lm_gain) / (length + s.travel_offset)

    def next_waypoint(self, view):
        cand = self.candidates(view)
        ok = valid_corridors(view, self.settings, cand)
        if ok.any():
            cand = cand[ok]
            area, _, score = self.scores(view, cand)
            # Only corridors that see at least explore.min_gain m^2 of new area are
            # candidates: the landmark term chooses among ways to explore, it does not make the
            # robot shuttle between known landmarks, nor do slivers behind obstacles keep it
            # from the unexplored part of the world.
            explores = area >= max(self.settings.min_gain, view.grid.cell ** 2)
            if explores.any():
                return cand[int(np.argmax(np.where(explores, score, -np.inf)))].copy()
        # Nothing new in reach of a straight corridor: a step through cleared space toward the
        # frontier (None when there is none: the exploration is done).
        cells, _ = frontier_targets(view.grid, self.settings.min_frontier, view.pose)
        return self.route_toward(view, cells)


PLANNERS = {"frontier": FrontierPlanner, "infogain": InfoGainPlanner}
"""Planners by name (the ``--planner`` of ``slampilot explore``)."""


def planner_from_name(name: str, cfg: Config) -> Planner:
    """A planner by name, for ``cfg``.

    Raises
    ------
    SlampilotError
        An unknown name.
    """
    if not isinstance(name, str) or name not in PLANNERS:
        raise SlampilotError(f"planner {name!r}: expected one of {', '.join(PLANNERS)}")
    return PLANNERS[name](cfg)
