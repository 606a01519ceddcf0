"""Plain NumPy reference implementations, one filter and one leg at a time.

Written for clarity, not speed: dense matrices in landmark order, explicit Jacobians, the
Joseph-form update.  The compiled engine (:mod:`slampilot.models.ekf`, :mod:`slampilot.sim.kernel`)
is held to these by the tests, and the benchmark times both.
"""

from __future__ import annotations

import numpy as np

from .follower import SEARCH_AHEAD_M, SPLINE_RESOLUTION, step_cap
from .geometry import wrap_angle
from .motion import OdometryModel, jacobians as motion_jacobians
from .sensor import inverse, inverse_jacobians, measurement_jacobian
from .splines import coefficients, evaluate


class ReferenceEKF:
    """Dense EKF-SLAM in landmark order (unseen landmarks have zero rows and columns)."""

    def __init__(self, n_landmarks: int, motion: OdometryModel, R, pose, pose_cov,
                 noise_scale: float = 1.0, kind: str = "inekf"):
        D = 3 + 2 * n_landmarks
        self.mu = np.zeros(D)
        self.P = np.zeros((D, D))
        self.mu[:3] = pose
        self.P[:3, :3] = pose_cov
        self.seen = np.zeros(n_landmarks, dtype=bool)
        self.motion = motion
        self.R = np.asarray(R, dtype=float)
        self.noise_scale = noise_scale
        self.kind = kind
        self.sensed = False

    def predict(self, u) -> None:
        u = np.asarray(u, dtype=float)
        m = self.motion.mean(u)
        st, sr = self.motion.std(u) * self.noise_scale
        G, V = motion_jacobians(self.mu[:3], m)
        th = self.mu[2]
        self.mu[0] += m[0] * np.cos(th)
        self.mu[1] += m[0] * np.sin(th)
        self.mu[2] = wrap_angle(th + m[1])
        D = len(self.mu)
        F = np.eye(D)
        F[:3, :3] = G
        Q = np.zeros((D, D))
        Q[:3, :3] = V @ np.diag([st**2, sr**2]) @ V.T
        self.P = F @ self.P @ F.T + Q

    def observe(self, j: int, z) -> float:
        z = np.asarray(z, dtype=float)
        i = 3 + 2 * j
        if not self.seen[j]:
            Gp, Gz = inverse_jacobians(self.mu[:3], z)
            self.mu[i:i + 2] = inverse(self.mu[:3], z)
            cross = Gp @ self.P[:3, :]
            self.P[i:i + 2, :] = cross
            self.P[:, i:i + 2] = cross.T
            self.P[i:i + 2, i:i + 2] = Gp @ self.P[:3, :3] @ Gp.T + Gz @ self.R @ Gz.T
            self.seen[j] = True
            return -1.0
        D = len(self.mu)
        Hp, Hl = measurement_jacobian(self.mu[:3], self.mu[i:i + 2])
        H = np.zeros((2, D))
        H[:, :3] = Hp
        H[:, i:i + 2] = Hl
        d = self.mu[i:i + 2] - self.mu[:2]
        zhat = np.array([np.hypot(*d), np.arctan2(d[1], d[0]) - self.mu[2]])
        nu = z - zhat
        nu[1] = wrap_angle(nu[1])
        S = H @ self.P @ H.T + self.R
        K = self.P @ H.T @ np.linalg.inv(S)
        old = self.mu.copy()
        self.mu = self.mu + K @ nu
        self.mu[2] = wrap_angle(self.mu[2])
        A = np.eye(D) - K @ H
        self.P = A @ self.P @ A.T + K @ self.R @ K.T  # Joseph form
        if self.kind == "inekf":
            self._invariant_correction(old)
        return float(nu @ np.linalg.solve(S, nu))

    def _invariant_correction(self, old) -> None:
        """The right-invariant form of the update just made (see :mod:`slampilot.models.ekf`):
        positions moved through the SE(2) exponential of the correction, covariance re-anchored
        with ``A = I + c e_theta^T``."""
        phi = float(wrap_angle(self.mu[2] - old[2]))
        c, s = np.cos(phi), np.sin(phi)
        if abs(phi) > 1e-9:
            V = np.array([[s / phi, -(1.0 - c) / phi], [(1.0 - c) / phi, s / phi]])
        else:
            V = np.array([[1.0 - phi * phi / 6.0, -phi / 2.0], [phi / 2.0, 1.0 - phi * phi / 6.0]])
        Rot = np.array([[c, -s], [s, c]])
        J = np.array([[0.0, -1.0], [1.0, 0.0]])
        anchor = np.zeros(len(self.mu))
        for a in [0] + [3 + 2 * j for j in np.nonzero(self.seen)[0]]:
            o = old[a:a + 2]
            new = Rot @ o + V @ ((self.mu[a:a + 2] - o) - phi * (J @ o))
            self.mu[a:a + 2] = new
            anchor[a:a + 2] = J @ (new - o)
        A = np.eye(len(self.mu))
        A[:, 2] += anchor
        self.P = A @ self.P @ A.T


# -- one leg at a time ----------------------------------------------------------------------------

def _closest_index(pts, cum, start, p, reach):
    """Same rule as the compiled follower: the closest vertex from ``start`` up to ``reach``."""
    ahead = np.nonzero(cum[start:] <= cum[start] + reach)[0] + start
    d = np.sum((pts[ahead] - p) ** 2, axis=1)
    return int(ahead[np.argmin(d)])


def _point_at_length(pts, cum, s):
    if s >= cum[-1]:
        return pts[-1]
    return np.array([np.interp(s, cum, pts[:, 0]), np.interp(s, cum, pts[:, 1])])


def _sense(cfg, pose, ekf: ReferenceEKF, landmarks, eps) -> None:
    """Measure every landmark in range and field of view of the true ``pose`` with the draws
    ``eps`` (N, 2) and fuse each into ``ekf``, in landmark order."""
    s = cfg.sensor
    d = landmarks - pose[:2]
    rng = np.hypot(d[:, 0], d[:, 1])
    brg = wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - pose[2])
    for j in range(len(landmarks)):
        if (rng[j] > s.max_range or rng[j] < s.min_range
                or abs(brg[j]) > np.deg2rad(s.fov_deg) / 2.0):
            continue
        z = np.array([rng[j] + s.range_std * eps[j, 0],
                      wrap_angle(brg[j] + s.bearing_std * eps[j, 1])])
        ekf.observe(j, z)


def run_leg(cfg, true_pose, ekf: ReferenceEKF, landmarks, waypoint, action: int,
            action_params, eps_motion, eps_meas, on_step=None):
    """Drive one leg with plain NumPy: the reference for
    :func:`slampilot.sim.kernel.run_legs_kernel`.

    Parameters
    ----------
    true_pose : (3,) ndarray
    ekf : ReferenceEKF
        Updated in place.
    landmarks : (N, 2) ndarray
    waypoint : (2,) ndarray
    action : int
        Spline action index, or -1 for the hand controller.
    action_params : (A, 3) ndarray
    eps_motion : (M, 2) ndarray; eps_meas : (M, N, 2) ndarray
        Standard-normal noise streams of this leg.
    on_step : callable, optional
        Called as ``on_step(0, true_pose, ekf)`` after the first look (or none), then as
        ``on_step(steps, true_pose, ekf)`` after every time step (``steps`` counts
        the steps taken so far), e.g. to record the leg.

    Returns
    -------
    true_pose : (3,) ndarray
    steps : int
    failed : bool
    distance : float
    """

    r, c = cfg.robot, cfg.controller
    motion = OdometryModel.from_config(cfg.noise)
    dtrans, max_turn = r.speed * r.dt, r.omega_max * r.dt
    wp = np.asarray(waypoint, dtype=float)
    M = len(eps_motion)
    pose = np.array(true_pose, dtype=float)
    if cfg.filter.sense_at_start and not ekf.sensed:
        _sense(cfg, pose, ekf, landmarks, eps_meas[M - 1])  # a fresh robot looks, then moves
    ekf.sensed = True
    if on_step is not None:
        on_step(0, pose, ekf)
    est = ekf.mu[:3].copy()
    if action >= 0:
        coef = coefficients(est, wp, action_params[action])
        pts = evaluate(coef, np.arange(SPLINE_RESOLUTION) / (SPLINE_RESOLUTION - 1))
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        total = cum[-1]
    else:
        total = float(np.hypot(*(wp - est[:2])))
    # As the kernel passes them (every KernelParams field is a float): one compiled step_cap.
    cap = step_cap(float(total), float(dtrans), float(c.step_factor), float(c.step_margin))
    idx, turning, e_prev, first, steps, dist = 0, action < 0, 0.0, True, 0, 0.0
    arrived = np.sum((est[:2] - wp) ** 2) <= c.arrival_radius**2
    while not arrived and steps < cap:
        est = ekf.mu[:3]
        if action >= 0:
            idx = _closest_index(pts, cum, idx, est[:2], c.lookahead + SEARCH_AHEAD_M)
            goal = _point_at_length(pts, cum, cum[idx] + c.lookahead)
        else:
            goal = wp
        e = float(wrap_angle(np.arctan2(goal[1] - est[1], goal[0] - est[0]) - est[2]))
        if action < 0 and turning and abs(e) <= np.deg2rad(c.turn_tolerance_deg):
            turning, first = False, True
        if action < 0 and turning:
            u = np.array([0.0, np.clip(e, -max_turn, max_turn)])
        else:
            if first:
                e_prev = e
            u = np.array([dtrans, np.clip(c.kp * e + c.kd * (e - e_prev), -max_turn, max_turn)])
        first, e_prev = False, e
        k = steps % M
        executed = motion.sample(u, eps_motion[k])
        pose = np.array([pose[0] + executed[0] * np.cos(pose[2]),
                         pose[1] + executed[0] * np.sin(pose[2]),
                         wrap_angle(pose[2] + executed[1])])
        dist += abs(executed[0])
        ekf.predict(u)
        _sense(cfg, pose, ekf, landmarks, eps_meas[k])
        steps += 1
        arrived = np.sum((ekf.mu[:2] - wp) ** 2) <= c.arrival_radius**2
        if on_step is not None:
            on_step(steps, pose, ekf)
    return pose, steps, not arrived, dist
