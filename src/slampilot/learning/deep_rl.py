"""Deep-RL baselines: PPO, DQN and SAC (Stable-Baselines3) on the vector environment.

``slampilot train CONFIG --algo ppo|dqn|sac`` lands here (:func:`train_network`).  The learner
drives :class:`~slampilot.envs.vector.LegVectorEnv` (every sub-environment's leg in one kernel
call) through a thin adapter to Stable-Baselines3's ``VecEnv``; after training, the network's
weights are exported into a :class:`~slampilot.learning.network_policy.NetworkPolicy` whose
forward pass runs in NumPy, so the policy file holds JSON and ``.npy`` arrays only and loads
with neither pickle nor torch.

The budget is counted in legs simulated, as PSDP's is (one environment step is one leg), so
the two can be compared at equal budgets; the default is the legs PSDP simulates for the same
config (:func:`psdp_legs`).  Episodes are ``psdp.horizon`` legs in ``world.landmarks``
landmarks (PSDP's training world); the sub-environments are seeded from :data:`TRAIN_SEED_BASE`
upwards, far from the seeds evaluations draw their trials from.  Undiscounted returns
(``gamma = 1``): an episode is ``T`` legs and the objective is the sum of their rewards, as in
PSDP.  Stable-Baselines3 and Gymnasium are the optional extra ``rl``, imported on first use.
"""

from __future__ import annotations

import math
import random
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..checks import check_count, is_integer
from ..config import MAX_M1, Config
from ..errors import ArgumentError, SlampilotError
from ..progress import ProgressCallback, report
from .network_policy import NetworkPolicy
from .psdp import legs_per_step

ALGOS = ("psdp", "ppo", "dqn", "sac")
"""What ``train --algo`` takes."""

DISCRETE_ALGOS = ("ppo", "dqn")
CONTINUOUS_ALGOS = ("ppo", "sac")

TRAIN_SEED_BASE = 1_000_000_000
"""Sub-environment ``j`` of a deep-RL run at config seed ``s`` is seeded
``TRAIN_SEED_BASE + SEEDS_PER_RUN s + j``; evaluations draw from their own, smaller seeds."""

SEEDS_PER_RUN = 1000
"""The most sub-environments a run may have: run ``s``'s seeds end below run ``s + 1``'s, so
two config seeds never train on the same episodes."""


def require_rl() -> None:
    """Import Stable-Baselines3 and Gymnasium, or fail with one line naming the extra."""
    try:
        import gymnasium  # noqa: F401
        import stable_baselines3  # noqa: F401
    except ImportError as exc:
        raise SlampilotError(f"--algo ppo/dqn/sac needs the optional extra rl (pip install "
                             f"'slampilot[rl]'): {exc.name or exc} is not installed") from None


def psdp_legs(cfg: Config) -> int:
    """Legs PSDP simulates for ``cfg``: ``m1 A m2 T (T + 1) / 2`` roll-out legs (step ``t``
    rolls each action out for ``T - t + 1`` legs), plus the hand roll-in's legs
    (:func:`slampilot.learning.psdp.legs_per_step`)."""
    return int(sum(legs_per_step(cfg, t) for t in range(1, cfg.psdp.horizon + 1)))


@dataclass(frozen=True)
class DeepRLSettings:
    """The learner's settings (the defaults are what ``train`` uses).

    ``envs`` sub-environments step together (one kernel call); the rest are
    Stable-Baselines3's hyperparameters of each algorithm, chosen for a small observation
    (``3 k`` features), a short undiscounted episode and a budget of ~10^5 legs.
    """

    envs: int = 64
    net: tuple[int, ...] = (64, 64)
    learning_rate: float = 3e-4
    ppo_steps: int = 32  # per sub-environment per rollout: 2048 legs per update
    ppo_batch: int = 256
    ppo_epochs: int = 10
    ppo_entropy: float = 0.01
    dqn_buffer: int = 100_000
    dqn_batch: int = 128
    dqn_starts: int = 5_000
    dqn_exploration: float = 0.3
    dqn_target_every: int = 2_000
    sac_buffer: int = 100_000
    sac_batch: int = 256
    sac_starts: int = 5_000
    gradient_steps: int = 2  # per vector step of the off-policy learners (DQN, SAC)
    torch_threads: int = 1  # small networks: the cores are the kernel's

    def check(self) -> None:
        """Refuse settings Stable-Baselines3 or torch would fail on deep inside (a batch of 0
        is an ``AssertionError``, 0 threads a ``RuntimeError``) or train nonsense with (a
        zero-width layer, a NaN learning rate).

        Raises
        ------
        ArgumentError
            Naming the setting.
        """
        counts = {"ppo_steps": 1, "ppo_batch": 1, "ppo_epochs": 1, "dqn_buffer": 1,
                  "dqn_batch": 1, "dqn_starts": 0, "dqn_target_every": 1, "sac_buffer": 1,
                  "sac_batch": 1, "sac_starts": 0, "gradient_steps": 1, "torch_threads": 1}
        for name, low in counts.items():
            check_count(name, getattr(self, name), low)
        if not isinstance(self.net, (tuple, list)) or not self.net \
                or not all(is_integer(w) and w >= 1 for w in self.net):
            raise ArgumentError("net", f"must be layer widths >= 1, got {self.net!r}")
        for name, lo, hi in (("learning_rate", 0.0, 1.0), ("ppo_entropy", 0.0, 1.0),
                             ("dqn_exploration", 0.0, 1.0)):
            v = getattr(self, name)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
            if not ok or not lo <= v <= hi or (name == "learning_rate" and v == 0.0):
                raise ArgumentError(name, f"must be a finite number in "
                                          f"{'(0' if name == 'learning_rate' else '[0'}, 1], "
                                          f"got {v!r}")


@dataclass
class NetworkTraining:
    """What :func:`train_network` gives: the final policy and snapshots along the way."""

    policy: NetworkPolicy
    snapshots: list[tuple[int, NetworkPolicy]] = field(default_factory=list)
    legs: int = 0
    seconds: float = 0.0
    model: Any = None  #: the Stable-Baselines3 model (not saved: the policy file is the result)


def check_algo(algo: str, continuous: bool) -> None:
    """Refuse an algorithm that does not fit the action space (DQN is discrete only, SAC
    continuous only).

    Raises
    ------
    ArgumentError
        For the parameter ``algo``.
    """
    if algo not in ALGOS:
        raise ArgumentError("algo", f"expected one of {', '.join(ALGOS)}, got {algo!r}")
    if algo == "psdp" and continuous:
        raise ArgumentError("algo", "psdp chooses among the action set's splines; "
                                    "--continuous is for ppo and sac")
    if algo == "dqn" and continuous:
        raise ArgumentError("algo", "dqn needs discrete actions (leave out --continuous)")
    if algo == "sac" and not continuous:
        raise ArgumentError("algo", "sac needs continuous actions (add --continuous)")


def sb3_vec_env(vec):
    """``vec`` (:class:`~slampilot.envs.vector.LegVectorEnv`) as a Stable-Baselines3 ``VecEnv``:
    lists of info dicts, ``terminal_observation`` at an episode's end, seeds through
    ``seed()``."""
    from stable_baselines3.common.vec_env import VecEnv

    class LegSB3VecEnv(VecEnv):
        def __init__(self):
            self.vec = vec  # before the base class asks for the render mode
            super().__init__(vec.num_envs, vec.single_observation_space,
                             vec.single_action_space)
            self._actions = None

        def reset(self):
            seeds = self._seeds
            seed = None if seeds[0] is None else [int(s) for s in seeds]
            obs, _ = self.vec.reset(seed=seed)
            self._reset_seeds()
            return obs

        def step_async(self, actions):
            self._actions = actions

        def step_wait(self):
            obs, reward, term, trunc, info = self.vec.step(self._actions)
            B = self.num_envs
            infos: list[dict[str, Any]] = [{} for _ in range(B)]
            if term.any():
                final = info["final_info"]
                for b in range(B):
                    infos[b] = {k: v[b] for k, v in final.items() if not k.startswith("_")}
                    infos[b]["terminal_observation"] = info["final_obs"][b]
                    infos[b]["TimeLimit.truncated"] = False
            return obs, reward.astype(np.float32), term | trunc, infos

        def close(self):
            self.vec.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(self.vec, attr_name)] * len(self._indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            raise AttributeError(f"cannot set {attr_name} on the leg environments")

        def env_method(self, method_name, *args, indices=None, **kwargs):
            raise AttributeError(f"the leg environments have no method {method_name} to call")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._indices(indices))

        def _indices(self, indices):
            if indices is None:
                return range(self.num_envs)
            return [indices] if isinstance(indices, int) else indices

    return LegSB3VecEnv()


def dense_layers(modules) -> tuple[list[np.ndarray], list[np.ndarray], list[str]]:
    """Weights, biases and activations of a chain of torch modules (Linear, Tanh, ReLU,
    Flatten, Identity); anything else is refused."""
    import torch

    weights, biases, acts = [], [], []
    for m in modules:
        if isinstance(m, torch.nn.Linear):
            weights.append(m.weight.detach().cpu().numpy().astype(np.float32))
            biases.append(m.bias.detach().cpu().numpy().astype(np.float32))
            acts.append("identity")
        elif isinstance(m, (torch.nn.Tanh, torch.nn.ReLU)):
            if not acts or acts[-1] != "identity":
                raise SlampilotError(f"export: {type(m).__name__} without a layer before it")
            acts[-1] = "tanh" if isinstance(m, torch.nn.Tanh) else "relu"
        elif isinstance(m, (torch.nn.Flatten, torch.nn.Identity)):
            continue
        elif isinstance(m, torch.nn.Sequential):
            w, b, a = dense_layers(list(m))
            weights += w
            biases += b
            acts += a
        else:
            raise SlampilotError(f"export: cannot run a {type(m).__name__} layer in NumPy")
    return weights, biases, acts


def export_policy(model, algo: str, cfg: Config, vec, training: dict) -> NetworkPolicy:
    """The deterministic policy of a trained Stable-Baselines3 ``model`` as a
    :class:`NetworkPolicy`."""
    from stable_baselines3.common.torch_layers import FlattenExtractor

    pol = model.policy
    if algo == "dqn":
        chain, head = [pol.q_net.q_net], "argmax"
        extractor = pol.q_net.features_extractor
    elif algo == "sac":
        chain, head = [pol.actor.latent_pi, pol.actor.mu], "tanh_box"
        extractor = pol.actor.features_extractor
    else:
        chain = [pol.mlp_extractor.policy_net, pol.action_net]
        head = "clip_box" if vec.continuous else "argmax"
        extractor = pol.pi_features_extractor
    if not isinstance(extractor, FlattenExtractor):
        raise SlampilotError(f"export: cannot run a {type(extractor).__name__} in NumPy")
    w, b, a = dense_layers(chain)
    low = high = None
    if head != "argmax":
        low = vec.single_action_space.low.astype(np.float64)
        high = vec.single_action_space.high.astype(np.float64)
    return NetworkPolicy(cfg, w, b, a, head, vec.legs, vec.batch.remaining_in_obs, low=low,
                         high=high, algo=algo, training=training)


@contextmanager
def kept_global_state(torch_threads: int):
    """Run with torch on ``torch_threads`` threads; restore the caller's thread count and
    Python's, NumPy's and torch's global random states on leaving.

    Stable-Baselines3 seeds all three streams from the model's seed (``set_random_seed`` in
    the model's constructor) and draws from them while it learns; a caller's own global streams
    must not come back reseeded from a training (the library itself never draws from them),
    nor its torch on another number of threads.
    """
    import torch

    from ..sim.threads import numba_threads

    py, np_state, th = random.getstate(), np.random.get_state(), torch.get_rng_state()
    # CUDA's streams too where CUDA runs (torch.manual_seed seeds every device)
    cuda = torch.cuda.get_rng_state_all() if torch.cuda.is_initialized() else None
    threads = torch.get_num_threads()
    # numba's pool started now, not at the first environment step: starting it sets the
    # thread count of the OpenMP runtime torch shares (slampilot.sim.threads)
    numba_threads()
    torch.set_num_threads(torch_threads)
    try:
        yield
    finally:
        random.setstate(py)
        np.random.set_state(np_state)
        torch.set_rng_state(th)
        if cuda is not None:
            torch.cuda.set_rng_state_all(cuda)
        torch.set_num_threads(threads)


def make_model(algo: str, env, settings: DeepRLSettings, seed: int):
    """A Stable-Baselines3 model of ``algo`` on ``env``."""
    import torch
    from stable_baselines3 import DQN, PPO, SAC

    s = settings
    net = list(s.net)
    common = dict(learning_rate=s.learning_rate, gamma=1.0, seed=seed, verbose=0,
                  device="cpu")
    if algo == "ppo":
        return PPO("MlpPolicy", env, n_steps=s.ppo_steps, batch_size=s.ppo_batch,
                   n_epochs=s.ppo_epochs, ent_coef=s.ppo_entropy,
                   policy_kwargs=dict(net_arch=dict(pi=net, vf=net),
                                      activation_fn=torch.nn.Tanh), **common)
    if algo == "dqn":
        return DQN("MlpPolicy", env, buffer_size=s.dqn_buffer, batch_size=s.dqn_batch,
                   learning_starts=s.dqn_starts, exploration_fraction=s.dqn_exploration,
                   target_update_interval=s.dqn_target_every, train_freq=1,
                   gradient_steps=s.gradient_steps, policy_kwargs=dict(net_arch=net), **common)
    return SAC("MlpPolicy", env, buffer_size=s.sac_buffer, batch_size=s.sac_batch,
               learning_starts=s.sac_starts, train_freq=1, gradient_steps=s.gradient_steps,
               policy_kwargs=dict(net_arch=net), **common)


def train_network(cfg: Config, algo: str, continuous: bool = False, legs: int | None = None,
                  settings: DeepRLSettings | None = None, snapshot_legs=(),
                  callback: ProgressCallback | None = None) -> NetworkTraining:
    """Train ``algo`` on the vector environment for a budget of ``legs`` legs.

    Parameters
    ----------
    cfg : Config
    algo : {"ppo", "dqn", "sac"}
    continuous : bool
        Spline parameters (a ``Box``) rather than the action set's splines.
    legs : int, optional
        The budget (default :func:`psdp_legs`); rounded up to whole vector steps.
    settings : DeepRLSettings, optional
    snapshot_legs : sequence of int
        Also export the policy when these many legs have been simulated (learning curves).
    callback : callable, optional
        Receives a :class:`~slampilot.progress.Progress` (task ``train``, unit ``leg``).

    Returns
    -------
    NetworkTraining
    """
    require_rl()
    check_algo(algo, continuous)
    if algo == "psdp":
        raise ArgumentError("algo", "psdp trains with slampilot.learning.train")
    s = DeepRLSettings() if settings is None else settings
    if not isinstance(s, DeepRLSettings):
        raise ArgumentError("settings", f"must be DeepRLSettings, got {type(s).__name__}")
    s.check()
    # The sub-environments first: a budget below one step of 5000 of them is their fault.
    if not is_integer(s.envs) or not 1 <= s.envs <= SEEDS_PER_RUN:
        raise ArgumentError("envs", f"{s.envs!r} sub-environments: between 1 and "
                                    f"{SEEDS_PER_RUN} (each run's episodes are seeded in a "
                                    f"block of {SEEDS_PER_RUN})")
    if legs is not None and (not is_integer(legs) or legs < 1):
        raise ArgumentError("legs", f"must be a whole number of legs >= 1, got {legs!r}")
    budget = psdp_legs(cfg) if legs is None else int(legs)
    most = psdp_legs(cfg.replace(psdp={"m1": MAX_M1}))
    if budget > most:
        raise ArgumentError("legs", f"a budget of {budget:,} legs is more than PSDP's largest "
                                    f"run for this config ({most:,} legs at psdp.m1 = "
                                    f"{MAX_M1:,})")
    if budget < s.envs:
        raise ArgumentError("legs", f"a budget of {budget} legs is less than one step of "
                                    f"{s.envs} sub-environments")
    with kept_global_state(s.torch_threads):
        return _train(cfg, algo, continuous, budget, s, snapshot_legs, callback)


def _train(cfg: Config, algo: str, continuous: bool, budget: int, s: DeepRLSettings,
           snapshot_legs, callback: ProgressCallback | None) -> NetworkTraining:
    """:func:`train_network`'s training, its inputs checked: the environment, the model and
    its learning (inside :func:`kept_global_state`)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    from ..envs.vector import LegVectorEnv

    vec = LegVectorEnv(s.envs, continuous=continuous, config=cfg)
    env = sb3_vec_env(vec)
    model = make_model(algo, env, s, cfg.seed)
    # a logger with no outputs: Stable-Baselines3's default one makes an empty folder in the
    # system's temporary directory for every run (``logger.configure`` with no folder)
    model.set_logger(Logger(folder=None, output_formats=[]))
    # after the model: Stable-Baselines3's constructor seeds its env with the config's seed
    # (``set_random_seed``), which would make sub-environment 0 drive evaluate's own trials
    env.seed(TRAIN_SEED_BASE + SEEDS_PER_RUN * cfg.seed)
    marks = sorted(int(m) for m in snapshot_legs if 0 < int(m) < budget)
    snapshots: list[tuple[int, NetworkPolicy]] = []
    t0 = time.perf_counter()

    def figures(done: int) -> dict:
        return {"algo": algo, "continuous": bool(continuous), "legs": int(done),
                "envs": s.envs, "net": list(s.net)}

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            done = self.num_timesteps
            while marks and done >= marks[0]:
                marks.pop(0)
                snapshots.append((done, export_policy(self.model, algo, cfg, vec,
                                                      figures(done))))
            report(callback, "train", min(done, budget), budget, unit="leg")
            return True

    try:
        model.learn(total_timesteps=budget, callback=Progress())
    finally:
        env.close()
    done = int(model.num_timesteps)
    report(callback, "train", budget, budget, unit="leg", finished=True)
    policy = export_policy(model, algo, cfg, vec, figures(done))
    return NetworkTraining(policy, snapshots, done, time.perf_counter() - t0, model)


def train_network_file(cfg: Config, out: str | Path, algo: str, continuous: bool = False,
                       legs: int | None = None, settings: DeepRLSettings | None = None,
                       callback: ProgressCallback | None = None,
                       inputs: dict | None = None) -> NetworkTraining:
    """:func:`train_network`, then write the policy file ``out`` (atomically) and its log
    ``OUT.log.json`` (wall time, legs per second)."""
    from ..fileio import atomic_write_json
    from .training import check_training_outputs, log_path

    require_rl()
    check_algo(algo, continuous)
    check_training_outputs(out, inputs)
    res = train_network(cfg, algo, continuous, legs, settings, callback=callback)
    res.policy.save(out)
    atomic_write_json(log_path(out), {"algo": algo, "continuous": bool(continuous),
                                      "legs": res.legs, "seconds": res.seconds,
                                      "legs_per_second": res.legs / max(res.seconds, 1e-9)})
    return res
