"""Angles and planar frames."""

from __future__ import annotations

import numpy as np
from numba import njit

TWO_PI = 2.0 * np.pi


def wrap_angle(a):
    """Wrap angles to [-pi, pi).

    Parameters
    ----------
    a : float or ndarray
        Angles in radians, any shape.
    """
    return (np.asarray(a) + np.pi) % TWO_PI - np.pi


@njit(cache=True, inline="always")
def wrap(a: float) -> float:
    """Scalar wrap to [-pi, pi) for compiled code; same formula as :func:`wrap_angle`."""
    return (a + np.pi) % TWO_PI - np.pi


def to_robot_frame(pose, points):
    """Express world points in the frame of ``pose``.

    Parameters
    ----------
    pose : ndarray, shape (..., 3)
    points : ndarray, shape (..., K, 2)

    Returns
    -------
    ndarray, shape (..., K, 2)
    """
    pose = np.asarray(pose, dtype=float)
    points = np.asarray(points, dtype=float)
    d = points - pose[..., None, :2]
    c, s = np.cos(pose[..., 2])[..., None], np.sin(pose[..., 2])[..., None]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
