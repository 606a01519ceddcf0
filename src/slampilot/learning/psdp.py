"""Policy Search by Dynamic Programming (Bagnell et al. 2003; paper sec. III-A, fig. 2).

PSDP learns ``pi_1 .. pi_T`` backwards.  For ``t = T`` down to 1 it draws ``m1`` start states
(uniform pose, fresh landmarks and waypoints, fresh EKF), rolls every action out ``m2`` times
(take the action for one leg, then follow the already learned ``pi_{t+1} .. pi_T``), labels each
state with its best action and fits a multi-class SVM to the (features, label) pairs.

Work is cut into *chunks* of ``psdp.chunk`` start states.  A chunk's result depends only on the
config, the step and the chunk's index (each start state draws from its own child of the seed),
so it is the same wherever it runs: in this process, on local worker processes, or on a Dask
cluster, and a run can stop after any chunk and resume to the same bytes.  :func:`run_psdp` is
the one backward loop; where chunks run is an executor's business
(:mod:`slampilot.learning.executors`) and what survives a kill is a store's
(:mod:`slampilot.learning.checkpoint`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..checks import check_count, is_integer
from ..config import Config
from ..errors import ArgumentError, SlampilotError
from ..models.features import features
from ..progress import ProgressCallback, report
from ..models.follower import HAND
from ..models.world import sample_landmarks
from ..sim.scenarios import Scenarios, sample_true_start
from ..sim.simulator import LegSimulator
from ..sim.state import BatchState
from .policy import Policy, label_counts
from .svm import OneStepClassifier


def start_state_seeds(cfg: Config, t: int, first: int, count: int) -> list[np.random.SeedSequence]:
    """Seeds of start states ``first .. first + count - 1`` of PSDP step ``t`` (1-based)."""
    return [np.random.SeedSequence([cfg.seed, 0x5D9, t, i]) for i in range(first, first + count)]


def check_step(cfg: Config, t) -> int:
    """``t`` as a PSDP step, refused unless a whole number in ``1 .. psdp.horizon`` (step 0 or
    T + 1 gave start states and leg counts of steps that do not exist).

    Raises
    ------
    ArgumentError
        For the parameter ``t``.
    """
    if not is_integer(t) or not 1 <= t <= cfg.psdp.horizon:
        raise ArgumentError("t", f"must be a PSDP step from 1 to {cfg.psdp.horizon}, got {t!r}")
    return int(t)


def rollin_legs(cfg: Config, t: int) -> int:
    """Legs driven before step ``t``'s start state: ``t - 1`` with hand roll-in, else 0."""
    t = check_step(cfg, t)
    return t - 1 if cfg.psdp.start_states == "hand_rollin" else 0


def sample_start_states(cfg: Config, t: int, first: int, count: int) -> Scenarios:
    """The start states of a chunk as scenarios, ``m2`` per start state (same landmarks, start and
    waypoints; independent noise streams), state-major: scenario ``i * m2 + r``.

    With ``psdp.start_states = "hand_rollin"`` each scenario also holds the ``t - 1`` legs of
    the roll-in before them (their noise is the first roll-out's); with
    ``psdp.resample_landmarks`` the roll-outs after the first have landmarks of their own."""
    T, m2, k = cfg.psdp.horizon, cfg.psdp.m2, cfg.lookahead
    t = check_step(cfg, t)
    check_count("first", first, 0)
    check_count("count", count, 1)
    legs = rollin_legs(cfg, t) + T - t + 1
    rngs = [np.random.default_rng(s) for s in start_state_seeds(cfg, t, first, count)]
    base = Scenarios.from_generators(cfg, rngs, legs, extra_waypoints=k - 1)
    if m2 == 1:
        return base
    idx = np.repeat(np.arange(count), m2)
    sc = base.subset(idx)
    # Rollouts after the first draw fresh noise from the same per-state streams.
    # So do their true start poses: the value of a state averages over what the filter cannot
    # know.
    for i, rng in enumerate(rngs):
        for r in range(1, m2):
            sc.redraw_noise(i * m2 + r, rng)
            sc.start_true[i * m2 + r] = sample_true_start(rng, sc.start[i * m2 + r],
                                                          cfg.mdp.initial_pose_std)
            if cfg.psdp.resample_landmarks:
                sc.landmarks[i * m2 + r] = sample_landmarks(rng, sc.landmarks.shape[1],
                                                            cfg.world.size)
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
        ``pi_{t+1} .. pi_T``, already learned, in that order.
    threads : int, optional
        Numba threads for the leg kernel.
    """
    T, m1, m2, size = cfg.psdp.horizon, cfg.psdp.m1, cfg.psdp.m2, cfg.psdp.chunk
    k = cfg.lookahead
    t = check_step(cfg, t)
    if not is_integer(chunk) or not 0 <= chunk < n_chunks(cfg):
        raise ArgumentError("chunk", f"must be a chunk index in 0..{n_chunks(cfg) - 1}, got "
                                     f"{chunk!r}")
    if not isinstance(later, (list, tuple)) or len(later) != T - t:
        got = f"{len(later)}" if isinstance(later, (list, tuple)) else repr(later)
        raise ArgumentError("later", f"must be the {T - t} policies pi_{t + 1}..pi_{T}, got "
                                     f"{got}")
    first = chunk * size
    n = min(size, m1 - first)
    sc = sample_start_states(cfg, t, first, n)
    sim = LegSimulator(cfg, threads=threads)
    A = sim.n_actions
    legs = T - t + 1
    r0 = rollin_legs(cfg, t)  # leg index of the start state in each scenario
    # The start state of each of the n states: a fresh filter, or the hand controller's state
    # after the roll-in legs (driven once, on the first roll-out's scenario).
    start = BatchState.fresh(cfg, sc, np.arange(0, n * m2, m2))
    for j in range(r0):
        sim.run(start, sc, j, HAND)
    rows = np.repeat(np.arange(n), m2 * A)
    state = start.take(rows)
    state.scenario = np.repeat(np.arange(n * m2), A)  # roll-out r of state i: scenario i m2 + r
    if r0 == 0:  # each roll-out of a fresh state has its own true start (its own prior draw)
        state.true_pose = sc.start_true[state.scenario].copy()
    actions = np.tile(np.arange(A), n * m2)
    feats = features(start.estimate, sc.waypoints[np.arange(0, n * m2, m2), r0:r0 + k])
    total = sim.run(state, sc, r0, actions).reward
    for j in range(1, legs):
        f = features(state.estimate, sc.waypoints[state.scenario, r0 + j:r0 + j + k])
        a = later[j - 1].predict(f)  # leg j + 1 of the roll-out is driven by pi_{t+j}
        total = total + sim.run(state, sc, r0 + j, a).reward
    values = total.reshape(n, m2, A).mean(axis=1)
    bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
    if bad.size:
        raise SlampilotError(f"numerical failure: PSDP step {t}, start state "
                             f"{first + int(bad[0])}: an action's value is not finite (the run "
                             f"overflowed: too much noise for the filter?); no policy is written")
    # argmax takes the lowest action index among equal values: a deterministic tie-break.
    labels = np.argmax(values, axis=1).astype(np.int64)
    return ChunkResult(chunk, feats, labels, values, len(state) * legs + n * r0)


def check_chunk_memory(cfg: Config) -> None:
    """Refuse a config whose largest chunk would exceed the memory limit, before any work
    (:mod:`slampilot.sim.memory`): its noise streams and its ``chunk x m2 x A`` filters."""
    from ..sim import memory
    from ..sim.params import max_steps, stream_steps

    n = min(cfg.psdp.chunk, cfg.psdp.m1)
    S, T, N = n * cfg.psdp.m2, cfg.psdp.horizon, cfg.world.landmarks
    M = max_steps(cfg)
    need = (memory.noise_bytes(S + n + 1, T, stream_steps(cfg), N)
            + memory.filter_bytes(S * cfg.n_actions, N))
    memory.check(need, f"one training chunk ({n} start states x m2 = {cfg.psdp.m2} x "
                       f"{cfg.n_actions} actions, {T} leg(s) of up to {M} steps, {N} landmarks)",
                 f"psdp.chunk, world.landmarks, the actions or {memory.STEP_KEYS}")


def n_chunks(cfg: Config) -> int:
    """Chunks of one PSDP step."""
    return -(-cfg.psdp.m1 // cfg.psdp.chunk)


def legs_per_step(cfg: Config, t: int) -> int:
    """Leg simulations of PSDP step ``t``: ``m1 m2 A (T - t + 1)``, plus ``m1 (t - 1)`` roll-in
    legs with ``psdp.start_states = "hand_rollin"``."""
    return (cfg.psdp.m1 * cfg.psdp.m2 * cfg.n_actions * (cfg.psdp.horizon - t + 1)
            + cfg.psdp.m1 * rollin_legs(cfg, t))


def fit_step(cfg: Config, results) -> tuple[OneStepClassifier, np.ndarray]:
    """The SVM of one step from its chunks (taken in chunk order), and its labels
    (``psdp.labels``: see :func:`labels_and_weights`)."""
    results = sorted(results, key=lambda r: r.index)
    if not results:
        raise ArgumentError("results", "no chunk results to fit a step on")
    X = np.concatenate([r.features for r in results])
    if cfg.psdp.labels == "argmax":
        y = np.concatenate([r.labels for r in results])
        return OneStepClassifier.fit(X, y, cfg.svm.C, cfg.svm.gamma), y
    V = np.concatenate([r.values for r in results])
    y, w = labels_and_weights(cfg, X, V)
    return OneStepClassifier.fit(X, y, cfg.svm.C, cfg.svm.gamma, sample_weight=w), y


def labels_and_weights(cfg: Config, X: np.ndarray, values: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray | None]:
    """Labels (and sample weights) of a step's start states from their roll-out values.

    ``argmax``: the best action (lowest index on ties), no weights.  ``smoothed``: the best
    action of the values averaged over the ``psdp.smooth_k`` nearest start states in feature
    space (the state itself included): the leg's value depends on where the path passes
    landmarks, which the features cannot see, so one state's best action is a noisy label of
    what is best on average there.  ``regret_weighted``: the best action, weighted by the
    state's regret (best value minus the mean value over actions): states where the choice
    hardly matters count little.

    Parameters
    ----------
    X : (n, F) features; values : (n, A) estimated values (higher is better)
    """
    kind = cfg.psdp.labels
    if kind == "argmax":
        return np.argmax(values, axis=1).astype(np.int64), None
    if kind == "regret_weighted":
        regret = values.max(axis=1) - values.mean(axis=1)
        scale = float(regret.mean()) if regret.mean() > 0 else 1.0
        # Normalised to mean 1 (so C keeps its meaning), with a floor: SVC drops zero weights.
        return np.argmax(values, axis=1).astype(np.int64), np.maximum(regret / scale, 1e-3)
    if kind == "smoothed":
        from sklearn.neighbors import NearestNeighbors

        k = min(int(cfg.psdp.smooth_k), len(X))
        idx = NearestNeighbors(n_neighbors=k).fit(X).kneighbors(X, return_distance=False)
        smooth = values[idx].mean(axis=1)
        return np.argmax(smooth, axis=1).astype(np.int64), None
    raise ValueError(f"unknown psdp.labels {kind!r}")


def step_training_figures(labels: np.ndarray, legs: int) -> dict:
    """The deterministic training figures of one step: samples, legs simulated, label counts
    (wall-clock times vary between runs and are kept out of policy files)."""
    return {"samples": int(np.asarray(labels).size), "legs": int(legs),
            "label_counts": label_counts(labels)}


def training_record(cfg: Config, figures: dict[int, dict]) -> dict:
    """The ``training`` dict of a policy file, from the figures of every step."""
    T = cfg.psdp.horizon
    missing = [t for t in range(1, T + 1) if t not in figures]
    if missing:
        raise ArgumentError("figures", f"no figures of step(s) {missing} of {T}")
    return {"steps": [figures[t] for t in range(1, T + 1)],
            "legs": sum(legs_per_step(cfg, t) for t in range(1, T + 1))}


# -- the backward loop ---------------------------------------------------------------------------

class Executor(Protocol):
    """Runs chunks somewhere: ``map(fn, args_list)`` yields ``fn(*args, threads)`` results in
    any order (see :mod:`slampilot.learning.executors`)."""

    name: str

    def map(self, fn, args_list): ...


class StepStore(Protocol):
    """Keeps finished chunks and steps (a checkpoint folder); every method may do nothing."""

    def load_step(self, t: int): ...
    def save_step(self, t: int, clf: OneStepClassifier, labels: np.ndarray) -> None: ...
    def load_chunk(self, t: int, c: int) -> ChunkResult | None: ...
    def save_chunk(self, t: int, r: ChunkResult) -> None: ...


class NoStore:
    """Keeps nothing: every chunk is computed, nothing survives the process."""

    def load_step(self, t):
        return None

    def save_step(self, t, clf, labels):
        pass

    def load_chunk(self, t, c):
        return None

    def save_chunk(self, t, r):
        pass


@dataclass
class TrainingLog:
    """Wall-clock figures of a run (they vary between runs, so they are not in policy files)."""

    executor: str | None = None
    steps: dict[str, dict] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"executor": self.executor, "steps": self.steps}


def run_psdp(cfg: Config, executor: Executor, store: StepStore | None = None,
             callback: ProgressCallback | None = None,
             log: TrainingLog | None = None) -> Policy:
    """PSDP's backward loop: learn ``pi_T`` down to ``pi_1`` and return the policy.

    Parameters
    ----------
    cfg : Config
    executor : Executor
        Where chunks run; asked for nothing when every chunk is already in ``store``.
    store : StepStore, optional
        Finished steps and chunks to reuse, and where to keep new ones (default: none).
    callback : callable, optional
        Receives a :class:`~slampilot.progress.Progress` per step as chunks finish.
    log : TrainingLog, optional
        Filled with the wall-clock figures of every step computed here.
    """
    check_chunk_memory(cfg)
    store = NoStore() if store is None else store
    log = TrainingLog() if log is None else log
    T = cfg.psdp.horizon
    steps: list[OneStepClassifier | None] = [None] * T
    figures: dict[int, dict] = {}
    for t in range(T, 0, -1):
        total = legs_per_step(cfg, t)
        task = f"PSDP step {t}/{T} (pi_{t})"
        done = store.load_step(t)
        if done is not None:
            steps[t - 1], labels = done
            figures[t] = step_training_figures(labels, total)
            report(callback, task, total, total, note="from checkpoint", finished=True)
            continue
        later = list(steps[t:])  # pi_{t+1} .. pi_T
        results = {}
        for c in range(n_chunks(cfg)):
            r = store.load_chunk(t, c)
            if r is not None:
                results[c] = r
        todo = [c for c in range(n_chunks(cfg)) if c not in results]
        done_legs = sum(r.legs for r in results.values())
        report(callback, task, done_legs, total)
        t0 = time.perf_counter()
        legs_run = 0
        if todo:
            if not callable(getattr(executor, "map", None)):
                raise ArgumentError("executor", f"must have a map(fn, args_list) method, got "
                                                f"{type(executor).__name__}")
            log.executor = getattr(executor, "name", type(executor).__name__)
            for r in executor.map(step_chunk, [(cfg, t, c, later) for c in todo]):
                store.save_chunk(t, r)
                results[r.index] = r
                legs_run += r.legs
                done_legs += r.legs
                report(callback, task, done_legs, total)
            missing = sorted(set(todo) - set(results))
            if missing:  # an executor that dropped chunks: no step is fitted on a part of it
                raise SlampilotError(f"PSDP step {t}: the executor returned no result for "
                                     f"chunk(s) {missing[:5]} of {n_chunks(cfg)}")
        report(callback, task, done_legs, total, note="fitting SVM")
        t_fit = time.perf_counter()
        clf, labels = fit_step(cfg, results.values())
        fit_s = time.perf_counter() - t_fit
        store.save_step(t, clf, labels)
        steps[t - 1] = clf
        figures[t] = step_training_figures(labels, total)
        wall = time.perf_counter() - t0
        log.steps[str(t)] = {"seconds": wall, "svm_seconds": fit_s, "legs_run": legs_run,
                             "legs_per_second": legs_run / max(wall - fit_s, 1e-9)}
        report(callback, task, done_legs, total,
               note=f"{clf.n_classes} classes, {clf.n_support_vectors} SVs", finished=True)
    return Policy(cfg, steps, training=training_record(cfg, figures))


def train_in_process(cfg: Config, threads: int | None = None) -> Policy:
    """Train a policy in this process, without checkpoints or progress (small runs and tests);
    the same loop, and so the same policy, as :func:`slampilot.learning.training.train`.

    Examples
    --------
    >>> from slampilot import Config, train_in_process
    >>> cfg = Config().replace(psdp={"m1": 4, "chunk": 2},
    ...                        actions={"start_tangent": [1.0], "arrival_tangent": [1.0]})
    >>> policy = train_in_process(cfg)
    >>> policy.horizon, policy.n_actions, policy.training["legs"]
    (1, 8, 32)
    """
    from .executors import InProcess

    return run_psdp(cfg, InProcess(threads))
