"""The distance-optimal baseline and a fixed spline action."""

from __future__ import annotations

import numpy as np

from ..models.follower import HAND
from .base import Controller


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
