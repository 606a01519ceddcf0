"""Replay a real MRCLAM robot log through the compiled EKF-SLAM kernels and judge its map.

The filter starts at the origin of its own frame with an exact pose (the frame is *defined* by
the start), so its map can only be compared with the ground truth after a rigid alignment; see
:func:`robust_align`.

Time handling
-------------
Odometry rows ``(t_k, v_k, w_k)`` are velocity commands valid on ``[t_k, t_{k+1})``.  The replay
walks the intervals in order; a measurement at time ``t`` inside an interval splits it: predict
with ``(v_k (t - t_prev), w_k (t - t_prev))`` up to ``t``, then update, then go on.  Measurements
before the first or at or after the last odometry timestamp have no motion to place them and
are skipped, and counted (``sightings_outside_odometry`` in the report; there are none in
Dataset 1).

Process noise
-------------
The odometry model's std is proportional to the increment, and the log is cut into ~10 ms
increments, so the accumulated variance over a fixed distance shrinks with the step (it is the
sum of squares of many small stds): a coefficient of 0.2 at 0.1 m/s accumulates only ~0.6 cm of
std per metre driven, much less than the same coefficient would mean for one step per metre.
The coefficients are therefore per-log-step figures, chosen on this data (see ``DEFAULT_*``).
A robot that stands still gets no process noise at all under a proportional model, so an
optional random-walk floor (std per sqrt(second); its variance is added on every step in
proportion to ``dt``) is available; it is off by default because it did not improve the maps of
Dataset 1 (robots 3 and 5 got worse).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._jitcache import njit
from ..errors import ArgumentError, DataError
from ..models.ekf import (WORK_ROWS, ekf_observe_upper, ekf_predict_upper, mirror_upper,
                          to_landmark_order)
from ..models.geometry import wrap_angle
from ..models.motion import OdometryModel
from .log import RobotLog, with_latency
from .mrclam import load_robot

# Chosen on Dataset 1 by a coarse sweep (0.01..10) over all five robots: the median error is
# flat (within ~0.03 m) from 0.1 to 1 and worst for the largest robot-5 values; cross terms, a
# random-walk floor or a chi-square gate did not help (a gate of 9-14 made robots 4 and 5 diverge:
# real odometry is biased enough that true re-sightings get rejected).
DEFAULT_TRANS_NOISE = 0.2
DEFAULT_ROT_NOISE = 0.2
DEFAULT_TRANS_FROM_ROT = 0.0
DEFAULT_ROT_FROM_TRANS = 0.0
DEFAULT_RANGE_STD = 0.1
DEFAULT_BEARING_STD = 0.05
#: A landmark is an outlier when its error exceeds ``max(OUTLIER_FACTOR * median, OUTLIER_FLOOR)``.
OUTLIER_FACTOR = 3.0
OUTLIER_FLOOR_M = 0.3
#: :func:`replay_loop`'s ``innovations`` when none are recorded (empty, so never written).
NO_INNOVATIONS = np.zeros((0, 5))


# -- the compiled whole-log loop --------------------------------------------------------------

@njit(cache=True)
def replay_loop(odo_t, odo_v, odo_w, m_t, m_j, m_r, m_b, mu, P, slot_of, lm_of_slot, n_seen,
                coef, var_r, var_b, gate, floor_var_xy, floor_var_th, path, invariant, noise_step,
                innovations):
    """Run the filter over one whole log, in place.

    Parameters
    ----------
    odo_t, odo_v, odo_w : (K,) float64
        Odometry timestamps (non-decreasing) and the commands valid from each until the next.
    m_t : (M,) float64, m_j : (M,) int64, m_r, m_b : (M,) float64
        Measurements in time order: time, landmark index, range, bearing.
    mu, P, slot_of, lm_of_slot, n_seen
        Filter state, as :func:`slampilot.models.ekf.ekf_observe` takes it.  Only the upper
        triangle of ``P`` is read; on return its active block is whole (mirrored).
    coef : (6,) float64
        :meth:`OdometryModel.as_array`.
    var_r, var_b, gate : float
        Measurement noise variances and chi-square gate (``np.inf``: none).
    floor_var_xy, floor_var_th : float
        Random-walk process noise (m^2/s, rad^2/s) added on every step, so a robot that stands
        still still loses certainty; 0 for the plain proportional model.
    path : (K, 3) float64
        Out: the pose estimate at each odometry timestamp.
    invariant : bool
        The right-invariant update (``filter.kind = "inekf"``) or the textbook one.
    noise_step : float
        0 (the replay's own convention): ``coef`` is per log step, whatever its length.  A
        positive value (s) makes ``coef`` per step of that length instead: the std of a piece
        of ``dt`` seconds is scaled by ``sqrt(noise_step / dt)``, so its variance is that of a
        ``noise_step`` step at the same speed times ``dt / noise_step`` and the accumulated
        variance no longer depends on how finely the log is cut (see
        :mod:`slampilot.realdata.noisefit`).
    innovations : (R, 5) float64
        Out: one row per accepted update, up to R of them: time, NIS, ``log det S`` of the
        innovation covariance, landmark index, and the measurement's index in ``m_t``;
        (0, 5): none recorded (and no ``log det S`` computed).

    Every argument is required: numba compiles a call that leaves one out apart from one that
    passes it (17 s each, cold), so every caller passes all of them.

    Returns
    -------
    counts : (3,) int64
        Initialisations, accepted updates and gated (rejected) updates.
    nis_sum : float
        Sum of the normalised innovation squared of the accepted updates.
    """
    K = odo_t.shape[0]
    M = m_t.shape[0]
    counts = np.zeros(3, dtype=np.int64)
    # The loop keeps the upper triangle of P only, as the leg kernel does, and mirrors it once
    # at the end: every upper entry is what the full-matrix steps give, bit for bit, and the
    # mirrors after each prediction and update took a third of the loop's time
    # (benchmarks/compare_replay.py, docs/benchmarks.md).
    work = np.empty((WORK_ROWS, P.shape[0]))
    nis_sum = 0.0
    im = 0
    # Nothing places a measurement that precedes the first command.
    while im < M and m_t[im] < odo_t[0]:
        im += 1
    for k in range(K):
        path[k, 0] = mu[0]
        path[k, 1] = mu[1]
        path[k, 2] = mu[2]
        if k == K - 1:
            break
        t_prev = odo_t[k]
        t_end = odo_t[k + 1]
        v = odo_v[k]
        w = odo_w[k]
        while True:
            fuse = im < M and m_t[im] < t_end
            t_to = m_t[im] if fuse else t_end
            dt = t_to - t_prev
            if dt > 0.0:
                n = 3 + 2 * n_seen[0]
                scale = np.sqrt(noise_step / dt) if noise_step > 0.0 else 1.0
                ekf_predict_upper(mu, P, n, v * dt, w * dt, coef, scale)
                if floor_var_xy > 0.0 or floor_var_th > 0.0:
                    P[0, 0] += floor_var_xy * dt
                    P[1, 1] += floor_var_xy * dt
                    P[2, 2] += floor_var_th * dt
                t_prev = t_to
            if not fuse:
                break
            logdet = 0.0
            if innovations.shape[0] > 0 and slot_of[m_j[im]] >= 0:
                logdet = innovation_logdet(mu, P, 3 + 2 * slot_of[m_j[im]], var_r, var_b)
            nis = ekf_observe_upper(mu, P, slot_of, lm_of_slot, n_seen, m_j[im], m_r[im],
                                    m_b[im], var_r, var_b, gate, work, invariant)
            if nis == -1.0:
                counts[0] += 1
            elif nis == -2.0:
                counts[2] += 1
            else:
                if counts[1] < innovations.shape[0]:
                    row = counts[1]
                    innovations[row, 0] = m_t[im]
                    innovations[row, 1] = nis
                    innovations[row, 2] = logdet
                    innovations[row, 3] = m_j[im]
                    innovations[row, 4] = im
                counts[1] += 1
                nis_sum += nis
            im += 1
    mirror_upper(P, 3 + 2 * n_seen[0])
    return counts, nis_sum


@njit(cache=True)
def innovation_logdet(mu, P, i, var_r, var_b):
    """``log det S`` of the range-bearing innovation of the landmark whose state starts at
    index ``i``, before the update.

    ``H`` is non-zero only on the pose (0, 1, 2) and the landmark (``i``, ``i + 1``), so ``S =
    H P H^T + R`` needs only that 5 x 5 block of ``P``; the NIS itself comes from
    :func:`slampilot.models.ekf.ekf_observe`, this is the other half of the Gaussian
    log-likelihood of the innovation.
    """
    dx = mu[i] - mu[0]
    dy = mu[i + 1] - mu[1]
    q = dx * dx + dy * dy
    sq = np.sqrt(q)
    idx = (0, 1, 2, i, i + 1)
    h0 = (-dx / sq, -dy / sq, 0.0, dx / sq, dy / sq)
    h1 = (dy / q, -dx / q, -1.0, -dy / q, dx / q)
    s00 = var_r
    s01 = 0.0
    s11 = var_b
    for a in range(5):
        for b in range(5):
            # The upper triangle only (idx increases): the replay's loop keeps no other.
            p = P[idx[a], idx[b]] if a <= b else P[idx[b], idx[a]]
            s00 += h0[a] * p * h0[b]
            s01 += h0[a] * p * h1[b]
            s11 += h1[a] * p * h1[b]
    return np.log(s00 * s11 - s01 * s01)


def _warm_up() -> None:
    """Compile (or load from cache) :func:`replay_loop` on a tiny log, so timing excludes it."""
    t = np.array([0.0, 0.1, 0.2])
    z = np.zeros(3)
    D = 3 + 2 * 2
    replay_loop(t, z + 0.1, z, np.array([0.05]), np.array([0], dtype=np.int64), np.array([1.0]),
                np.array([0.0]), np.zeros(D), np.zeros((D, D)), np.full(2, -1, np.int64),
                np.full(2, -1, np.int64), np.zeros(1, np.int64), np.zeros(6), 0.01, 0.01,
                np.inf, 0.0, 0.0, np.zeros((3, 3)), True, 0.0, NO_INNOVATIONS)


# -- alignment -----------------------------------------------------------------------------------

def rigid_align(src, dst):
    """Least-squares rigid transform (rotation and translation, no scale) from ``src`` to ``dst``.

    Kabsch/Umeyama in 2-D: minimises ``sum |R src_i + t - dst_i|^2`` over proper rotations
    (``det R = +1``); the sign correction keeps a reflection from ever being returned, which
    matters for near-collinear maps where the unconstrained optimum can be a mirror image.

    Parameters
    ----------
    src, dst : (N, 2) array_like, N >= 2

    Returns
    -------
    R : (2, 2) ndarray
    t : (2,) ndarray
    """
    src = np.asarray(src, dtype=float)
    dst = np.asarray(dst, dtype=float)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 2 or len(src) < 2:
        raise ValueError("rigid_align needs two (N, 2) arrays with N >= 2")
    cs = src.mean(axis=0)
    cd = dst.mean(axis=0)
    H = (src - cs).T @ (dst - cd)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    R = Vt.T @ np.diag([1.0, d]) @ U.T
    t = cd - R @ cs
    return R, t


def outlier_threshold(errors) -> float:
    """Error above which a landmark is flagged: ``max(3 x median, 0.3 m)``."""
    return max(OUTLIER_FACTOR * float(np.median(errors)), OUTLIER_FLOOR_M)


def robust_align(est, true, max_iter: int = 5):
    """Rigid alignment that is not dragged by a few grossly wrong landmarks.

    Fit on all pairs, flag errors above :func:`outlier_threshold`, refit on the rest, and repeat
    until the flagged set stops changing.  Errors are always measured for *all* landmarks under
    the final fit, so a flagged landmark still reports how far off it is.  This is what keeps the
    swapped ground-truth pair of Dataset 1 (subjects 11 and 17) from bending the fit of the
    other 13.

    Parameters
    ----------
    est, true : (N, 2) array_like
        Paired estimated and ground-truth positions.

    Returns
    -------
    R, t
        Final transform (est -> true frame).
    errors : (N,) ndarray
    outlier : (N,) bool ndarray
    """
    est = np.asarray(est, dtype=float)
    true = np.asarray(true, dtype=float)
    inlier = np.ones(len(est), dtype=bool)
    R, t = rigid_align(est, true)
    for _ in range(max_iter):
        err = np.linalg.norm(est @ R.T + t - true, axis=1)
        # The threshold comes from the median of the fit's inliers' errors, which the outliers
        # cannot inflate once they are out of the fit.
        new_inlier = err <= outlier_threshold(err[inlier])
        if new_inlier.sum() < 3 or np.array_equal(new_inlier, inlier):
            break
        inlier = new_inlier
        R, t = rigid_align(est[inlier], true[inlier])
    err = np.linalg.norm(est @ R.T + t - true, axis=1)
    return R, t, err, ~inlier


# -- the replay ------------------------------------------------------------------------------------

@dataclass
class ReplayResult:
    """What one replay found.

    The first seven attributes, with ``updates``, ``gated``, ``mean_nis``, ``kind`` and
    ``latency``, are the report (:meth:`summary`); the rest are there for plotting and
    inspection.
    """

    robot: int
    landmarks_mapped: int
    median_error_m: float
    rmse_m: float
    per_landmark: list[dict]
    outliers: list[int]
    runtime_s: float
    # -- details
    subjects: np.ndarray = field(repr=False, default=None)
    seen: np.ndarray = field(repr=False, default=None)
    landmarks: np.ndarray = field(repr=False, default=None)
    landmark_covs: np.ndarray = field(repr=False, default=None)
    landmarks_aligned: np.ndarray = field(repr=False, default=None)
    landmark_covs_aligned: np.ndarray = field(repr=False, default=None)
    landmarks_true: np.ndarray = field(repr=False, default=None)
    path: np.ndarray = field(repr=False, default=None)
    path_aligned: np.ndarray = field(repr=False, default=None)
    rotation: np.ndarray = field(repr=False, default=None)
    translation: np.ndarray = field(repr=False, default=None)
    errors: np.ndarray = field(repr=False, default=None)
    rmse_inliers_m: float = float("nan")
    updates: int = 0
    gated: int = 0
    mean_nis: float = float("nan")  #: of the accepted re-sightings; consistent: 2
    kind: str = "inekf"
    skipped_robot: int = 0
    skipped_unknown: int = 0
    latency: float = 0.0  #: s, each sighting placed that long before its stamp
    #: Sightings before the first or at or after the last odometry stamp (after the latency):
    #: no motion places them, so the filter skips them.
    outside_odometry: int = 0

    def summary(self) -> dict:
        """The JSON report: ``robot, landmarks_mapped, median_error_m, rmse_m, per_landmark,
        outliers, runtime_s, updates, gated, mean_nis`` (None without an update),
        ``filter_kind, latency_s, sightings_outside_odometry``."""
        return {"robot": self.robot, "landmarks_mapped": self.landmarks_mapped,
                "median_error_m": self.median_error_m, "rmse_m": self.rmse_m,
                "per_landmark": [dict(d) for d in self.per_landmark],
                "outliers": list(self.outliers), "runtime_s": self.runtime_s,
                "updates": int(self.updates), "gated": int(self.gated),
                "mean_nis": float(self.mean_nis) if self.updates else None,
                "filter_kind": self.kind, "latency_s": float(self.latency),
                "sightings_outside_odometry": int(self.outside_odometry)}


def replay_log(log: RobotLog, motion: OdometryModel | None = None,
               range_std: float = DEFAULT_RANGE_STD, bearing_std: float = DEFAULT_BEARING_STD,
               gate: float = np.inf, floor_xy: float = 0.0, floor_rot: float = 0.0,
               kind: str = "inekf", noise_step: float = 0.0,
               latency: float = 0.0) -> ReplayResult:
    """Run EKF-SLAM over a loaded log and judge its map against the ground truth.

    Parameters
    ----------
    log : RobotLog
    motion : OdometryModel, optional
        Filter's odometry noise (default: the ``DEFAULT_*`` coefficients of this module).
    range_std, bearing_std : float
        Measurement noise std (m, rad).
    gate : float
        Chi-square gate on the NIS of re-observations (``inf``: none).
    floor_xy, floor_rot : float
        Random-walk process noise std per sqrt(second) (m, rad); 0: off.
    kind : {"inekf", "ekf"}
        The filter's update (``filter.kind``).
    noise_step : float
        0: the motion coefficients are per log step (this module's convention); positive: per
        step of that many seconds (a config's ``robot.dt``; see :func:`replay_loop`).
    latency : float
        Seconds by which each sighting's recorded time lags the moment it was taken
        (``sensor.latency``; :func:`~slampilot.realdata.log.with_latency`).
    """
    if kind not in ("ekf", "inekf"):
        raise DataError(f"filter kind must be ekf or inekf, got {kind!r}")
    if motion is None:
        motion = OdometryModel(DEFAULT_TRANS_NOISE, DEFAULT_ROT_NOISE, DEFAULT_TRANS_FROM_ROT,
                               DEFAULT_ROT_FROM_TRANS)
    check_settings(motion, range_std, bearing_std, gate, floor_xy, floor_rot)
    log = with_latency(log, latency)
    log.check()  # its fields may have been edited since it was made
    N = len(log.landmark_subjects)
    D = 3 + 2 * N
    mu = np.zeros(D)
    P = np.zeros((D, D))
    slot_of = np.full(N, -1, dtype=np.int64)
    lm_of_slot = np.full(N, -1, dtype=np.int64)
    n_seen = np.zeros(1, dtype=np.int64)
    odo = np.ascontiguousarray(log.odometry)
    path = np.zeros((len(odo), 3))

    _warm_up()
    t0 = time.perf_counter()
    try:
        with np.errstate(all="ignore"):
            counts, nis_sum = replay_loop(
                np.ascontiguousarray(odo[:, 0]), np.ascontiguousarray(odo[:, 1]),
                np.ascontiguousarray(odo[:, 2]), log.meas_time, log.meas_landmark,
                log.meas_range, log.meas_bearing, mu, P, slot_of, lm_of_slot, n_seen,
                motion.as_array(), float(range_std) ** 2, float(bearing_std) ** 2, float(gate),
                float(floor_xy) ** 2, float(floor_rot) ** 2, path, kind == "inekf",
                float(noise_step), NO_INNOVATIONS)
    except (ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError) as exc:
        raise _numerical_failure(log.robot, f"{type(exc).__name__}: {exc}") from None
    runtime = time.perf_counter() - t0
    if not (np.isfinite(mu).all() and np.isfinite(P).all() and np.isfinite(path).all()):
        raise _numerical_failure(log.robot, "the estimate is not finite")

    mean, cov = to_landmark_order(mu, P, slot_of)
    lms = mean[3:].reshape(N, 2)
    idx = 3 + 2 * np.arange(N)
    covs = np.stack([cov[np.ix_([i, i + 1], [i, i + 1])] for i in idx])
    seen = slot_of >= 0
    usable = seen & np.isfinite(log.landmarks_true).all(axis=1)
    # What replay_loop skips: it fuses sightings from the first odometry stamp up to (not
    # including) the last.
    outside = int(np.sum((log.meas_time < odo[0, 0]) | (log.meas_time >= odo[-1, 0])))
    if usable.sum() < 3:
        why = (f" ({outside} of {len(log.meas_time)} sightings fall outside the odometry's "
               f"time span, {odo[0, 0]:.3f} to {odo[-1, 0]:.3f} s, and place none)"
               if outside else "")
        raise DataError(f"robot {log.robot}: only {int(usable.sum())} landmarks both mapped and "
                        f"in the ground truth; need at least 3 to align the map{why}")
    try:
        R, t, err_u, out_u = robust_align(lms[usable], log.landmarks_true[usable])
    except np.linalg.LinAlgError as exc:
        raise _numerical_failure(log.robot, f"alignment: {exc}") from None
    if not (np.isfinite(R).all() and np.isfinite(t).all() and np.isfinite(err_u).all()):
        raise _numerical_failure(log.robot, "the alignment is not finite")
    errors = np.full(N, np.nan)
    errors[usable] = err_u
    outlier = np.zeros(N, dtype=bool)
    outlier[usable] = out_u

    aligned = np.full((N, 2), np.nan)
    aligned[seen] = lms[seen] @ R.T + t
    covs_aligned = np.einsum("ij,njk,lk->nil", R, covs, R)
    path_aligned = np.column_stack([path[:, :2] @ R.T + t,
                                    wrap_angle(path[:, 2] + np.arctan2(R[1, 0], R[0, 0]))])
    subjects = np.asarray(log.landmark_subjects)
    per = [{"subject": int(subjects[j]), "error_m": float(errors[j])}
           for j in np.nonzero(usable)[0]]
    return ReplayResult(
        robot=log.robot, landmarks_mapped=int(seen.sum()),
        median_error_m=float(np.median(err_u)), rmse_m=float(np.sqrt(np.mean(err_u ** 2))),
        per_landmark=per, outliers=[int(s) for s in subjects[outlier]], runtime_s=runtime,
        subjects=subjects, seen=seen, landmarks=lms, landmark_covs=covs,
        landmarks_aligned=aligned, landmark_covs_aligned=covs_aligned,
        landmarks_true=log.landmarks_true, path=path, path_aligned=path_aligned, rotation=R,
        translation=t, errors=errors,
        rmse_inliers_m=float(np.sqrt(np.mean(err_u[~out_u] ** 2))),
        updates=int(counts[1]), gated=int(counts[2]),
        mean_nis=float(nis_sum / counts[1]) if counts[1] else float("nan"), kind=kind,
        skipped_robot=log.skipped_robot,
        skipped_unknown=log.skipped_unknown, latency=float(latency),
        outside_odometry=outside)


def _numerical_failure(robot: int, what: str) -> DataError:
    return DataError(f"robot {robot}: numerical failure in the filter ({what}); the log's "
                     f"numbers or the noise settings are too large for it")


#: Accepted ranges of the replay's settings: parameter -> (low, high); the low end is open for
#: a std (it must be positive).
SETTING_RANGES = {"trans_noise": (0.0, 10.0), "rot_noise": (0.0, 10.0),
                  "trans_from_rot": (0.0, 10.0), "rot_from_trans": (0.0, 10.0),
                  "range_std": (1e-6, 1e3), "bearing_std": (1e-6, 10.0),
                  "floor_xy": (0.0, 10.0), "floor_rot": (0.0, 10.0)}


def check_settings(motion: OdometryModel, range_std: float, bearing_std: float, gate: float,
                   floor_xy: float, floor_rot: float) -> None:
    """Refuse settings outside :data:`SETTING_RANGES` (and a gate that is not positive).

    Raises
    ------
    ArgumentError
        Naming the parameter (the command line shows its flag).
    """
    values = {"trans_noise": motion.trans, "rot_noise": motion.rot,
              "trans_from_rot": motion.trans_from_rot, "rot_from_trans": motion.rot_from_trans,
              "range_std": range_std, "bearing_std": bearing_std, "floor_xy": floor_xy,
              "floor_rot": floor_rot}
    for name, val in values.items():
        lo, hi = SETTING_RANGES[name]
        try:
            val = float(val)
        except (TypeError, ValueError):
            raise ArgumentError(name, f"must be a number, got {val!r}") from None
        if not lo <= val <= hi:
            raise ArgumentError(name, f"must be between {lo:g} and {hi:g}, got {val:g}")
    try:
        ok = float(gate) > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ArgumentError("gate", f"must be positive, got {gate!r}")


def replay_mrclam(folder: str | Path, robot: int, **kw) -> ReplayResult:
    """Load robot ``robot`` of the MRCLAM data set in ``folder`` and :func:`replay_log` it."""
    return replay_log(load_robot(folder, robot), **kw)
