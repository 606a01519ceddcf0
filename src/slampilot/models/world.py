"""The world: a square of side ``size`` with point landmarks; start poses and waypoints."""

from __future__ import annotations

import numpy as np


def sample_landmarks(rng: np.random.Generator, n: int, size: float) -> np.ndarray:
    """``n`` landmarks uniform over the world, shape (n, 2)."""
    return rng.uniform(0.0, size, size=(n, 2))


def sample_pose(rng: np.random.Generator, size: float) -> np.ndarray:
    """A pose uniform over the world with a uniform heading in [-pi, pi), shape (3,)."""
    return np.array([rng.uniform(0.0, size), rng.uniform(0.0, size), rng.uniform(-np.pi, np.pi)])


def sample_waypoints(rng: np.random.Generator, start, k: int, min_leg: float, max_leg: float,
                     size: float) -> np.ndarray:
    """``k`` waypoints, each ``U[min_leg, max_leg]`` from the previous one in a uniform direction,
    resampled until inside the world; shape (k, 2)."""
    out = np.empty((k, 2))
    prev = np.asarray(start, dtype=float)[:2]
    for i in range(k):
        while True:
            d = rng.uniform(min_leg, max_leg)
            a = rng.uniform(-np.pi, np.pi)
            p = prev + d * np.array([np.cos(a), np.sin(a)])
            if 0.0 <= p[0] <= size and 0.0 <= p[1] <= size:
                break
        out[i] = p
        prev = p
    return out


def inside(points, size: float) -> np.ndarray:
    """Mask of points (..., 2) inside the world."""
    p = np.asarray(points, dtype=float)
    return np.all((p >= 0.0) & (p <= size), axis=-1)
