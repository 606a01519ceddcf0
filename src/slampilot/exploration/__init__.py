"""Exploration: a coverage grid, high-level planners that choose waypoints with free corridors,
and the loop that drives a controller leg by leg through a world with obstacles (paper
sec. IV-D and the planner the paper assumes).

=============  ==============================================================================
``grid``       ``CoverageGrid``: cells seen, obstacles found, frontier cells, coverage
``planners``   ``FrontierPlanner`` (Yamauchi 1997), ``InfoGainPlanner``; ``planner_from_name``
``screening``  a leg's spline action checked against the mapped obstacles before it is driven
``explore``    ``explore``: one seeded world, until the budget or full coverage; ``Exploration``;
               ``collision_legs``: what the estimate did on each colliding leg
``compare``    ``compare_explorations``: (planner, controller) pairs on the same seeded worlds
``figures``    the exploration figure and animation (matplotlib, imported on use)
=============  ==============================================================================

Above ``evaluation`` in the layering: it uses ``sim``, ``controllers`` and
``evaluation.statistics``.
"""

from .explore import Exploration, LegFrame, collision_legs, explore
from .grid import CoverageGrid
from .planners import (PLANNERS, FrontierPlanner, InfoGainPlanner, MapView, Planner,
                       planner_from_name)

__all__ = ["CoverageGrid", "Exploration", "FrontierPlanner", "InfoGainPlanner", "LegFrame",
           "MapView", "PLANNERS", "Planner", "collision_legs", "explore",
           "planner_from_name"]
