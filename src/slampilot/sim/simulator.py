"""The leg simulator: drives many legs at once with true motion, noisy sensing and the EKF.

This is the hot path of training and evaluation.  :class:`LegSimulator` holds what a config
fixes (actions, kernel parameters, odometry coefficients, the noise-stream length) and offers
two entry points:

* :meth:`LegSimulator.run` -- drive every pair of a :class:`~slampilot.sim.state.BatchState`
  through one leg of its :class:`~slampilot.sim.scenarios.Scenarios` and score it (the reward);
* :meth:`LegSimulator.advance` -- the one public method every backend implements: advance
  given :class:`~slampilot.sim.arrays.LegArrays` (any worlds, waypoints and noise, e.g. the
  planning oracle's noiseless model of its own map).  What a backend must honour is checked by
  :func:`slampilot.sim.contract.check_leg_simulator`.

A single leg is a batch of one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..config import Config
from ..errors import ArgumentError, SlampilotError
from ..models.follower import HAND
from ..models.metrics import uncertainty
from ..models.motion import OdometryModel
from ..models.splines import ActionSet
from . import memory
from .arrays import NO_KEYS, LegArrays, LegEvents, LegResultArrays, Recording, contiguous_int
from .kernel import run_legs_kernel
from .params import check_leg_steps, kernel_params, max_steps
from .scenarios import Scenarios
from .state import BatchState
from .threads import numba_threads


@dataclass
class LegOutcome:
    """What a batch of legs did.  Arrays have shape (B,); recordings (B, M + 1, ...)."""

    steps: np.ndarray
    failed: np.ndarray
    distance: np.ndarray
    uncertainty_before: np.ndarray
    uncertainty_after: np.ndarray
    reward: np.ndarray
    true_path: np.ndarray | None = None
    est_path: np.ndarray | None = None
    pose_covs: np.ndarray | None = None
    corridor_exit: np.ndarray | None = None  #: (B,) bool (all False when unchecked)
    collided: np.ndarray | None = None  #: (B,) bool
    deviation: np.ndarray | None = None  #: (B,) largest distance from the corridor line, m

    def path(self, b: int, which: str = "true") -> np.ndarray:
        """The recorded path of leg ``b``: (steps + 1, 3)."""
        arr = self.true_path if which == "true" else self.est_path
        if arr is None:
            raise ValueError("legs were run without record=True")
        return arr[b, : min(int(self.steps[b]), arr.shape[1] - 1) + 1]

    def steps_out_of_sight(self, landmarks: np.ndarray, sensor) -> np.ndarray:
        """(B,) steps of each recorded leg at whose end no landmark lay in range and view of
        the true pose (``sensor``: a :class:`~slampilot.models.sensor.RangeBearingSensor`;
        obstacles not considered): the steps the filter dead-reckoned.  ``landmarks`` (B, N, 2)
        are the legs' worlds.  200 legs at a time (the distances of every step to every
        landmark)."""
        if self.true_path is None:
            raise ValueError("legs were run without record=True")
        landmarks = np.asarray(landmarks, dtype=float)
        dark = np.concatenate([~sensor.any_visible(self.true_path[lo:lo + 200, 1:],
                                                   landmarks[lo:lo + 200, None])
                               for lo in range(0, len(landmarks), 200)])
        return (dark & (np.arange(dark.shape[1]) < self.steps[:, None])).sum(axis=1)


def leg_reward(before: np.ndarray, after: np.ndarray, failed: np.ndarray,
               failure_penalty: float) -> np.ndarray:
    """The reward of a leg: the decrease of the uncertainty measure, less the penalty of a
    failed leg (paper sec. IV)."""
    return before - after - failure_penalty * failed


def check_waypoints(waypoints, B: int, world_size: float) -> np.ndarray:
    """``waypoints`` as a (B, 2) float64 array of finite points within one world's width of
    the world (a leg's step cap grows with its length: a far waypoint would drive for hours).

    Raises
    ------
    SlampilotError
        Another shape, a non-finite value or a point that far out.
    """
    w = np.asarray(waypoints, dtype=np.float64)
    if w.shape != (B, 2):
        raise SlampilotError(f"waypoints: expected shape ({B}, 2), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise SlampilotError("waypoints: values must be finite")
    if np.any(w < -world_size) or np.any(w > 2 * world_size):
        raise SlampilotError(f"waypoints: must lie within {world_size:g} m of the "
                             f"{world_size:g} m world")
    return w


MAX_TANGENT_SCALE = 100.0
"""The largest tangent scale of a spline, as of the config's action set (``actions.*``)."""


def check_spline_params(spline_params, B: int) -> np.ndarray:
    """``spline_params`` as a contiguous (B, 3) float64 array of finite ``(m0, delta, m1)`` with
    tangent scales in (0, :data:`MAX_TANGENT_SCALE`] (a longer spline's step cap would let one
    leg drive for hours).

    Raises
    ------
    SlampilotError
        Another shape, a non-finite value or a tangent scale out of range.
    """
    p = np.ascontiguousarray(spline_params, dtype=np.float64)
    if p.shape != (B, 3):
        raise SlampilotError(f"spline_params: expected shape ({B}, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise SlampilotError("spline_params: values must be finite")
    if np.any(p[:, 0] <= 0) or np.any(p[:, 2] <= 0):
        raise SlampilotError("spline_params: the tangent scales m0 and m1 must be > 0")
    if np.any(p[:, 0] > MAX_TANGENT_SCALE) or np.any(p[:, 2] > MAX_TANGENT_SCALE):
        raise SlampilotError(f"spline_params: the tangent scales m0 and m1 must be at most "
                             f"{MAX_TANGENT_SCALE:g}")
    return p


@dataclass
class LegSimulator:
    """Drives batches of legs for one config with the compiled kernel.

    Parameters
    ----------
    cfg : Config
    threads : int, optional
        Numba threads for the kernel (default: numba's default, all cores).
    corridors : bool
        Check every leg's corridor (``obstacles.corridor_width``) and report exits even when
        ``obstacles.corridor_penalty`` is 0 (an exploration counts them); a penalty > 0
        checks them anyway.

    Examples
    --------
    >>> import numpy as np
    >>> from slampilot import BatchState, Config, LegSimulator, Scenarios
    >>> cfg = Config()
    >>> sim = LegSimulator(cfg)
    >>> sc = Scenarios.sample(cfg, seed=0, count=3, legs=1)
    >>> state = BatchState.fresh(cfg, sc)
    >>> out = sim.run(state, sc, leg=0, actions=np.array([-1, 0, 5]))  # hand, splines 0 and 5
    >>> out.reward.shape, bool(out.failed.any())
    ((3,), False)
    """

    cfg: Config
    threads: int | None = None
    corridors: bool = False
    actions: ActionSet = field(init=False)

    def __post_init__(self):
        if self.threads is not None and (isinstance(self.threads, bool)
                                         or not isinstance(self.threads, (int, np.integer))
                                         or self.threads < 1):
            raise ArgumentError("threads", f"must be an integer >= 1, got {self.threads!r}")
        self.actions = ActionSet.from_config(self.cfg.actions)
        self.action_params = self.actions.params
        self.params = kernel_params(self.cfg)
        if self.corridors:
            self.params = self.params._replace(
                corridor_half=float(self.cfg.obstacles.corridor_width / 2.0))
        self.coef_true = OdometryModel.from_config(self.cfg.noise).as_array()
        self.coef_filter = self.coef_true.copy()
        check_leg_steps(self.cfg)  # counter noise: no tables for the memory limit to see
        self.max_steps = max_steps(self.cfg)

    @property
    def n_actions(self) -> int:
        return len(self.action_params)

    def uncertainty(self, state: BatchState) -> np.ndarray:
        """The config's reward measure (``mdp.reward``) of every pair, (B,)."""
        kind = self.cfg.mdp.reward
        if kind == "true_error":
            return uncertainty(kind, state.pose_cov, true_error=state.true_pose_error())
        if kind == "map_uncertainty":
            return uncertainty(kind, state.pose_cov,
                               map_uncertainty_=state.map_uncertainty(self.cfg.world.size))
        return uncertainty(kind, state.pose_cov, state.map_trace())

    def run(self, state: BatchState, scenarios: Scenarios, leg: int | np.ndarray, actions,
            record: bool = False, waypoints=None, spline_params=None,
            step_limit=None) -> LegOutcome:
        """Drive every pair of ``state`` through its leg ``leg`` with the given actions.

        Parameters
        ----------
        state : BatchState
            Updated in place.
        scenarios : Scenarios
            Landmarks and noise streams (``state.scenario`` indexes them), in either layout
            (a backend that reads tables is given counter noise as tables).
        leg : int or (B,) int
            Which leg of each scenario: its noise stream, and its waypoint unless given.
        actions : (B,) int
            Spline action indices, or :data:`~slampilot.models.follower.HAND` (-1).
        record : bool
            Keep the true and estimated paths and the pose covariances of every step.
        waypoints : (B, 2), optional
            Override the scenarios' waypoints.
        spline_params : (B, 3) float, optional
            Drive leg ``b`` along the spline ``(m0, delta, m1) = spline_params[b]`` (any values,
            not only the action set's); ``actions`` must then be None.  The noise streams are
            read modulo their length, so a spline longer than any of the action set's reuses
            its leg's noise past ``max_steps``.
        step_limit : int or (B,) int, optional
            End leg ``b`` after ``step_limit[b]`` steps if it has not ended before (it then
            fails unless it arrived); the compiled engine only.  An exploration cuts a leg short
            with it.
        """
        # The kernel indexes without bounds checks: what it is given must fit, or it would
        # read and write past the arrays (a user may build or edit any of them).
        scenarios.check()
        state.check(scenarios)
        B = len(state)
        params = None
        if spline_params is not None:
            params = check_spline_params(spline_params, B)
            if actions is not None:
                raise SlampilotError("give either actions or spline_params, not both")
            if type(self).advance is not LegSimulator.advance:
                raise SlampilotError(f"{type(self).__name__}: spline parameters per leg need "
                                     f"the compiled engine")
            actions = np.arange(B)
        actions = contiguous_int(actions, B, "actions")
        n_actions = self.n_actions if params is None else B
        if np.any(actions >= n_actions) or np.any(actions < HAND):
            bad = int(actions[(actions >= self.n_actions) | (actions < HAND)][0])
            raise SlampilotError(f"action index {bad} out of range 0..{n_actions - 1} "
                                 f"(or -1 for the hand controller)")
        leg_idx = contiguous_int(leg, B, "leg")
        if np.any(leg_idx < 0) or np.any(leg_idx >= scenarios.legs):
            raise SlampilotError(f"leg index out of range 0..{scenarios.legs - 1}")
        if waypoints is None:
            waypoints = scenarios.waypoints[state.scenario, leg_idx]
        else:
            waypoints = check_waypoints(waypoints, B, self.cfg.world.size)
        # Writable and contiguous, as contiguous_int's arrays: numba types read-only arrays
        # apart, and each type would compile the kernel again.
        scen = np.require(state.scenario, requirements="CW")
        keys = NO_KEYS
        if scenarios.counter:
            if type(self).advance is LegSimulator.advance:
                keys = np.ascontiguousarray(scenarios.noise_keys, dtype=np.uint64)
            else:  # a backend that reads tables gets the same numbers as tables
                scenarios = scenarios.as_tables(self.cfg)
        legs = LegArrays(scenarios.landmarks, scen, np.require(waypoints, np.float64, "CW"),
                         actions, scenarios.eps_motion, scenarios.eps_meas, scen, leg_idx, keys)
        if step_limit is not None:
            step_limit = contiguous_int(step_limit, B, "step_limit")
            if np.any(step_limit < 0):
                raise SlampilotError(f"step_limit must be >= 0, got {int(step_limit.min())}")
        before = self.uncertainty(state)
        events = None
        if (scenarios.obstacles.shape[1] > 0 or self.params.corridor_half > 0.0
                or self.params.occlude > 0.0 or step_limit is not None):
            if type(self).advance is not LegSimulator.advance:
                raise SlampilotError(f"{type(self).__name__}: obstacles, occlusion, "
                                     f"corridors and step limits need the compiled backend "
                                     f"(LegSimulator)")
            events = LegEvents.empty(B, scenarios.obstacles, step_limit)
            res, rec = self.advance(state, legs, record=record, events=events,
                                    action_params=params)
        elif params is None:
            res, rec = self.advance(state, legs, record=record)
        else:
            res, rec = self.advance(state, legs, record=record, action_params=params)
        after = self.uncertainty(state)
        reward = leg_reward(before, after, res.failed, self.cfg.mdp.failure_penalty)
        o = self.cfg.obstacles
        if events is None:
            events = LegEvents.empty(B)
        else:
            # Only when on: a penalty of 0 leaves every reward as it was, bit for bit.
            if o.corridor_penalty > 0.0:
                reward = reward - o.corridor_penalty * events.corridor_exit
            if o.collision_penalty > 0.0:
                reward = reward - o.collision_penalty * events.collided
        out = LegOutcome(res.steps, res.failed, res.distance, before, after, reward,
                         corridor_exit=events.corridor_exit, collided=events.collided,
                         deviation=events.deviation)
        if record:
            out.true_path, out.est_path, out.pose_covs = rec
        return out

    def advance(self, state: BatchState, legs: LegArrays, record: bool = False,
                action_params: np.ndarray | None = None,
                events: LegEvents | None = None) -> tuple[LegResultArrays, Recording]:
        """Advance every pair of ``state`` through one leg; the method each backend provides.

        Parameters
        ----------
        state : BatchState
            Updated in place.
        legs : LegArrays
            Worlds, waypoints, actions and noise of the ``B`` legs (not checked here:
            :meth:`run` validates what it builds).
        record : bool
            Fill per-step recordings of ``max_steps + 1`` steps.
        action_params : (A', 3) float, optional
            The splines ``legs.actions`` index (default: the config's action set).
        events : LegEvents, optional
            The worlds' obstacles, and where the corridor exits and collisions are written
            (default: no obstacles, results dropped).  Only the compiled backend takes it.

        Returns
        -------
        results : LegResultArrays
        recording : Recording
            Zero-sized placeholders unless ``record``.
        """
        import numba

        B = len(state)
        if record:
            memory.check(memory.recording_bytes(B, self.max_steps),
                         f"recordings of {B} leg(s) of up to {self.max_steps} steps",
                         memory.STEP_KEYS)
        out = LegResultArrays(np.zeros(B, dtype=np.int64), np.zeros(B, dtype=np.bool_),
                              np.zeros(B))
        rec = Recording.empty(B, self.max_steps, record)
        if events is None:
            events = LegEvents.empty(B)
        prev = numba_threads()  # starts numba's pool, torch's thread count kept
        if self.threads is not None:
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))
        try:
            run_legs_kernel(state.arrays(), legs,
                            self.action_params if action_params is None else action_params,
                            self.params,
                            self.coef_true, self.coef_filter, out, rec, bool(record), events)
        except (ZeroDivisionError, SystemError) as exc:
            if not isinstance(exc, ZeroDivisionError) and not isinstance(
                    exc.__cause__ or exc.__context__, ZeroDivisionError):
                raise
            # The compiled filter divides by zero only when an estimate has run so far off
            # (some 1e32 m) that a landmark placed from it lies on it after rounding: a filter
            # that diverged during the leg, before the checks after a leg could see it.  The
            # batch's state is then partly driven.
            raise SlampilotError("numerical failure: a leg's filter diverged (its estimate ran "
                                 "so far that an update divided by zero); smaller noise "
                                 "(noise.*), a shorter robot.dt or milder actions keep it "
                                 "finite") from None
        finally:
            if self.threads is not None:
                numba.set_num_threads(prev)
        return out, rec
