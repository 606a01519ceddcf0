"""Obstacles: discs in the world, their geometry, how they are sampled and the file they are read
from.

An obstacle is a disc ``(x, y, r)``; a world's obstacles are an array (K, 3).  The robot is a
point: its true path *collides* when it enters a disc (distance to the centre < r).  A landmark
is *occluded* from a position when the segment between them passes through a disc.  A leg's
*corridor* (paper sec. IV-D) is the strip of width ``w`` around the straight segment from the
leg's start estimate to its waypoint; the robot leaves it when its estimated position's
distance to the segment exceeds ``w / 2``.

The compiled functions (``*_nb``) are what the leg kernel inlines; the NumPy functions are the
same tests over arrays, for the planners and the tests.

Obstacle file format
--------------------
A text file, one obstacle per line: a disc ``x y r``, or a wall ``wall x1 y1 x2 y2 thickness``,
in metres, separated by spaces or commas; ``#`` starts a comment; blank lines are skipped.
Every number must be finite, ``r`` between :data:`MIN_RADIUS` and the world's size, the centre
and a wall's ends inside the world.  A wall
becomes a row of overlapping discs of radius ``thickness / 2``, their centres ``thickness / 2``
apart from end to end (:func:`wall_discs`), so that everything the discs do (collisions,
occlusion, corridors, the planners' maps) a wall does; its band is at least ``0.87 x
thickness`` wide everywhere, and the thickness must be at least
:data:`WALL_STEP_FACTOR` times the robot's step (``robot.speed x robot.dt``), so that no step
crosses a wall without ending inside it.  At most :data:`MAX_OBSTACLES` discs, walls' included.
For example::

    # two pillars, a round table and a wall with a 4 m doorway
    10 10 1.5
    20.5, 8, 0.8
    25 25 2.0   # the table
    wall 0 17.5 15 17.5 0.3
    wall 19 17.5 35 17.5 0.3
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._jitcache import njit
from ..checks import is_integer
from ..config import MAX_OBSTACLES
from ..errors import ConfigError, DataError, InputError
from ..fileio import cached_by_file, read_number_rows

MAX_FILE_BYTES = 1 << 20
"""The largest obstacle file read."""

WALL_STEP_FACTOR = 1.5
"""A wall is at least this many robot steps thick: its narrowest band (``0.87 x thickness``)
is then wider than a step, so a true step cannot jump across it."""

SAMPLE_TRIES = 10_000
"""Draws of one disc before :func:`sample_discs` gives up."""

NO_OBSTACLES = np.zeros((0, 3))
"""A world without obstacles."""

MIN_RADIUS = 1e-6
"""The smallest disc radius an obstacle file may give, m: every test compares squared
distances with ``r * r``, which for a radius near 1e-160 or below is zero or subnormal, so such
a disc would silently be no obstacle at all."""


def as_discs(discs, what: str = "discs") -> np.ndarray:
    """``discs`` as a float array (K, 3) of rows ``x, y, r``, checked: every value finite and
    every radius > 0.  An empty sequence is no discs; one row of three, one disc.

    Every function here that takes discs reads them through this: a (K, 2) array of points
    reshaped into rows of three would silently become other discs.

    Raises
    ------
    InputError
        Another shape, a value that is not finite or a radius <= 0 (the message names
        ``what``).
    """
    try:
        d = np.asarray(discs, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{what}: expected an array (K, 3) of discs x, y, r") from None
    if d.size == 0:
        return NO_OBSTACLES
    if d.ndim == 1 and d.shape[0] == 3:
        d = d[None]
    if d.ndim != 2 or d.shape[1] != 3:
        raise InputError(f"{what}: expected an array (K, 3) of discs x, y, r, got shape "
                         f"{d.shape}")
    if not np.isfinite(d).all():
        raise InputError(f"{what}: every x, y and r must be finite")
    if not (d[:, 2] > 0.0).all():
        raise InputError(f"{what}: every radius must be > 0, got {float(d[:, 2].min()):g}")
    return d


# -- compiled tests (inlined into the leg kernel) -------------------------------------------------

@njit(cache=True, inline="always")
def inside_any_nb(discs, x, y):
    """True when ``(x, y)`` lies strictly inside one of ``discs`` (K, 3)."""
    for i in range(discs.shape[0]):
        dx = x - discs[i, 0]
        dy = y - discs[i, 1]
        if dx * dx + dy * dy < discs[i, 2] * discs[i, 2]:
            return True
    return False


@njit(cache=True, inline="always")
def closest_offset_nb(cx, cy, ux, uy, uu):
    """The offset ``(dx, dy)`` of a point ``(cx, cy)`` from the closest point of the segment from
    the origin to ``(ux, uy)`` (``uu = ux^2 + uy^2``): the one formula of every disc test here."""
    t = 0.0
    if uu > 0.0:
        t = min(max((cx * ux + cy * uy) / uu, 0.0), 1.0)
    return cx - t * ux, cy - t * uy


@njit(cache=True, inline="always")
def segment_distance_nb(px, py, ax, ay, bx, by):
    """Distance from ``(px, py)`` to the segment from ``(ax, ay)`` to ``(bx, by)``."""
    ux = bx - ax
    uy = by - ay
    uu = ux * ux + uy * uy
    t = 0.0
    if uu > 0.0:
        t = min(max(((px - ax) * ux + (py - ay) * uy) / uu, 0.0), 1.0)
    dx = px - ax - t * ux
    dy = py - ay - t * uy
    return np.sqrt(dx * dx + dy * dy)


# -- the same tests over arrays ------------------------------------------------------------------

def segment_distance(points, a, b) -> np.ndarray:
    """Distance of ``points`` (..., 2) to the segment from ``a`` (2,) to ``b`` (2,); (...)."""
    p = np.asarray(points, dtype=float)
    a = np.asarray(a, dtype=float)
    u = np.asarray(b, dtype=float) - a
    uu = float(u @ u)
    rel = p - a
    t = np.zeros(p.shape[:-1]) if uu == 0.0 else np.clip(rel @ u / uu, 0.0, 1.0)
    return np.hypot(rel[..., 0] - t * u[0], rel[..., 1] - t * u[1])


def inside_any(discs, points) -> np.ndarray:
    """Mask (...) of ``points`` (..., 2) strictly inside one of ``discs`` (K, 3).

    Compiled (:func:`_inside_any_points_nb`): the coverage grid asks it for thousands of cells
    against the hundreds of discs of a floor's walls at every leg.
    """
    d = np.require(as_discs(discs), np.float64, "CW")
    p = np.asarray(points, dtype=float)
    out = np.zeros(p.shape[:-1], dtype=bool)
    if len(d) and out.size:
        _inside_any_points_nb(d, np.require(p.reshape(-1, 2), np.float64, "CW"),
                              out.reshape(-1))
    return out


@njit(cache=True)
def _inside_any_points_nb(discs, points, out):
    """``out[s]``: ``points[s]`` (S, 2) lies strictly inside one of ``discs`` (K, 3) (the
    squared distance below the squared radius, as :func:`inside_any_nb`)."""
    for s in range(points.shape[0]):
        out[s] = inside_any_nb(discs, points[s, 0], points[s, 1])


def segments_gaps(discs, a, b) -> np.ndarray:
    """Gap between each segment ``a[i] -> b[i]`` ((S, 2) each) and the edge of each disc,
    (S, K): negative where the segment passes through the disc."""
    d = as_discs(discs)
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    a, b = np.broadcast_arrays(a, b)
    u = b - a  # (S, 2)
    uu = np.einsum("si,si->s", u, u)
    rel = d[None, :, :2] - a[:, None, :]  # (S, K, 2)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(uu[:, None] > 0, np.einsum("ski,si->sk", rel, u) / uu[:, None], 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.hypot(rel[..., 0] - t * u[:, None, 0], rel[..., 1] - t * u[:, None, 1]) - d[:, 2]


def segments_clearance(discs, a, b) -> np.ndarray:
    """Gap between each segment ``a[i] -> b[i]`` ((S, 2) each) and the nearest disc's edge,
    (S,): negative when the segment passes through a disc, ``inf`` without discs."""
    gaps = segments_gaps(discs, a, b)
    if gaps.shape[1] == 0:
        return np.full(gaps.shape[0], np.inf)
    return gaps.min(axis=1)


def segments_blocked(discs, a, b) -> np.ndarray:
    """Mask (S,): the segment ``a[i] -> b[i]`` passes strictly through a disc: the gap of
    :func:`segments_gaps` is negative for one of them (used for line of sight).

    Compiled (:func:`_segments_blocked_nb`, which stops at the first blocking disc): the
    coverage grid tests every cell in view against every known obstacle.
    """
    d = np.require(as_discs(discs), np.float64, "CW")
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.atleast_2d(np.asarray(b, dtype=float))
    a, b = np.broadcast_arrays(a, b)
    out = np.zeros(a.shape[0], dtype=bool)
    if len(d) and len(out):
        _segments_blocked_nb(d, np.require(a, np.float64, "CW"), np.require(b, np.float64, "CW"),
                             out)
    return out


#: Relative margin of the squared-distance shortcut of :func:`_segments_blocked_nb`: outside
#: ``r^2 (1 -+ margin)`` the comparison of ``hypot`` with ``r`` cannot go the other way.
_SQ_MARGIN = 1e-10


@njit(cache=True, inline="always")
def gap_blocked_nb(discs, ax, ay, bx, by):
    """True when the segment from ``(ax, ay)`` to ``(bx, by)`` has a negative gap to one of
    ``discs`` (K, 3), with the gap computed as :func:`segments_gaps` does (``hypot`` of the
    offset from the closest point, minus the radius), so the two agree bit for bit.  Most discs
    are decided by the squared distance alone; ``hypot`` is called only within a relative
    :data:`_SQ_MARGIN` of the edge.  The one line-of-sight test: of the leg kernel's sensing
    (a landmark hidden behind an obstacle), of :func:`segments_blocked` (the figures' record of
    what was seen) and of the coverage grid (:mod:`slampilot.exploration.grid`), so that all
    three agree on a segment that grazes a disc."""
    ux = bx - ax
    uy = by - ay
    uu = ux * ux + uy * uy
    for k in range(discs.shape[0]):
        dx, dy = closest_offset_nb(discs[k, 0] - ax, discs[k, 1] - ay, ux, uy, uu)
        r = discs[k, 2]
        q = dx * dx + dy * dy
        rr = r * r
        if q >= rr * (1.0 + _SQ_MARGIN):
            continue
        if q <= rr * (1.0 - _SQ_MARGIN) or np.hypot(dx, dy) - r < 0.0:
            return True
    return False


@njit(cache=True)
def _segments_blocked_nb(discs, a, b, out):
    """``out[s]``: :func:`gap_blocked_nb` of the segment ``a[s] -> b[s]`` ((S, 2) each)."""
    for s in range(a.shape[0]):
        out[s] = gap_blocked_nb(discs, a[s, 0], a[s, 1], b[s, 0], b[s, 1])


def polylines_clearance(discs, paths, lengths) -> np.ndarray:
    """Least gap between each polyline and the edges of ``discs`` (K, 3).

    Parameters
    ----------
    discs : (K, 3)
    paths : (C, S, 2)
        Polyline ``c`` is ``paths[c, :lengths[c]]`` (its segments between consecutive points;
        a single point's own distance).
    lengths : (C,) int
        Points of each polyline, 1 to S.

    Returns
    -------
    (C,)
        Negative where a polyline passes through a disc; ``inf`` without discs.
    """
    d = np.require(as_discs(discs), np.float64, "CW")
    p = np.require(paths, np.float64, "CW")
    n = np.require(np.asarray(lengths, dtype=np.int64).reshape(-1), np.int64, "CW")
    if p.ndim != 3 or p.shape[2] != 2 or len(n) != p.shape[0]:
        raise ValueError(f"paths of shape {p.shape} with {len(n)} lengths: expected (C, S, 2) "
                         "and (C,)")
    if len(n) and (n.min() < 1 or n.max() > p.shape[1]):
        raise ValueError(f"polyline lengths must be 1 to {p.shape[1]}")
    out = np.full(len(n), np.inf)
    if len(d):
        _polylines_clearance_nb(d, p, n, out)
    return out


@njit(cache=True)
def _polylines_clearance_nb(discs, paths, lengths, out):
    """``out[c]``: the least of ``segment_distance_nb - r`` over the segments of polyline ``c``
    and the discs."""
    for c in range(paths.shape[0]):
        m = lengths[c]
        best = np.inf
        for i in range(max(m - 1, 1)):
            j = min(i + 1, m - 1)
            for k in range(discs.shape[0]):
                g = segment_distance_nb(discs[k, 0], discs[k, 1], paths[c, i, 0], paths[c, i, 1],
                                        paths[c, j, 0], paths[c, j, 1]) - discs[k, 2]
                if g < best:
                    best = g
        out[c] = best


# -- worlds --------------------------------------------------------------------------------------

def sample_discs(rng: np.random.Generator, count: int, size: float, min_radius: float,
                 max_radius: float, keep_clear, clearance: float) -> np.ndarray:
    """``count`` discs, radius ``U[min_radius, max_radius]``, centres uniform over the world,
    each at least ``clearance`` from every point of ``keep_clear`` (P, 2) (landmarks, the start
    pose) and not overlapping another disc; (count, 3).

    Raises
    ------
    ConfigError
        A disc could not be placed in :data:`SAMPLE_TRIES` draws (too many or too large discs
        for the world).
    InputError
        ``count`` not a whole number from 0 to :data:`MAX_OBSTACLES`, ``size`` not finite and
        > 0, the radii not finite with ``0 < min_radius <= max_radius``, ``clearance`` not
        finite and >= 0, or ``keep_clear`` not finite points (P, 2).
    """
    if not is_integer(count) or not 0 <= count <= MAX_OBSTACLES:
        raise InputError(f"count: must be a whole number from 0 to {MAX_OBSTACLES}, got "
                         f"{count!r}")
    try:
        size, lo, hi, clearance = (float(v) for v in (size, min_radius, max_radius, clearance))
    except (TypeError, ValueError):
        raise InputError("size, min_radius, max_radius and clearance: must be numbers") \
            from None
    if not (math.isfinite(size) and size > 0.0):
        raise InputError(f"size: must be finite and > 0, got {size!r}")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
        raise InputError(f"radii: need finite 0 < min_radius <= max_radius, got {lo!r} and "
                         f"{hi!r}")
    if not (math.isfinite(clearance) and clearance >= 0.0):
        raise InputError(f"clearance: must be finite and >= 0, got {clearance!r}")
    keep = np.asarray(keep_clear, dtype=float)
    if keep.size == 0:
        keep = np.zeros((0, 2))
    if keep.ndim != 2 or keep.shape[1] != 2 or not np.isfinite(keep).all():
        raise InputError(f"keep_clear: expected finite points (P, 2), got shape {keep.shape}")
    min_radius, max_radius = lo, hi
    out = np.empty((count, 3))
    for i in range(count):
        for _ in range(SAMPLE_TRIES):
            r = rng.uniform(min_radius, max_radius)
            c = rng.uniform(0.0, size, size=2)
            if len(keep) and np.min(np.hypot(*(keep - c).T)) < r + clearance:
                continue
            if i and np.min(np.hypot(*(out[:i, :2] - c).T) - out[:i, 2]) < r:
                continue
            out[i] = (c[0], c[1], r)
            break
        else:
            raise ConfigError(f"config: obstacle {i + 1} of {count} could not be placed in "
                              f"{SAMPLE_TRIES} draws clear of the landmarks and the start; lower "
                              f"obstacles.count, obstacles.max_radius or obstacles.clearance")
    return out


def wall_disc_count(x1: float, y1: float, x2: float, y2: float, thickness: float) -> int:
    """How many discs :func:`wall_discs` makes the wall of, without making them."""
    r = 0.5 * float(thickness)
    length = float(np.hypot(x2 - x1, y2 - y1))
    return int(np.ceil(length / r)) + 1 if length > 0.0 else 1


def wall_discs(x1: float, y1: float, x2: float, y2: float, thickness: float) -> np.ndarray:
    """The discs a wall from ``(x1, y1)`` to ``(x2, y2)`` is made of, (K, 3): radius
    ``thickness / 2``, centres at most that far apart from end to end (so that neighbouring
    discs overlap and the band between them is at least ``sqrt(3) / 2 x thickness`` wide)."""
    r = 0.5 * float(thickness)
    n = wall_disc_count(x1, y1, x2, y2, thickness)
    t = np.linspace(0.0, 1.0, n)
    return np.column_stack([x1 + t * (x2 - x1), y1 + t * (y2 - y1), np.full(n, r)])


@cached_by_file
def read_obstacle_file(path, size: float, min_wall: float = 0.0) -> np.ndarray:
    """The discs of an obstacle file (see the module's docstring), its walls as rows of discs,
    (K, 3); read once per version of the file (:func:`~slampilot.fileio.cached_by_file`).

    Parameters
    ----------
    min_wall : float
        The thinnest wall allowed, m (:data:`WALL_STEP_FACTOR` times the robot's step).

    Raises
    ------
    DataError
        A missing or unreadable file, or a line that is neither three numbers ``x y r`` with a
        radius from :data:`MIN_RADIUS` to ``size`` and the centre inside the ``size`` m world
        nor a wall with its ends inside it and at least ``min_wall`` thick; more than
        :data:`MAX_OBSTACLES` discs.  The message names the file and the line.
    """
    def too_many(line: int) -> DataError:
        return DataError(f"obstacles: {Path(path)}: more than {MAX_OBSTACLES} discs (walls "
                         f"included, line {line})")

    discs = []
    for n, kind, v in read_number_rows(path, MAX_FILE_BYTES, "obstacles", DataError, "x y r",
                                       MAX_OBSTACLES, "discs",
                                       keyed={"wall": "x1 y1 x2 y2 thickness"}):
        where = f"obstacles: {Path(path)} line {n}"
        if kind == "wall":
            x1, y1, x2, y2, t = v
            if t <= 0.0 or t < min_wall * (1.0 - 1e-9):  # 1.5 x 0.2 is 0.30000000000000004
                need = f" (at least {min_wall:g}: {WALL_STEP_FACTOR:g} robot steps)" \
                    if min_wall > 0 else ""
                raise DataError(f"{where}: the wall's thickness {t:g} is too thin{need}")
            if not 2.0 * MIN_RADIUS <= t <= 2.0 * size:
                raise DataError(f"{where}: the wall's thickness must be from "
                                f"{2.0 * MIN_RADIUS:g} to twice the world's size, got {t:g}")
            for x, y in ((x1, y1), (x2, y2)):
                if not (0.0 <= x <= size and 0.0 <= y <= size):
                    raise DataError(f"{where}: the wall's end ({x:g}, {y:g}) is outside the "
                                    f"{size:g} m world")
            if len(discs) + wall_disc_count(x1, y1, x2, y2, t) > MAX_OBSTACLES:
                raise too_many(n)  # counted before they are made: a long thin wall can be millions
            discs.extend(map(tuple, wall_discs(x1, y1, x2, y2, t)))
        else:
            x, y, r = v
            if not MIN_RADIUS <= r <= size:
                raise DataError(f"{where}: the radius must be from {MIN_RADIUS:g} to the "
                                f"world's size {size:g} m, got {r:g}")
            if not (0.0 <= x <= size and 0.0 <= y <= size):
                raise DataError(f"{where}: centre ({x:g}, {y:g}) is outside the {size:g} m "
                                f"world")
            discs.append((x, y, r))
        if len(discs) > MAX_OBSTACLES:
            raise too_many(n)
    return np.array(discs, dtype=float).reshape(-1, 3)


def write_obstacle_file(path, discs) -> None:
    """Write ``discs`` (K, 3) in the obstacle file format (atomically)."""
    from ..fileio import atomic_write_text

    lines = ["# x y r (m): one disc per line"]
    lines += [f"{float(x)!r} {float(y)!r} {float(r)!r}"
              for x, y, r in as_discs(discs)]
    atomic_write_text(path, "\n".join(lines) + "\n")
