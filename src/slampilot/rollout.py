"""The leg simulator: drives many legs at once with true motion, noisy sensing and the EKF.

This is the hot path of training and evaluation.  One compiled kernel advances a whole batch of
legs in parallel (``numba.prange`` over legs); each leg runs its controller, the true motion with
its noise, the filter prediction, the sensing of every landmark in range and the filter updates,
step after step until it arrives or fails.  A single leg is a batch of one.

Common random numbers
---------------------
All noise comes from pre-drawn standard-normal streams owned by a :class:`Scenarios` set: for
scenario ``s`` and leg ``l``, ``eps_motion[s, l, k]`` drives the motion noise of time step ``k``
and ``eps_meas[s, l, k, j]`` the measurement of landmark ``j`` at that step.  Every controller
driven on the same scenario therefore sees the same landmarks and the same noise, so differences
between them are the controllers'.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from .config import Config
from .controllers import (HAND, SEARCH_AHEAD_M, SPLINE_RESOLUTION, closest_index,
                          cumulative_length, heading_error, pd_turn, point_at_length)
from .errors import SlampilotError
from .filter import ekf_observe_ws, ekf_predict
from .geometry import wrap
from .mdp import uncertainty
from .motion import OdometryModel, motion_mean_std
from .splines import ActionSet, coefficients, length, spline_polyline
from .world import sample_landmarks, sample_pose, sample_waypoints

# Indices into the kernel's parameter vector.
_P_DTRANS, _P_MAXTURN, _P_LOOK, _P_KP, _P_KD, _P_ARRIVE, _P_SFACTOR, _P_SMARGIN, _P_TURNTOL, \
    _P_RANGE, _P_HALFFOV, _P_RSTD, _P_BSTD, _P_VAR_R, _P_VAR_B, _P_FSCALE, _P_GATE = range(17)


def kernel_params(cfg: Config) -> np.ndarray:
    """The parameter vector of the compiled kernel for a config."""
    r, c, s = cfg.robot, cfg.controller, cfg.sensor
    return np.array([r.speed * r.dt, r.omega_max * r.dt, c.lookahead, c.kp, c.kd,
                     c.arrival_radius, c.step_factor, float(c.step_margin),
                     np.deg2rad(c.turn_tolerance_deg), s.max_range, np.deg2rad(s.fov_deg) / 2.0,
                     s.range_std, s.bearing_std, s.range_std**2, s.bearing_std**2,
                     cfg.noise.filter_scale, np.inf], dtype=np.float64)


@functools.lru_cache(maxsize=64)
def max_steps(cfg: Config) -> int:
    """Length of the noise streams of one leg: the step cap of the longest action on the longest
    leg, with room for legs that start up to twice the arrival radius beyond ``mdp.max_leg``."""
    params = ActionSet.from_config(cfg.actions).params
    rel = np.linspace(-np.pi, np.pi, 73)
    poses = np.stack([np.zeros_like(rel), np.zeros_like(rel), rel], axis=-1)
    coef = coefficients(poses[:, None, :], np.array([1.0, 0.0]), params[None, :, :])
    ratio = max(float(length(coef).max()), 1.0)
    longest = ratio * (cfg.mdp.max_leg + 2.0 * cfg.controller.arrival_radius)
    c, r = cfg.controller, cfg.robot
    return int(np.ceil(c.step_factor * longest / (r.speed * r.dt))) + c.step_margin + 1


# -- the kernel ----------------------------------------------------------------------------------

@njit(cache=True)
def _run_one_leg(b, true_pose, mu, P, slot_of, lm_of_slot, n_seen, landmarks, wx, wy, action,
                 action_params, em, ez, prm, coef_true, coef_filt, rec_true, rec_est, rec_cov,
                 record):
    """Drive leg ``b`` to its waypoint; returns (steps, failed, distance travelled)."""
    N = landmarks.shape[0]
    M = em.shape[0]
    D = P.shape[1]
    work = np.empty((D, 2))
    pts = np.empty((SPLINE_RESOLUTION, 2))
    cum = np.empty(SPLINE_RESOLUTION)
    dtrans = prm[_P_DTRANS]
    max_turn = prm[_P_MAXTURN]
    look = prm[_P_LOOK]
    kp = prm[_P_KP]
    kd = prm[_P_KD]
    r_arrive2 = prm[_P_ARRIVE] * prm[_P_ARRIVE]
    max_range = prm[_P_RANGE]
    # Slightly above max_range^2, so that rounding never drops a landmark the sqrt test keeps.
    max_range2 = max_range * max_range * (1.0 + 1e-12)
    half_fov = prm[_P_HALFFOV]
    rstd = prm[_P_RSTD]
    bstd = prm[_P_BSTD]

    ex = mu[b, 0]
    ey = mu[b, 1]
    eth = mu[b, 2]
    straight = np.sqrt((wx - ex) ** 2 + (wy - ey) ** 2)
    if action >= 0:
        total = spline_polyline(ex, ey, eth, wx, wy, action_params[action, 0],
                                action_params[action, 1], action_params[action, 2], pts)
        cumulative_length(pts, cum)
    else:
        total = straight
    cap = int(prm[_P_SFACTOR] * total / dtrans) + int(prm[_P_SMARGIN])

    idx = 0
    turning = action < 0
    e_prev = 0.0
    first = True
    steps = 0
    dist = 0.0
    arrived = (ex - wx) ** 2 + (ey - wy) ** 2 <= r_arrive2
    tx = true_pose[b, 0]
    ty = true_pose[b, 1]
    tth = true_pose[b, 2]
    if record:
        rec_true[b, 0, 0] = tx
        rec_true[b, 0, 1] = ty
        rec_true[b, 0, 2] = tth
        for q in range(3):
            rec_est[b, 0, q] = mu[b, q]
            for r_ in range(3):
                rec_cov[b, 0, q, r_] = P[b, q, r_]
    while not arrived and steps < cap:
        ex = mu[b, 0]
        ey = mu[b, 1]
        eth = mu[b, 2]
        # -- controller: one odometry command from the estimate --
        if action >= 0:
            idx = closest_index(pts, cum, idx, ex, ey, look + SEARCH_AHEAD_M)
            gx, gy = point_at_length(pts, cum, idx, cum[idx] + look)
            e = heading_error(ex, ey, eth, gx, gy)
            if first:
                e_prev = e
            u_rot = pd_turn(e, e_prev, kp, kd, max_turn)
            u_trans = dtrans
        else:
            e = heading_error(ex, ey, eth, wx, wy)
            if turning and abs(e) <= prm[_P_TURNTOL]:
                turning = False
                first = True
            if turning:
                u_rot = min(max(e, -max_turn), max_turn)
                u_trans = 0.0
            else:
                if first:
                    e_prev = e
                u_rot = pd_turn(e, e_prev, kp, kd, max_turn)
                u_trans = dtrans
        first = False
        e_prev = e
        # -- the world: true motion with noise (streams are periodic past their length) --
        k = steps % M
        mt, mr, st, sr = motion_mean_std(u_trans, u_rot, coef_true)
        at = mt + st * em[k, 0]
        ar = mr + sr * em[k, 1]
        tx += at * np.cos(tth)
        ty += at * np.sin(tth)
        tth = wrap(tth + ar)
        dist += abs(at)
        # -- the filter --
        n = 3 + 2 * n_seen[b]
        ekf_predict(mu[b], P[b], n, u_trans, u_rot, coef_filt, prm[_P_FSCALE])
        for j in range(N):
            dx = landmarks[j, 0] - tx
            dy = landmarks[j, 1] - ty
            q = dx * dx + dy * dy
            if q > max_range2:  # most landmarks are out of range: skip their sqrt
                continue
            rng = np.sqrt(q)
            if rng > max_range:
                continue
            brg = wrap(np.arctan2(dy, dx) - tth)
            if abs(brg) > half_fov:
                continue
            zr = rng + rstd * ez[k, j, 0]
            zb = wrap(brg + bstd * ez[k, j, 1])
            ekf_observe_ws(mu[b], P[b], slot_of[b], lm_of_slot[b], n_seen[b:b + 1], j, zr, zb,
                           prm[_P_VAR_R], prm[_P_VAR_B], prm[_P_GATE], work)
        steps += 1
        ex = mu[b, 0]
        ey = mu[b, 1]
        arrived = (ex - wx) ** 2 + (ey - wy) ** 2 <= r_arrive2
        if record and steps < rec_true.shape[1]:
            rec_true[b, steps, 0] = tx
            rec_true[b, steps, 1] = ty
            rec_true[b, steps, 2] = tth
            for q in range(3):
                rec_est[b, steps, q] = mu[b, q]
                for r_ in range(3):
                    rec_cov[b, steps, q, r_] = P[b, q, r_]
    true_pose[b, 0] = tx
    true_pose[b, 1] = ty
    true_pose[b, 2] = tth
    return steps, not arrived, dist


@njit(parallel=True, cache=True)
def run_legs_kernel(true_pose, mu, P, slot_of, lm_of_slot, n_seen, landmarks, lm_index,
                    waypoints, actions, action_params, eps_motion, eps_meas, noise_index,
                    leg_index, prm, coef_true, coef_filt, steps_out, failed_out, dist_out,
                    rec_true, rec_est, rec_cov, record):
    """Advance every leg of a batch, in parallel.  Shapes: ``B`` legs, ``D = 3 + 2N``.

    Parameters
    ----------
    true_pose : (B, 3); mu : (B, D); P : (B, D, D); slot_of, lm_of_slot : (B, N); n_seen : (B,)
        The batch state, updated in place.
    landmarks : (S, N, 2) true landmark sets; lm_index : (B,) which one each leg lives in.
    waypoints : (B, 2); actions : (B,) int (-1: hand controller); action_params : (A, 3)
    eps_motion : (S2, L, M, 2); eps_meas : (S2, L, M, N, 2)
        Noise streams; leg ``b`` uses ``[noise_index[b], leg_index[b]]``.
    prm : kernel_params(); coef_true, coef_filt : (6,) odometry coefficients
    steps_out, failed_out, dist_out : (B,) outputs
    rec_true, rec_est : (B or 1, M + 1, 3); rec_cov : (B or 1, M + 1, 3, 3); record : bool
    """
    for b in prange(true_pose.shape[0]):
        s, f, d = _run_one_leg(b, true_pose, mu, P, slot_of, lm_of_slot, n_seen,
                               landmarks[lm_index[b]], waypoints[b, 0], waypoints[b, 1],
                               actions[b], action_params,
                               eps_motion[noise_index[b], leg_index[b]],
                               eps_meas[noise_index[b], leg_index[b]], prm, coef_true, coef_filt,
                               rec_true, rec_est, rec_cov, record)
        steps_out[b] = s
        failed_out[b] = f
        dist_out[b] = d


# -- scenarios and batch state -----------------------------------------------------------------

@dataclass
class Scenarios:
    """Trials to drive: landmarks, start poses, waypoints and the noise streams of every leg.

    Attributes
    ----------
    landmarks : (S, N, 2)
    start : (S, 3)
    waypoints : (S, K, 2)
        ``K >= legs``: leg ``l`` drives to waypoint ``l``; later ones are the lookahead.
    eps_motion : (S, legs, M, 2)
    eps_meas : (S, legs, M, N, 2)
    """

    landmarks: np.ndarray
    start: np.ndarray
    waypoints: np.ndarray
    eps_motion: np.ndarray
    eps_meas: np.ndarray

    def __len__(self) -> int:
        return len(self.start)

    @property
    def legs(self) -> int:
        return self.eps_motion.shape[1]

    @classmethod
    def sample(cls, cfg: Config, seed, count: int, legs: int, extra_waypoints: int = 0,
               n_landmarks: int | None = None) -> "Scenarios":
        """Draw ``count`` scenarios; scenario ``i`` depends only on ``seed`` and ``i``.

        Parameters
        ----------
        seed : int, numpy.random.SeedSequence or numpy.random.Generator
            Each scenario gets its own child stream, so a scenario does not depend on how many
            others are drawn with it.
        legs : int
            Legs with noise streams.
        extra_waypoints : int
            Waypoints beyond ``legs`` (the lookahead of the last leg).
        """
        if isinstance(seed, np.random.Generator):
            children = seed.spawn(count)
        else:
            ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
            children = [np.random.default_rng(c) for c in ss.spawn(count)]
        return cls.from_generators(cfg, children, legs, extra_waypoints, n_landmarks)

    @classmethod
    def from_generators(cls, cfg: Config, rngs, legs: int, extra_waypoints: int = 0,
                        n_landmarks: int | None = None) -> "Scenarios":
        N = cfg.world.landmarks if n_landmarks is None else n_landmarks
        W = cfg.world.size
        M = max_steps(cfg)
        S = len(rngs)
        lm = np.empty((S, N, 2))
        start = np.empty((S, 3))
        wps = np.empty((S, legs + extra_waypoints, 2))
        em = np.empty((S, legs, M, 2))
        ez = np.empty((S, legs, M, N, 2))
        for i, rng in enumerate(rngs):
            lm[i] = sample_landmarks(rng, N, W)
            start[i] = sample_pose(rng, W)
            wps[i] = sample_waypoints(rng, start[i], legs + extra_waypoints, cfg.mdp.min_leg,
                                      cfg.mdp.max_leg, W)
            em[i] = rng.standard_normal((legs, M, 2))
            ez[i] = rng.standard_normal((legs, M, N, 2))
        return cls(lm, start, wps, em, ez)

    def subset(self, idx) -> "Scenarios":
        idx = np.asarray(idx)
        return Scenarios(self.landmarks[idx], self.start[idx], self.waypoints[idx],
                         self.eps_motion[idx], self.eps_meas[idx])


@dataclass
class BatchState:
    """The state of ``B`` robot-plus-filter pairs (see :mod:`slampilot.filter` for the layout).

    ``scenario[b]`` is the scenario that pair ``b`` lives in (its landmarks and noise streams).
    """

    true_pose: np.ndarray
    mu: np.ndarray
    P: np.ndarray
    slot_of: np.ndarray
    lm_of_slot: np.ndarray
    n_seen: np.ndarray
    scenario: np.ndarray

    def __len__(self) -> int:
        return len(self.true_pose)

    @classmethod
    def fresh(cls, cfg: Config, scenarios: Scenarios, scenario_index=None) -> "BatchState":
        """New filters at the scenarios' start poses with the initial pose covariance."""
        idx = np.arange(len(scenarios)) if scenario_index is None else np.asarray(scenario_index)
        B = len(idx)
        N = scenarios.landmarks.shape[1]
        D = 3 + 2 * N
        start = scenarios.start[idx]
        mu = np.zeros((B, D))
        mu[:, :3] = start
        P = np.zeros((B, D, D))
        P[:, :3, :3] = np.diag(np.asarray(cfg.mdp.initial_pose_std) ** 2)
        return cls(start.copy(), mu, P, np.full((B, N), -1, dtype=np.int64),
                   np.full((B, N), -1, dtype=np.int64), np.zeros(B, dtype=np.int64),
                   idx.astype(np.int64))

    def take(self, idx) -> "BatchState":
        """A copy of the pairs ``idx`` (repeats allowed: one state, many actions)."""
        idx = np.asarray(idx)
        return BatchState(self.true_pose[idx], self.mu[idx], self.P[idx], self.slot_of[idx],
                          self.lm_of_slot[idx], self.n_seen[idx], self.scenario[idx])

    @property
    def pose_cov(self) -> np.ndarray:
        return self.P[:, :3, :3]

    @property
    def estimate(self) -> np.ndarray:
        return self.mu[:, :3]

    def map_trace(self) -> np.ndarray:
        """Sum of the landmark variances of seen landmarks, (B,)."""
        return np.einsum("bii->b", self.P)[:] - np.einsum("bii->b", self.P[:, :3, :3])

    def landmark_estimates(self) -> np.ndarray:
        """(B, N, 2) landmark estimates in landmark order; NaN where unseen."""
        B, N = self.slot_of.shape
        out = np.full((B, N, 2), np.nan)
        bb, jj = np.nonzero(self.slot_of >= 0)
        s = self.slot_of[bb, jj]
        out[bb, jj, 0] = self.mu[bb, 3 + 2 * s]
        out[bb, jj, 1] = self.mu[bb, 4 + 2 * s]
        return out

    def metrics(self, scenarios: Scenarios, world_size: float) -> dict[str, np.ndarray]:
        """The three judging metrics of the paper (sec. V) per pair, each (B,)."""
        B, N = self.slot_of.shape
        seen = self.slot_of >= 0
        unseen = N - seen.sum(axis=1)
        est = self.landmark_estimates()
        true = scenarios.landmarks[self.scenario]
        d2 = np.where(seen, np.sum((np.nan_to_num(est) - true) ** 2, axis=-1), world_size**2 / 6)
        return {
            "pose_uncertainty": np.einsum("bii->b", self.P[:, :3, :3]),
            "map_uncertainty": self.map_trace() + unseen * 2.0 * world_size**2 / 12.0,
            "map_sse": d2.sum(axis=1),
        }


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

    def path(self, b: int, which: str = "true") -> np.ndarray:
        """The recorded path of leg ``b``: (steps + 1, 3)."""
        arr = self.true_path if which == "true" else self.est_path
        if arr is None:
            raise ValueError("legs were run without record=True")
        return arr[b, : min(int(self.steps[b]), arr.shape[1] - 1) + 1]


@dataclass
class LegSimulator:
    """Drives batches of legs for one config.

    Parameters
    ----------
    cfg : Config
    threads : int, optional
        Numba threads for the kernel (default: numba's default, all cores).
    """

    cfg: Config
    threads: int | None = None
    actions: ActionSet = field(init=False)

    def __post_init__(self):
        self.actions = ActionSet.from_config(self.cfg.actions)
        self._params = self.actions.params
        self._prm = kernel_params(self.cfg)
        self._coef_true = OdometryModel.from_config(self.cfg.noise).as_array()
        self._coef_filt = self._coef_true.copy()
        self._M = max_steps(self.cfg)

    @property
    def n_actions(self) -> int:
        return len(self._params)

    def _uncertainty(self, state: BatchState) -> np.ndarray:
        return uncertainty(self.cfg.mdp.reward, state.pose_cov, state.map_trace())

    def run(self, state: BatchState, scenarios: Scenarios, leg: int | np.ndarray, actions,
            record: bool = False, waypoints=None) -> LegOutcome:
        """Drive every pair of ``state`` through its leg ``leg`` with the given actions.

        Parameters
        ----------
        state : BatchState
            Updated in place.
        scenarios : Scenarios
            Landmarks and noise streams (``state.scenario`` indexes them).
        leg : int or (B,) int
            Which leg of each scenario: its noise stream, and its waypoint unless given.
        actions : (B,) int
            Spline action indices, or :data:`~slampilot.controllers.HAND` (-1).
        record : bool
            Keep the true and estimated paths and the pose covariances of every step.
        waypoints : (B, 2), optional
            Override the scenarios' waypoints.
        """
        B = len(state)
        actions = np.ascontiguousarray(np.broadcast_to(np.asarray(actions, dtype=np.int64), (B,)))
        if np.any(actions >= self.n_actions) or np.any(actions < HAND):
            bad = int(actions[(actions >= self.n_actions) | (actions < HAND)][0])
            raise SlampilotError(f"action index {bad} out of range 0..{self.n_actions - 1} "
                                 f"(or -1 for the hand controller)")
        leg_idx = np.ascontiguousarray(np.broadcast_to(np.asarray(leg, dtype=np.int64), (B,)))
        if np.any(leg_idx < 0) or np.any(leg_idx >= scenarios.legs):
            raise SlampilotError(f"leg index out of range 0..{scenarios.legs - 1}")
        if waypoints is None:
            waypoints = scenarios.waypoints[state.scenario, leg_idx]
        waypoints = np.ascontiguousarray(waypoints, dtype=np.float64)
        before = self._uncertainty(state)
        steps = np.zeros(B, dtype=np.int64)
        failed = np.zeros(B, dtype=np.bool_)
        dist = np.zeros(B)
        nrec = self._M + 1 if record else 1
        rb = B if record else 1
        rec_true = np.zeros((rb, nrec, 3))
        rec_est = np.zeros((rb, nrec, 3))
        rec_cov = np.zeros((rb, nrec, 3, 3))
        self._call(state, scenarios.landmarks, state.scenario, waypoints, actions,
                   scenarios.eps_motion, scenarios.eps_meas, state.scenario, leg_idx, steps,
                   failed, dist, rec_true, rec_est, rec_cov, record)
        after = self._uncertainty(state)
        reward = before - after - self.cfg.mdp.failure_penalty * failed
        out = LegOutcome(steps, failed, dist, before, after, reward)
        if record:
            out.true_path, out.est_path, out.pose_covs = rec_true, rec_est, rec_cov
        return out

    def _call(self, state, landmarks, lm_index, waypoints, actions, eps_motion, eps_meas,
              noise_index, leg_idx, steps, failed, dist, rec_true, rec_est, rec_cov, record):
        import numba

        prev = numba.get_num_threads()
        if self.threads is not None:
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))
        try:
            run_legs_kernel(state.true_pose, state.mu, state.P, state.slot_of, state.lm_of_slot,
                            state.n_seen, landmarks, np.ascontiguousarray(lm_index), waypoints,
                            actions, self._params, eps_motion, eps_meas,
                            np.ascontiguousarray(noise_index), leg_idx, self._prm,
                            self._coef_true, self._coef_filt, steps, failed, dist, rec_true,
                            rec_est, rec_cov, record)
        finally:
            if self.threads is not None:
                numba.set_num_threads(prev)


# -- controllers over whole trials ---------------------------------------------------------------

class Controller:
    """Chooses the action of every pair of a batch at the start of a leg.

    Subclasses implement :meth:`choose`; ``name`` labels results.
    """

    name = "controller"

    def choose(self, sim: LegSimulator, state: BatchState, scenarios: Scenarios, leg: int,
               legs_total: int) -> np.ndarray:
        raise NotImplementedError


class HandController(Controller):
    """The distance-optimal baseline: turn in place toward the waypoint, then drive straight."""

    name = "hand"

    def choose(self, sim, state, scenarios, leg, legs_total):
        return np.full(len(state), HAND, dtype=np.int64)


class FixedAction(Controller):
    """Always the same spline action (for inspection and tests)."""

    def __init__(self, index: int):
        self.index = int(index)
        self.name = f"action:{self.index}"

    def choose(self, sim, state, scenarios, leg, legs_total):
        sim.actions.check_index(self.index)
        return np.full(len(state), self.index, dtype=np.int64)


@dataclass
class TrialResult:
    """Controllers' results on a set of trials; arrays have shape (S,) unless noted.

    ``legs`` holds one :class:`LegOutcome` per leg (with recordings when asked for), and
    ``actions`` (S, legs) the action each leg took.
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
    decision_s: float = 0.0
    decisions: int = 0

    def summary(self, i: int = 0) -> dict:
        """Metrics of trial ``i`` as plain floats."""
        return {
            "pose_uncertainty": float(self.pose_uncertainty[i]),
            "map_uncertainty": float(self.map_uncertainty[i]),
            "map_sse": float(self.map_sse[i]),
            "path_length_m": float(self.path_length_m[i]),
            "steps": int(self.steps[i]),
            "failures": int(self.failures[i]),
        }


def drive(sim: LegSimulator, controller: Controller, scenarios: Scenarios, legs: int | None = None,
          record: bool = False) -> TrialResult:
    """Drive ``controller`` through the first ``legs`` legs of every scenario, all in one batch.

    Every controller driven on the same ``scenarios`` sees the same landmarks and noise streams.
    """
    import time

    legs = scenarios.legs if legs is None else int(legs)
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
        a = controller.choose(sim, state, scenarios, leg, legs)
        decision_s += time.perf_counter() - t0
        out = sim.run(state, scenarios, leg, a, record=record)
        actions[:, leg] = a
        dist += out.distance
        steps += out.steps
        failures += out.failed
        reward += out.reward
        outcomes.append(out)
    m = state.metrics(scenarios, sim.cfg.world.size)
    return TrialResult(controller.name, m["pose_uncertainty"], m["map_uncertainty"], m["map_sse"],
                       dist, steps, failures, reward, actions, state, outcomes, decision_s,
                       S * legs)
