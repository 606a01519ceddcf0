"""Plain NumPy reference implementations, one filter and one leg at a time.

Written for clarity, not speed: dense matrices in landmark order, explicit Jacobians, the
Joseph-form update.  The compiled engine (:mod:`slampilot.filter`, :mod:`slampilot.rollout`)
is held to these by the tests, and the benchmark times both.
"""

from __future__ import annotations

import numpy as np

from .geometry import wrap_angle
from .motion import OdometryModel, jacobians as motion_jacobians
from .sensor import inverse, inverse_jacobians, measurement_jacobian


class ReferenceEKF:
    """Dense EKF-SLAM in landmark order (unseen landmarks have zero rows and columns)."""

    def __init__(self, n_landmarks: int, motion: OdometryModel, R, pose, pose_cov,
                 noise_scale: float = 1.0):
        D = 3 + 2 * n_landmarks
        self.mu = np.zeros(D)
        self.P = np.zeros((D, D))
        self.mu[:3] = pose
        self.P[:3, :3] = pose_cov
        self.seen = np.zeros(n_landmarks, dtype=bool)
        self.motion = motion
        self.R = np.asarray(R, dtype=float)
        self.noise_scale = noise_scale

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
        self.mu = self.mu + K @ nu
        self.mu[2] = wrap_angle(self.mu[2])
        A = np.eye(D) - K @ H
        self.P = A @ self.P @ A.T + K @ self.R @ K.T  # Joseph form
        return float(nu @ np.linalg.solve(S, nu))
