"""Cubic-spline actions (paper eqs. 2-4).

A spline runs from the robot's position to the next waypoint, ``t`` in [0, 1]::

    x(t) = a_x t^3 + b_x t^2 + c_x t + d_x,   y(t) likewise.

It is the cubic Hermite curve fixed by both end points and both end tangents.  The start tangent
points along the robot's heading (eq. 4); three parameters are free and make up an action: the
start tangent magnitude ``m0 L``, the arrival heading ``phi = bearing + delta`` and the arrival
tangent magnitude ``m1 L``, with ``L`` the straight-line distance to the waypoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jitcache import njit
from ..checks import is_integer
from ..errors import SlampilotError

_GL_X, _GL_W = np.polynomial.legendre.leggauss(32)
_GL_T = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


@dataclass(frozen=True)
class ActionSet:
    """The discrete set of spline actions.

    Action ``k`` has parameters ``params[k] = (m0, delta, m1)`` (multiples of L, radians,
    multiples of L), enumerated with ``m1`` fastest, then ``delta``, then ``m0``.
    """

    m0: tuple[float, ...]
    delta: tuple[float, ...]
    m1: tuple[float, ...]

    def __post_init__(self):
        # Each a non-empty sequence of finite numbers (the config's own ranges are checked
        # there): a scalar was a TypeError at len(), an empty or NaN field an empty or NaN set.
        for name in ("m0", "delta", "m1"):
            v = getattr(self, name)
            ok = isinstance(v, (tuple, list)) and len(v) > 0 and all(
                isinstance(x, (int, float, np.integer, np.floating))
                and not isinstance(x, (bool, np.bool_)) and math.isfinite(x) for x in v)
            if not ok:
                raise SlampilotError(f"ActionSet: {name} must be a non-empty sequence of "
                                     f"finite numbers, got {v!r}")

    @classmethod
    def from_config(cls, actions) -> "ActionSet":
        return cls(tuple(actions.start_tangent),
                   tuple(float(np.deg2rad(d)) for d in actions.heading_offsets_deg),
                   tuple(actions.arrival_tangent))

    def __len__(self) -> int:
        return len(self.m0) * len(self.delta) * len(self.m1)

    @property
    def params(self) -> np.ndarray:
        """Shape (A, 3): (m0, delta, m1) per action."""
        g = np.meshgrid(self.m0, self.delta, self.m1, indexing="ij")
        return np.stack([x.ravel() for x in g], axis=-1).astype(np.float64)

    def check_index(self, k: int) -> int:
        """``k`` as an action index, refused unless a whole number in range (1.7 would be
        action 1, True action 1)."""
        if not is_integer(k) or not 0 <= k < len(self):
            raise SlampilotError(f"action index {k!r} out of range 0..{len(self) - 1}")
        return int(k)

    def describe(self, k: int) -> str:
        m0, d, m1 = self.params[self.check_index(k)]
        return f"action {k}: m0={m0:g}L, delta={np.rad2deg(d):+g} deg, m1={m1:g}L"


def coefficients(pose, waypoint, params) -> np.ndarray:
    """Spline coefficients for poses, waypoints and action parameters (broadcast together).

    Parameters
    ----------
    pose : ndarray, shape (..., 3)
    waypoint : ndarray, shape (..., 2)
    params : ndarray, shape (..., 3)
        (m0, delta, m1) as in :class:`ActionSet`.

    Returns
    -------
    ndarray, shape (..., 2, 4)
        ``[[a_x, b_x, c_x, d_x], [a_y, b_y, c_y, d_y]]``.
    """
    pose = np.asarray(pose, dtype=np.float64)
    wp = np.asarray(waypoint, dtype=np.float64)
    params = np.asarray(params, dtype=np.float64)
    # The last axes exactly (3, 2, 3): broadcasting them would read a pose of [5.0] as
    # (5, 5, 5); the leading axes broadcast as documented.
    for name, a, width in (("pose", pose, 3), ("waypoint", wp, 2), ("params", params, 3)):
        if a.ndim == 0 or a.shape[-1] != width:
            raise SlampilotError(f"coefficients: {name} must have shape (..., {width}), got "
                                 f"{a.shape}")
        if not np.isfinite(a).all():
            raise SlampilotError(f"coefficients: {name} must be finite")
    try:
        lead = np.broadcast_shapes(pose.shape[:-1], wp.shape[:-1], params.shape[:-1])
    except ValueError:
        raise SlampilotError(f"coefficients: shapes {pose.shape}, {wp.shape} and "
                             f"{params.shape} do not broadcast") from None
    # Contiguous and writable (a broadcast of full shape is neither copied nor writable): one
    # compiled signature whatever the caller passes.
    P = np.require(np.broadcast_to(pose, lead + (3,)).reshape(-1, 3), np.float64, "CW")
    Wp = np.require(np.broadcast_to(wp, lead + (2,)).reshape(-1, 2), np.float64, "CW")
    A = np.require(np.broadcast_to(params, lead + (3,)).reshape(-1, 3), np.float64, "CW")
    out = np.empty((P.shape[0], 2, 4))
    if not coefficients_into(P, Wp, A, out):
        raise SlampilotError("zero-length leg: the waypoint is at the robot's position")
    return out.reshape(lead + (2, 4))


@njit(cache=True)
def coefficients_into(poses, waypoints, params, out):
    """Compiled core of :func:`coefficients` over flat arrays (M, 3), (M, 2), (M, 3) into
    ``out`` (M, 2, 4); returns False (and stops) at a zero-length leg."""
    for m in range(poses.shape[0]):
        x, y, th = poses[m, 0], poses[m, 1], poses[m, 2]
        wx, wy = waypoints[m, 0], waypoints[m, 1]
        dx = wx - x
        dy = wy - y
        L = math.hypot(dx, dy)
        if not L > 0.0:
            return False
        phi = math.atan2(dy, dx) + params[m, 1]
        t0x = params[m, 0] * L * math.cos(th)
        t0y = params[m, 0] * L * math.sin(th)
        t1x = params[m, 2] * L * math.cos(phi)
        t1y = params[m, 2] * L * math.sin(phi)
        out[m, 0, 0] = 2.0 * (x - wx) + t0x + t1x
        out[m, 1, 0] = 2.0 * (y - wy) + t0y + t1y
        out[m, 0, 1] = 3.0 * (wx - x) - 2.0 * t0x - t1x
        out[m, 1, 1] = 3.0 * (wy - y) - 2.0 * t0y - t1y
        out[m, 0, 2] = t0x
        out[m, 1, 2] = t0y
        out[m, 0, 3] = x
        out[m, 1, 3] = y
    return True


def _coef_and_t(coef, t) -> tuple[np.ndarray, np.ndarray]:
    """``coef`` (..., 2, 4) and ``t`` (M,) as float arrays, checked (einsum would take a
    (3, 4) array as three-dimensional splines)."""
    coef = np.asarray(coef, dtype=float)
    t = np.asarray(t, dtype=float)
    if coef.ndim < 2 or coef.shape[-2:] != (2, 4):
        raise SlampilotError(f"splines: coef must have shape (..., 2, 4), got {coef.shape}")
    if t.ndim != 1:
        raise SlampilotError(f"splines: t must have shape (M,), got {t.shape}")
    return coef, t


def evaluate(coef, t) -> np.ndarray:
    """Points on splines: ``coef`` (..., 2, 4), ``t`` (M,) -> (..., M, 2)."""
    coef, t = _coef_and_t(coef, t)
    basis = np.stack([t**3, t**2, t, np.ones_like(t)], axis=-1)  # (M, 4)
    return np.einsum("...cj,mj->...mc", coef, basis)


def derivative(coef, t, order: int = 1) -> np.ndarray:
    """First or second derivative w.r.t. ``t``: (..., M, 2)."""
    coef, t = _coef_and_t(coef, t)
    if order == 1:
        basis = np.stack([3 * t**2, 2 * t, np.ones_like(t), np.zeros_like(t)], axis=-1)
    elif order == 2:
        basis = np.stack([6 * t, 2 * np.ones_like(t), np.zeros_like(t), np.zeros_like(t)], axis=-1)
    else:
        raise ValueError("order must be 1 or 2")
    return np.einsum("...cj,mj->...mc", coef, basis)


def curvature(coef, t) -> np.ndarray:
    """Signed curvature (1/m) at parameters ``t``: (..., M)."""
    d1 = derivative(coef, t, 1)
    d2 = derivative(coef, t, 2)
    cross = d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]
    speed = np.hypot(d1[..., 0], d1[..., 1])
    return cross / np.maximum(speed, 1e-12) ** 3


def length(coef) -> np.ndarray:
    """Arc length (m) by 32-point Gauss-Legendre quadrature of |r'(t)|: (...,)."""
    d1 = derivative(coef, _GL_T, 1)
    return np.hypot(d1[..., 0], d1[..., 1]) @ _GL_W


MAX_ARC_POINTS = 1_000_000
"""The most points :func:`sample_arclength` returns (a spacing of 1e-300 m asked for more than
NumPy can hold)."""


def sample_arclength(coef, spacing: float, resolution: int = 512):
    """Points at (nearly) equal arc-length spacing along one spline.

    Parameters
    ----------
    coef : ndarray, shape (2, 4)
    spacing : float
        Target distance between consecutive points, m.

    Returns
    -------
    points : ndarray, shape (M, 2)
        Includes both end points.
    s : ndarray, shape (M,)
        Arc length of each point from the start.
    """
    coef = np.asarray(coef, dtype=np.float64)
    if coef.shape != (2, 4) or not np.isfinite(coef).all():
        raise SlampilotError(f"sample_arclength: coef must be finite (2, 4), got {coef.shape}")
    if isinstance(spacing, bool) or not isinstance(spacing, (int, float, np.integer,
                                                             np.floating)) \
            or not (math.isfinite(spacing) and spacing > 0):
        raise SlampilotError(f"sample_arclength: spacing must be finite and > 0, got "
                             f"{spacing!r}")
    if not is_integer(resolution) or resolution < 2:
        raise SlampilotError(f"sample_arclength: resolution must be a whole number >= 2, got "
                             f"{resolution!r}")
    t = np.linspace(0.0, 1.0, resolution)
    pts = evaluate(coef, t)
    seg = np.hypot(*np.diff(pts, axis=0).T)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    if cum[-1] / spacing > MAX_ARC_POINTS:
        raise SlampilotError(f"sample_arclength: a spacing of {spacing:g} m gives more than "
                             f"{MAX_ARC_POINTS:,} points along {cum[-1]:.3g} m")
    n = max(int(np.ceil(cum[-1] / spacing)), 1)
    s = np.linspace(0.0, cum[-1], n + 1)
    tt = np.interp(s, cum, t)
    return evaluate(coef, tt), s


# -- compiled form used by the rollout kernel ---------------------------------------------------

@njit(cache=True)
def spline_polyline(x, y, th, wx, wy, m0, delta, m1, out):
    """Sample the spline of one action at ``len(out)`` uniform parameters into ``out`` (M, 2);
    return the polyline length."""
    dx = wx - x
    dy = wy - y
    L = np.sqrt(dx * dx + dy * dy)
    phi = np.arctan2(dy, dx) + delta
    t0x = m0 * L * np.cos(th)
    t0y = m0 * L * np.sin(th)
    t1x = m1 * L * np.cos(phi)
    t1y = m1 * L * np.sin(phi)
    ax = 2.0 * (x - wx) + t0x + t1x
    ay = 2.0 * (y - wy) + t0y + t1y
    bx = 3.0 * (wx - x) - 2.0 * t0x - t1x
    by = 3.0 * (wy - y) - 2.0 * t0y - t1y
    M = out.shape[0]
    total = 0.0
    for k in range(M):
        t = k / (M - 1)
        out[k, 0] = ((ax * t + bx) * t + t0x) * t + x
        out[k, 1] = ((ay * t + by) * t + t0y) * t + y
        if k > 0:
            ex = out[k, 0] - out[k - 1, 0]
            ey = out[k, 1] - out[k - 1, 1]
            total += np.sqrt(ex * ex + ey * ey)
    return total
