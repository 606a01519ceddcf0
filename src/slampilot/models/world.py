"""The world: a square of side ``size`` with point landmarks; start poses and waypoints."""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError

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
