"""The leg simulator: trials with common random numbers, batch state, the compiled kernel.

=====================  =======================================================================
``counter_noise``      standard normals computed from a trial's key and their address (leg,
                       step, landmark): the noise of ``noise.streams = "counter"``
``scenarios``          trials to drive: landmarks, start poses, waypoints, and their noise
                       (pre-drawn tables, or counter keys)
``state``              the batch of robot-plus-filter pairs and the metrics read off it
``params``             the kernel's parameters as one typed structure; the noise-stream length
``arrays``             the named tuples of arrays every backend reads and writes
``kernel``             the compiled leg kernel, stage by stage
``simulator``          ``LegSimulator``: ``run`` (one leg, scored) and ``advance`` (any backend)
``torch_backend``      the same legs in PyTorch, stage by stage like the kernel, on a GPU when
                       there is one (optional extra)
``reference_backend``  ``ReferenceLegSimulator``: the NumPy reference leg after leg (slow, plain)
``contract``           ``check_leg_simulator``: what every backend must honour, as a check
=====================  =======================================================================

A backend is a ``LegSimulator`` subclass that overrides ``advance``; ``contract`` checks one.
"""

from .arrays import FilterArrays, LegArrays, LegResultArrays, Recording
from .params import KernelParams, kernel_params, max_steps
from .scenarios import Scenarios
from .simulator import LegOutcome, LegSimulator, leg_reward
from .state import BatchState

__all__ = ["BatchState", "FilterArrays", "KernelParams", "LegArrays", "LegOutcome",
           "LegResultArrays", "LegSimulator", "Recording", "Scenarios", "kernel_params",
           "leg_reward", "max_steps"]
