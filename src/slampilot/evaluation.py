"""Judging a controller: the uncertainty and error metrics of the paper (sec. V)."""

from __future__ import annotations

import numpy as np


def pose_uncertainty(cov) -> float:
    """Trace of the pose block of a covariance (D, D) or (3, 3)."""
    return float(np.trace(np.asarray(cov)[:3, :3]))


def map_uncertainty(cov, seen, world_size: float) -> float:
    """Sum over landmarks of the trace of their 2x2 covariance.

    Parameters
    ----------
    cov : (D, D) ndarray in landmark order
    seen : (N,) bool
    world_size : float
        A landmark never seen counts at the uniform prior over the world, W^2/12 per axis.
    """
    cov = np.asarray(cov)
    seen = np.asarray(seen, dtype=bool)
    diag = np.diagonal(cov)[3:].reshape(-1, 2).sum(axis=1)
    prior = 2.0 * world_size**2 / 12.0
    return float(np.where(seen, diag, prior).sum())


def map_sse(landmark_estimates, landmarks_true, seen, world_size: float) -> float:
    """Sum over landmarks of the squared distance between estimate and truth.

    A landmark never seen counts at W^2/6 (the expected squared error of a uniform guess).
    """
    est = np.asarray(landmark_estimates, dtype=float)
    true = np.asarray(landmarks_true, dtype=float)
    seen = np.asarray(seen, dtype=bool)
    d2 = np.where(seen, np.sum((np.nan_to_num(est) - true) ** 2, axis=-1), world_size**2 / 6.0)
    return float(d2.sum())
