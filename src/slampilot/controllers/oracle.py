"""A one-step planning oracle: tries every action in its own noiseless model of the world."""

from __future__ import annotations

import numpy as np

from ..checks import is_integer
from ..errors import InputError, SlampilotError
from ..models.follower import HAND
from ..models.metrics import map_trace, pose_trace
from ..sim.arrays import LegArrays, LegResultArrays, Recording, contiguous_int
from ..sim.simulator import LegSimulator, check_waypoints
from ..sim.state import BatchState
from .base import Controller

#: What the oracle can minimise at the waypoint: the filter's predicted pose trace (the paper's
#: reward), or the pose trace plus the seen landmarks' variances (the whole covariance's trace:
#: a candidate that re-observes mapped landmarks and tightens them scores better).
OBJECTIVES = ("trace", "map_trace")

#: Where the oracle puts the landmarks its filter has not seen yet: far outside any world, so
#: that its noiseless look-ahead never observes them (its model of the world is its own map).
FAR_AWAY = 1.0e9


# -- legs in the filter's own noiseless model ------------------------------------------------

def model_legs(sim: LegSimulator, state: BatchState, rows, waypoints, actions, *,
               unseen_at=None, record: bool = False, action_params=None
               ) -> tuple[BatchState, LegResultArrays, Recording]:
    """Drive legs in the filter's noiseless model of the world: the expected legs.

    Leg ``i`` starts from a copy of pair ``rows[i]`` of ``state`` whose true pose is its
    estimate; the world's landmarks are that filter's estimates (the unseen ones put
    :data:`FAR_AWAY`, or at ``unseen_at``), and every noise stream is zero.  The recorded true
    path of such a leg is the path the follower expects to drive (its turn-rate limit
    included), and the copy's covariance at the end is the covariance the filter expects.

    Parameters
    ----------
    sim : LegSimulator
    state : BatchState
        Not modified.
    rows : (L,) int
        The pair of ``state`` each leg starts from (repeats allowed).
    waypoints : (L, 2)
    actions : (L,) int
        Indices into ``action_params`` (default: the config's action set); -1 is the hand
        controller.
    unseen_at : (B, N, 2), optional
        Where to put the landmarks each filter has not seen (default: :data:`FAR_AWAY`).
    record : bool
        Record every step's pose (the expected paths).
    action_params : (A', 3), optional

    Returns
    -------
    state : BatchState
        The ``L`` copies after their legs.
    results : LegResultArrays
    recording : Recording
    """
    # advance indexes without bounds checks: what it is given here must fit.
    state.check()
    rows = contiguous_int(np.reshape(rows, -1), np.size(rows), "rows")
    if rows.size and (rows.min() < 0 or rows.max() >= len(state)):
        raise SlampilotError(f"rows: must be in 0..{len(state) - 1}")
    waypoints = check_waypoints(np.reshape(waypoints, (-1, 2)), len(rows), sim.cfg.world.size)
    actions = contiguous_int(actions, len(rows), "actions")
    n_actions = sim.n_actions if action_params is None else len(action_params)
    if actions.size and (actions.min() < HAND or actions.max() >= n_actions):
        raise SlampilotError(f"actions: must be in -1..{n_actions - 1}")
    used, lm_index = np.unique(rows, return_inverse=True)
    landmarks = state.landmark_estimates()[used]
    fill = FAR_AWAY if unseen_at is None else np.asarray(unseen_at, dtype=np.float64)[used]
    landmarks = np.ascontiguousarray(np.where(np.isnan(landmarks), fill, landmarks))
    N = state.slot_of.shape[1]
    cs = state.take(rows)  # copies
    cs.true_pose = cs.mu[:, :3].copy()  # never a view of mu (N = 0)
    # Zero noise: streams of length one suffice (the kernel reads them modulo their length).
    zeros = np.zeros(len(rows), dtype=np.int64)
    legs = LegArrays(landmarks, np.ascontiguousarray(lm_index, dtype=np.int64),
                     np.ascontiguousarray(waypoints), actions,
                     np.zeros((1, 1, 1, 2)), np.zeros((1, 1, 1, N, 2)), zeros, zeros)
    res, rec = sim.advance(cs, legs, record=record, action_params=action_params)
    return cs, res, rec


# -- the planning oracle ----------------------------------------------------------------------

class OracleController(Controller):
    """A one-step planning oracle: at each waypoint it tries every action in its own model.

    For each state of the batch and each candidate action (every spline action, and the hand
    controller unless ``include_hand=False``) it drives the next leg in the filter's model of the
    world, with no noise: the truth is the current estimate (a copy of the filter with
    ``true_pose := estimated pose``), the landmarks are the filter's current estimates (a
    landmark it has not seen is unknown to it and is put :data:`FAR_AWAY`, so it is never
    observed), and every noise stream is zero.  The filter then follows the *expected* path and
    its covariance is the covariance the filter expects to have at the waypoint.  The oracle
    picks the candidate with the least predicted ``objective`` at the waypoint (a candidate that
    fails to arrive in the model is only picked if all fail); ties go to the lowest action index
    (the hand controller is index -1).

    All ``B x C`` candidate legs of a batch go through the compiled kernel in one call; a batch
    too large for ``max_bytes`` of covariance copies is cut into as few calls as needed.

    Parameters
    ----------
    include_hand : bool
        Also consider the hand controller (default True, so that in its own model the oracle is
        never worse than hand).
    max_bytes : int
        Bound on the memory of the candidates' covariance matrices per kernel call.
    knows_unseen : bool
        A diagnostic variant (default False): put the landmarks the filter has not seen yet at
        their true positions, so the oracle plans with knowledge of where they are.  Seen
        landmarks stay at the filter's estimates either way.
    objective : {"trace", "map_trace"}
        What to minimise at the waypoint (:data:`OBJECTIVES`): the pose covariance's trace (the
        default, the paper's reward), or the trace of the whole covariance, pose and seen
        landmarks (``oracle:map_trace`` on the command line).
    """

    name = "oracle"

    def __init__(self, include_hand: bool = True, max_bytes: int = 1 << 30,
                 knows_unseen: bool = False, objective: str = "trace"):
        if not isinstance(objective, str) or objective not in OBJECTIVES:
            raise InputError(f"oracle objective {objective!r}: expected one of "
                             + ", ".join(OBJECTIVES))
        self.include_hand = bool(include_hand)
        self.max_bytes = int(max_bytes)
        self.knows_unseen = bool(knows_unseen)
        self.objective = objective
        if self.knows_unseen:
            self.name = "oracle_known_map"
        if objective != "trace":
            self.name = f"{self.name}:{objective}"

    def candidates(self, sim: LegSimulator) -> np.ndarray:
        """The candidate actions, in increasing index order (-1 is the hand controller)."""
        first = -1 if self.include_hand else 0
        return np.arange(first, sim.n_actions, dtype=np.int64)

    def predict(self, sim: LegSimulator, state: BatchState, waypoints,
                unseen_at=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The oracle's noiseless prediction for every state and candidate action.

        Parameters
        ----------
        sim : LegSimulator
        state : BatchState
            Not modified.
        waypoints : (B, 2)
            The target of each state's next leg.
        unseen_at : (B, N, 2), optional
            Where to put the landmarks the filter has not seen (default: :data:`FAR_AWAY`).

        Returns
        -------
        values : (B, C) float
            The predicted objective at the waypoint (the pose covariance's trace by default).
        failed : (B, C) bool
            The candidate did not arrive within its step cap in the model.
        candidates : (C,) int
            :meth:`candidates`.
        """
        cand = self.candidates(sim)
        B, C = len(state), len(cand)
        D = state.P.shape[1]
        values = np.empty((B, C))
        failed = np.zeros((B, C), dtype=np.bool_)
        if B == 0:
            return values, failed, cand
        waypoints = np.asarray(waypoints, dtype=np.float64).reshape(B, 2)
        per_call = max(1, self.max_bytes // max(1, C * D * D * 8))
        for lo in range(0, B, per_call):
            hi = min(B, lo + per_call)
            n = hi - lo
            rows = np.repeat(np.arange(lo, hi), C)
            cs, res, _ = model_legs(sim, state, rows, waypoints[rows], np.tile(cand, n),
                                    unseen_at=unseen_at)
            v = pose_trace(cs.P)
            if self.objective == "map_trace":
                v = v + map_trace(cs.P)
            values[lo:hi] = v.reshape(n, C)
            failed[lo:hi] = res.failed.reshape(n, C)
        return values, failed, cand

    @staticmethod
    def pick(values: np.ndarray, failed: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """The chosen action per row: least predicted value among the candidates that arrive
        (all of them where none does), the first (lowest index) on ties."""
        v = np.where(failed, np.inf, values)
        none_arrive = failed.all(axis=1)
        v[none_arrive] = values[none_arrive]
        return candidates[np.argmin(v, axis=1)]

    def choose(self, sim, state, scenarios, leg, legs_total):
        scenarios.check()
        state.check(scenarios)  # the scenarios' landmarks and waypoints are read per pair
        if not is_integer(leg) or not 0 <= leg < scenarios.waypoints.shape[1]:
            raise SlampilotError(f"leg: must be an integer in 0..{scenarios.waypoints.shape[1] - 1}"
                                 f", got {leg!r}")
        wps = scenarios.waypoints[state.scenario, leg]
        unseen = scenarios.landmarks[state.scenario] if self.knows_unseen else None
        return self.pick(*self.predict(sim, state, wps, unseen))
