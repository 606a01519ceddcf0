"""The exploration loop: plan the next waypoints, drive one leg with a controller, update the
map, until the budget in metres is spent or the world is covered.

One exploration is one world (landmarks, obstacles, start pose and noise streams drawn from the
seed by :meth:`~slampilot.sim.scenarios.Scenarios.sample`, leg ``l`` driving on noise stream
``l``), so every (planner, controller) pair explored on the same seed meets the same world and
the same noise.  Each leg:

1. the planner reads the robot's belief (:class:`~slampilot.exploration.planners.MapView`) and
   returns the next k waypoints with free corridors (receding horizon: the plan is made again
   after every leg, because the map has changed; a plan whose corridors a newly found obstacle
   blocks is counted as replanned for an obstacle);
2. the controller chooses the leg's action from the estimate and the k waypoints; a spline
   that would run into (or too near) a mapped obstacle is replaced by the controller's best
   allowed action (:mod:`~slampilot.exploration.screening`);
3. the compiled engine drives the leg among the true obstacles, checking its corridor;
4. obstacles within sensor range of the true path are found, each placed in the map at its
   exact range and bearing from the estimated pose of the step that found it (so the map shares
   the estimate's frame), and the cells seen from the estimated path are marked.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..controllers.base import Controller
from ..controllers.trials import check_finite
from ..errors import ArgumentError, SlampilotError
from ..models.obstacles import segments_clearance
from ..progress import ProgressCallback, report
from ..sim.scenarios import Scenarios, check_seed
from ..sim.simulator import LegSimulator
from ..sim.state import BatchState
from .grid import CoverageGrid
from .planners import MapView, Planner
from .screening import ScreenSettings, screen_action

MAX_CELLS = 4_000_000
"""The most coverage-grid cells (``(world.size / explore.cell)^2``)."""


@dataclass
class LegFrame:
    """What one leg of an exploration drove and saw, for figures and animations."""

    plan: np.ndarray  #: (k', 2) the waypoints planned at its start (the first is driven to)
    start_estimate: np.ndarray  #: (3,)
    true_path: np.ndarray  #: (steps + 1, 3)
    est_path: np.ndarray  #: (steps + 1, 3)
    pose_covs: np.ndarray  #: (steps + 1, 3, 3)
    known_obstacles: np.ndarray  #: (K, 3) found by its end
    landmarks: np.ndarray  #: (N, 2) estimates at its end, NaN where unmapped
    landmark_covs: np.ndarray  #: (N, 2, 2) at its end, NaN where unmapped
    seen: np.ndarray  #: (H, H) bool coverage grid at its end


@dataclass
class Exploration:
    """The result of one exploration.

    ``timeline`` holds one dict per leg (the metrics after it, cumulative where a count);
    ``frames`` one :class:`LegFrame` per leg when recorded.
    """

    planner: str
    controller: str
    seed: object
    budget_m: float
    stop_reason: str
    coverage: float
    landmarks_mapped: int
    map_sse: float
    pose_error_sq: float
    pose_trace: float
    collisions: int
    corridor_exits: int
    path_length_m: float
    legs: int
    replans_for_obstacles: int
    decision_s: float
    leg_s: float
    initial_coverage: float = 0.0
    timeline: list[dict] = field(default_factory=list)
    frames: list[LegFrame] = field(default_factory=list)
    scenarios: Scenarios | None = None
    grid: CoverageGrid | None = None
    actions_screened: int = 0  #: legs whose chosen spline a mapped obstacle ruled out
    pose_nees: float = float("nan")  #: the final pose's NEES (3 dof): is the trace honest?
    pose_cov: np.ndarray | None = None  #: the final pose covariance (3, 3)
    legs_cut: int = 0  #: legs ended early when a re-observation moved the estimate

    @property
    def coverage_per_metre(self) -> float:
        return self.coverage / self.path_length_m if self.path_length_m > 0 else float("nan")

    def coverage_at(self, metres: float) -> float:
        """Coverage after ``metres`` driven, interpolated linearly between legs (from the
        coverage at the start; the last value past the end of the run)."""
        path = [0.0] + [t["path_length_m"] for t in self.timeline]
        cov = [self.initial_coverage] + [t["coverage"] for t in self.timeline]
        return float(np.interp(metres, path, cov))

    def summary(self) -> dict:
        """The JSON of ``slampilot explore``."""
        return {"planner": self.planner, "controller": self.controller,
                "seed": self.seed, "budget_m": self.budget_m, "stop_reason": self.stop_reason,
                "coverage": self.coverage, "landmarks_mapped": self.landmarks_mapped,
                "map_sse": self.map_sse, "pose_error_sq": self.pose_error_sq,
                "pose_trace": self.pose_trace, "pose_nees": self.pose_nees,
                "collisions": self.collisions,
                "corridor_exits": self.corridor_exits, "path_length_m": self.path_length_m,
                "legs": self.legs, "replans_for_obstacles": self.replans_for_obstacles,
                "actions_screened": self.actions_screened, "legs_cut": self.legs_cut,
                "decision_ms_per_leg": 1e3 * self.decision_s / max(self.legs, 1),
                "timeline": self.timeline}


def first_jump(est_path, threshold: float, world_size: float) -> int | None:
    """The step after which a leg with the estimated path ``est_path`` (S, 3) should stop: the
    first step whose estimate moves by more than ``threshold`` m (a re-observation that
    corrected it) and lands inside the world; None when no step does."""
    moved = np.hypot(*np.diff(est_path[:, :2], axis=0).T)
    # Not where the estimate lands outside the world: the map has no cells there to plan
    # from, and the leg, driven on, comes back to its waypoint inside.
    inside = np.all((est_path[1:, :2] >= 0.0) & (est_path[1:, :2] <= world_size), axis=1)
    over = np.flatnonzero((moved > threshold) & inside)
    return int(over[0]) + 1 if len(over) else None


def jump_step(sim: LegSimulator, state: BatchState, sc: Scenarios, leg: int, action,
              waypoint, threshold: float) -> int | None:
    """The step after which the next leg should stop (:func:`first_jump`), found by driving the
    leg on a copy of ``state`` (the same noise, so the leg itself drives the same steps up to
    there); None when no step does.  The estimate is what the robot knows: the leg is cut
    where the robot sees its own estimate jump, and the plan is made again from there."""
    return _probe(sim, state, sc, leg, action, waypoint, threshold)[2]


def _probe(sim, state, sc, leg, action, waypoint, threshold):
    """Leg ``leg`` driven on a copy of the one-pair ``state``: ``(copy, outcome, step limit)``."""
    probe = state.take(np.zeros(1, dtype=np.int64))
    out = sim.run(probe, sc, leg, action, record=True,
                  waypoints=np.asarray(waypoint, dtype=float)[None])
    return probe, out, first_jump(out.path(0, "est"), threshold, sim.cfg.world.size)


def drive_leg(sim: LegSimulator, state: BatchState, sc: Scenarios, leg: int, action,
              waypoint, threshold: float):
    """Drive leg ``leg`` of the one-pair ``state`` (updated in place) toward ``waypoint``,
    cut after the step :func:`first_jump` finds (``threshold`` > 0; 0: never cut).

    The leg is driven on a copy first; when it is not cut, the copy is the leg (the same noise
    and the same steps) and is kept, so only a cut leg is driven twice.  Returns the recorded
    :class:`~slampilot.sim.simulator.LegOutcome` and the step limit (None: not cut)."""
    wp = np.asarray(waypoint, dtype=float)[None]
    if threshold <= 0.0:
        return sim.run(state, sc, leg, action, record=True, waypoints=wp), None
    probe, out, limit = _probe(sim, state, sc, leg, action, waypoint, threshold)
    if limit is None:
        state.put(np.zeros(1, dtype=np.int64), probe)
        return out, None
    return sim.run(state, sc, leg, action, record=True, waypoints=wp, step_limit=[limit]), limit


def collision_legs(run: "Exploration") -> list[dict]:
    """Every collision of a recorded exploration (``explore(..., record=True)``), with what the
    estimate was doing: per colliding leg its number and action, the estimate's position error
    (estimated against true, m) at the leg's start and at its end, and the largest change of
    that error in one step (a re-observation that moved the estimate mid-leg).

    Raises
    ------
    ArgumentError
        The run was not recorded.
    """
    if len(run.frames) != len(run.timeline):
        raise ArgumentError("run", "collision_legs needs a recorded run (record=True)")
    out = []
    for row, f in zip(run.timeline, run.frames):
        if row["collided"]:
            err = f.est_path[:, :2] - f.true_path[:, :2]
            step = np.hypot(*np.diff(err, axis=0).T) if len(err) > 1 else np.zeros(1)
            out.append({"leg": row["leg"], "action": row["action"],
                        "error_start_m": float(np.hypot(*err[0])),
                        "error_end_m": float(np.hypot(*err[-1])),
                        "largest_step_change_m": float(step.max())})
    return out


def check_budget(budget_m) -> float:
    """Refuse a budget that is not a finite number > 0.

    Raises
    ------
    ArgumentError
        For the parameter ``budget_m``.
    """
    try:
        b = float(budget_m)
    except (TypeError, ValueError):
        raise ArgumentError("budget_m", f"must be a number of metres, got {budget_m!r}") \
            from None
    if not (math.isfinite(b) and b > 0):
        raise ArgumentError("budget_m", f"must be a finite number of metres > 0, got {budget_m!r}")
    return b


def find_obstacles(true_obstacles, found: np.ndarray, positions, max_range: float) -> np.ndarray:
    """Mark (in ``found``, (K,) bool) the obstacles whose edge came within ``max_range`` of
    one of ``positions`` (P, 2); returns the indices newly found."""
    return _find(true_obstacles, found, positions, max_range)[0]


def _in_range(true_obstacles, positions, max_range: float) -> np.ndarray:
    """(P, K) bool: the edge of obstacle k (``true_obstacles`` (K, 3)) lies within
    ``max_range`` of position p (``positions`` (P, 2)): what the robot senses from there."""
    d = np.asarray(true_obstacles, dtype=float).reshape(-1, 3)
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    gap = np.hypot(p[:, None, 0] - d[None, :, 0], p[:, None, 1] - d[None, :, 1]) - d[None, :, 2]
    return gap <= max_range


def _find(true_obstacles, found, positions, max_range):
    """:func:`find_obstacles`, with the index into ``positions`` where each was found."""
    if not len(found):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    near = _in_range(true_obstacles, positions, max_range)
    new = np.flatnonzero(near.any(axis=0) & ~found)
    found[new] = True
    return new, np.argmax(near[:, new], axis=0)


def last_sightings(true_obstacles, positions, max_range: float) -> tuple[np.ndarray, np.ndarray]:
    """Which obstacles (K, 3) came within ``max_range`` of one of ``positions`` (P, 2) (their
    edge did), and the last index into ``positions`` where each did (-1 for the others)."""
    near = _in_range(true_obstacles, positions, max_range)
    P, K = near.shape
    if not K or not P:
        return np.zeros(K, dtype=bool), np.full(K, -1, dtype=np.int64)
    sensed = near.any(axis=0)
    last = P - 1 - np.argmax(near[::-1], axis=0)
    return sensed, np.where(sensed, last, -1).astype(np.int64)


def map_obstacles(true_obstacles, true_poses, est_poses) -> np.ndarray:
    """Where the robot puts obstacles it senses: each disc (K, 3) seen from the true pose
    (K, 3), placed at the same range and bearing from the estimated pose (K, 3).  The map then
    shares the estimate's frame, as a real robot's does (its obstacle sensing is exact, its
    pose is not)."""
    d = np.asarray(true_obstacles, dtype=float).reshape(-1, 3)
    t = np.asarray(true_poses, dtype=float).reshape(-1, 3)
    e = np.asarray(est_poses, dtype=float).reshape(-1, 3)
    rel = d[:, :2] - t[:, :2]
    rot = e[:, 2] - t[:, 2]
    c, s_ = np.cos(rot), np.sin(rot)
    x = e[:, 0] + c * rel[:, 0] - s_ * rel[:, 1]
    y = e[:, 1] + s_ * rel[:, 0] + c * rel[:, 1]
    return np.column_stack([x, y, d[:, 2]])


def _view(state: BatchState, grid: CoverageGrid, known: np.ndarray, dead_ends) -> MapView:
    slots = state.slot_of[0]
    seen = np.flatnonzero(slots >= 0)
    s = slots[seen]
    lm = np.stack([state.mu[0, 3 + 2 * s], state.mu[0, 4 + 2 * s]], axis=-1)
    traces = state.P[0, 3 + 2 * s, 3 + 2 * s] + state.P[0, 4 + 2 * s, 4 + 2 * s]
    return MapView(state.mu[0, :3].copy(), grid, known, lm, traces,
                   np.array(dead_ends, dtype=float).reshape(-1, 2))


def _landmark_covs(state: BatchState) -> np.ndarray:
    N = state.slot_of.shape[1]
    out = np.full((N, 2, 2), np.nan)
    for j in np.flatnonzero(state.slot_of[0] >= 0):
        i = 3 + 2 * int(state.slot_of[0, j])
        out[j] = state.P[0, i:i + 2, i:i + 2]
    return out


def check_discrete(controller: Controller, spec: str | None = None) -> None:
    """Refuse a controller that chooses continuous spline parameters: screening and the leg
    cuts drive the action set's splines by index.

    Raises
    ------
    SlampilotError
        Or :class:`~slampilot.errors.ArgumentError` for ``pairs`` when ``spec`` (the
        controller as a pair names it) is given.
    """
    if not controller.continuous:
        return
    what = f"explore: controller {controller.name}" if spec is None else spec
    msg = (f"{what} chooses continuous spline parameters; exploration drives the action set's "
           f"splines (a discrete policy, hand, oracle or action:K)")
    raise SlampilotError(msg) if spec is None else ArgumentError("pairs", msg)


def explore(cfg: Config, planner: Planner, controller: Controller, budget_m: float, seed,
            record: bool = False, sim: LegSimulator | None = None,
            callback: ProgressCallback | None = None) -> Exploration:
    """Explore one seeded world until ``budget_m`` metres are driven (the leg that crosses the
    budget is finished), ``explore.coverage_goal`` is reached or no frontier is left.

    Parameters
    ----------
    cfg : Config
        The world (``[world]``, ``[obstacles]``), the robot and the exploration settings.
    planner : Planner
    controller : Controller
        E.g. ``controllers.from_spec("hand", cfg)`` or ``from_spec("policy:FILE", cfg)``.
    budget_m : float
    seed : int or list of int
        The world and its noise (the same seed: the same world for every pair).
    record : bool
        Keep a :class:`LegFrame` per leg (for figures and animations).
    sim : LegSimulator, optional
        Must check corridors (``corridors=True``); built when not given.
    callback : ProgressCallback, optional
        Progress in metres driven.

    Examples
    --------
    >>> from slampilot import Config
    >>> from slampilot.controllers import from_spec
    >>> from slampilot.exploration import explore, planner_from_name
    >>> cfg = Config().replace(obstacles={"count": 5})
    >>> run = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg),
    ...               budget_m=40.0, seed=3)
    >>> run.path_length_m >= 40.0 or run.stop_reason != "budget", 0.0 < run.coverage <= 1.0
    (True, True)
    """
    check_seed(seed)
    budget = check_budget(budget_m)
    check_discrete(controller)
    W = cfg.world.size
    if (W / cfg.explore.cell) ** 2 > MAX_CELLS:
        raise SlampilotError(f"config: explore.cell {cfg.explore.cell:g} gives more than "
                             f"{MAX_CELLS} cells over the {W:g} m world; raise explore.cell")
    sim = LegSimulator(cfg, corridors=True) if sim is None else sim
    if sim.cfg != cfg:  # the loop's strides and grid are cfg's, the legs the simulator's
        raise SlampilotError("explore: the simulator's config is not the exploration's "
                             "(LegSimulator(cfg, corridors=True) with the same cfg)")
    if sim.params.corridor_half <= 0.0:
        raise SlampilotError("explore: the simulator must check corridors "
                             "(LegSimulator(cfg, corridors=True))")
    k = max(cfg.explore.waypoints or cfg.lookahead, 1)
    # Always explore.max_legs noise streams, whatever the budget: the world (its obstacles are
    # drawn after the noise) and every leg's noise then depend on the seed alone.
    max_legs = cfg.explore.max_legs
    sc = Scenarios.sample(cfg, seed, 1, max_legs, extra_waypoints=k)
    state = BatchState.fresh(cfg, sc)
    true_obs = sc.obstacles[0]
    found = np.zeros(len(true_obs), dtype=bool)
    grid = CoverageGrid.for_world(cfg, true_obs)
    max_range = cfg.sensor.max_range
    half_w = cfg.obstacles.corridor_width / 2.0
    stride = max(1, int(cfg.explore.cell / (cfg.robot.speed * cfg.robot.dt)))
    latest_view = cfg.explore.obstacle_view == "latest"
    stop_jump = cfg.explore.stop_jump
    dtrans = cfg.robot.speed * cfg.robot.dt

    # The look from the start pose: obstacles in range, then the cells in view.
    known = np.zeros((0, 3))  # the found obstacles as the robot maps them
    row_of = np.full(len(true_obs), -1, dtype=np.int64)  # each found obstacle's row in known
    new, _ = _find(true_obs, found, state.true_pose[:, :2], max_range)
    if len(new):
        known = map_obstacles(true_obs[new], np.repeat(state.true_pose, len(new), axis=0),
                              np.repeat(state.mu[:, :3], len(new), axis=0))
        row_of[new] = np.arange(len(new))
    grid.mark_occupied(known)
    grid.mark_seen(state.mu[:, :3], known)
    initial = grid.coverage()

    timeline: list[dict] = []
    frames: list[LegFrame] = []
    path = 0.0
    collisions = exits = replans = screened = cut = 0
    screen = ScreenSettings.from_config(cfg)
    decision_s = leg_s = 0.0
    dead_ends: list[np.ndarray] = []
    stop = "max_legs"
    for leg in range(max_legs):
        if path >= budget:
            stop = "budget"
            break
        if grid.coverage() >= cfg.explore.coverage_goal:
            stop = "coverage"
            break
        view = _view(state, grid, known, dead_ends)
        t0 = time.perf_counter()
        plan = planner.plan(view, k)
        dt_plan = time.perf_counter() - t0
        if not len(plan):
            stop = "no_frontier"
            break
        wps = np.concatenate([plan, np.repeat(plan[-1:], k - len(plan), axis=0)])
        sc.waypoints[0, leg:leg + k] = wps
        t0 = time.perf_counter()
        action = controller.choose(sim, state, sc, leg, leg + k)
        action, was_screened = screen_action(screen, controller, sim, state, sc, leg, leg + k,
                                             action, known, wps[0])
        screened += was_screened
        dt_plan += time.perf_counter() - t0
        decision_s += dt_plan
        start_est = state.mu[0, :3].copy()
        t0 = time.perf_counter()
        out, limit = drive_leg(sim, state, sc, leg, action, wps[0],
                               dtrans + stop_jump if stop_jump > 0.0 else 0.0)
        leg_s += time.perf_counter() - t0
        was_cut = limit is not None and int(out.steps[0]) == limit and bool(out.failed[0]) \
            and not bool(out.collided[0])
        cut += was_cut
        true_path, est_path = out.path(0, "true"), out.path(0, "est")
        if latest_view:
            # Every obstacle in range on this leg is mapped from where the robot last had it
            # in range, where the estimate of that moment puts it: the map of the obstacles
            # follows the estimate as re-observations correct it.
            sensed, at = last_sightings(true_obs, true_path[:, :2], max_range)
            new = np.flatnonzero(sensed & ~found)
            again = np.flatnonzero(sensed & found)
            found |= sensed
            new_at, again_at = at[new], at[again]
        else:
            new, new_at = _find(true_obs, found, true_path[:, :2], max_range)
            again = np.zeros(0, dtype=np.int64)
            if out.collided[0]:
                # A bump: the robot senses the obstacles around it again from where it
                # stopped (the leg's last recorded pose: a collision ends the leg where it
                # is), and maps them, those just found too, where its estimate of now puts
                # them.
                again = np.flatnonzero(found & _in_range(true_obs, state.true_pose[:, :2],
                                                         max_range)[0])
            again_at = np.full(len(again), len(true_path) - 1, dtype=np.int64)
        if len(new):
            mapped = map_obstacles(true_obs[new], true_path[new_at], est_path[new_at])
            row_of[new] = len(known) + np.arange(len(new))
            known = np.concatenate([known, mapped])
            # The rest of the plan made at this leg's start, checked against what was found.
            rest = np.concatenate([wps[:1], plan[1:]])
            if len(rest) > 1 and np.any(segments_clearance(mapped, rest[:-1], rest[1:])
                                        <= half_w):
                replans += 1
        if len(again):
            known[row_of[again]] = map_obstacles(true_obs[again], true_path[again_at],
                                                 est_path[again_at])
            grid.occupied[:] = False
            grid.mark_occupied(known)
        elif len(new):
            grid.mark_occupied(known[row_of[new]])
        added = grid.mark_seen(np.concatenate([est_path[::stride], est_path[-1:]]), known)
        if added == 0 and not was_cut:  # a leg cut short did not try its waypoint
            dead_ends.append(wps[0].copy())
        path += float(out.distance[0])
        collided, exited = bool(out.collided[0]), bool(out.corridor_exit[0])
        collisions += collided
        exits += exited
        m = state.metrics(sc, W)
        check_finite({k_: v for k_, v in m.items() if k_ != "map_nees"},
                     f"exploration leg {leg + 1}")
        timeline.append({
            "leg": leg + 1, "waypoint": [float(v) for v in wps[0]],
            "planned": [[float(a), float(b)] for a, b in plan],
            "action": int(action[0]), "action_screened": bool(was_screened),
            "steps": int(out.steps[0]),
            "failed": bool(out.failed[0]), "cut_on_jump": bool(was_cut),
            "collided": collided, "corridor_exit": exited,
            "corridor_deviation_m": float(out.deviation[0]),
            "obstacles_found": int(found.sum()), "path_length_m": path,
            "coverage": grid.coverage(), "landmarks_mapped": int(state.n_seen[0]),
            "map_sse": float(m["map_sse"][0]), "pose_error_sq": float(m["pose_error_sq"][0]),
            "pose_trace": float(m["pose_uncertainty"][0]),
            "pose_nees": float(m["pose_nees"][0]),
            "decision_ms": 1e3 * dt_plan})
        if record:
            n = int(out.steps[0]) + 1
            frames.append(LegFrame(plan.copy(), start_est, true_path.copy(), est_path.copy(),
                                   out.pose_covs[0, :n].copy(), known.copy(),
                                   state.landmark_estimates()[0], _landmark_covs(state),
                                   grid.seen.copy()))
        report(callback, "explore", int(min(path, budget)), int(math.ceil(budget)), "m",
               note=f"coverage {grid.coverage():.0%}")
    else:
        stop = "budget" if path >= budget else "max_legs"
    report(callback, "explore", int(math.ceil(budget)), int(math.ceil(budget)), "m",
           finished=True)
    m = state.metrics(sc, W)
    return Exploration(planner.name, controller.name, seed if not isinstance(seed, np.ndarray)
                       else seed.tolist(), budget, stop, grid.coverage(), int(state.n_seen[0]),
                       float(m["map_sse"][0]), float(m["pose_error_sq"][0]),
                       float(m["pose_uncertainty"][0]), collisions, exits, path, len(timeline),
                       replans, decision_s, leg_s, initial, timeline, frames, sc, grid,
                       actions_screened=screened, pose_nees=float(m["pose_nees"][0]),
                       pose_cov=np.array(state.P[0, :3, :3]), legs_cut=cut)
