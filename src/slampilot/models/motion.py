"""Odometry motion model (paper eqs. 5-9): move forward by delta_trans, then turn by delta_rot.

The executed increment is the commanded one, scaled by a systematic bias, plus zero-mean Gaussian
noise whose std grows with the commanded motion (the general four-coefficient odometry model)::

    std_trans = a_t |delta_trans| + a_tr |delta_rot|
    std_rot   = a_r |delta_rot|   + a_rt |delta_trans|

With ``a_tr = a_rt = 0`` and no bias this is exactly the paper's model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jitcache import njit
from ..errors import ArgumentError
from .geometry import wrap, wrap_angle


@dataclass(frozen=True)
class OdometryModel:
    """Noise and bias coefficients of the odometry model.

    Parameters
    ----------
    trans, rot : float
        ``a_t`` and ``a_r``: std per unit of commanded translation / rotation.
    trans_from_rot, rot_from_trans : float
        Cross terms ``a_tr`` (m per rad) and ``a_rt`` (rad per m).
    trans_bias, rot_bias : float
        Executed mean is ``commanded * (1 + bias)``.
    """

    trans: float = 0.05
    rot: float = 0.2
    trans_from_rot: float = 0.0
    rot_from_trans: float = 0.0
    trans_bias: float = 0.0
    rot_bias: float = 0.0

    def __post_init__(self):
        for name in ("trans", "rot", "trans_from_rot", "rot_from_trans"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ArgumentError(name, f"must be a finite number >= 0, got {v!r}")
        for name in ("trans_bias", "rot_bias"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > -1):  # -1 would stop every command
                raise ArgumentError(name, f"must be a finite number > -1, got {v!r}")

    @classmethod
    def from_config(cls, noise, scale: float = 1.0) -> "OdometryModel":
        """The model of a ``[noise]`` config section, with noise std multiplied by ``scale``."""
        return cls(noise.trans * scale, noise.rot * scale, noise.trans_from_rot * scale,
                   noise.rot_from_trans * scale, noise.trans_bias, noise.rot_bias)

    def as_array(self) -> np.ndarray:
        """Coefficients in the order the compiled kernels read them."""
        return np.array([self.trans, self.rot, self.trans_from_rot, self.rot_from_trans,
                         self.trans_bias, self.rot_bias], dtype=np.float64)

    def mean(self, u):
        """Executed mean increment; ``u`` has shape (..., 2)."""
        u = np.asarray(u, dtype=float)
        return u * np.array([1.0 + self.trans_bias, 1.0 + self.rot_bias])

    def std(self, u):
        """Std of the executed increment, shape (..., 2)."""
        u = np.abs(np.asarray(u, dtype=float))
        st = self.trans * u[..., 0] + self.trans_from_rot * u[..., 1]
        sr = self.rot * u[..., 1] + self.rot_from_trans * u[..., 0]
        return np.stack([st, sr], axis=-1)

    def sample(self, u, eps):
        """Executed increment for commanded ``u`` and standard-normal draws ``eps`` (..., 2)."""
        return self.mean(u) + self.std(u) * np.asarray(eps, dtype=float)


def propagate(pose, u_exec):
    """New pose after an executed increment (eqs. 7-9).

    Parameters
    ----------
    pose : ndarray, shape (..., 3)
    u_exec : ndarray, shape (..., 2)
        (delta_trans, delta_rot) actually executed.
    """
    pose = np.asarray(pose, dtype=float)
    u_exec = np.asarray(u_exec, dtype=float)
    th = pose[..., 2]
    return np.stack([pose[..., 0] + u_exec[..., 0] * np.cos(th),
                     pose[..., 1] + u_exec[..., 0] * np.sin(th),
                     wrap_angle(th + u_exec[..., 1])], axis=-1)


def jacobians(pose, u_exec):
    """Jacobians of :func:`propagate` with respect to the pose (3x3) and the increment (3x2)."""
    th = float(pose[2])
    c, s = np.cos(th), np.sin(th)
    G = np.array([[1.0, 0.0, -u_exec[0] * s], [0.0, 1.0, u_exec[0] * c], [0.0, 0.0, 1.0]])
    V = np.array([[c, 0.0], [s, 0.0], [0.0, 1.0]])
    return G, V


# -- compiled scalar forms (same formulas), used by the filter and rollout kernels -----------------

@njit(cache=True, inline="always")
def motion_mean_std(dtrans, drot, coef):
    """(mean_trans, mean_rot, std_trans, std_rot) for a commanded increment; ``coef`` from
    :meth:`OdometryModel.as_array`."""
    at, ar = abs(dtrans), abs(drot)
    return (dtrans * (1.0 + coef[4]), drot * (1.0 + coef[5]),
            coef[0] * at + coef[2] * ar, coef[1] * ar + coef[3] * at)


@njit(cache=True, inline="always")
def move(x, y, th, dtrans, drot):
    """Eqs. 7-9 on scalars."""
    return x + dtrans * np.cos(th), y + dtrans * np.sin(th), wrap(th + drot)
