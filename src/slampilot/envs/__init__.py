"""The decision problem in Gymnasium's interface (the optional extra ``rl``).

=================  ===========================================================================
``episodes``       ``EpisodeBatch``: episodes of ``T`` legs in lockstep, one kernel call a step
``single``         ``LegEnv`` (``Discrete``: the action set's splines), ``LegContinuousEnv``
                   (``Box``: the spline's parameters)
``vector``         ``LegVectorEnv``: Gymnasium's vector API, every sub-environment in one call
=================  ===========================================================================

Importing this package registers, with Gymnasium:

* ``slampilot/Leg-v0`` -- :class:`LegEnv`; ``gymnasium.make_vec("slampilot/Leg-v0", n,
  vectorization_mode="vector_entry_point")`` gives :class:`LegVectorEnv`;
* ``slampilot/LegContinuous-v0`` -- :class:`LegContinuousEnv`, and its vector form likewise.

Keyword arguments (``config=``, ``legs=``, ``landmarks=``, ...) pass through ``make``.
"""

from ..errors import SlampilotError

try:
    import gymnasium
except ImportError:  # pragma: no cover - depends on the installation
    raise SlampilotError("slampilot.envs needs Gymnasium: pip install 'slampilot[rl]'") from None

from .episodes import EpisodeBatch, spline_bounds
from .single import LegContinuousEnv, LegEnv
from .vector import LegVectorEnv


def _vector_discrete(num_envs: int = 1, **kwargs) -> LegVectorEnv:
    return LegVectorEnv(num_envs, continuous=False, **kwargs)


def _vector_continuous(num_envs: int = 1, **kwargs) -> LegVectorEnv:
    return LegVectorEnv(num_envs, continuous=True, **kwargs)


ENV_IDS = ("slampilot/Leg-v0", "slampilot/LegContinuous-v0")

if ENV_IDS[0] not in gymnasium.registry:
    gymnasium.register(ENV_IDS[0], entry_point=LegEnv, vector_entry_point=_vector_discrete)
    gymnasium.register(ENV_IDS[1], entry_point=LegContinuousEnv,
                       vector_entry_point=_vector_continuous)

__all__ = ["ENV_IDS", "EpisodeBatch", "LegContinuousEnv", "LegEnv", "LegVectorEnv",
           "spline_bounds"]
