"""Episodes of the decision problem, many at once: the core of every environment here.

An episode is ``T`` legs of one trial: a fresh filter at the trial's start estimate, one decision
(a spline) per waypoint, the config's leg reward after each leg.  Episode ``j`` of a
sub-environment seeded with ``seed`` is evaluation trial ``j // K`` over landmark count
``counts[j % K]`` (``K`` counts, taken in turn): the trial that ``evaluate`` with that seed
draws (:func:`slampilot.sim.scenarios.trial_seed`, or with ``noise.streams = "counter"``
:func:`slampilot.sim.counter_noise.trial_keys`), so a policy trained in an
environment is judged on trials drawn the same way, and an environment seeded like an
evaluation replays its trials.

:class:`EpisodeBatch` runs ``B`` such episodes in lockstep (every episode has ``T`` legs, so
they start and end together): one call of the compiled leg kernel per step, whatever ``B``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..checks import is_integer
from ..config import MAX_ENV_SEED, Config
from ..controllers.policy import lookahead_waypoints
from ..errors import SlampilotError
from ..models.features import features
from ..sim.counter_noise import trial_keys
from ..sim.scenarios import Scenarios, check_noise_memory, obstacle_generators, trial_seed
from ..sim.simulator import LegSimulator
from ..sim.state import BatchState
from ..sim.threads import numba_threads

METRICS = ("pose_uncertainty", "map_uncertainty", "map_sse", "pose_error_sq",
           "position_error_sq", "heading_error_sq", "pose_nees", "map_nees")
"""The judging metrics an environment's ``info`` carries after every leg (the filter's belief
and the truth; see :meth:`slampilot.sim.state.BatchState.metrics`)."""

DRAWS_PER_THREAD = 16
"""Scenarios drawn per thread at least (fewer are drawn on the calling thread)."""

LEG_FIELDS = ("steps", "failed", "distance", "uncertainty_before", "uncertainty_after",
              "collided", "corridor_exit")
"""What an environment's ``info`` carries about the leg just driven."""


def spline_bounds(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """The box of spline parameters ``(m0, delta, m1)`` a continuous learner chooses from: the
    action set's range of each tangent scale, and every arrival heading offset (-pi .. pi).

    Returns
    -------
    low, high : (3,) float64
    """
    a = cfg.actions
    for key, vals in (("start_tangent", a.start_tangent), ("arrival_tangent", a.arrival_tangent)):
        if min(vals) >= max(vals):  # a box with no width: nothing for a learner to choose
            raise SlampilotError(f"actions.{key}: a continuous action chooses within the range "
                                 f"of its values, which needs two different ones, got "
                                 f"{list(vals)}")
    low = np.array([min(a.start_tangent), -np.pi, min(a.arrival_tangent)])
    high = np.array([max(a.start_tangent), np.pi, max(a.arrival_tangent)])
    return low, high


def observation_size(cfg: Config, remaining_in_obs: bool) -> int:
    """Length of an observation: ``3 k`` features, and the legs-remaining fraction if asked."""
    return 3 * cfg.lookahead + int(bool(remaining_in_obs))


def check_counts(landmarks, cfg: Config) -> tuple[int, ...]:
    """The landmark counts episodes are drawn over (default: ``world.landmarks``, the world
    PSDP trains in)."""
    if landmarks is None:
        return (int(cfg.world.landmarks),)
    try:
        given = [landmarks] if is_integer(landmarks) else list(landmarks)
    except TypeError:
        given = [landmarks]
    # Whole numbers only: int() would truncate 2.7 to 2, and NaN or "ab" would be a traceback.
    if not given or not all(is_integer(n) for n in given):
        raise SlampilotError(f"landmarks: expected a whole number or a list of them, got "
                             f"{landmarks!r}")
    counts = tuple(int(n) for n in given)
    if any(n < 0 for n in counts) or len(set(counts)) != len(counts):
        raise SlampilotError(f"landmarks: expected distinct counts >= 0, got {landmarks!r}")
    return counts


def episode_legs(legs, cfg: Config) -> int:
    """``T``, legs per episode: ``legs``, a whole number >= 1 (default ``psdp.horizon``)."""
    if legs is None:
        return int(cfg.psdp.horizon)
    if not is_integer(legs) or legs < 1:
        raise SlampilotError(f"legs: expected a whole number of legs >= 1, got {legs!r}")
    return int(legs)


def check_env_seed(seed, count: int = 1) -> int:
    """A sub-environment's seed: an integer in [0, MAX_ENV_SEED] (what the counter-noise keys
    hold), and ``seed + count - 1`` too when ``count`` sub-environments are
    seeded from it."""
    if not is_integer(seed) or seed < 0 or seed > MAX_ENV_SEED - (count - 1):
        raise SlampilotError(f"seed: expected an integer in [0, {MAX_ENV_SEED - (count - 1)}], "
                             f"got {seed!r}")
    return int(seed)


@dataclass
class StepResult:
    """What one step of ``B`` episodes gave: rewards (B,), whether the episodes ended, and the
    per-episode info arrays (each (B,))."""

    reward: np.ndarray
    terminated: bool
    info: dict[str, np.ndarray]


class EpisodeBatch:
    """``B`` episodes of ``legs`` legs in lockstep, driven by one kernel call per step.

    Parameters
    ----------
    cfg : Config
    legs : int
        ``T``, legs per episode.
    landmarks : tuple of int
        Landmark counts taken in turn by successive episodes (one count when ``B > 1``: a
        kernel call drives worlds of one size).
    remaining_in_obs : bool
        Append the legs remaining, as a fraction of ``T``, to the features: a single network
        then knows which of the ``T`` decisions it takes (PSDP learns one policy per step).
    threads : int, optional
        Numba threads for the kernel.
    """

    def __init__(self, cfg: Config, legs: int, landmarks: tuple[int, ...],
                 remaining_in_obs: bool, threads: int | None = None):
        if legs < 1:
            raise SlampilotError(f"legs: expected an episode of >= 1 legs, got {legs}")
        self.cfg = cfg
        self.legs = int(legs)
        self.counts = tuple(landmarks)
        self.remaining_in_obs = bool(remaining_in_obs)
        self.sim = LegSimulator(cfg, threads=threads)
        self.k = cfg.lookahead
        self.scenarios: Scenarios | None = None
        self.state: BatchState | None = None
        self.leg = 0
        self.landmark_count = np.zeros(0, dtype=np.int64)
        self._pool = None
        self._pool_size = 0

    @property
    def n_actions(self) -> int:
        return self.sim.n_actions

    def begin(self, seeds, episodes) -> None:
        """Start episode ``episodes[b]`` of the sub-environment seeded ``seeds[b]``, for each b."""
        K = len(self.counts)
        ns = [self.counts[int(j) % K] for j in episodes]
        if len(set(ns)) > 1:
            raise SlampilotError("episodes of one batch must have the same landmark count")
        trials = [int(j) // K for j in episodes]
        B = len(ns)
        sc = self.scenarios
        if sc is None or len(sc) != B or sc.landmarks.shape[1] != ns[0]:
            check_noise_memory(self.cfg, B, self.legs, ns[0])
            # Kept from episode to episode: fresh arrays of this size cost page faults that
            # take as long as the draws.
            sc = self.scenarios = Scenarios.empty(self.cfg, B, self.legs, max(self.k - 1, 0),
                                                  ns[0])
        if sc.counter:
            # Every episode's world and noise key in one compiled call.
            keys = trial_keys(seeds, ns, trials)
            sc.fill_from_keys(self.cfg, np.arange(B), keys)
            rngs = obstacle_generators(self.cfg, keys)
        else:
            rngs = self._draw(sc, [trial_seed(s, n, t) for s, n, t in zip(seeds, ns, trials)])
        # The obstacles evaluate's trials have, from the same generators after the same draws.
        sc.draw_obstacles(self.cfg, rngs)
        self.state = BatchState.fresh(self.cfg, sc)
        self.leg = 0
        self.landmark_count = np.array(ns, dtype=np.int64)

    def _draw(self, sc: Scenarios, seeds) -> list:
        """Draw scenario ``b`` from ``seeds[b]``, for every b, on the kernel's thread count;
        returns the generators, each after its scenario's draws.

        The noise of a leg takes longer to draw than the leg takes to drive, and NumPy's
        generators release the GIL while they fill an array: threads (each scenario from its
        own generator, so the numbers do not depend on which thread draws them) keep the
        environment near the kernel's speed."""
        B = len(seeds)
        workers = min(self.sim.threads or numba_threads(), B // DRAWS_PER_THREAD)

        rngs = [np.random.default_rng(s) for s in seeds]

        def draw(lo: int, hi: int) -> None:
            for b in range(lo, hi):
                sc.draw(self.cfg, b, rngs[b])

        if workers < 2:
            draw(0, B)
            return rngs
        if self._pool is None or self._pool_size != workers:
            from concurrent.futures import ThreadPoolExecutor

            if self._pool is not None:
                self._pool.shutdown()
            self._pool, self._pool_size = ThreadPoolExecutor(workers), workers
        edges = np.linspace(0, B, workers + 1).astype(int)
        for f in [self._pool.submit(draw, lo, hi) for lo, hi in zip(edges[:-1], edges[1:])]:
            f.result()
        return rngs

    def close(self) -> None:
        """Stop the drawing threads."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def observation(self) -> np.ndarray:
        """(B, F) float32: the features of the next ``k`` waypoints from the estimated pose (and
        the legs remaining, counting the next one, over ``T``; 0 once the episode is over)."""
        st, sc = self.state, self.scenarios
        wps = lookahead_waypoints(sc, st.scenario, min(self.leg, sc.waypoints.shape[1] - 1),
                                  self.k)
        f = features(st.estimate, wps)
        if self.remaining_in_obs:
            left = np.full((len(st), 1), (self.legs - self.leg) / self.legs)
            f = np.concatenate([f, left], axis=1)
        return f.astype(np.float32)

    def step(self, actions=None, spline_params=None) -> StepResult:
        """Drive every episode's next leg with spline indices ``actions`` (B,) or spline
        parameters ``spline_params`` (B, 3)."""
        if self.state is None:
            raise SlampilotError("step before reset")
        if self.leg >= self.legs:
            raise SlampilotError("step after the episode ended; reset first")
        out = self.sim.run(self.state, self.scenarios, self.leg, actions,
                           spline_params=spline_params)
        self.leg += 1
        m = self.state.metrics(self.scenarios, self.cfg.world.size)
        info = {name: m[name] for name in METRICS}
        info["steps"] = out.steps
        info["failed"] = out.failed
        info["distance"] = out.distance
        info["uncertainty_before"] = out.uncertainty_before
        info["uncertainty_after"] = out.uncertainty_after
        info["collided"] = out.collided  # with obstacles (obstacles.count or obstacles.file)
        info["corridor_exit"] = out.corridor_exit  # checked when obstacles.corridor_penalty > 0
        info["leg"] = np.full(len(self.state), self.leg, dtype=np.int64)
        info["landmarks"] = self.landmark_count.copy()
        return StepResult(out.reward, self.leg >= self.legs, info)
