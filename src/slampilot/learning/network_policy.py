"""A policy that is a small neural network, run in NumPy: the deep-RL baselines' policy.

A :class:`NetworkPolicy` is a stack of dense layers (weights and biases exported from the trained
network, float32 as trained) and a head that turns the last layer's output into a decision:

``argmax``     the index of the largest output: a spline of the action set (DQN's Q-values,
               PPO's logits; the deterministic action of either);
``tanh_box``   ``low + (tanh(y) + 1) / 2 * (high - low)``: spline parameters ``(m0, delta, m1)``
               (SAC's deterministic action);
``clip_box``   ``y`` clipped to ``[low, high]``: spline parameters (PPO's Gaussian mean).

Its input is the observation of :mod:`slampilot.envs`: SPEC's features of the next ``k``
waypoints and, with ``remaining_in_obs``, the legs remaining over ``T``.  It drives like a
PSDP :class:`~slampilot.learning.policy.Policy` (the same ``lookahead``, ``horizon``,
``step_for_leg`` and ``act_batch``), so ``evaluate``, ``drive`` and the ``policy:FILE``
controller take it; a continuous one's ``act_batch`` gives ``(M, 3)`` spline parameters.  Its
file (:mod:`slampilot.learning.policy_file`) holds JSON and ``.npy`` arrays only: no pickle,
and no torch needed to load or run it.
"""

from __future__ import annotations

import json
import operator
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import __version__
from ..config import Config
from ..errors import InputError, SlampilotError
from ..models.features import features
from ..models.splines import ActionSet
from .policy import normalised_json, step_for_remaining

ACTIVATIONS = ("tanh", "relu", "identity")
HEADS = ("argmax", "tanh_box", "clip_box")


def activate(x: np.ndarray, kind: str) -> np.ndarray:
    """``kind`` applied elementwise (``identity``: unchanged)."""
    if kind == "tanh":
        return np.tanh(x)
    if kind == "relu":
        return np.maximum(x, np.float32(0.0))
    return x


class NetworkPolicy:
    """A dense network from observations to decisions.

    Parameters
    ----------
    config : Config
        The problem it was trained on.
    weights, biases : sequences of float32 arrays
        Layer ``i`` maps ``x`` to ``activations[i](x @ weights[i].T + biases[i])``;
        ``weights[i]`` has shape ``(out_i, in_i)`` (torch's layout).
    activations : sequence of str
        One of :data:`ACTIVATIONS` per layer (the last is usually ``identity``).
    head : str
        One of :data:`HEADS`.
    horizon : int
        ``T``, the legs of the episodes it was trained on.
    remaining_in_obs : bool
        Its input ends with the legs remaining over ``T``.
    low, high : (3,) float64, optional
        The box of spline parameters (continuous heads only).
    algo : str
        What trained it (``ppo``, ``dqn``, ``sac``).
    training : dict, optional
        JSON-able training figures.
    written_by : str, optional
        The library version that wrote the file it was loaded from.
    """

    kind = "network"

    def __init__(self, config: Config, weights: Sequence[np.ndarray], biases: Sequence[np.ndarray],
                 activations: Sequence[str], head: str, horizon: int, remaining_in_obs: bool,
                 low=None, high=None, algo: str = "", training: dict | None = None,
                 written_by: str | None = None) -> None:
        if not isinstance(config, Config):
            raise InputError(f"network policy: config must be a Config, got "
                             f"{type(config).__name__}")
        weights = [np.ascontiguousarray(w, dtype=np.float32) for w in weights]
        biases = [np.ascontiguousarray(b, dtype=np.float32) for b in biases]
        activations = [str(a) for a in activations]
        if not weights or not (len(weights) == len(biases) == len(activations)):
            raise InputError("network policy: need as many weights, biases and activations, "
                             "at least one layer")
        if any(a not in ACTIVATIONS for a in activations):
            raise InputError(f"network policy: activations must be in {ACTIVATIONS}")
        if head not in HEADS:
            raise InputError(f"network policy: head must be one of {HEADS}, got {head!r}")
        if isinstance(horizon, bool) or operator.index(horizon) < 1:
            raise InputError(f"network policy: horizon must be >= 1, got {horizon!r}")
        n_in = 3 * config.lookahead + int(bool(remaining_in_obs))
        for i, (w, b) in enumerate(zip(weights, biases)):
            if w.ndim != 2 or b.shape != (w.shape[0],):
                raise InputError(f"network policy: layer {i}: weight (out, in) and bias (out,) "
                                 f"do not fit: {w.shape}, {b.shape}")
            if w.shape[1] != n_in:
                raise InputError(f"network policy: layer {i} takes {w.shape[1]} inputs, "
                                 f"expected {n_in}")
            if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
                raise InputError(f"network policy: layer {i} has non-finite weights")
            n_in = w.shape[0]
        A = config.n_actions
        if head == "argmax":
            if n_in != A:
                raise InputError(f"network policy: {n_in} outputs for {A} actions")
            low = high = None
        else:
            if n_in != 3:
                raise InputError(f"network policy: {n_in} outputs for 3 spline parameters")
            low = np.asarray(low, dtype=np.float64)
            high = np.asarray(high, dtype=np.float64)
            if low.shape != (3,) or high.shape != (3,) or not np.all(np.isfinite(low)) \
                    or not np.all(np.isfinite(high)) or not np.all(low < high) \
                    or low[0] <= 0 or low[2] <= 0:
                raise InputError("network policy: the box of spline parameters must be finite, "
                                 "low < high, with tangent scales > 0")
        self._config = config
        self._weights = tuple(weights)
        self._biases = tuple(biases)
        for a in self._weights + self._biases:
            a.setflags(write=False)
        self._activations = tuple(activations)
        self._head = head
        self._horizon = int(horizon)
        self._remaining = bool(remaining_in_obs)
        self._low, self._high = low, high
        self._algo = str(algo)
        self._params = ActionSet.from_config(config.actions).params
        self._params.setflags(write=False)
        self._training = normalised_json({} if training is None else training,
                                         "network policy: training figures")
        self._written_by = written_by if isinstance(written_by, str) else None

    # -- what it is -----------------------------------------------------------------------------
    config = property(lambda self: self._config)
    weights = property(lambda self: self._weights)
    biases = property(lambda self: self._biases)
    activations = property(lambda self: self._activations)
    head = property(lambda self: self._head)
    horizon = property(lambda self: self._horizon)
    remaining_in_obs = property(lambda self: self._remaining)
    algo = property(lambda self: self._algo)
    written_by = property(lambda self: self._written_by)

    @property
    def continuous(self) -> bool:
        """It chooses spline parameters rather than one of the action set's splines."""
        return self._head != "argmax"

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The box of spline parameters ``(low, high)``, (3,) each; None for a discrete head."""
        return None if self._low is None else (self._low.copy(), self._high.copy())

    @property
    def params(self) -> np.ndarray:
        """The config's action set (A, 3): what a discrete head's indices name."""
        return self._params

    @property
    def n_actions(self) -> int:
        return int(self._params.shape[0])

    @property
    def lookahead(self) -> int:
        return self._config.lookahead

    @property
    def training(self) -> dict[str, Any]:
        return json.loads(json.dumps(self._training))

    def step_for_leg(self, leg_index: int, legs_total: int) -> int:
        """0-based step, as :meth:`Policy.step_for_leg`: ``T - r`` with ``r`` legs remaining
        (``r <= T``), else 0."""
        i, n = operator.index(leg_index), operator.index(legs_total)
        if not 0 <= i < n:
            raise InputError(f"leg_index must be in 0..{n - 1}, got {i}")
        return step_for_remaining(self._horizon, n - i)

    # -- deciding -------------------------------------------------------------------------------
    def observations(self, poses, waypoints, step: int = 0) -> np.ndarray:
        """The network's input for ``M`` states, (M, F) float32, as the environments give it."""
        t = operator.index(step)
        if not 0 <= t < self._horizon:
            raise InputError(f"step must be in 0..{self._horizon - 1}, got {t}")
        poses = np.asarray(poses, dtype=np.float64)
        wps = np.asarray(waypoints, dtype=np.float64)
        k = self.lookahead
        if poses.ndim != 2 or poses.shape[1] != 3 or wps.shape != (poses.shape[0], k, 2):
            raise InputError(f"act_batch: poses must be (M, 3) and waypoints (M, {k}, 2), got "
                             f"{poses.shape} and {wps.shape}")
        if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(wps))):
            raise InputError("act_batch: poses and waypoints must be finite")
        f = features(poses, wps)
        if self._remaining:
            f = np.concatenate([f, np.full((len(f), 1), (self._horizon - t) / self._horizon)],
                               axis=1)
        return f.astype(np.float32)

    def forward(self, obs: np.ndarray) -> np.ndarray:
        """The last layer's output for observations (M, F): (M, outputs) float32."""
        x = np.asarray(obs, dtype=np.float32)
        for w, b, a in zip(self._weights, self._biases, self._activations):
            x = activate(x @ w.T + b, a)
        return x

    def decide(self, obs: np.ndarray) -> np.ndarray:
        """Decisions for observations (M, F): (M,) int64 spline indices, or (M, 3) float64
        spline parameters."""
        y = self.forward(obs)
        bad = ~np.isfinite(y).all(axis=1)
        if bad.any():  # an argmax of NaN would be action 0, decided on nothing
            raise SlampilotError(f"numerical failure: the network policy's output is not finite "
                                 f"for {int(bad.sum())} of {len(y)} observations (weights that "
                                 f"overflow float32)")
        if self._head == "argmax":
            return np.argmax(y, axis=1).astype(np.int64)
        y = y.astype(np.float64)
        if self._head == "tanh_box":
            return self._low + 0.5 * (np.tanh(y) + 1.0) * (self._high - self._low)
        return np.clip(y, self._low, self._high)

    def act_batch(self, poses, waypoints, step: int = 0) -> np.ndarray:
        """Decisions for ``M`` states: (M,) spline indices, or (M, 3) spline parameters."""
        obs = self.observations(poses, waypoints, step)
        if len(obs) == 0:
            return np.zeros((0, 3) if self.continuous else 0,
                            dtype=np.float64 if self.continuous else np.int64)
        return self.decide(obs)

    def act(self, pose, waypoints, step: int = 0):
        """One decision: an int spline index, or (3,) spline parameters."""
        out = self.act_batch(np.asarray(pose, dtype=np.float64)[None],
                             np.asarray(waypoints, dtype=np.float64)[None], step)
        return out[0] if self.continuous else int(out[0])

    # -- description and files ------------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        """A JSON-able description."""
        from .policy_file import FORMAT_NAME, FORMAT_VERSION

        return {"format": FORMAT_NAME, "format_version": FORMAT_VERSION,
                "policy_kind": self.kind, "library_version": self._written_by or __version__,
                "algo": self._algo, "horizon": self._horizon, "lookahead": self.lookahead,
                "inputs": int(self._weights[0].shape[1]),
                "layers": [[int(w.shape[1]), int(w.shape[0]), a]
                           for w, a in zip(self._weights, self._activations)],
                "head": self._head, "remaining_in_obs": self._remaining,
                "bounds": None if self._low is None else [self._low.tolist(),
                                                          self._high.tolist()],
                "parameters": int(sum(w.size + b.size for w, b in zip(self._weights,
                                                                       self._biases))),
                "training": self.training, "config": self._config.to_dict()}

    def to_bytes(self) -> bytes:
        from .policy_file import policy_to_bytes

        return policy_to_bytes(self)

    def save(self, path: str | Path) -> None:
        from .policy_file import save_policy

        save_policy(self, path)
