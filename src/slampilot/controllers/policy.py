"""A learned policy as a controller."""

from __future__ import annotations

import numpy as np

from ..errors import SlampilotError
from ..models.follower import HAND
from .base import Controller


def decision_lookahead(controller) -> int:
    """Waypoints ``controller`` sees at a decision: its policy's lookahead, 1 for a controller
    without a policy (the trials it is compared on hold that many ahead of each leg)."""
    return int(getattr(getattr(controller, "policy", None), "lookahead", 1))


def lookahead_waypoints(scenarios, scenario_index, leg: int, k: int) -> np.ndarray:
    """The next ``k`` waypoints of each pair at leg ``leg``, (B, k, 2); past the scenario's
    waypoints the last one repeats."""
    wps = scenarios.waypoints[scenario_index, leg:leg + k]
    if wps.shape[1] < k:
        pad = np.repeat(wps[:, -1:], k - wps.shape[1], axis=1)
        wps = np.concatenate([wps, pad], axis=1)
    return wps


class PolicyController(Controller):
    """Drives with a learned policy (anything with ``lookahead``, ``step_for_leg`` and
    ``act_batch``, such as :class:`~slampilot.learning.policy.Policy`): at each leg, the step
    for the number of legs remaining (a T-step policy driven for more legs repeats ``pi_1``).

    Parameters
    ----------
    policy : Policy
    name : str
    step : int, optional
        Force one step on every leg (the chained one-step policy uses ``pi_1`` throughout).
    """

    def __init__(self, policy, name: str = "learned", step: int | None = None):
        self.policy = policy
        self.name = name
        self.step = step
        self._checked_sim = None  # the simulator whose actions are the policy's

    def _check_actions(self, sim) -> None:
        """Refuse a simulator whose action set is not the policy's: its action ``k`` would be
        another spline than the one the policy learned as ``k``."""
        if sim is self._checked_sim or self.continuous:
            return
        ours = getattr(self.policy, "params", None)
        theirs = getattr(getattr(sim, "actions", None), "params", None)
        if ours is not None and theirs is not None and (
                ours.shape != theirs.shape
                or not np.allclose(ours, theirs, rtol=0.0, atol=1e-12)):
            detail = (f"its {len(ours)} actions are other splines than the simulator's"
                      if ours.shape == theirs.shape else
                      f"its {len(ours)} actions differ from the simulator's {len(theirs)}")
            raise SlampilotError(f"policy {self.name!r}: {detail} (drive it with the actions "
                                 f"it was trained on)")
        self._checked_sim = sim

    @property
    def continuous(self) -> bool:
        """Whether the policy chooses spline parameters (a continuous network policy)."""
        return bool(getattr(self.policy, "continuous", False))

    def _inputs(self, state, scenarios, leg, legs_total):
        """The lookahead waypoints (B, k, 2) and the policy step of leg ``leg``."""
        wps = lookahead_waypoints(scenarios, state.scenario, leg, self.policy.lookahead)
        step = self.policy.step_for_leg(leg, legs_total) if self.step is None else self.step
        return wps, step

    def choose(self, sim, state, scenarios, leg, legs_total):
        self._check_actions(sim)
        wps, step = self._inputs(state, scenarios, leg, legs_total)
        return self.policy.act_batch(state.estimate, wps, step=step)

    def choose_allowed(self, sim, state, scenarios, leg, legs_total, allowed):
        """The allowed action with the most of the policy's one-vs-one votes (its own choice
        when that is allowed; ties to the lowest index, as libsvm), the hand action where the
        policy votes for none of them.  Needs ``votes_batch`` of the policy; without it, the
        base class's rule."""
        if not hasattr(self.policy, "votes_batch"):
            return super().choose_allowed(sim, state, scenarios, leg, legs_total, allowed)
        self._check_actions(sim)
        wps, step = self._inputs(state, scenarios, leg, legs_total)
        votes = np.where(allowed, self.policy.votes_batch(state.estimate, wps, step=step), -1)
        best = np.argmax(votes, axis=1)
        return np.where(votes[np.arange(len(best)), best] >= 0, best, HAND).astype(np.int64)
