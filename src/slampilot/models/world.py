"""The world: a square of side ``size`` with point landmarks; start poses and waypoints.

Landmarks are drawn uniformly in every world, or, with ``world.landmark_file``, are the same
fixed layout in every world: a place whose landmarks (beacons, fiducials, a surveyed map) are
known, explored or driven in with every other draw (start, waypoints, noise) as usual.

Landmark file format
--------------------
A text file, one landmark per line: ``x y`` in metres, separated by spaces or commas; ``#``
starts a comment; blank lines are skipped.  Every number must be finite and the landmark inside
the world (``0 <= x, y <= world.size``); at most :data:`MAX_LAYOUT_LANDMARKS` of them (the
limit of ``world.landmarks``), at least one.  The number of landmarks must be
``world.landmarks``.  For example::

    # four beacons in the corners of a 20 m hall, one on the pillar
    1 1
    19, 1
    1 19
    19 19
    10 10.5   # the pillar
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError, DataError
from ..fileio import cached_by_file, read_number_rows

MAX_LAYOUT_LANDMARKS = 500
"""The most landmarks a landmark file holds (the limit of ``world.landmarks``)."""

MAX_LAYOUT_BYTES = 1 << 20
"""The largest landmark file read."""

MAX_TRIES = 100_000
"""Draws of one waypoint before :func:`sample_waypoints` gives up (a config the validation lets
through places a waypoint within a few hundred draws from anywhere in the world)."""


def sample_landmarks(rng: np.random.Generator, n: int, size: float) -> np.ndarray:
    """``n`` landmarks uniform over the world, shape (n, 2)."""
    return rng.uniform(0.0, size, size=(n, 2))


def sample_pose(rng: np.random.Generator, size: float) -> np.ndarray:
    """A pose uniform over the world with a uniform heading in [-pi, pi), shape (3,)."""
    return np.array([rng.uniform(0.0, size), rng.uniform(0.0, size), rng.uniform(-np.pi, np.pi)])


def sample_waypoints(rng: np.random.Generator, start, k: int, min_leg: float, max_leg: float,
                     size: float) -> np.ndarray:
    """``k`` waypoints, each ``U[min_leg, max_leg]`` from the previous one in a uniform direction,
    resampled until inside the world; shape (k, 2).

    Raises
    ------
    ConfigError
        No waypoint inside the world after :data:`MAX_TRIES` draws (the spacing does not fit
        the world).
    """
    out = np.empty((k, 2))
    prev = np.asarray(start, dtype=float)[:2]
    for i in range(k):
        for _ in range(MAX_TRIES):
            d = rng.uniform(min_leg, max_leg)
            a = rng.uniform(-np.pi, np.pi)
            p = prev + d * np.array([np.cos(a), np.sin(a)])
            if 0.0 <= p[0] <= size and 0.0 <= p[1] <= size:
                break
        else:
            raise no_waypoint_error(min_leg, max_leg, size,
                                    f"({prev[0]:.3g}, {prev[1]:.3g})")
        out[i] = p
        prev = p
    return out


def no_waypoint_error(min_leg: float, max_leg: float, size: float, origin: str) -> ConfigError:
    """The error of a waypoint that :data:`MAX_TRIES` draws did not place ``min_leg`` to
    ``max_leg`` from ``origin`` (a description of the point before) inside the world."""
    return ConfigError(f"config: no waypoint {min_leg:g} to {max_leg:g} m from {origin} lies "
                       f"inside the {size:g} m world after {MAX_TRIES} draws; lower mdp.min_leg "
                       f"and mdp.max_leg or raise world.size")


def inside(points, size: float) -> np.ndarray:
    """Mask of points (..., 2) inside the world."""
    p = np.asarray(points, dtype=float)
    return np.all((p >= 0.0) & (p <= size), axis=-1)


@cached_by_file
def read_landmark_file(path, size: float) -> np.ndarray:
    """The landmarks of a landmark file (see the module's docstring), shape (N, 2); read once
    per version of the file (:func:`~slampilot.fileio.cached_by_file`: every chunk of a training
    run and every batch of trials builds its worlds from it).

    Raises
    ------
    DataError
        A missing or unreadable file, an empty one, or a line that is not two finite numbers
        ``x y`` inside the ``size`` m world; the message names the file and the line.
    """
    rows = read_number_rows(path, MAX_LAYOUT_BYTES, "landmarks", DataError, "x y",
                            MAX_LAYOUT_LANDMARKS, "landmarks")
    if not rows:
        raise DataError(f"landmarks: {path}: no landmark in the file")
    for n, _, (x, y) in rows:
        if not (0.0 <= x <= size and 0.0 <= y <= size):
            raise DataError(f"landmarks: {path} line {n}: ({x:g}, {y:g}) is outside the "
                            f"{size:g} m world")
    return np.array([row.values for row in rows], dtype=float).reshape(-1, 2)


def fixed_layout(path, size: float, n: int) -> np.ndarray:
    """The landmark file's layout for worlds of ``n`` landmarks, shape (n, 2).

    Raises
    ------
    DataError
        As :func:`read_landmark_file`.
    ConfigError
        The file holds another number of landmarks than ``n``.
    """
    layout = read_landmark_file(path, size)
    if len(layout) != n:
        raise ConfigError(f"world.landmark_file: {path} holds {len(layout)} landmark(s), but the "
                          f"worlds have {n} (set world.landmarks = {len(layout)})")
    return layout
