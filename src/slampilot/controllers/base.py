"""What a controller is: at the start of each leg, an action for every pair of a batch."""

from __future__ import annotations

import numpy as np

from ..models.follower import HAND
from ..sim.scenarios import Scenarios
from ..sim.simulator import LegSimulator
from ..sim.state import BatchState


class Controller:
    """Chooses the action of every pair of a batch at the start of a leg.

    Subclasses implement :meth:`choose`; ``name`` labels results.  An action is a spline index
    of the simulator's action set, or :data:`~slampilot.models.follower.HAND` (-1); a
    continuous controller returns (B, 3) spline parameters ``(m0, delta, m1)`` instead.
    """

    name = "controller"
    continuous = False
    """Whether :meth:`choose` returns spline parameters rather than action indices."""

    def choose(self, sim: LegSimulator, state: BatchState, scenarios: Scenarios, leg: int,
               legs_total: int) -> np.ndarray:
        """Actions (B,) int64 (or (B, 3) spline parameters) for leg ``leg`` (0-based) of
        ``legs_total``."""
        raise NotImplementedError

    def choose_allowed(self, sim: LegSimulator, state: BatchState, scenarios: Scenarios,
                       leg: int, legs_total: int, allowed: np.ndarray) -> np.ndarray:
        """Like :meth:`choose`, among the spline actions ``allowed`` (B, A) bool only (an
        exploration forbids those that run into a mapped obstacle); the hand action where the
        choice is not allowed.  A controller that can rank its actions overrides this to drive
        its best allowed one."""
        a = np.asarray(self.choose(sim, state, scenarios, leg, legs_total))
        if a.ndim != 1:  # continuous spline parameters: not among the indexed actions
            return np.full(len(state), HAND, dtype=np.int64)
        ok = (a >= 0) & np.take_along_axis(allowed, np.maximum(a, 0)[:, None], axis=1)[:, 0]
        return np.where(ok, a, HAND).astype(np.int64)
