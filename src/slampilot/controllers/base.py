"""What a controller is: at the start of each leg, an action for every pair of a batch."""

from __future__ import annotations

import numpy as np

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

    def choose(self, sim: LegSimulator, state: BatchState, scenarios: Scenarios, leg: int,
               legs_total: int) -> np.ndarray:
        """Actions (B,) int64 (or (B, 3) spline parameters) for leg ``leg`` (0-based) of
        ``legs_total``."""
        raise NotImplementedError
