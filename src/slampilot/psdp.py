"""Policy Search by Dynamic Programming (Bagnell et al. 2003; paper sec. III-A, fig. 2).

PSDP learns ``pi_1 .. pi_T`` backwards.  For ``t = T`` down to 1 it draws ``m1`` start states
(uniform pose, fresh landmarks and waypoints, fresh EKF), rolls every action out ``m2`` times
(take the action for one leg, then follow the already learned ``pi_{t+1} .. pi_T``), labels each
state with its best action and fits a multi-class SVM to the (features, label) pairs.

Work is cut into *chunks* of ``psdp.chunk`` start states.  A chunk's result depends only on the
config, the step and the chunk's index (each start state draws from its own child of the seed),
so it is the same wherever it runs: in this process, on local worker processes, or on a Dask
cluster, and a run can stop after any chunk and resume to the same bytes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Config
from .mdp import features
from .policy import OneStepClassifier, Policy
from .rollout import BatchState, Controller, LegSimulator, Scenarios


def start_state_seeds(cfg: Config, t: int, first: int, count: int) -> list[np.random.SeedSequence]:
    """Seeds of start states ``first .. first + count - 1`` of PSDP step ``t`` (1-based)."""
    return [np.random.SeedSequence([cfg.seed, 0x5D9, t, i]) for i in range(first, first + count)]


def sample_start_states(cfg: Config, t: int, first: int, count: int) -> Scenarios:
    """The start states of a chunk as scenarios, ``m2`` per start state (same landmarks, start and
    waypoints; independent noise streams), state-major: scenario ``i * m2 + r``."""
    T, m2, k = cfg.psdp.horizon, cfg.psdp.m2, cfg.lookahead
    legs = T - t + 1
    rngs = [np.random.default_rng(s) for s in start_state_seeds(cfg, t, first, count)]
    base = Scenarios.from_generators(cfg, rngs, legs, extra_waypoints=k - 1)
    if m2 == 1:
        return base
    idx = np.repeat(np.arange(count), m2)
    sc = base.subset(idx)
    # Rollouts after the first draw fresh noise from the same per-state streams.
    for i, rng in enumerate(rngs):
        for r in range(1, m2):
            sc.eps_motion[i * m2 + r] = rng.standard_normal(sc.eps_motion.shape[1:])
            sc.eps_meas[i * m2 + r] = rng.standard_normal(sc.eps_meas.shape[1:])
    return sc


@dataclass
class ChunkResult:
    """Features (n, 3k), labels (n,) and estimated values (n, A) of a chunk's start states."""

    index: int
    features: np.ndarray
    labels: np.ndarray
    values: np.ndarray
    legs: int


def step_chunk(cfg: Config, t: int, chunk: int, later: list[OneStepClassifier],
               threads: int | None = None) -> ChunkResult:
    """Estimate the value of every action at the start states of one chunk of PSDP step ``t``.

    Parameters
    ----------
    cfg : Config
    t : int
        PSDP step, 1-based (``pi_t`` is being learned).
    chunk : int
        Chunk index; start states ``chunk * psdp.chunk`` onwards.
    later : list of OneStepClassifier
        ``pi_{t+1} .. pi_T``, already learned.
    threads : int, optional
        Numba threads for the leg kernel.
    """
    T, m1, m2, size = cfg.psdp.horizon, cfg.psdp.m1, cfg.psdp.m2, cfg.psdp.chunk
    k = cfg.lookahead
    first = chunk * size
    n = min(size, m1 - first)
    sc = sample_start_states(cfg, t, first, n)
    sim = LegSimulator(cfg, threads=threads)
    A = sim.n_actions
    legs = T - t + 1
    scen = np.repeat(np.arange(n * m2), A)
    actions = np.tile(np.arange(A), n * m2)
    state = BatchState.fresh(cfg, sc, scen)
    base = sc.subset(np.arange(0, n * m2, m2))
    feats = features(base.start, base.waypoints[:, :k])
    total = sim.run(state, sc, 0, actions).reward
    for j in range(1, legs):
        f = features(state.estimate, sc.waypoints[state.scenario, j:j + k])
        a = later[j - 1].predict(f)
        total = total + sim.run(state, sc, j, a).reward
    values = total.reshape(n, m2, A).mean(axis=1)
    # argmax takes the lowest action index among equal values: a deterministic tie-break.
    labels = np.argmax(values, axis=1).astype(np.int64)
    return ChunkResult(chunk, feats, labels, values, len(state) * legs)


def n_chunks(cfg: Config) -> int:
    return -(-cfg.psdp.m1 // cfg.psdp.chunk)


def legs_per_step(cfg: Config, t: int) -> int:
    """Leg simulations of PSDP step ``t``: ``m1 m2 A (T - t + 1)``."""
    return cfg.psdp.m1 * cfg.psdp.m2 * cfg.n_actions * (cfg.psdp.horizon - t + 1)


def fit_step(cfg: Config, results: list[ChunkResult]) -> tuple[OneStepClassifier, np.ndarray]:
    """The SVM of one step from its chunks (in chunk order)."""
    results = sorted(results, key=lambda r: r.index)
    X = np.concatenate([r.features for r in results])
    y = np.concatenate([r.labels for r in results])
    return OneStepClassifier.fit(X, y, cfg.svm.C, cfg.svm.gamma), y


class PolicyController(Controller):
    """Drives with a learned :class:`~slampilot.policy.Policy`: at each leg, the step for the
    number of legs remaining (a T-step policy driven for more legs repeats ``pi_1``)."""

    def __init__(self, policy: Policy, name: str = "learned", step: int | None = None):
        self.policy = policy
        self.name = name
        self.step = step  # force one step (the chained one-step policy uses pi_1 throughout)

    def choose(self, sim, state, scenarios, leg, legs_total):
        k = self.policy.lookahead
        wps = scenarios.waypoints[state.scenario, leg:leg + k]
        if wps.shape[1] < k:  # past the scenario's waypoints: repeat the last one
            pad = np.repeat(wps[:, -1:], k - wps.shape[1], axis=1)
            wps = np.concatenate([wps, pad], axis=1)
        step = self.policy.step_for_leg(leg, legs_total) if self.step is None else self.step
        return self.policy.act_batch(state.estimate, wps, step=step)


def step_training_figures(labels: np.ndarray, legs: int) -> dict:
    """The deterministic training figures of one step: samples, legs simulated, label counts
    (wall-clock times vary between runs and are kept out of policy files)."""
    vals, counts = np.unique(labels, return_counts=True)
    return {"samples": int(labels.size), "legs": int(legs),
            "label_counts": {str(int(v)): int(c) for v, c in zip(vals, counts)}}


def training_record(cfg: Config, figures: dict[int, dict]) -> dict:
    """The ``training`` dict of a policy file, from the figures of every step."""
    T = cfg.psdp.horizon
    return {"steps": [figures[t] for t in range(1, T + 1)],
            "legs": sum(legs_per_step(cfg, t) for t in range(1, T + 1))}


def train_in_process(cfg: Config, threads: int | None = None) -> Policy:
    """Train a policy in this process, without checkpoints or progress (small runs and tests);
    gives the same policy as :func:`slampilot.training.train`."""
    T = cfg.psdp.horizon
    steps: list[OneStepClassifier | None] = [None] * T
    figures = {}
    for t in range(T, 0, -1):
        later = list(steps[t:])  # pi_{t+1} .. pi_T
        results = [step_chunk(cfg, t, c, later, threads) for c in range(n_chunks(cfg))]
        steps[t - 1], y = fit_step(cfg, results)
        figures[t] = step_training_figures(y, legs_per_step(cfg, t))
    return Policy(cfg, steps, training=training_record(cfg, figures))
