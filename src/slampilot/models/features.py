"""The learner's view of a decision state (paper sec. IV): features of the next waypoints.

A state is the robot's estimated pose and the next ``k`` waypoints; per waypoint the features are
its range and the cosine and sine of its bearing in the robot's frame, ``3 k`` numbers in all.
"""

from __future__ import annotations

import math

import numpy as np

from .._jitcache import njit
from ..errors import ArgumentError


@njit(cache=True)
def features_into(poses, waypoints, out):
    """Compiled core of :func:`features`: ``poses`` (M, 3), ``waypoints`` (M, k, 2) into
    ``out`` (M, 3 k)."""
    M, k = waypoints.shape[0], waypoints.shape[1]
    for m in range(M):
        c = math.cos(poses[m, 2])
        s = math.sin(poses[m, 2])
        for i in range(k):
            dx = waypoints[m, i, 0] - poses[m, 0]
            dy = waypoints[m, i, 1] - poses[m, 1]
            lx = c * dx + s * dy
            ly = -s * dx + c * dy
            r = math.hypot(lx, ly)
            safe = r if r > 0.0 else 1.0
            out[m, 3 * i] = r
            out[m, 3 * i + 1] = lx / safe
            out[m, 3 * i + 2] = ly / safe


def features(pose, waypoints) -> np.ndarray:
    """Learner features of the state: per waypoint, range, cos(bearing), sin(bearing) in the
    robot's frame (cos/sin avoid the wrap at +-pi).

    Parameters
    ----------
    pose : ndarray, shape (..., 3)
    waypoints : ndarray, shape (..., k, 2)

    Returns
    -------
    ndarray, shape (..., 3 k)
    """
    pose = np.asarray(pose, dtype=np.float64)
    waypoints = np.asarray(waypoints, dtype=np.float64)
    # Checked, not broadcast: a (1,)-long last axis would broadcast to a pose or a point.
    if pose.ndim < 1 or pose.shape[-1] != 3:
        raise ArgumentError("pose", f"expected shape (..., 3), got {pose.shape}")
    if waypoints.ndim < 2 or waypoints.shape[-1] != 2:
        raise ArgumentError("waypoints", f"expected shape (..., k, 2), got {waypoints.shape}")
    k = waypoints.shape[-2]
    if k == 0:
        raise ArgumentError("waypoints", "expected at least one waypoint (k >= 1), got none")
    try:
        lead = np.broadcast_shapes(pose.shape[:-1], waypoints.shape[:-2])
    except ValueError:
        raise ArgumentError("waypoints", f"leading shape {waypoints.shape[:-2]} does not "
                                         f"broadcast with the poses' {pose.shape[:-1]}") from None
    # Contiguous and writable (a broadcast of full shape is neither copied nor writable): one
    # compiled signature whatever the caller passes.
    P = np.require(np.broadcast_to(pose, lead + (3,)).reshape(-1, 3), np.float64, "CW")
    W = np.require(np.broadcast_to(waypoints, lead + (k, 2)).reshape(-1, k, 2), np.float64, "CW")
    out = np.empty((P.shape[0], 3 * k))
    features_into(P, W, out)
    return out.reshape(lead + (3 * k,))
