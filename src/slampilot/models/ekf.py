"""EKF-SLAM with range-bearing landmarks, as compiled kernels over plain arrays.

State layout
------------
The state of one filter is ``mu`` (D,) and ``P`` (D, D) with ``D = 3 + 2 N``: the pose, then one
2-vector per landmark *slot*.  Slots are handed out in the order landmarks are first seen, so the
part of the state that is in use is always the leading block ``[:3 + 2 * n_seen]``; every kernel
touches only that block, which keeps an update at O(n_active^2) and leaves unseen landmarks at
exactly zero.  ``slot_of[j]`` is the slot of landmark ``j`` (-1 while unseen) and
``lm_of_slot[s]`` the landmark in slot ``s``.

Many filters share the same kernels through a leading batch axis: ``mu`` (B, D), ``P`` (B, D, D),
``slot_of`` and ``lm_of_slot`` (B, N), ``n_seen`` (B,).  The rollout engine advances thousands
of such filters in parallel; :class:`EKFSLAM` is the one-filter convenience wrapper.

Loops that index arrays use unsigned indices (``np.uint64``): numba then computes no
negative-index wrap-around and LLVM vectorises the loops; the arithmetic, and so every bit of
the result, is the same.

Updates are sequential per landmark (in the order given) in the covariance form
``P - K S K^T``, computed on one triangle and mirrored, so ``P`` is exactly symmetric; the NumPy
reference (:mod:`slampilot.models.reference`) uses the Joseph form and the tests hold the two
together.

Filter kinds
------------
``ekf`` is the textbook update.  ``inekf`` (the default, ``filter.kind``) is the
right-invariant EKF update with the covariance kept in these Euclidean coordinates: the same
gain and covariance, then the correction applied through the SE_{N+1}(2) exponential (a
rotation by the heading correction of every position, pose and landmarks, plus the translation
part) and the covariance re-anchored to the moved mean, ``P <- A P A^T`` with
``A = I + c e_theta^T``.  A shared heading error rotates the whole map rigidly; the textbook
update can only stretch it along the tangent, which on the legs this project drives (full-rate
point turns before the first landmark is seen) makes it overconfident.  The prediction and the
landmark initialisation are the same for both kinds.  ``docs/consistency.md`` has the
measurements that chose it.
"""

from __future__ import annotations

import numpy as np

from .._jitcache import njit
from ..checks import is_integer
from ..config import MdpConfig
from ..errors import ArgumentError
from .geometry import wrap
from .motion import OdometryModel, motion_mean_std
from .sensor import RangeBearingSensor

# kernels ----------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def ekf_predict_upper(mu, P, n, dtrans, drot, coef, scale):
    """:func:`ekf_predict` on the upper triangle of ``P`` only (the leg kernel's storage).

    Reads and writes ``P[a, b]`` with ``a <= b`` only and leaves the lower triangle as it was.
    Every upper entry is computed by the same operations, in the same order, as in
    :func:`ekf_predict` (which mirrors it), so the two agree bit for bit.
    """
    mt, mr, st, sr = motion_mean_std(dtrans, drot, coef)
    st *= scale
    sr *= scale
    th = mu[2]
    c = np.cos(th)
    s = np.sin(th)
    mu[0] += mt * c
    mu[1] += mt * s
    mu[2] = wrap(th + mr)
    g02 = -mt * s
    g12 = mt * c
    # G P G^T with G identity plus the two theta entries: rows 0 and 1 gain g * row 2, then
    # columns 0 and 1 gain g * column 2 (read after the row pass).  Beyond column 2 only the
    # row pass touches the upper triangle.
    p22 = P[2, 2]
    p02 = P[0, 2]
    p12 = P[1, 2]
    t02 = p02 + g02 * p22
    t12 = p12 + g12 * p22
    r00 = P[0, 0] + g02 * p02
    r01 = P[0, 1] + g02 * p12
    r11 = P[1, 1] + g12 * p12
    for k in range(np.uint64(3), np.uint64(n)):  # unsigned: see the module text
        P[0, k] += g02 * P[2, k]
        P[1, k] += g12 * P[2, k]
    P[0, 2] = t02
    P[1, 2] = t12
    vt = st * st
    P[0, 0] = r00 + g02 * t02 + c * c * vt
    P[0, 1] = r01 + g12 * t02 + c * s * vt
    P[1, 1] = r11 + g12 * t12 + s * s * vt
    P[2, 2] = p22 + sr * sr


@njit(cache=True, inline="always")
def ekf_predict(mu, P, n, dtrans, drot, coef, scale):
    """Propagate one filter through a commanded odometry increment, in place.

    Parameters
    ----------
    mu : (D,) float64, P : (D, D) float64
    n : int
        Active dimension ``3 + 2 * n_seen``.
    dtrans, drot : float
        Commanded increment.
    coef : (6,) float64
        :meth:`OdometryModel.as_array` of the filter's model.
    scale : float
        Multiplier on the model's noise std (filter mismatch; 1.0 for the true model).
    """
    ekf_predict_upper(mu, P, n, dtrans, drot, coef, scale)
    for k in range(n):
        P[k, 0] = P[0, k]
    for k in range(1, n):
        P[k, 1] = P[1, k]


KINDS = ("ekf", "inekf")
"""Filter kinds (``filter.kind``): the textbook EKF update, and the right-invariant update."""

WORK_ROWS = 7
"""Rows of the scratch array (``(WORK_ROWS, D)``) of :func:`ekf_observe_ws`."""


@njit(cache=True)
def ekf_observe(mu, P, slot_of, lm_of_slot, n_seen, j, r, b, var_r, var_b, gate, invariant):
    """Fuse one range-bearing measurement of landmark ``j``, in place.

    Allocates its scratch space; hot loops call :func:`ekf_observe_ws` with a reused buffer.
    See :func:`ekf_observe_ws` for the arguments and the return value.  ``invariant`` has no
    default: numba compiles a call that leaves it out apart from one that passes it.
    """
    work = np.empty((WORK_ROWS, P.shape[0]))
    return ekf_observe_ws(mu, P, slot_of, lm_of_slot, n_seen, j, r, b, var_r, var_b, gate, work,
                          invariant)


@njit(cache=True, inline="always")
def mirror_upper(P, n):
    """Copy the upper triangle of the active block ``P[:n, :n]`` onto its lower triangle."""
    un = np.uint64(n)
    for k in range(un):
        for m in range(k + np.uint64(1), un):
            P[m, k] = P[k, m]


@njit(cache=True, inline="always")
def ekf_observe_ws(mu, P, slot_of, lm_of_slot, n_seen, j, r, b, var_r, var_b, gate, work,
                   invariant=False):
    """Fuse one range-bearing measurement of landmark ``j``, in place.

    A landmark seen for the first time is initialised from the measurement (inverse sensor model,
    with the covariance its Jacobians give) and takes the next free slot.

    Parameters
    ----------
    n_seen : (1,) int64
        Landmarks seen so far; incremented on initialisation.
    gate : float
        Reject an update whose normalised innovation squared exceeds this (``np.inf``: never).
    work : (WORK_ROWS, D) float64
        Scratch space (see :func:`ekf_observe_upper`).
    invariant : bool
        The right-invariant update (``filter.kind = "inekf"``) instead of the textbook one.

    Returns
    -------
    float
        The normalised innovation squared of the update, or -1.0 for an initialisation,
        or -2.0 for a gated (rejected) measurement.
    """
    nis = ekf_observe_upper(mu, P, slot_of, lm_of_slot, n_seen, j, r, b, var_r, var_b, gate,
                            work, invariant)
    if nis != -2.0:
        mirror_upper(P, 3 + 2 * n_seen[0])
    return nis


@njit(cache=True, inline="always")
def ekf_observe_upper(mu, P, slot_of, lm_of_slot, n_seen, j, r, b, var_r, var_b, gate, work,
                      invariant=False):
    """:func:`ekf_observe_ws` on the upper triangle of ``P`` only (the leg kernel's storage).

    Reads ``P[a, b]`` with ``a <= b`` only and writes the upper triangle (an initialisation
    also writes the new rows).  The textbook update ``P - K (P H^T)^T`` and, for the
    right-invariant kind, the re-anchoring ``A P A^T`` (``A = I + c e_2^T``, see the module
    text) are one pass over the upper triangle, row by row with contiguous inner loops: the
    updated row 2 that the re-anchoring needs is computed first.  Every entry goes through the
    same operations in the same order as the two separate passes (update, mirror, then
    re-anchoring) of the previous version, so the results are the same bit for bit.

    ``work`` (WORK_ROWS, D): rows 0 and 1 ``P H^T``, 2 and 3 the gain ``K``, 4 the mean before
    the update, 5 the anchor vector ``c``, 6 the updated row 2.
    """
    s_idx = slot_of[j]
    n = 3 + 2 * n_seen[0]
    if s_idx < 0:
        i = n
        a = mu[2] + b
        ca = np.cos(a)
        sa = np.sin(a)
        mu[i] = mu[0] + r * ca
        mu[i + 1] = mu[1] + r * sa
        # Gx = [[1, 0, -r sa], [0, 1, r ca]], Gz = [[ca, -r sa], [sa, r ca]]
        g0 = -r * sa
        g1 = r * ca
        for k in range(n):
            p1k = P[1, k] if k >= 1 else P[0, 1]
            p2k = P[2, k] if k >= 2 else P[k, 2]
            v0 = P[0, k] + g0 * p2k
            v1 = p1k + g1 * p2k
            P[i, k] = v0
            P[i + 1, k] = v1
            P[k, i] = v0
            P[k, i + 1] = v1
        # Gx Prr Gx^T from the new cross rows: P[i, 0:3] = Gx Prr.
        p00 = P[i, 0] + g0 * P[i, 2]
        p01 = P[i, 1] + g1 * P[i, 2]
        p11 = P[i + 1, 1] + g1 * P[i + 1, 2]
        # Gz R Gz^T
        rr = r * r * var_b
        p00 += ca * ca * var_r + sa * sa * rr
        p01 += ca * sa * var_r - sa * ca * rr
        p11 += sa * sa * var_r + ca * ca * rr
        P[i, i] = p00
        P[i, i + 1] = p01
        P[i + 1, i] = p01
        P[i + 1, i + 1] = p11
        slot_of[j] = n_seen[0]
        lm_of_slot[n_seen[0]] = j
        n_seen[0] += 1
        return -1.0

    i = 3 + 2 * s_idx
    dx = mu[i] - mu[0]
    dy = mu[i + 1] - mu[1]
    q = dx * dx + dy * dy
    sq = np.sqrt(q)
    # The five non-zero columns of H: 0, 1, 2, i, i+1 (each read from the upper triangle).
    h00 = -dx / sq
    h01 = -dy / sq
    h10 = dy / q
    h11 = -dx / q
    # P H^T, (n, 2), as rows 0 and 1 of work.
    un = np.uint64(n)
    one, two, ui, ui1 = np.uint64(1), np.uint64(2), np.uint64(i), np.uint64(i + 1)
    for k in range(un):
        pk0 = P[0, k]
        pk1 = P[1, k] if k >= one else P[0, 1]
        pk2 = P[2, k] if k >= two else P[k, 2]
        pki = P[k, i] if k <= ui else P[i, k]
        pki1 = P[k, i + 1] if k <= ui1 else P[i + 1, k]
        work[0, k] = h00 * (pk0 - pki) + h01 * (pk1 - pki1)
        work[1, k] = h10 * (pk0 - pki) + h11 * (pk1 - pki1) - pk2
    s00 = h00 * (work[0, 0] - work[0, i]) + h01 * (work[0, 1] - work[0, i + 1]) + var_r
    s01 = h00 * (work[1, 0] - work[1, i]) + h01 * (work[1, 1] - work[1, i + 1])
    s11 = (h10 * (work[1, 0] - work[1, i]) + h11 * (work[1, 1] - work[1, i + 1]) - work[1, 2]
           + var_b)
    det = s00 * s11 - s01 * s01
    i00 = s11 / det
    i01 = -s01 / det
    i11 = s00 / det
    nu0 = r - sq
    nu1 = wrap(b - (np.arctan2(dy, dx) - mu[2]))
    nis = nu0 * (i00 * nu0 + i01 * nu1) + nu1 * (i01 * nu0 + i11 * nu1)
    if nis > gate:
        return -2.0
    # K = P H^T S^-1 (rows 2 and 3 of work) and the mean.
    for k in range(un):
        if invariant:
            work[4, k] = mu[k]
        k0 = work[0, k] * i00 + work[1, k] * i01
        k1 = work[0, k] * i01 + work[1, k] * i11
        work[2, k] = k0
        work[3, k] = k1
        mu[k] += k0 * nu0 + k1 * nu1
    mu[2] = wrap(mu[2])
    if not invariant:
        textbook_upper(P, work, n)
        return nis
    # The right-invariant update: the mean through the exponential, the anchor vector c.
    invariant_mean(mu, n, work[4], work[5])
    # Row 2 of the textbook update (its entries (0, 2) and (1, 2) from rows 0 and 1).
    for m in range(2):
        work[6, m] = P[m, 2] - (work[2, m] * work[0, 2] + work[3, m] * work[1, 2])
    k0 = work[2, 2]
    k1 = work[3, 2]
    for m in range(np.uint64(2), un):
        work[6, m] = P[2, m] - (k0 * work[0, m] + k1 * work[1, m])
    p22 = work[6, 2]
    invariant_upper(P, work, n, p22)
    return nis


@njit(cache=True, inline="always")
def textbook_upper(P, work, n):
    """``P -= K (P H^T)^T`` on the upper triangle of the active block, ``K`` in rows 2 and 3 of
    ``work`` and ``P H^T`` in rows 0 and 1.

    Two rows at a time: each entry of the work rows is loaded once for both (the pass is bound
    by loads, not arithmetic); every entry goes through the same operations as one row at a
    time.  Loop indices are unsigned so that no negative-index wrap-around is computed and the
    inner loop runs in SIMD lanes.
    """
    k = 0
    while k + 1 < n:
        a0 = work[2, k]
        a1 = work[3, k]
        b0 = work[2, k + 1]
        b1 = work[3, k + 1]
        P[k, k] = P[k, k] - (a0 * work[0, k] + a1 * work[1, k])
        for m in range(np.uint64(k + 1), np.uint64(n)):
            w0 = work[0, m]
            w1 = work[1, m]
            P[k, m] = P[k, m] - (a0 * w0 + a1 * w1)
            P[k + 1, m] = P[k + 1, m] - (b0 * w0 + b1 * w1)
        k += 2
    if k < n:
        P[k, k] = P[k, k] - (work[2, k] * work[0, k] + work[3, k] * work[1, k])


@njit(cache=True, inline="always")
def invariant_upper(P, work, n, p22):
    """The right-invariant update's covariance pass on the upper triangle: the textbook
    update, then the re-anchoring ``A (.) A^T``, entry by entry (``work``: rows 0 and 1
    ``P H^T``, 2 and 3 ``K``, 5 the anchor vector ``c``, 6 the textbook update's row 2;
    ``p22`` its entry (2, 2)).  Two rows at a time, as :func:`textbook_upper`."""
    k = 0
    while k + 1 < n:
        a0 = work[2, k]
        a1 = work[3, k]
        ac = work[5, k]
        ap = work[6, k]
        aq = p22 * ac
        b0 = work[2, k + 1]
        b1 = work[3, k + 1]
        bc = work[5, k + 1]
        bp = work[6, k + 1]
        bq = p22 * bc
        v = P[k, k] - (a0 * work[0, k] + a1 * work[1, k])
        P[k, k] = v + ac * work[6, k] + ap * work[5, k] + aq * work[5, k]
        for m in range(np.uint64(k + 1), np.uint64(n)):
            w0 = work[0, m]
            w1 = work[1, m]
            w5 = work[5, m]
            w6 = work[6, m]
            v = P[k, m] - (a0 * w0 + a1 * w1)
            P[k, m] = v + ac * w6 + ap * w5 + aq * w5
            u = P[k + 1, m] - (b0 * w0 + b1 * w1)
            P[k + 1, m] = u + bc * w6 + bp * w5 + bq * w5
        k += 2
    if k < n:
        ac = work[5, k]
        v = P[k, k] - (work[2, k] * work[0, k] + work[3, k] * work[1, k])
        P[k, k] = v + ac * work[6, k] + work[6, k] * work[5, k] + (p22 * ac) * work[5, k]


@njit(cache=True, inline="always")
def invariant_mean(mu, n, old, c):
    """The mean of the right-invariant update, in place, and its anchor vector.

    ``mu`` (active block ``n``) holds the textbook update's mean and ``old`` the mean before
    it.  Every position ``p`` (the pose's and each landmark's) becomes
    ``R(phi) p_old + V(phi) (dp + phi J p_old)`` with ``phi`` the heading correction, ``dp``
    the textbook increment and ``J`` the rotation by +90 degrees; ``c`` (n,) receives the anchor
    vector of the covariance's re-anchoring ``P <- A P A^T``, ``A = I + c e_2^T``:
    ``c = J (p_new - p_old)`` per position, ``c[2] = 0``.
    """
    phi = wrap(mu[2] - old[2])
    cp = np.cos(phi)
    sp = np.sin(phi)
    if abs(phi) > 1e-9:
        v0 = sp / phi
        v1 = -(1.0 - cp) / phi
    else:  # the series of sin(phi)/phi and -(1 - cos(phi))/phi
        v0 = 1.0 - phi * phi / 6.0
        v1 = -phi / 2.0
    c[2] = 0.0
    a = 0
    while a < n:
        ox = old[a]
        oy = old[a + 1]
        ex = (mu[a] - ox) + phi * oy
        ey = (mu[a + 1] - oy) - phi * ox
        nx = cp * ox - sp * oy + v0 * ex + v1 * ey
        ny = sp * ox + cp * oy - v1 * ex + v0 * ey
        mu[a] = nx
        mu[a + 1] = ny
        c[a] = -(ny - oy)
        c[a + 1] = nx - ox
        a = 3 if a == 0 else a + 2


# one-filter wrapper --------------------------------------------------------------------------


class EKFSLAM:
    """One EKF-SLAM filter over ``n_landmarks`` point landmarks with known association.

    Parameters
    ----------
    n_landmarks : int
    motion : OdometryModel
        The filter's motion model.
    sensor : RangeBearingSensor
        The filter's sensor model (its noise is used; range and field of view are the caller's).
    pose : array_like, shape (3,)
        Initial pose estimate.
    pose_cov : array_like, shape (3, 3), optional
        Initial pose covariance (default: :func:`default_pose_cov`).
    gate : float, optional
        Chi-square gate on the innovation of re-observed landmarks (default: none).
    noise_scale : float, optional
        Multiplier on the motion model's std (1.0: the model as given).
    kind : {"inekf", "ekf"}
        The update (see the module text); default the right-invariant one.
    """

    def __init__(self, n_landmarks: int, motion: OdometryModel, sensor: RangeBearingSensor,
                 pose=(0.0, 0.0, 0.0), pose_cov=None, gate: float = np.inf,
                 noise_scale: float = 1.0, kind: str = "inekf"):
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
        if not is_integer(n_landmarks) or n_landmarks < 0:
            raise ArgumentError("n_landmarks", f"must be an integer >= 0, got {n_landmarks!r}")
        pose = np.asarray(pose, dtype=np.float64)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ArgumentError("pose", f"expected three finite numbers, got {pose.tolist()}")
        if pose_cov is not None:
            pose_cov = np.asarray(pose_cov, dtype=np.float64)
            if pose_cov.shape != (3, 3) or not np.all(np.isfinite(pose_cov)) or not \
                    np.allclose(pose_cov, pose_cov.T) or np.linalg.eigvalsh(pose_cov).min() < 0:
                raise ArgumentError("pose_cov", "expected a symmetric positive semi-definite "
                                                "(3, 3) matrix")
        self.kind = kind
        self.n_landmarks = int(n_landmarks)
        self.motion = motion
        self.sensor = sensor
        self.gate = float(gate)
        self.noise_scale = float(noise_scale)
        D = 3 + 2 * self.n_landmarks
        self.mu_ = np.zeros(D)
        self.P_ = np.zeros((D, D))
        self.mu_[:3] = pose
        self.P_[:3, :3] = default_pose_cov() if pose_cov is None else pose_cov
        self.slot_of_ = np.full(self.n_landmarks, -1, dtype=np.int64)
        self.lm_of_slot_ = np.full(self.n_landmarks, -1, dtype=np.int64)
        self.n_seen_ = np.zeros(1, dtype=np.int64)
        self._coef = motion.as_array()
        self._var = (sensor.range_std**2, sensor.bearing_std**2)

    @property
    def n_active(self) -> int:
        return 3 + 2 * int(self.n_seen_[0])

    def predict(self, u) -> None:
        """Propagate through a commanded increment ``u = (delta_trans, delta_rot)``."""
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (2,) or not np.all(np.isfinite(u)):
            raise ArgumentError("u", f"expected two finite numbers, got {u.tolist()}")
        ekf_predict(self.mu_, self.P_, self.n_active, float(u[0]), float(u[1]), self._coef,
                    self.noise_scale)

    def observe(self, j: int, z) -> float:
        """Fuse measurement ``z = (range, bearing)`` of landmark ``j``; see :func:`ekf_observe`."""
        if not is_integer(j):
            raise ArgumentError("j", f"must be a landmark index (an integer), got {j!r}")
        if not 0 <= j < self.n_landmarks:
            raise IndexError(f"landmark index {j} out of range 0..{self.n_landmarks - 1}")
        z = np.asarray(z, dtype=np.float64)
        if z.shape != (2,) or not np.all(np.isfinite(z)) or z[0] <= 0:
            raise ArgumentError("z", f"expected a finite range > 0 and bearing, got {z.tolist()}")
        return float(ekf_observe(self.mu_, self.P_, self.slot_of_, self.lm_of_slot_,
                                 self.n_seen_, int(j), float(z[0]), float(z[1]),
                                 self._var[0], self._var[1], self.gate,
                                 self.kind == "inekf"))

    # views in landmark order ------------------------------------------------------------------
    @property
    def pose(self) -> np.ndarray:
        return self.mu_[:3].copy()

    @property
    def pose_cov(self) -> np.ndarray:
        return self.P_[:3, :3].copy()

    @property
    def seen(self) -> np.ndarray:
        """Boolean mask (N,) of landmarks initialised so far."""
        return self.slot_of_ >= 0

    def state_permutation(self) -> np.ndarray:
        """Indices into the slot-ordered state that give landmark order (unseen: -1)."""
        return landmark_order_index(self.slot_of_)

    @property
    def mean(self) -> np.ndarray:
        """Full state (D,) in landmark order; unseen landmarks are NaN."""
        return to_landmark_order(self.mu_, self.P_, self.slot_of_)[0]

    @property
    def cov(self) -> np.ndarray:
        """Full covariance (D, D) in landmark order; rows of unseen landmarks are zero."""
        return to_landmark_order(self.mu_, self.P_, self.slot_of_)[1]

    @property
    def landmarks(self) -> np.ndarray:
        """Landmark estimates (N, 2); NaN where unseen."""
        return self.mean[3:].reshape(-1, 2)

    @property
    def landmark_covs(self) -> np.ndarray:
        """Landmark covariances (N, 2, 2); zero where unseen."""
        C = self.cov
        idx = 3 + 2 * np.arange(self.n_landmarks)
        return np.stack([C[np.ix_([i, i + 1], [i, i + 1])] for i in idx]) if len(idx) else \
            np.zeros((0, 2, 2))


def landmark_order_index(slot_of) -> np.ndarray:
    """For each landmark-order state index, the slot-order index (-1 for unseen landmarks)."""
    slot_of = np.asarray(slot_of)
    idx = np.full(3 + 2 * len(slot_of), -1, dtype=np.int64)
    idx[:3] = [0, 1, 2]
    seen = np.nonzero(slot_of >= 0)[0]
    idx[3 + 2 * seen] = 3 + 2 * slot_of[seen]
    idx[4 + 2 * seen] = 4 + 2 * slot_of[seen]
    return idx


def to_landmark_order(mu, P, slot_of):
    """Reorder one slot-ordered state into landmark order.

    Returns
    -------
    mean : (D,) ndarray, NaN for unseen landmarks
    cov : (D, D) ndarray, zero rows/columns for unseen landmarks
    """
    idx = landmark_order_index(slot_of)
    ok = idx >= 0
    mean = np.full(len(idx), np.nan)
    mean[ok] = np.asarray(mu)[idx[ok]]
    cov = np.zeros((len(idx), len(idx)))
    cov[np.ix_(ok, ok)] = np.asarray(P)[np.ix_(idx[ok], idx[ok])]
    return mean, cov


def default_pose_cov() -> np.ndarray:
    """The initial pose covariance of the config's defaults, ``diag(mdp.initial_pose_std^2)``."""
    return np.diag(np.asarray(MdpConfig().initial_pose_std) ** 2)


def filter_from_config(cfg, pose=(0.0, 0.0, 0.0), pose_cov=None) -> EKFSLAM:
    """An :class:`EKFSLAM` with the filter's models of a :class:`~slampilot.config.Config`."""
    std = np.asarray(cfg.mdp.initial_pose_std)
    return EKFSLAM(cfg.world.landmarks, OdometryModel.from_config(cfg.noise),
                   RangeBearingSensor.from_config(cfg.sensor), pose=pose,
                   pose_cov=np.diag(std**2) if pose_cov is None else pose_cov,
                   noise_scale=cfg.noise.filter_scale, kind=cfg.filter.kind)
