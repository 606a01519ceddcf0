"""The paper's judging metrics (sec. V) and the uncertainty a leg's reward measures.

One owner for each formula: the simulator's batch state, the evaluation and the oracle all call
these.  Arrays are slot-ordered filter states with a leading batch axis (see
:mod:`slampilot.models.ekf`); a landmark never seen counts at its uniform prior over the square
world of side ``W``: variance ``W^2 / 12`` per axis in the map uncertainty, expected squared
error ``W^2 / 6`` in the map SSE.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .geometry import wrap_angle

REWARDS = ("trace", "logdet", "map_trace", "true_error")
"""The measures a leg's reward can be the decrease of (``mdp.reward``): the filter's belief
(``trace``, ``logdet``, ``map_trace``) or the truth (``true_error``, the squared pose error,
which no overconfident filter can make look small)."""


def unseen_landmark_trace(world_size: float) -> float:
    """Trace of the uniform prior's 2x2 covariance of a landmark: ``2 W^2 / 12``."""
    return 2.0 * world_size**2 / 12.0


def unseen_landmark_sq_error(world_size: float) -> float:
    """Expected squared distance of a uniform guess from a landmark: ``W^2 / 6``."""
    return world_size**2 / 6.0


def pose_trace(P: np.ndarray) -> np.ndarray:
    """Trace of the pose block; ``P`` (B, D, D) -> (B,)."""
    P = _batch_covariances(P, "pose_trace")
    return np.einsum("bii->b", P[:, :3, :3])


def map_trace(P: np.ndarray) -> np.ndarray:
    """Sum of the landmark variances of seen landmarks; ``P`` (B, D, D) -> (B,).

    Unseen slots are exactly zero, so this is the trace of everything but the pose block.
    """
    P = _batch_covariances(P, "map_trace")
    return np.einsum("bii->b", P)[:] - np.einsum("bii->b", P[:, :3, :3])


def map_uncertainty(P: np.ndarray, n_unseen: np.ndarray, world_size: float) -> np.ndarray:
    """Map uncertainty (B,): seen landmarks' variances plus the prior of each unseen one.

    Parameters
    ----------
    P : (B, D, D) slot-ordered covariances
    n_unseen : (B,) int
        Landmarks not yet seen.
    world_size : float
    """
    n_unseen = np.asarray(n_unseen)
    if n_unseen.dtype.kind not in "iu" or np.any(n_unseen < 0):
        # -3 unseen landmarks would subtract their prior, 1.5 or True count as numbers.
        raise InputError(f"map_uncertainty: n_unseen must be counts >= 0, got dtype "
                         f"{n_unseen.dtype}")
    _check_world_size(world_size)
    # Written as n * 2 W^2 / 12 left to right (not n * unseen_landmark_trace(W)): the same
    # rounding as every result recorded so far.
    return map_trace(P) + n_unseen * 2.0 * world_size**2 / 12.0


def map_sse(estimates: np.ndarray, truth: np.ndarray, seen: np.ndarray,
            world_size: float) -> np.ndarray:
    """Sum over landmarks of the squared estimation error (B,).

    Parameters
    ----------
    estimates, truth : (B, N, 2)
        Landmark estimates in landmark order (anything where unseen) and the true positions.
    seen : (B, N) bool
    world_size : float
    """
    estimates, truth, seen = np.asarray(estimates), np.asarray(truth), np.asarray(seen)
    if estimates.ndim != 3 or estimates.shape[-1] != 2 or truth.shape != estimates.shape \
            or seen.shape != estimates.shape[:-1]:
        # A seen mask of another shape would broadcast over every landmark.
        raise InputError(f"map_sse: expected estimates and truth (B, N, 2) and seen (B, N), got "
                         f"{estimates.shape}, {truth.shape} and {seen.shape}")
    _check_world_size(world_size)
    d2 = np.where(seen, np.sum((np.nan_to_num(estimates) - truth) ** 2, axis=-1),
                  unseen_landmark_sq_error(world_size))
    return d2.sum(axis=1)


def pose_errors(true_pose: np.ndarray, estimate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared position error and squared wrapped heading error of the estimates, (B,) each;
    ``true_pose`` (B, 3), ``estimate`` (B, >= 3)."""
    true_pose, estimate = np.asarray(true_pose), np.asarray(estimate)
    if true_pose.ndim != 2 or estimate.ndim != 2 or true_pose.shape[1] < 3 \
            or estimate.shape[1] < 3 or len(true_pose) != len(estimate):
        raise InputError(f"pose_errors: expected poses (B, 3) and estimates (B, >= 3), got "
                         f"{true_pose.shape} and {estimate.shape}")
    d = true_pose[:, :2] - estimate[:, :2]
    h = wrap_angle(true_pose[:, 2] - estimate[:, 2])
    return np.sum(d * d, axis=1), h * h


def pose_nees(true_pose: np.ndarray, mu: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Pose NEES ``e^T P_pose^-1 e`` (B,), heading error wrapped; a consistent filter averages 3.
    """
    true_pose, mu, P = np.asarray(true_pose), np.asarray(mu), np.asarray(P)
    if true_pose.ndim != 2 or mu.ndim != 2 or P.ndim != 3 or true_pose.shape[1] < 3 \
            or mu.shape[1] < 3 or P.shape[1] < 3 or P.shape[2] < 3 \
            or not len(true_pose) == len(mu) == len(P):
        raise InputError(f"pose_nees: expected true poses (B, 3), means (B, D) and covariances "
                         f"(B, D, D), got {true_pose.shape}, {mu.shape} and {P.shape}")
    e = true_pose[:, :3] - mu[:, :3]
    e[:, 2] = wrap_angle(e[:, 2])
    return np.einsum("bi,bi->b", e, _solve_each(P[:, :3, :3], e))


def _solve_each(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A[i]^-1 b[i]`` for each row, (B, n) from (B, n, n) and (B, n), in one batched LAPACK
    call; a singular ``A[i]`` has no solution: NaN for that row alone, the others solved one at
    a time (a batched solve raises for the whole batch)."""
    try:
        return np.linalg.solve(A, b[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        x = np.full(b.shape, np.nan)
        for i in range(len(b)):
            try:
                x[i] = np.linalg.solve(A[i], b[i])
            except np.linalg.LinAlgError:
                pass
        return x


def map_nees(mu: np.ndarray, P: np.ndarray, slot_of: np.ndarray,
             landmarks: np.ndarray) -> np.ndarray:
    """Map NEES per degree of freedom over the seen landmarks, jointly (B,); a consistent filter
    averages 1.  NaN for a filter that has seen no landmark.

    Parameters
    ----------
    mu : (B, D), P : (B, D, D), slot_of : (B, N)
        Slot-ordered filters.
    landmarks : (B, N, 2)
        The true landmarks of each filter's world.
    """
    mu, P, slot_of, landmarks = _map_nees_inputs(mu, P, slot_of, landmarks)
    B = mu.shape[0]
    out = np.full(B, np.nan)
    seen = slot_of >= 0
    counts = seen.sum(axis=1)
    # Filters that have seen the same number of landmarks are solved together (one batched
    # LAPACK call: the same factorisation per matrix as one at a time, so the same bits).
    for n in np.unique(counts[counts > 0]):
        bs = np.flatnonzero(counts == n)
        lm = np.nonzero(seen[bs])[1].reshape(bs.size, n)  # seen landmarks, in landmark order
        slots = slot_of[bs[:, None], lm]
        idx = np.stack([3 + 2 * slots, 4 + 2 * slots], axis=2).reshape(bs.size, 2 * n)
        d = landmarks[bs[:, None], lm].reshape(bs.size, 2 * n) - mu[bs[:, None], idx]
        C = P[bs[:, None, None], idx[:, :, None], idx[:, None, :]]
        x = _solve_each(C, d)  # a singular map block: NaN for that filter alone
        for i, b in enumerate(bs):
            out[b] = float(d[i] @ x[i]) / (2 * n)
    return out


def _map_nees_inputs(mu, P, slot_of, landmarks):
    """``map_nees``' arrays checked against each other: a ``slot_of`` of another shape or
    with slots past the state was an ``IndexError`` deep in the fancy indexing, and a float
    one indexed nothing."""
    mu, P = np.asarray(mu), np.asarray(P)
    slot_of, landmarks = np.asarray(slot_of), np.asarray(landmarks)
    shapes = f"{mu.shape}, {P.shape}, {slot_of.shape} and {landmarks.shape}"
    if mu.ndim != 2 or P.shape != mu.shape + mu.shape[1:] or mu.shape[1] < 3 \
            or slot_of.ndim != 2 or len(slot_of) != len(mu) \
            or landmarks.shape != slot_of.shape + (2,):
        raise InputError(f"map_nees: expected means (B, D), covariances (B, D, D), slot_of "
                         f"(B, N) and landmarks (B, N, 2), got {shapes}")
    if slot_of.dtype.kind not in "iu":
        raise InputError(f"map_nees: slot_of must hold whole slots, got dtype {slot_of.dtype}")
    n_slots = (mu.shape[1] - 3) // 2
    if slot_of.size and (slot_of.max() >= n_slots or slot_of.min() < -1):
        raise InputError(f"map_nees: slot_of must be -1 (unseen) or a slot below {n_slots}, "
                         f"got values in [{slot_of.min()}, {slot_of.max()}]")
    return mu, P, slot_of, landmarks


def uncertainty(kind: str, pose_cov, map_trace_: float | np.ndarray = 0.0,
                true_error: float | np.ndarray = 0.0,
                map_uncertainty_: float | np.ndarray = 0.0):
    """The scalar whose decrease over a leg is the leg's reward.

    ``trace``: trace of the pose covariance (..., 3, 3); ``logdet``: its log-determinant;
    ``map_trace``: the trace of the pose plus the given trace of the map block (seen landmarks
    only, so seeing a new landmark *raises* it); ``map_uncertainty``: the trace of the pose plus
    the given map uncertainty, in which an unseen landmark counts at its uniform prior (see
    :func:`map_uncertainty`), so a leg is rewarded for the landmarks it brings into the map: the
    map-aware reward that asks for coverage; ``true_error``: the given squared pose error
    against the truth (position plus heading).
    """
    pose_cov = np.asarray(pose_cov, dtype=float)
    if pose_cov.ndim < 2 or pose_cov.shape[-2:] != (3, 3):
        raise InputError(f"uncertainty: pose_cov must have shape (..., 3, 3), got "
                         f"{pose_cov.shape}")
    if kind == "trace":
        return np.trace(pose_cov, axis1=-2, axis2=-1)
    if kind == "logdet":
        # A covariance that is not positive definite has no log-determinant: NaN, which the
        # callers report as a diverged filter (slogdet's log |det| would read -I as 0.0).
        sign, logdet = np.linalg.slogdet(pose_cov)
        return np.where(sign > 0, logdet, np.nan)[()]
    if kind == "map_trace":
        return np.trace(pose_cov, axis1=-2, axis2=-1) + map_trace_
    if kind == "map_uncertainty":
        return np.trace(pose_cov, axis1=-2, axis2=-1) + map_uncertainty_
    if kind == "true_error":
        return np.asarray(true_error, dtype=float)
    raise ValueError(f"unknown reward {kind!r}")


def _check_world_size(world_size) -> None:
    if isinstance(world_size, (bool, np.bool_)) or not np.isfinite(world_size) \
            or not world_size > 0:
        raise InputError(f"world_size must be finite and > 0, got {world_size!r}")


def _batch_covariances(P, what: str) -> np.ndarray:
    """``P`` as a batch of square covariances (B, D, D) with D >= 3 (a single matrix was an
    ``IndexError`` deep in ``einsum``)."""
    P = np.asarray(P)
    if P.ndim != 3 or P.shape[1] != P.shape[2] or P.shape[1] < 3:
        raise InputError(f"{what}: expected covariances (B, D, D) with D >= 3, got {P.shape}")
    return P
