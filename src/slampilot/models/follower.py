"""Low-level control within a leg: the P-D spline follower and the hand controller's maths.

Both act on the filter's pose *estimate* (the robot does not know its true pose) and emit one
odometry command ``(delta_trans, delta_rot)`` per time step.  The compiled step functions here
are called from the leg kernel (:mod:`slampilot.sim.kernel`); :mod:`slampilot.models.reference`
has the same logic in plain Python.

Which controller drives a leg is chosen per leg: action ``k >= 0`` is spline ``k`` of the
:class:`~slampilot.models.splines.ActionSet` followed by the P-D loop, and :data:`HAND` (-1) is
the hand controller (turn in place toward the waypoint at the maximum rate, then drive
straight).  The leg-level controllers that choose those codes are in
:mod:`slampilot.controllers`.

The compiled functions here are the kernel's primitives and check nothing, as
:meth:`~slampilot.sim.simulator.LegSimulator.advance` checks nothing: numba does no bounds
checks, so arrays that do not fit (a ``cum`` shorter than ``pts``, an index past the end)
read or write outside them.  Call them with arrays built as the kernel builds them; the
checked ways in are :meth:`~slampilot.sim.simulator.LegSimulator.run` and
:func:`~slampilot.controllers.drive`.
"""

from __future__ import annotations

import numpy as np

from .._jitcache import njit
from .geometry import wrap

HAND = -1
"""Action code of the hand controller."""

SPLINE_RESOLUTION = 256
"""Points per spline polyline (uniform in the spline parameter)."""

SEARCH_AHEAD_M = 3.0
"""The closest-point search looks this far along the spline past the last closest point (plus
the lookahead), so a spline that loops back near itself cannot make the follower skip ahead."""


@njit(cache=True)
def cumulative_length(pts, cum):
    """Cumulative chord length of polyline ``pts`` (M, 2) into ``cum`` (M,)."""
    cum[0] = 0.0
    for k in range(1, pts.shape[0]):
        dx = pts[k, 0] - pts[k - 1, 0]
        dy = pts[k, 1] - pts[k - 1, 1]
        cum[k] = cum[k - 1] + np.sqrt(dx * dx + dy * dy)


@njit(cache=True)
def closest_index(pts, cum, start, x, y, reach):
    """Index of the polyline vertex closest to (x, y) among those from ``start`` up to arc length
    ``cum[start] + reach`` (progress along the spline never goes backwards)."""
    best = start
    dx = pts[start, 0] - x
    dy = pts[start, 1] - y
    bd = dx * dx + dy * dy
    limit = cum[start] + reach
    for k in range(start + 1, pts.shape[0]):
        if cum[k] > limit:
            break
        dx = pts[k, 0] - x
        dy = pts[k, 1] - y
        d = dx * dx + dy * dy
        if d < bd:
            bd = d
            best = k
    return best


@njit(cache=True)
def point_at_length(pts, cum, start, s):
    """The point at arc length ``s`` (linear between vertices; the end point beyond the end)."""
    M = pts.shape[0]
    if s >= cum[M - 1]:
        return pts[M - 1, 0], pts[M - 1, 1]
    k = start
    while k < M - 1 and cum[k + 1] < s:
        k += 1
    seg = cum[k + 1] - cum[k]
    f = 0.0 if seg <= 0.0 else (s - cum[k]) / seg
    return (pts[k, 0] + f * (pts[k + 1, 0] - pts[k, 0]),
            pts[k, 1] + f * (pts[k + 1, 1] - pts[k, 1]))


@njit(cache=True)
def pd_turn(e, e_prev, kp, kd, max_turn):
    """P-D heading correction, clipped to the turn-rate limit."""
    u = kp * e + kd * (e - e_prev)
    if u > max_turn:
        return max_turn
    if u < -max_turn:
        return -max_turn
    return u


@njit(cache=True)
def heading_error(x, y, th, tx, ty):
    return wrap(np.arctan2(ty - y, tx - x) - th)


@njit(cache=True)
def step_cap(length, dtrans, step_factor, step_margin):
    """Steps after which a leg has failed: ``step_factor * length / dtrans + step_margin``.

    ``length`` is the planned path (the spline's polyline, or the straight line for the hand
    controller) and ``dtrans`` the distance of one time step (``robot.speed * robot.dt``).
    """
    return int(step_factor * length / dtrans) + int(step_margin)
