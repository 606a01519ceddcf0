"""The decision problem as a Gymnasium vector environment: ``num_envs`` legs per kernel call.

:class:`LegVectorEnv` is ``num_envs`` copies of :class:`~slampilot.envs.single.LegEnv` (or of
:class:`~slampilot.envs.single.LegContinuousEnv`) behind Gymnasium's vector API, but its
``step`` drives every sub-environment's leg in one call of the compiled batched kernel instead
of one Python environment per leg.  It gives what ``gymnasium.vector.SyncVectorEnv`` over the
single environments gives with ``autoreset_mode=SAME_STEP`` (the tests compare the two): every
episode has ``T`` legs, so the sub-environments start and end together, and on the step that
ends them the observations returned are the next episodes' first ones, the last ones in
``info["final_obs"]`` and the last step's info in ``info["final_info"]``.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..checks import is_integer
from ..errors import SlampilotError
from ..sim.scenarios import check_noise_memory
from .episodes import EpisodeBatch, check_counts, check_env_seed, episode_legs
from .single import (check_flag, continuous_action_space, observation_space, resolve_config,
                     to_spline_params)


def batched_info(info: dict, B: int) -> dict:
    """A vector environment's info: every array with its all-true ``_key`` mask."""
    out: dict = {}
    for key, val in info.items():
        out[key] = val
        out[f"_{key}"] = np.ones(B, dtype=np.bool_)
    return out


class LegVectorEnv(VectorEnv):
    """``num_envs`` leg environments stepped by one kernel call.

    Parameters
    ----------
    num_envs : int
    continuous : bool
        Spline parameters (``Box``) rather than spline indices (``Discrete``) as actions.
    config, legs, remaining_in_obs, threads
        As for :class:`~slampilot.envs.single.LegEnv`.
    landmarks : int, optional
        The landmark count of every episode (one: a kernel call drives worlds of one size).

    Notes
    -----
    ``reset(seed=s)`` seeds sub-environment ``i`` with ``s + i`` (Gymnasium's convention), or
    with ``s[i]`` for a list; sub-environment ``i`` then runs the episodes a
    :class:`~slampilot.envs.single.LegEnv` reset with that seed runs.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int, continuous: bool = False, config=None,
                 legs: int | None = None, landmarks: int | None = None,
                 remaining_in_obs: bool | None = None, threads: int | None = None):
        if not is_integer(num_envs) or num_envs < 1:
            raise SlampilotError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
        cfg = resolve_config(config)
        T = episode_legs(legs, cfg)
        remaining = T > 1 if remaining_in_obs is None else check_flag(remaining_in_obs,
                                                                     "remaining_in_obs")
        counts = check_counts(landmarks, cfg)
        if len(counts) != 1:
            raise SlampilotError("landmarks: a vector environment takes one landmark count")
        # The first reset's check, made before the spaces and seeds of num_envs are built
        check_noise_memory(cfg, int(num_envs), T, counts[0])
        self.config = cfg
        self.render_mode = None
        self.continuous = check_flag(continuous, "continuous")
        self.num_envs = int(num_envs)
        self.batch = EpisodeBatch(cfg, T, counts, remaining, threads)
        self.single_observation_space = observation_space(cfg, remaining)
        self.single_action_space = (continuous_action_space(cfg) if self.continuous
                                    else spaces.Discrete(self.batch.n_actions))
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._seeds: list[int] | None = None
        self._episodes = np.zeros(self.num_envs, dtype=np.int64)

    @property
    def legs(self) -> int:
        """``T``, legs per episode."""
        return self.batch.legs

    def _begin(self) -> dict:
        self.batch.begin(self._seeds, self._episodes)
        info = {"episode_index": self._episodes.copy(),
                "landmarks": self.batch.landmark_count.copy()}
        self._episodes += 1
        return batched_info(info, self.num_envs)

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise SlampilotError(f"seed: expected {self.num_envs} seeds, got {len(seed)}")
            seeds = [check_env_seed(s) for s in seed]
            super().reset(seed=seeds[0])
        elif seed is not None:
            first = check_env_seed(seed, self.num_envs)
            seeds = [first + i for i in range(self.num_envs)]
            super().reset(seed=first)
        else:
            super().reset()
            seeds = self._seeds
            if seeds is None:
                seeds = [int(s) for s in self.np_random.integers(0, 2**62, self.num_envs)]
        if seed is not None or self._seeds is None:
            self._seeds = seeds
            self._episodes[:] = 0
        info = self._begin()
        return self.batch.observation(), info

    def step(self, actions):
        if self._seeds is None:
            raise SlampilotError("step before reset")
        if self.continuous:
            a = np.asarray(actions)
            if a.shape != (self.num_envs, 3):
                raise SlampilotError(f"actions: expected shape ({self.num_envs}, 3), "
                                     f"got {a.shape}")
            res = self.batch.step(spline_params=to_spline_params(a, self.single_action_space))
        else:
            a = np.asarray(actions)
            # Integer indices only, as the single environment takes: a bool array would
            # drive splines 1 and 0, floats would be rounded.
            if a.shape != (self.num_envs,) or a.dtype.kind not in "iu" \
                    or not self.action_space.contains(a.astype(self.action_space.dtype)):
                raise SlampilotError(f"actions: expected {self.num_envs} action indices in "
                                     f"0..{self.batch.n_actions - 1}")
            res = self.batch.step(actions=a.astype(np.int64))
        obs = self.batch.observation()
        B = self.num_envs
        terminated = np.full(B, res.terminated, dtype=np.bool_)
        truncated = np.zeros(B, dtype=np.bool_)
        info = batched_info(res.info, B)
        if res.terminated:
            final_obs = np.empty(B, dtype=object)
            for b in range(B):
                final_obs[b] = obs[b]
            final = {"final_obs": final_obs, "_final_obs": np.ones(B, dtype=np.bool_),
                     "final_info": info, "_final_info": np.ones(B, dtype=np.bool_)}
            info = {**final, **self._begin()}
            obs = self.batch.observation()
        return obs, res.reward.astype(np.float64), terminated, truncated, info

    def close_extras(self, **kwargs) -> None:
        self.batch.close()
