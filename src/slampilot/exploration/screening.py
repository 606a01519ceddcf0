"""Screening a leg's spline action against the obstacles in the robot's map.

A learned policy chooses its spline from the pose estimate and the waypoints alone: it was
trained in empty worlds and never sees an obstacle.  Every spline starts along the robot's
heading (eq. 4), so a robot that stands beside a mapped obstacle and faces it (the start pose
of an exploration may lie 1 m from one, ``obstacles.clearance``) is driven into it by most
splines, although the corridor's centre line is clear.  Before a leg is driven, the path of the
chosen action from the start estimate to the waypoint is therefore checked against the mapped
obstacles; an action whose path comes nearer to one than

    ``explore.action_clearance + explore.clearance_sigmas * sigma``

(``sigma``: the largest standard deviation of the start estimate's position, so that a robot
that knows less where it is keeps further away), or than the hand action's path keeps when that
is less, is not driven: the controller's best allowed action is
(:meth:`~slampilot.controllers.base.Controller.choose_allowed`), and the turn-then-drive hand
action when none is.

The path (``explore.screen_path``) is by default the one the follower *drives* along the spline
in the filter's noiseless model (:func:`~slampilot.controllers.oracle.model_legs`): a spline
whose waypoint lies behind the robot doubles back in a hairpin that the follower, held to the
turn-rate limit, drives as a loop of about ``speed / max_turn_rate`` radius, which may reach an
obstacle the curve itself keeps clear of.  ``"nominal"`` screens the spline curve and compares
it with the corridor's centre line (the behaviour before).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..controllers.oracle import model_legs
from ..models.follower import HAND
from ..models.obstacles import polylines_clearance, segment_distance, segments_clearance
from ..models.splines import coefficients, evaluate

SPLINE_SAMPLES = 64
"""Points per nominal spline at which its gap to the obstacles is measured."""


@dataclass(frozen=True)
class ScreenSettings:
    """The config values screening reads: ``explore.screen_actions``,
    ``explore.action_clearance``, ``explore.clearance_sigmas``, half the corridor width and
    ``explore.screen_path``."""

    enabled: bool
    clearance: float
    sigmas: float
    half_width: float
    path: str = "driven"

    @classmethod
    def from_config(cls, cfg: Config) -> "ScreenSettings":
        return cls(enabled=cfg.explore.screen_actions, clearance=cfg.explore.action_clearance,
                   sigmas=cfg.explore.clearance_sigmas,
                   half_width=cfg.obstacles.corridor_width / 2.0, path=cfg.explore.screen_path)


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


def required_gap(s: ScreenSettings, pose_cov, hand_gap: float) -> float:
    """The gap a spline must keep: ``clearance + sigmas * sigma`` (``sigma`` the largest
    standard deviation of the position block of ``pose_cov`` (3, 3)), at most ``hand_gap`` (the
    hand action's own gap: its driven path's, or the corridor centre line's for the nominal
    screen), so that no spline is asked to keep further away than the fallback does."""
    sigma = float(np.sqrt(max(np.linalg.eigvalsh(np.asarray(pose_cov)[:2, :2])[-1], 0.0)))
    return min(s.clearance + s.sigmas * sigma, float(hand_gap))


def driven_paths(sim, state, waypoint, actions, action_params=None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The paths the follower drives from pair 0 of ``state`` to ``waypoint`` (2,) along each
    of ``actions`` (C,) (indices into ``action_params``, default the config's action set; -1 the
    hand action) in the filter's noiseless model (:func:`~slampilot.controllers.oracle.model_legs`).

    Returns
    -------
    paths : (C, M + 1, 2)
        Positions at every step, ``M`` the simulator's step cap.
    lengths : (C,) int
        Points of each path (its steps + 1).
    """
    actions = np.asarray(actions, dtype=np.int64).reshape(-1)
    C = len(actions)
    wps = np.repeat(np.asarray(waypoint, dtype=np.float64).reshape(1, 2), C, axis=0)
    _, res, rec = model_legs(sim, state, np.zeros(C, dtype=np.int64), wps, actions,
                             record=True, action_params=action_params)
    paths = rec.true_path[:, :, :2]
    return paths, np.minimum(res.steps + 1, paths.shape[1])


def path_deviations(paths, lengths, start, waypoint) -> np.ndarray:
    """Largest distance (C,) of each path (``paths`` (C, S, 2), ``lengths`` (C,) points) from
    the straight segment ``start -> waypoint`` (the corridor's centre line)."""
    d = segment_distance(paths, start, waypoint)
    d[np.arange(d.shape[1])[None, :] >= np.asarray(lengths)[:, None]] = 0.0
    return d.max(axis=1)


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
    :meth:`~slampilot.controllers.base.Controller.choose_allowed` among the actions that are
    allowed and keep to the corridor.  Returns ``(action, screened)``, ``screened`` True when
    the choice was replaced."""
    a = np.asarray(action)
    obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
    if not s.enabled or not len(obstacles) or (a.ndim == 1 and a[0] < 0):
        return action, False
    pose, cov = state.mu[0, :3], state.P[0, :3, :3]
    wp = np.asarray(waypoint, dtype=float)
    every = sim.actions.params
    if s.path == "nominal":
        params = a.reshape(1, 3) if a.ndim == 2 else every
        ok = allowed_actions(s, pose, cov, wp, params, obstacles)
        if ok[0 if a.ndim == 2 else int(a[0])]:
            return action, False
        if a.ndim == 2:  # a continuous spline is all the controller offers
            ok = allowed_actions(s, pose, cov, wp, every, obstacles)
        # What replaces it keeps to the corridor too (the policy's own choice was trained to).
        ok &= corridor_deviations(pose, wp, every) <= s.half_width
    else:
        # The hand action and the choice first: most legs pass no obstacle near enough to
        # matter, and two model legs decide them.
        own = a.reshape(1, 3) if a.ndim == 2 else None
        paths, n = driven_paths(sim, state, wp, [HAND, 0 if own is not None else int(a[0])],
                                action_params=own)
        hand_gap, gap = polylines_clearance(obstacles, paths, n)
        need = required_gap(s, cov, hand_gap)
        if gap >= need:
            return action, False
        paths, n = driven_paths(sim, state, wp, np.arange(len(every)))
        ok = polylines_clearance(obstacles, paths, n) >= need
        ok &= path_deviations(paths, n, pose[:2], wp) <= s.half_width
    return controller.choose_allowed(sim, state, scenarios, leg, legs_total, ok[None]), True
