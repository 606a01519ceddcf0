"""The decision problem (paper sec. IV): state features, transitions and leg rewards."""

from __future__ import annotations

import numpy as np

from .geometry import to_robot_frame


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
    local = to_robot_frame(pose, waypoints)
    rng = np.hypot(local[..., 0], local[..., 1])
    safe = np.where(rng > 0, rng, 1.0)
    f = np.stack([rng, local[..., 0] / safe, local[..., 1] / safe], axis=-1)
    return f.reshape(*f.shape[:-2], -1)


def uncertainty(kind: str, pose_cov, map_trace: float | np.ndarray = 0.0):
    """The scalar that a leg's reward measures the decrease of.

    ``trace``: trace of the pose covariance (..., 3, 3); ``logdet``: its log-determinant;
    ``map_trace``: the trace of the pose plus the given trace of the map block.
    """
    pose_cov = np.asarray(pose_cov, dtype=float)
    if kind == "trace":
        return np.trace(pose_cov, axis1=-2, axis2=-1)
    if kind == "logdet":
        return np.linalg.slogdet(pose_cov)[1]
    if kind == "map_trace":
        return np.trace(pose_cov, axis1=-2, axis2=-1) + map_trace
    raise ValueError(f"unknown reward {kind!r}")
