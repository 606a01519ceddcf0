"""Angles and planar frames."""

from __future__ import annotations

import numpy as np

from .._jitcache import njit
from ..errors import InputError

TWO_PI = 2.0 * np.pi


def wrap_angle(a):
    """Wrap angles to [-pi, pi).

    Parameters
    ----------
    a : float or ndarray
        Angles in radians, any shape.
    """
    w = (np.asarray(a) + np.pi) % TWO_PI - np.pi
    # Just below -pi (mod 2 pi), (a + pi) % 2pi rounds up to exactly 2 pi and w to +pi: fold it.
    return w - TWO_PI * (w >= np.pi)


@njit(cache=True, inline="always")
def wrap(a: float) -> float:
    """Scalar wrap to [-pi, pi) for compiled code; same formula as :func:`wrap_angle`.

    Most angles are already in range, where ``(a + pi) % 2pi`` is ``a + pi`` exactly (the
    remainder is exact): those skip the ``fmod`` call, with the same result bit for bit.
    """
    y = a + np.pi
    if 0.0 <= y < TWO_PI:
        return y - np.pi
    w = y % TWO_PI - np.pi
    if w >= np.pi:  # see wrap_angle
        w -= TWO_PI
    return w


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
    # The last axes exactly: a (..., 1) points array would broadcast into (x, x) points.
    if pose.ndim < 1 or pose.shape[-1] != 3 or points.ndim < 2 or points.shape[-1] != 2:
        raise InputError(f"to_robot_frame: expected a pose (..., 3) and points (..., K, 2), got "
                         f"{pose.shape} and {points.shape}")
    d = points - pose[..., None, :2]
    c, s = np.cos(pose[..., 2])[..., None], np.sin(pose[..., 2])[..., None]
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
