"""Range-bearing sensor with a maximum range and a field of view; known data association."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ArgumentError
from .geometry import wrap_angle


@dataclass(frozen=True)
class RangeBearingSensor:
    """Range and bearing to every landmark within ``max_range`` and the field of view.

    Parameters
    ----------
    max_range : float
        Metres.
    fov_deg : float
        Full field of view in degrees, centred on the heading (360: all around).
    range_std, bearing_std : float
        Measurement noise std (m, rad).
    min_range : float
        Metres: nearer landmarks are not measured (0: none).
    """

    max_range: float = 10.0
    fov_deg: float = 360.0
    range_std: float = 0.1
    bearing_std: float = 0.02
    min_range: float = 0.0

    def __post_init__(self):
        for name in ("max_range", "range_std", "bearing_std"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ArgumentError(name, f"must be a finite number > 0, got {v!r}")
        if not (np.isfinite(self.fov_deg) and 0 < self.fov_deg <= 360):
            raise ArgumentError("fov_deg", f"must be in (0, 360], got {self.fov_deg!r}")
        if not (np.isfinite(self.min_range) and 0 <= self.min_range < self.max_range):
            raise ArgumentError("min_range", f"must be in [0, max_range), got "
                                             f"{self.min_range!r}")

    @classmethod
    def from_config(cls, sensor) -> "RangeBearingSensor":
        return cls(sensor.max_range, sensor.fov_deg, sensor.range_std, sensor.bearing_std,
                   sensor.min_range)

    @property
    def R(self) -> np.ndarray:
        """Measurement noise covariance, shape (2, 2)."""
        return np.diag([self.range_std**2, self.bearing_std**2])

    @property
    def half_fov(self) -> float:
        return np.deg2rad(self.fov_deg) / 2.0

    def as_array(self) -> np.ndarray:
        """(max_range, half_fov, range_var, bearing_var) for the compiled kernels."""
        return np.array([self.max_range, self.half_fov, self.range_std**2, self.bearing_std**2])

    def expected(self, pose, landmarks):
        """Noise-free (range, bearing) from ``pose`` (3,) to ``landmarks`` (N, 2); shape (N, 2)."""
        pose = np.asarray(pose, dtype=float)
        d = np.asarray(landmarks, dtype=float) - pose[:2]
        return np.stack([np.hypot(d[:, 0], d[:, 1]),
                         wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - pose[2])], axis=-1)

    def visible(self, pose, landmarks):
        """Boolean mask (N,) of landmarks inside range (``min_range`` to ``max_range``) and
        field of view."""
        z = self.expected(pose, landmarks)
        return ((z[:, 0] <= self.max_range) & (z[:, 0] >= self.min_range)
                & (np.abs(z[:, 1]) <= self.half_fov + 1e-12))

    def any_visible(self, poses, landmarks) -> np.ndarray:
        """Whether any landmark is inside range and field of view of each pose (the test of
        :meth:`visible`, batched; obstacles are not considered).

        Parameters
        ----------
        poses : (..., 3)
        landmarks : (..., N, 2)
            Broadcast against ``poses``' leading axes (e.g. (B, 1, N, 2) for the (B, M, 3)
            poses of B recorded paths).

        Returns
        -------
        (...) bool
        """
        poses = np.asarray(poses, dtype=float)
        landmarks = np.asarray(landmarks, dtype=float)
        if poses.shape[-1:] != (3,) or landmarks.ndim < 2 or landmarks.shape[-1] != 2:
            raise ArgumentError("poses", f"expected poses (..., 3) and landmarks (..., N, 2), "
                                         f"got {poses.shape} and {landmarks.shape}")
        d = landmarks - poses[..., None, :2]
        rng = np.hypot(d[..., 0], d[..., 1])
        seen = (rng <= self.max_range) & (rng >= self.min_range)
        if self.fov_deg < 360.0:
            brg = wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - poses[..., None, 2])
            seen &= np.abs(brg) <= self.half_fov + 1e-12
        return seen.any(axis=-1)

    def measure(self, pose, landmarks, eps):
        """Noisy measurements given standard-normal draws ``eps`` (N, 2); bearings wrapped."""
        z = self.expected(pose, landmarks) + np.asarray(eps) * [self.range_std, self.bearing_std]
        z[:, 1] = wrap_angle(z[:, 1])
        return z


def measurement_jacobian(pose, landmark):
    """Jacobians of (range, bearing) w.r.t. the pose (2x3) and the landmark (2x2)."""
    dx, dy = landmark[0] - pose[0], landmark[1] - pose[1]
    q = dx * dx + dy * dy
    r = np.sqrt(q)
    Hp = np.array([[-dx / r, -dy / r, 0.0], [dy / q, -dx / q, -1.0]])
    Hl = np.array([[dx / r, dy / r], [-dy / q, dx / q]])
    return Hp, Hl


def inverse(pose, z):
    """Landmark position (2,) from a pose (3,) and a measurement (range, bearing)."""
    a = pose[2] + z[1]
    return np.array([pose[0] + z[0] * np.cos(a), pose[1] + z[0] * np.sin(a)])


def inverse_jacobians(pose, z):
    """Jacobians of :func:`inverse` w.r.t. the pose (2x3) and the measurement (2x2)."""
    a = pose[2] + z[1]
    c, s = np.cos(a), np.sin(a)
    Gp = np.array([[1.0, 0.0, -z[0] * s], [0.0, 1.0, z[0] * c]])
    Gz = np.array([[c, -z[0] * s], [s, z[0] * c]])
    return Gp, Gz
