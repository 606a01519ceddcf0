"""Driving controllers over whole trials: one call per leg, the same noise for every controller."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..checks import check_count, is_integer
from ..config import Config
from ..errors import SlampilotError
from ..models.geometry import wrap_angle
from ..models.world import inside
from ..sim.scenarios import Scenarios
from ..sim.simulator import LegOutcome, LegSimulator
from ..sim.state import BatchState
from .base import Controller


CONTINUOUS = -2
"""The action recorded for a leg whose spline parameters a continuous controller chose."""


@dataclass
class TrialResult:
    """Controllers' results on a set of trials; arrays have shape (S,) unless noted.

    ``legs`` holds one :class:`LegOutcome` per leg (with recordings when asked for), and
    ``actions`` (S, legs) the action each leg took (:data:`CONTINUOUS` where a continuous
    controller chose the spline's parameters themselves).  Beside the filter's belief (the trace
    metrics) the truth: ``pose_error_sq`` (squared position plus squared heading error, with its
    two parts), ``pose_nees`` and ``map_nees`` (per degree of freedom over the seen landmarks;
    NaN where none was seen).
    """

    controller: str
    pose_uncertainty: np.ndarray
    map_uncertainty: np.ndarray
    map_sse: np.ndarray
    path_length_m: np.ndarray
    steps: np.ndarray
    failures: np.ndarray
    reward: np.ndarray
    actions: np.ndarray
    state: BatchState
    legs: list[LegOutcome]
    pose_error_sq: np.ndarray
    position_error_sq: np.ndarray
    heading_error_sq: np.ndarray
    pose_nees: np.ndarray
    map_nees: np.ndarray
    decision_s: float = 0.0
    decisions: int = 0

    def summary(self, i: int = 0) -> dict:
        """Metrics of trial ``i`` as plain numbers (``map_nees`` None when no landmark was
        seen)."""
        mn = float(self.map_nees[i])
        return {
            "pose_uncertainty": float(self.pose_uncertainty[i]),
            "map_uncertainty": float(self.map_uncertainty[i]),
            "map_sse": float(self.map_sse[i]),
            "pose_error_sq": float(self.pose_error_sq[i]),
            "position_error_sq": float(self.position_error_sq[i]),
            "heading_error_sq": float(self.heading_error_sq[i]),
            "pose_nees": float(self.pose_nees[i]),
            "map_nees": mn if np.isfinite(mn) else None,
            "path_length_m": float(self.path_length_m[i]),
            "steps": int(self.steps[i]),
            "failures": int(self.failures[i]),
        }


def drive(sim: LegSimulator, controller: Controller, scenarios: Scenarios, legs: int | None = None,
          record: bool = False) -> TrialResult:
    """Drive ``controller`` through the first ``legs`` legs of every scenario, all in one batch.

    Every controller driven on the same ``scenarios`` sees the same landmarks and noise streams.

    Examples
    --------
    >>> from slampilot import Config, HandController, LegSimulator, Scenarios, drive
    >>> cfg = Config()
    >>> trials = Scenarios.sample(cfg, seed=0, count=5, legs=2)
    >>> res = drive(LegSimulator(cfg), HandController(), trials)
    >>> res.pose_uncertainty.shape, int(res.failures.sum())
    ((5,), 0)
    """
    if legs is None:
        legs = scenarios.legs
    elif not is_integer(legs):
        raise SlampilotError(f"legs must be an integer, got {legs!r}")
    legs = int(legs)
    if not 1 <= legs <= scenarios.legs:
        raise SlampilotError(f"legs must be between 1 and {scenarios.legs}, got {legs}")
    state = BatchState.fresh(sim.cfg, scenarios)
    S = len(scenarios)
    dist = np.zeros(S)
    steps = np.zeros(S, dtype=np.int64)
    failures = np.zeros(S, dtype=np.int64)
    reward = np.zeros(S)
    actions = np.zeros((S, legs), dtype=np.int64)
    outcomes = []
    decision_s = 0.0
    for leg in range(legs):
        t0 = time.perf_counter()
        a = np.asarray(controller.choose(sim, state, scenarios, leg, legs))
        decision_s += time.perf_counter() - t0
        if a.ndim == 2:  # a continuous controller: the spline parameters of every leg
            out = sim.run(state, scenarios, leg, None, record=record, spline_params=a)
            actions[:, leg] = CONTINUOUS
        else:
            out = sim.run(state, scenarios, leg, a, record=record)
            actions[:, leg] = a
        dist += out.distance
        steps += out.steps
        failures += out.failed
        reward += out.reward
        outcomes.append(out)
        check_diverged(state, leg, legs, f"controller {controller.name}")
    m = state.metrics(scenarios, sim.cfg.world.size)
    # map_nees is undefined (NaN) for a filter that has seen no landmark: not a failure.
    check_finite({**{k: v for k, v in m.items() if k != "map_nees"}, "path_length_m": dist,
                  "reward": reward, "map_nees": m["map_nees"][np.isfinite(m["map_nees"])
                                                            | (state.n_seen > 0)]},
                 f"controller {controller.name}")
    return TrialResult(controller.name, m["pose_uncertainty"], m["map_uncertainty"], m["map_sse"],
                       dist, steps, failures, reward, actions, state, outcomes,
                       pose_error_sq=m["pose_error_sq"], position_error_sq=m["position_error_sq"],
                       heading_error_sq=m["heading_error_sq"], pose_nees=m["pose_nees"],
                       map_nees=m["map_nees"], decision_s=decision_s, decisions=S * legs)


def check_diverged(state: BatchState, leg: int, legs: int, what: str) -> None:
    """Refuse to go on once a trial's estimate or true pose is no longer finite: an EKF whose
    estimate has drifted far from the truth can diverge within a leg, and its next decision
    (or the next leg) would only carry the NaN further.

    Raises
    ------
    SlampilotError
        Naming the first such trial and the leg.
    """
    ok = np.isfinite(state.mu[:, :3]).all(axis=1) & np.isfinite(state.true_pose).all(axis=1)
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise SlampilotError(f"numerical failure: {what}: the filter of trial {i} diverged on "
                             f"leg {leg + 1} of {legs} (its pose is no longer finite); nothing "
                             f"is reported")


def check_finite(values: dict[str, np.ndarray], what: str) -> None:
    """Refuse a result with a non-finite number: a numerical failure, never a result.

    Raises
    ------
    SlampilotError
        Naming the first non-finite metric and trial.
    """
    for name, arr in values.items():
        a = np.atleast_1d(np.asarray(arr, dtype=np.float64))
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            i = int(bad[0])
            raise SlampilotError(f"numerical failure: {what}: {name} of trial {i} is "
                                 f"{float(a[i])}; the run overflowed (too much noise for the "
                                 f"filter?), nothing is reported")


def make_trial(cfg: Config, seed: int, legs: int, start=None, waypoints=None,
               lookahead: int | None = None) -> Scenarios:
    """One trial: landmarks and noise from ``seed``; start pose and waypoints sampled or given.

    Parameters
    ----------
    cfg : Config
    seed : int
    legs : int
        Legs to drive; the trial also holds the lookahead of the last leg.
    start : (3,) array_like, optional
        ``(x, y, theta)``, inside the world; theta is wrapped to [-pi, pi).
    waypoints : (K, 2) array_like, optional
        At least ``legs`` waypoints inside the world; sampled ones pad the lookahead.
    lookahead : int, optional
        Waypoints the controllers to drive see at a decision (default: the config's).  With
        noise tables (``noise.streams = "tables"``) a larger one is another trial: the
        generator draws the waypoints before the noise (see
        :func:`~slampilot.evaluation.evaluation_scenarios`).

    Raises
    ------
    SlampilotError
        A start or waypoint outside the world, too few waypoints, or a leg no longer than the
        arrival radius.

    Examples
    --------
    >>> from slampilot import Config, make_trial
    >>> sc = make_trial(Config(), seed=3, legs=2, start=(5.0, 5.0, 0.0),
    ...                 waypoints=[(14.0, 9.0), (20.0, 20.0)])
    >>> sc.start[0].tolist(), sc.waypoints.shape
    ([5.0, 5.0, 0.0], (1, 2, 2))
    """
    if lookahead is not None:
        check_count("lookahead", lookahead)
    extra = max((cfg.lookahead if lookahead is None else int(lookahead)) - 1, 0)
    sc = Scenarios.sample(cfg, seed, 1, legs, extra_waypoints=extra)
    W = cfg.world.size
    if start is not None:
        s = np.array(start, dtype=np.float64)  # a copy: the caller's start is not changed
        if s.shape != (3,) or not np.all(np.isfinite(s)):
            raise SlampilotError(f"start: expected three finite numbers x, y, theta, got "
                                 f"{s.tolist()}")
        if not inside(s[:2], W):
            raise SlampilotError(f"start ({s[0]:g}, {s[1]:g}): outside the {W:g} m world")
        if not -np.pi <= s[2] < np.pi:
            # Headings are angles: 0.5 + 2 pi is 0.5; left as given, a large one would swallow
            # the filter's increments in rounding. (One in range is kept bit for bit.)
            s[2] = wrap_angle(s[2])
        # The truth keeps its seeded offset from the estimate (a draw from the prior).
        offset = sc.start_true[0] - sc.start[0]
        sc.start[0] = s
        sc.start_true[0] = s + offset
        sc.start_true[0, 2] = wrap_angle(sc.start_true[0, 2])
    if waypoints is not None:
        pts = np.asarray(waypoints, dtype=np.float64)
        if pts.ndim == 1 and pts.size == 2:
            pts = pts.reshape(1, 2)  # one waypoint
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise SlampilotError(f"waypoints: expected (x, y) points, shape (K, 2), got "
                                 f"{pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise SlampilotError("waypoints: values must be finite")
        if len(pts) < legs:
            raise SlampilotError(f"waypoints: {legs} legs need {legs} waypoints, got {len(pts)}")
        bad = ~inside(pts, W)
        if bad.any():
            p = pts[bad][0]
            raise SlampilotError(f"waypoints: waypoint ({p[0]:g}, {p[1]:g}) is outside the "
                                 f"{W:g} m world")
        # Pad the lookahead with the sampled ones beyond what was given.
        if len(pts) < sc.waypoints.shape[1]:
            pts = np.concatenate([pts, sc.waypoints[0, len(pts):]])
        sc.waypoints = pts[None, : sc.waypoints.shape[1]].copy()
    chain = np.concatenate([sc.start[:, :2], sc.waypoints[0, :legs]])
    gaps = np.hypot(*np.diff(chain, axis=0).T)
    radius = cfg.controller.arrival_radius
    if np.any(gaps <= radius):
        i = int(np.argmax(gaps <= radius))
        raise SlampilotError(f"zero-length leg: leg {i + 1} is {gaps[i]:.3g} m long, within the "
                             f"arrival radius {radius:g} m")
    return sc
