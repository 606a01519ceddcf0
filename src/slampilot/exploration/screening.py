"""Screening a leg's spline action against the obstacles in the robot's map.

A learned policy chooses its spline from the pose estimate and the waypoints alone: it was
trained in empty worlds and never sees an obstacle.  Every spline starts along the robot's
heading (eq. 4), so a robot that stands beside a mapped obstacle and faces it (the start pose
of an exploration may lie 1 m from one, ``obstacles.clearance``) is driven into it by most
splines, although the corridor's centre line is clear.  Before a leg is driven, the nominal
spline of the chosen action (from the start estimate to the waypoint) is therefore checked
against the mapped obstacles; an action that comes nearer to one than

    ``explore.action_clearance + explore.clearance_sigmas * sigma``

(``sigma``: the largest standard deviation of the start estimate's position, so that a robot
that knows less where it is keeps further away), or than the corridor's centre line itself
keeps when that is less, is not driven: the controller's best allowed action is
(:meth:`~slampilot.controllers.base.Controller.choose_allowed`), and the turn-then-drive hand
action, which follows the centre line, when none is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..models.obstacles import segment_distance, segments_clearance
from ..models.splines import coefficients, evaluate

SPLINE_SAMPLES = 64
"""Points per nominal spline at which its gap to the obstacles is measured."""


@dataclass(frozen=True)
class ScreenSettings:
    """The config values screening reads: ``explore.screen_actions``,
    ``explore.action_clearance``, ``explore.clearance_sigmas`` and half the corridor width."""

    enabled: bool
    clearance: float
    sigmas: float
    half_width: float

    @classmethod
    def from_config(cls, cfg: Config) -> "ScreenSettings":
        return cls(enabled=cfg.explore.screen_actions, clearance=cfg.explore.action_clearance,
                   sigmas=cfg.explore.clearance_sigmas,
                   half_width=cfg.obstacles.corridor_width / 2.0)


def nominal_splines(pose, waypoint, params) -> np.ndarray:
    """Points (A, SPLINE_SAMPLES, 2) of the nominal spline of each action (``params`` (A, 3))
    from ``pose`` (3,) to ``waypoint`` (2,)."""
    p = np.asarray(params, dtype=float).reshape(-1, 3)
    return evaluate(coefficients(pose, waypoint, p), np.linspace(0.0, 1.0, SPLINE_SAMPLES))


def corridor_deviations(pose, waypoint, params) -> np.ndarray:
    """Largest distance (A,) of each action's nominal spline from the straight segment
    ``pose -> waypoint`` (the corridor's centre line)."""
    pose = np.asarray(pose, dtype=float)
    return segment_distance(nominal_splines(pose, waypoint, params), pose[:2],
                            waypoint).max(axis=1)


def spline_gaps(pose, waypoint, params, obstacles) -> np.ndarray:
    """Least gap between the nominal spline of each action and the edges of ``obstacles``.

    Parameters
    ----------
    pose : (3,)
        The start estimate.
    waypoint : (2,)
    params : (A, 3)
        ``(m0, delta, m1)`` of each action.
    obstacles : (K, 3)

    Returns
    -------
    (A,)
        Negative where the spline enters a disc; ``inf`` without obstacles.
    """
    d = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    p = np.asarray(params, dtype=float).reshape(-1, 3)
    if not len(d):
        return np.full(len(p), np.inf)
    pts = nominal_splines(pose, waypoint, p)
    gap = np.hypot(pts[..., None, 0] - d[:, 0], pts[..., None, 1] - d[:, 1]) - d[:, 2]
    return gap.min(axis=(1, 2))


def required_gap(s: ScreenSettings, pose_cov, line_gap: float) -> float:
    """The gap a spline must keep: ``clearance + sigmas * sigma`` (``sigma`` the largest
    standard deviation of the position block of ``pose_cov`` (3, 3)), at most ``line_gap`` (the
    corridor centre line's own gap, which the hand action keeps)."""
    sigma = float(np.sqrt(max(np.linalg.eigvalsh(np.asarray(pose_cov)[:2, :2])[-1], 0.0)))
    return min(s.clearance + s.sigmas * sigma, float(line_gap))


def allowed_actions(s: ScreenSettings, pose, pose_cov, waypoint, params,
                    obstacles) -> np.ndarray:
    """Mask (A,) of the actions (``params`` (A, 3)) whose nominal spline from ``pose`` to
    ``waypoint`` keeps :func:`required_gap` from every one of ``obstacles`` (K, 3)."""
    pose = np.asarray(pose, dtype=float)
    wp = np.asarray(waypoint, dtype=float)
    line = float(segments_clearance(obstacles, pose[None, :2], wp[None])[0])
    return spline_gaps(pose, wp, params, obstacles) >= required_gap(s, pose_cov, line)


def screen_action(s: ScreenSettings, controller, sim, state, scenarios, leg: int,
                  legs_total: int, action, obstacles, waypoint) -> tuple[np.ndarray, bool]:
    """The action to drive on leg ``leg`` of a one-pair exploration: ``action`` (the
    controller's choice, (1,) index or (1, 3) spline parameters) when it is allowed (or the
    hand action, or screening is off, or nothing is mapped), else the controller's
    :meth:`~slampilot.controllers.base.Controller.choose_allowed`.  Returns ``(action,
    screened)``, ``screened`` True when the choice was replaced."""
    a = np.asarray(action)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    if not s.enabled or not len(obstacles) or (a.ndim == 1 and a[0] < 0):
        return action, False
    pose, cov = state.mu[0, :3], state.P[0, :3, :3]
    params = a.reshape(1, 3) if a.ndim == 2 else sim.actions.params
    ok = allowed_actions(s, pose, cov, waypoint, params, obstacles)
    if ok[0 if a.ndim == 2 else int(a[0])]:
        return action, False
    if a.ndim == 2:  # a continuous spline is all the controller offers
        ok = allowed_actions(s, pose, cov, waypoint, sim.actions.params, obstacles)
    # What replaces it keeps to the corridor too (the policy's own choice was trained to).
    ok &= corridor_deviations(pose, waypoint, sim.actions.params) <= s.half_width
    return controller.choose_allowed(sim, state, scenarios, leg, legs_total, ok[None]), True
