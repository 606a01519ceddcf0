"""The state of a batch of robot-plus-filter pairs, and the metrics read off it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..errors import SlampilotError
from ..models import metrics
from . import memory
from .arrays import FilterArrays, check_rows
from .scenarios import Scenarios

FILTER_KEYS = ("the landmark count (world.landmarks, eval.landmarks) or the batch (psdp.chunk, "
               "psdp.m2 and the actions when training; the trials when evaluating)")


def check_filter_memory(pairs: int, n_landmarks: int) -> None:
    """Refuse ``pairs`` filters over ``n_landmarks`` landmarks above the memory limit."""
    memory.check(memory.filter_bytes(pairs, n_landmarks),
                 f"{pairs} filter(s) over {n_landmarks} landmark(s)", FILTER_KEYS)


@dataclass
class BatchState:
    """The state of ``B`` robot-plus-filter pairs (see :mod:`slampilot.models.ekf` for the
    slot-ordered layout).

    ``scenario[b]`` is the scenario that pair ``b`` lives in (its landmarks and noise streams);
    ``sensed[b]`` whether its filter has taken measurements yet (a fresh one senses from its
    start pose before it moves, when ``filter.sense_at_start``).
    """

    true_pose: np.ndarray
    mu: np.ndarray
    P: np.ndarray
    slot_of: np.ndarray
    lm_of_slot: np.ndarray
    n_seen: np.ndarray
    scenario: np.ndarray
    sensed: np.ndarray

    def __len__(self) -> int:
        return len(self.true_pose)

    @classmethod
    def fresh(cls, cfg: Config, scenarios: Scenarios, scenario_index=None) -> "BatchState":
        """New filters at the scenarios' start estimates with the initial pose covariance; the
        robots at the scenarios' true start poses."""
        if scenario_index is None:
            idx = np.arange(len(scenarios))
        else:
            idx = np.asarray(scenario_index)
            if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
                raise SlampilotError(f"scenario_index: expected a 1-D array of integers, got "
                                     f"{idx.dtype} of shape {idx.shape}")
            if idx.size and (idx.min() < 0 or idx.max() >= len(scenarios)):
                raise SlampilotError(f"scenario_index: must be in 0..{len(scenarios) - 1}, got "
                                     f"{int(idx.min())}..{int(idx.max())}")
        B = len(idx)
        N = scenarios.landmarks.shape[1]
        check_filter_memory(B, N)
        D = 3 + 2 * N
        start = scenarios.start[idx]
        mu = np.zeros((B, D))
        mu[:, :3] = start
        P = np.zeros((B, D, D))
        P[:, :3, :3] = np.diag(np.asarray(cfg.mdp.initial_pose_std) ** 2)
        return cls(scenarios.start_true[idx].copy(), mu, P, np.full((B, N), -1, dtype=np.int64),
                   np.full((B, N), -1, dtype=np.int64), np.zeros(B, dtype=np.int64),
                   idx.astype(np.int64), np.zeros(B, dtype=np.bool_))

    def take(self, idx) -> "BatchState":
        """A copy of the pairs ``idx`` (repeats allowed: one state, many actions)."""
        idx = check_rows(idx, len(self), "take")
        check_filter_memory(idx.size, self.slot_of.shape[1])
        return BatchState(self.true_pose[idx], self.mu[idx], self.P[idx], self.slot_of[idx],
                          self.lm_of_slot[idx], self.n_seen[idx], self.scenario[idx],
                          self.sensed[idx])

    def put(self, idx, other: "BatchState") -> None:
        """Write the pairs of ``other`` into pairs ``idx`` (distinct) of this state, in place:
        the inverse of :meth:`take` (a leg driven on a copy, kept)."""
        idx = np.asarray(idx)
        for name in ("true_pose", "mu", "P", "slot_of", "lm_of_slot", "n_seen", "scenario",
                     "sensed"):
            getattr(self, name)[idx] = getattr(other, name)

    def check(self, scenarios: Scenarios | None = None) -> None:
        """Refuse a state that does not fit ``scenarios`` or itself (a user may edit the
        fields): the compiled kernel indexes every array without bounds checks.

        Each array has one row per pair, ``mu`` is (B, 3 + 2 N) and ``P`` (B, D, D) for the
        scenarios' N landmarks (without ``scenarios``, the slot tables' N), ``scenario``
        indexes the scenarios, ``0 <= n_seen <= N``, and the slot tables hold -1 or a slot /
        landmark index below N.

        Raises
        ------
        SlampilotError
            Naming the field and what it should be.
        """
        B = len(self.scenario) if isinstance(self.scenario, np.ndarray) else -1
        N = (scenarios.landmarks.shape[1] if scenarios is not None
             else np.shape(self.slot_of)[-1] if np.ndim(self.slot_of) == 2 else -1)
        D = 3 + 2 * N
        expect = {"true_pose": ((B, 3), np.float64), "mu": ((B, D), np.float64),
                  "P": ((B, D, D), np.float64), "slot_of": ((B, N), np.int64),
                  "lm_of_slot": ((B, N), np.int64), "n_seen": ((B,), np.int64),
                  "scenario": ((B,), np.int64), "sensed": ((B,), np.bool_)}
        for name, (shape, dtype) in expect.items():
            arr = getattr(self, name)
            if not isinstance(arr, np.ndarray) or arr.shape != shape or arr.dtype != dtype:
                got = (f"{arr.shape} {arr.dtype}" if isinstance(arr, np.ndarray)
                       else type(arr).__name__)
                raise SlampilotError(f"state: {name} is {got}, expected {shape} "
                                     f"{np.dtype(dtype)} ({B} pairs over scenarios of {N} "
                                     f"landmarks)")
        if B == 0:
            return
        if scenarios is not None and (self.scenario.min() < 0
                                      or self.scenario.max() >= len(scenarios)):
            raise SlampilotError(f"state: scenario indices must be in 0..{len(scenarios) - 1}, "
                                 f"got {int(self.scenario.min())}..{int(self.scenario.max())}")
        if self.n_seen.min() < 0 or self.n_seen.max() > N:
            raise SlampilotError(f"state: n_seen must be in 0..{N}, got "
                                 f"{int(self.n_seen.min())}..{int(self.n_seen.max())}")
        if N and (min(self.slot_of.min(), self.lm_of_slot.min()) < -1
                  or max(self.slot_of.max(), self.lm_of_slot.max()) >= N):
            raise SlampilotError(f"state: slot_of and lm_of_slot must hold -1 or an index in "
                                 f"0..{N - 1}")

    def arrays(self) -> FilterArrays:
        """The arrays the simulator backends update in place (views, not copies)."""
        return FilterArrays(self.true_pose, self.mu, self.P, self.slot_of, self.lm_of_slot,
                            self.n_seen, self.sensed)

    @property
    def pose_cov(self) -> np.ndarray:
        """(B, 3, 3) view of the pose covariances."""
        return self.P[:, :3, :3]

    @property
    def estimate(self) -> np.ndarray:
        """(B, 3) view of the estimated poses."""
        return self.mu[:, :3]

    @property
    def seen(self) -> np.ndarray:
        """(B, N) bool: landmarks each filter has initialised."""
        return self.slot_of >= 0

    def map_trace(self) -> np.ndarray:
        """Sum of the landmark variances of seen landmarks, (B,)."""
        return metrics.map_trace(self.P)

    def map_uncertainty(self, world_size: float) -> np.ndarray:
        """Map uncertainty with the unseen-landmark prior (:func:`metrics.map_uncertainty`),
        (B,)."""
        seen = self.seen
        return metrics.map_uncertainty(self.P, seen.shape[1] - seen.sum(axis=1), world_size)

    def landmark_estimates(self) -> np.ndarray:
        """(B, N, 2) landmark estimates in landmark order; NaN where unseen."""
        B, N = self.slot_of.shape
        out = np.full((B, N, 2), np.nan)
        bb, jj = np.nonzero(self.slot_of >= 0)
        s = self.slot_of[bb, jj]
        out[bb, jj, 0] = self.mu[bb, 3 + 2 * s]
        out[bb, jj, 1] = self.mu[bb, 4 + 2 * s]
        return out

    def true_pose_error(self) -> np.ndarray:
        """Squared position plus squared heading error of the estimates, (B,)."""
        pos, head = metrics.pose_errors(self.true_pose, self.mu)
        return pos + head

    def metrics(self, scenarios: Scenarios, world_size: float) -> dict[str, np.ndarray]:
        """The judging metrics per pair, each (B,): the paper's three (sec. V) and the truth
        beside them; see :mod:`slampilot.models.metrics`."""
        seen = self.seen
        truth = scenarios.landmarks[self.scenario]
        pos, head = metrics.pose_errors(self.true_pose, self.mu)
        return {
            "pose_uncertainty": metrics.pose_trace(self.P),
            "map_uncertainty": self.map_uncertainty(world_size),
            "map_sse": metrics.map_sse(self.landmark_estimates(), truth, seen, world_size),
            "pose_error_sq": pos + head,
            "position_error_sq": pos,
            "heading_error_sq": head,
            "pose_nees": metrics.pose_nees(self.true_pose, self.mu, self.P),
            "map_nees": metrics.map_nees(self.mu, self.P, self.slot_of, truth),
        }
