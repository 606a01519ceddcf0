"""Leg-level controllers: at each waypoint, which spline (or the hand controller) to drive.

=================  ===========================================================================
``base``           ``Controller``: an action for every pair of a batch at the start of a leg
``hand``           the distance-optimal hand controller; a fixed spline action
``policy``         a learned policy as a controller
``oracle``         the one-step planning oracle (every action tried in its own model)
``registry``       controllers by spec: ``hand``, ``oracle``, ``action:K``, ``policy:FILE``
``trials``         ``drive`` a controller over whole trials; ``make_trial``
=================  ===========================================================================
"""

from .base import Controller
from .hand import FixedAction, HandController
from .oracle import OracleController
from .policy import PolicyController
from .registry import from_spec, register
from .trials import TrialResult, drive, make_trial

__all__ = ["Controller", "FixedAction", "HandController", "OracleController",
           "PolicyController", "TrialResult", "drive", "from_spec", "make_trial", "register"]
