"""The decision problem as one Gymnasium environment: one step is one leg.

:class:`LegEnv` chooses among the action set's splines (``Discrete(A)``); :class:`LegContinuousEnv`
chooses the spline's parameters themselves, ``(m0, delta, m1)`` in a ``Box`` (start tangent scale
and arrival tangent scale as multiples of the leg's length, arrival heading offset in radians),
so a learner is not held to the grid.  Both are episodes of :mod:`slampilot.envs.episodes`.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..config import Config, load_config
from ..errors import SlampilotError
from .episodes import (EpisodeBatch, check_counts, check_env_seed, episode_legs,
                       observation_size, spline_bounds)


def resolve_config(config) -> Config:
    """A :class:`Config`, a TOML path, or None (the built-in defaults)."""
    if config is None:
        return Config()
    if isinstance(config, Config):
        return config
    if isinstance(config, (str, Path)):
        return load_config(str(config), [])
    raise SlampilotError(f"config: expected a Config or a TOML path, got "
                         f"{type(config).__name__}")


def observation_space(cfg: Config, remaining_in_obs: bool) -> spaces.Box:
    """Per waypoint: range (>= 0, m), cos and sin of its bearing; then the legs remaining over
    ``T`` (in [0, 1]) when ``remaining_in_obs``."""
    k = cfg.lookahead
    low = np.tile(np.array([0.0, -1.0, -1.0], dtype=np.float32), k)
    high = np.tile(np.array([np.inf, 1.0, 1.0], dtype=np.float32), k)
    if remaining_in_obs:
        low, high = np.append(low, np.float32(0.0)), np.append(high, np.float32(1.0))
    assert low.size == observation_size(cfg, remaining_in_obs)
    return spaces.Box(low, high, dtype=np.float32)


def continuous_action_space(cfg: Config) -> spaces.Box:
    """``(m0, delta, m1)`` within :func:`~slampilot.envs.episodes.spline_bounds`."""
    low, high = spline_bounds(cfg)
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


def to_spline_params(actions, space: spaces.Box) -> np.ndarray:
    """Box actions (B, 3) as spline parameters: clipped to the box, float64."""
    raw = np.asarray(actions)
    # Real numbers only: float64 would drop a complex action's imaginary part (with only a
    # warning) and fail on strings with a traceback.
    if raw.dtype.kind not in "iuf":
        raise SlampilotError(f"action: spline parameters must be real numbers, got dtype "
                             f"{raw.dtype}")
    a = raw.astype(np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(a)):
        raise SlampilotError("action: spline parameters must be finite")
    return np.clip(a, space.low.astype(np.float64), space.high.astype(np.float64))


def check_flag(value, name: str) -> bool:
    """``value`` if it is a bool (``bool("no")`` is True: a string is not a flag)."""
    if not isinstance(value, (bool, np.bool_)):
        raise SlampilotError(f"{name}: expected True or False, got {value!r}")
    return bool(value)


def scalar_info(info: dict, b: int) -> dict:
    """Episode ``b``'s entries of a batch's info arrays, as numpy scalars (flags as ``bool``,
    which Gymnasium's vector environments batch into bool arrays)."""
    return {key: bool(val[b]) if val.dtype == np.bool_ else val[b] for key, val in info.items()}


class LegEnv(gym.Env):
    """One step is one leg; the action is one of the action set's splines.

    Parameters
    ----------
    config : Config, path or None
        The problem (default: the built-in config).
    legs : int, optional
        ``T``, legs per episode (default ``psdp.horizon``).
    landmarks : int or sequence of int, optional
        Landmark counts successive episodes take in turn (default ``world.landmarks``; give
        ``eval.landmarks`` to replay ``evaluate``'s trials).
    remaining_in_obs : bool, optional
        Append the legs remaining over ``T`` to the features (default: when ``T > 1``).
    threads : int, optional
        Numba threads for the kernel.

    Notes
    -----
    Observation: SPEC's features of the next ``k = config.lookahead`` waypoints from the
    estimated pose, ``(range, cos bearing, sin bearing)`` each, float32.  Reward: the config's
    leg reward (``mdp.reward``'s decrease, less ``mdp.failure_penalty`` for a failed leg,
    ``obstacles.collision_penalty`` for a collision and ``obstacles.corridor_penalty`` for a
    corridor exit: the reward ``evaluate`` judges the same leg by).  An
    episode ends (``terminated``) after ``T`` legs.  ``info`` after a step holds the judging
    metrics after the leg (:data:`~slampilot.envs.episodes.METRICS`: pose and map uncertainty,
    map error, true pose error, NEES; ``map_nees`` is NaN while no landmark is seen) and the
    leg's own figures (:data:`~slampilot.envs.episodes.LEG_FIELDS`).

    ``reset(seed=s)`` starts episode 0 of seed ``s``; each later ``reset()`` the next episode
    (episode ``j`` is ``evaluate``'s trial ``j // K`` of landmark count ``landmarks[j % K]`` at
    seed ``s``).  Without any seed the first reset draws one from Gymnasium's ``np_random``.

    Examples
    --------
    >>> import gymnasium as gym
    >>> import slampilot.envs
    >>> env = gym.make("slampilot/Leg-v0")
    >>> obs, info = env.reset(seed=3)
    >>> obs.shape, int(env.action_space.n)
    ((3,), 160)
    >>> obs, reward, terminated, truncated, info = env.step(17)
    >>> terminated, sorted(info)[:3]
    (True, ['collided', 'corridor_exit', 'distance'])
    """

    metadata = {"render_modes": []}
    continuous = False

    def __init__(self, config=None, legs: int | None = None, landmarks=None,
                 remaining_in_obs: bool | None = None, threads: int | None = None):
        cfg = resolve_config(config)
        T = episode_legs(legs, cfg)
        remaining = T > 1 if remaining_in_obs is None else check_flag(remaining_in_obs,
                                                                     "remaining_in_obs")
        self.config = cfg
        self.batch = EpisodeBatch(cfg, T, check_counts(landmarks, cfg), remaining, threads)
        self.observation_space = observation_space(cfg, remaining)
        self.action_space = (continuous_action_space(cfg) if self.continuous
                             else spaces.Discrete(self.batch.n_actions))
        self._seed: int | None = None
        self._episode = 0

    @property
    def legs(self) -> int:
        """``T``, legs per episode."""
        return self.batch.legs

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            seed = check_env_seed(seed)  # before Gymnasium's own seeding, which raises its own
        super().reset(seed=seed)
        if seed is not None:
            self._seed, self._episode = seed, 0
        elif self._seed is None:
            self._seed, self._episode = int(self.np_random.integers(0, 2**62)), 0
        episode = self._episode
        self.batch.begin([self._seed], [episode])
        self._episode += 1
        info = {"episode_index": episode, "landmarks": int(self.batch.landmark_count[0])}
        return self.batch.observation()[0], info

    def step(self, action):
        if self.continuous:
            if np.shape(action) != (3,):
                raise SlampilotError(f"action: expected spline parameters (m0, delta, m1) of "
                                     f"shape (3,), got shape {np.shape(action)}")
            res = self.batch.step(spline_params=to_spline_params(action, self.action_space))
        else:
            # Discrete.contains takes True for 1: a flag is not an action index.
            if isinstance(action, (bool, np.bool_)) or not self.action_space.contains(action):
                raise SlampilotError(f"action {action!r} is not in {self.action_space}")
            res = self.batch.step(actions=np.array([int(action)]))
        obs = self.batch.observation()[0]
        return obs, float(res.reward[0]), bool(res.terminated), False, scalar_info(res.info, 0)


class LegContinuousEnv(LegEnv):
    """:class:`LegEnv` whose action is the spline's parameters, ``(m0, delta, m1)`` in a Box.

    ``m0`` and ``m1`` range over the action set's tangent scales (multiples of the leg's
    straight-line length), ``delta`` (the arrival heading's offset from the leg's bearing,
    radians) over -pi .. pi; actions outside the box are clipped to it.  The 160-action grid is
    a subset of the box.
    """

    continuous = True
