"""PSDP (:mod:`slampilot.learning.psdp`): the labels are the argmax of independently recomputed action
values (a brute force that drives every state, noise stream and action alone, for horizons 1 to
3, where the order of the later policies first matters, and for every reward measure), run_psdp
hands each step the later policies in order, start states do not depend on how the work is cut
into chunks, and a learned one-step policy beats the hand controller on pose uncertainty.

Every random number comes from a fixed seed, so the suite is deterministic.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from slampilot.config import load_config
from slampilot.controllers import HandController, PolicyController, drive
from slampilot.learning import psdp
from slampilot.learning.svm import OneStepClassifier
from slampilot.models.features import features
from slampilot.models.follower import HAND
from slampilot.sim import BatchState, LegSimulator, Scenarios

# 12 actions, 5 landmarks: a brute-force recomputation stays cheap.
SMALL = ["world.landmarks=5", "actions.start_tangent=[0.5, 1.0]",
         "actions.heading_offsets_deg=[-90.0, 0.0, 90.0]", "actions.arrival_tangent=[0.5, 1.0]",
         "psdp.m1=6", "psdp.chunk=3"]

_SCEN_FIELDS = ("landmarks", "start", "waypoints", "eps_motion", "eps_meas", "start_true")


def _cfg(*extra: str):
    return load_config(None, SMALL + list(extra))


@functools.lru_cache(maxsize=None)
def _later_policies(*extra: str) -> tuple[OneStepClassifier, ...]:
    """``pi_2 .. pi_T`` of the config (learned by PSDP itself; the brute force only follows
    them, so any classifiers would do)."""
    cfg = _cfg(*extra)
    T = cfg.psdp.horizon
    steps: list[OneStepClassifier | None] = [None] * T
    for t in range(T, 1, -1):
        results = [psdp.step_chunk(cfg, t, c, list(steps[t:])) for c in range(psdp.n_chunks(cfg))]
        steps[t - 1], _ = psdp.fit_step(cfg, results)
    return tuple(steps[1:])


def _measure(kind: str, state: BatchState, world_size: float) -> float:
    """The reward measure of the one pair of ``state``, from its raw arrays."""
    pose = state.P[0, :3, :3]
    if kind == "trace":
        return float(np.trace(pose))
    if kind == "logdet":
        return float(np.log(np.linalg.det(pose)))
    if kind == "map_trace":
        return float(np.trace(pose) + sum(state.P[0, 3 + 2 * s, 3 + 2 * s]
                                          + state.P[0, 4 + 2 * s, 4 + 2 * s]
                                          for s in state.slot_of[0] if s >= 0))
    if kind == "map_uncertainty":
        return float(np.trace(pose) + sum(state.P[0, 3 + 2 * s, 3 + 2 * s]
                                          + state.P[0, 4 + 2 * s, 4 + 2 * s]
                                          if s >= 0 else 2 * world_size ** 2 / 12
                                          for s in state.slot_of[0]))
    if kind == "true_error":
        d = state.true_pose[0] - state.mu[0, :3]
        h = (d[2] + np.pi) % (2 * np.pi) - np.pi
        return float(d[0] ** 2 + d[1] ** 2 + h * h)
    raise AssertionError(kind)


def _brute_force_values(cfg, t: int, chunk: int, later) -> tuple[np.ndarray, np.ndarray]:
    """(n, A) values and (n, 3k) features of the chunk's start states, every (state, noise
    stream, action) driven on its own: one scenario, a fresh filter, a batch of one leg, then
    the later policies in order (leg ``j + 1`` of the roll-out by ``later[j - 1]``, that is
    ``pi_{t+j}``), the reward recomputed from the raw filter arrays (:func:`_measure`)."""
    T, m1, m2, size = cfg.psdp.horizon, cfg.psdp.m1, cfg.psdp.m2, cfg.psdp.chunk
    k = cfg.lookahead
    legs = T - t + 1
    first = chunk * size
    n = min(size, m1 - first)
    sim = LegSimulator(cfg, threads=1)
    A = sim.n_actions
    penalty = cfg.mdp.failure_penalty
    kind = cfg.mdp.reward
    values = np.zeros((n, A))
    feats = np.zeros((n, 3 * k))
    # With hand roll-in, step t starts after legs 1 .. t-1 driven by the hand controller.
    rollin = t - 1 if cfg.psdp.start_states == "hand_rollin" else 0
    for i in range(n):
        own = psdp.sample_start_states(cfg, t, first + i, 1)  # this start state alone
        assert len(own) == m2
        for a in range(A):
            per_stream = []
            for r in range(m2):
                sc = own.subset([r])
                # the roll-in is driven once, on the first roll-out's noise; every roll-out
                # goes on from where it ends
                first_sc = own.subset([0])
                state = BatchState.fresh(cfg, first_sc if rollin else sc)
                for j in range(rollin):
                    sim.run(state, first_sc, j, np.array([HAND]))
                if a == 0 and r == 0:
                    feats[i] = features(state.estimate[0], sc.waypoints[0, rollin:rollin + k])
                total = 0.0
                action = np.array([a])
                for j in range(legs):
                    if j > 0:
                        f = features(state.estimate, sc.waypoints[:, rollin + j:rollin + j + k])
                        action = later[j - 1].predict(f)
                    before = _measure(kind, state, cfg.world.size)
                    out = sim.run(state, sc, rollin + j, action)
                    after = _measure(kind, state, cfg.world.size)
                    total += before - after - penalty * float(out.failed[0])
                per_stream.append(total)
            values[i, a] = sum(per_stream) / m2
    return values, feats


def _lowest_argmax(values: np.ndarray) -> np.ndarray:
    return np.array([min(a for a in range(row.size) if row[a] == row.max()) for row in values])


@pytest.mark.parametrize("extra, t", [
    ((), 1),
    (("psdp.horizon=2",), 2),
    (("psdp.horizon=2",), 1),  # the rollout follows pi_2
    (("psdp.horizon=2", "psdp.m2=2"), 1),  # values averaged over 2 noise streams
    # T = 3: the roll-out follows pi_2 then pi_3 (their order is invisible at T <= 2)
    (("psdp.horizon=3",), 2),
    (("psdp.horizon=3",), 1),
    # the other reward measures (paper sec. IV uses the trace; the rest are options)
    (("mdp.reward=logdet",), 1),
    (("mdp.reward=map_trace", "psdp.horizon=2"), 1),
    (("mdp.reward=true_error",), 1),
    (("mdp.reward=map_uncertainty", "psdp.horizon=2"), 1),
    # the paper's start states: every step from a fresh filter and an empty map
    (("psdp.horizon=2", "psdp.start_states=fresh"), 2),
    (("psdp.horizon=3", "psdp.start_states=fresh"), 2),
    (("psdp.horizon=3", "psdp.start_states=fresh", "psdp.m2=2"), 1),
], ids=["T1", "T2-step2", "T2-step1", "T2-step1-m2", "T3-step2", "T3-step1", "logdet",
        "map_trace-T2", "true_error", "map_uncertainty-T2", "fresh-T2-step2", "fresh-T3-step2",
        "fresh-T3-step1-m2"])
def test_labels_are_argmax_of_brute_force_values(extra, t):
    cfg = _cfg(*extra)
    later = list(_later_policies(*extra))[t - 1:]
    assert len(later) == cfg.psdp.horizon - t
    for chunk in range(psdp.n_chunks(cfg)):
        res = psdp.step_chunk(cfg, t, chunk, later)
        values, feats = _brute_force_values(cfg, t, chunk, later)
        assert res.index == chunk
        assert res.values.shape == values.shape == (cfg.psdp.chunk, cfg.n_actions)
        np.testing.assert_allclose(res.values, values, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(res.labels, _lowest_argmax(values))
        np.testing.assert_allclose(res.features, feats, rtol=0, atol=1e-12)
        rollin = t - 1 if cfg.psdp.start_states == "hand_rollin" else 0
        assert res.legs == cfg.psdp.chunk * (cfg.psdp.m2 * cfg.n_actions
                                             * (cfg.psdp.horizon - t + 1) + rollin)
        # The values must actually discriminate between actions (else argmax is vacuous).
        assert np.all(np.ptp(values, axis=1) > 1e-6)


def test_rollout_really_follows_the_later_policy():
    """Guard for the horizon-2 case above: pi_2 is not a constant, and following it differs
    from following a constant policy (so a step_chunk that ignored ``later`` would fail)."""
    extra = ("psdp.horizon=2",)
    cfg = _cfg(*extra)
    (pi2,) = _later_policies(*extra)
    assert pi2.n_classes > 1
    res = psdp.step_chunk(cfg, 1, 0, [pi2])
    other = psdp.step_chunk(cfg, 1, 0, [OneStepClassifier.constant(int(pi2.classes[0]), 6)])
    assert not np.array_equal(res.values, other.values)


def test_rollout_follows_the_later_policies_in_order():
    """Guard for the T = 3 cases above: pi_2 then pi_3 is not pi_3 then pi_2, so a roll-out
    that took the later policies in the wrong order would give other values."""
    extra = ("psdp.horizon=3",)
    cfg = _cfg(*extra)
    pi2, pi3 = _later_policies(*extra)
    right = psdp.step_chunk(cfg, 1, 0, [pi2, pi3])
    wrong = psdp.step_chunk(cfg, 1, 0, [pi3, pi2])
    assert not np.array_equal(right.values, wrong.values)


class _Recording:
    """An in-process executor that keeps the arguments of every chunk it runs."""

    name = "recording"

    def __init__(self):
        self.calls = []

    def map(self, fn, args_list):
        for args in args_list:
            self.calls.append(args)
            yield fn(*args, None)


def test_run_psdp_hands_each_step_the_later_policies_in_order():
    """T = 3: step 3 rolls out with no later policy, step 2 with [pi_3], step 1 with
    [pi_2, pi_3] (the very classifiers of the returned policy, in that order); and pi_1 is the
    SVM of the step-1 chunks computed with them (a brute-force chain of T = 3 steps)."""
    cfg = _cfg("psdp.horizon=3")
    ex = _Recording()
    pol = psdp.run_psdp(cfg, ex)
    assert pol.horizon == 3
    by_step: dict[int, list] = {}
    for c, t, chunk, later in ex.calls:
        assert c is cfg
        by_step.setdefault(t, []).append((chunk, later))
    assert sorted(by_step) == [1, 2, 3]
    for t, calls in by_step.items():
        assert [chunk for chunk, _ in calls] == list(range(psdp.n_chunks(cfg)))
        for _, later in calls:
            assert len(later) == 3 - t
            for j, clf in enumerate(later):
                assert clf is pol.steps[t + j], (t, j)
    # pi_2 and pi_3 as learned by the independent backward chain of the brute-force tests ...
    pi2, pi3 = _later_policies("psdp.horizon=3")
    assert pol.steps[1].same_as(pi2) and pol.steps[2].same_as(pi3)
    # ... and pi_1 from the chunks rolled out with them, in that order.
    rs = [psdp.step_chunk(cfg, 1, c, [pi2, pi3]) for c in range(psdp.n_chunks(cfg))]
    pi1, _ = psdp.fit_step(cfg, rs)
    assert pol.steps[0].same_as(pi1)


def test_m2_averages_distinct_noise_streams():
    cfg = _cfg("psdp.m2=2")
    sc = psdp.sample_start_states(cfg, 1, 0, 3)
    assert len(sc) == 6
    for i in range(3):
        a, b = sc.subset([2 * i]), sc.subset([2 * i + 1])
        for name in ("landmarks", "start", "waypoints"):  # the same start state ...
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        for name in ("eps_motion", "eps_meas"):  # ... with independent noise
            assert not np.array_equal(getattr(a, name), getattr(b, name))
        # ... and its own true start pose, drawn from the filter's prior around the same
        # estimate (the value of a state averages over what the filter cannot know).
        assert not np.array_equal(a.start_true, b.start_true)
        assert np.all(np.abs(b.start_true[0, :2] - b.start[0, :2])
                      < 6 * np.asarray(cfg.mdp.initial_pose_std[:2]))
    # The first noise stream is that of m2 = 1.
    one = psdp.sample_start_states(_cfg(), 1, 0, 3)
    for name in _SCEN_FIELDS:
        np.testing.assert_array_equal(getattr(sc.subset([0, 2, 4]), name), getattr(one, name))


# -- determinism across work splitting ------------------------------------------------------------

def _chunked_start_states(cfg, t: int) -> Scenarios:
    parts = []
    for c in range(psdp.n_chunks(cfg)):
        first = c * cfg.psdp.chunk
        parts.append(psdp.sample_start_states(cfg, t, first, min(cfg.psdp.chunk,
                                                                 cfg.psdp.m1 - first)))
    return Scenarios(*(np.concatenate([getattr(p, f) for p in parts]) for f in _SCEN_FIELDS))


@pytest.mark.parametrize("m2", [1, 2])
def test_start_states_do_not_depend_on_chunk_size(m2):
    base = ["psdp.horizon=2", "psdp.m1=10", f"psdp.m2={m2}"]
    for t in (1, 2):
        by3 = _chunked_start_states(_cfg(*base, "psdp.chunk=3"), t)
        by5 = _chunked_start_states(_cfg(*base, "psdp.chunk=5"), t)
        whole = psdp.sample_start_states(_cfg(*base), t, 0, 10)
        assert len(by3) == len(by5) == len(whole) == 10 * m2
        for f in _SCEN_FIELDS:
            np.testing.assert_array_equal(getattr(by3, f), getattr(by5, f), err_msg=f)
            np.testing.assert_array_equal(getattr(by3, f), getattr(whole, f), err_msg=f)
    # ... but they do depend on the step and on the seed.
    s1 = psdp.sample_start_states(_cfg(*base), 1, 0, 4)
    s2 = psdp.sample_start_states(_cfg(*base), 2, 0, 4)
    s_seed = psdp.sample_start_states(_cfg(*base, "seed=1"), 1, 0, 4)
    assert not np.array_equal(s1.start, s2.start)
    assert not np.array_equal(s1.start, s_seed.start)
    # ... and start states differ from one another.
    assert len(np.unique(s1.start[:, 0])) == 4


def test_chunk_results_do_not_depend_on_chunk_size():
    base = ["psdp.horizon=2", "psdp.m1=10"]
    pi2 = None
    for t in (2, 1):
        out = {}
        for size in (3, 5):
            cfg = _cfg(*base, f"psdp.chunk={size}")
            later = [] if t == 2 else [pi2]
            rs = [psdp.step_chunk(cfg, t, c, later) for c in range(psdp.n_chunks(cfg))]
            out[size] = rs
            if t == 2 and size == 3:
                pi2, _ = psdp.fit_step(cfg, rs[::-1])  # fit_step orders the chunks itself
        for name in ("features", "labels", "values"):
            a = np.concatenate([getattr(r, name) for r in out[3]])
            b = np.concatenate([getattr(r, name) for r in out[5]])
            np.testing.assert_array_equal(a, b, err_msg=name)
        assert sum(r.legs for r in out[3]) == sum(r.legs for r in out[5]) \
            == psdp.legs_per_step(_cfg(*base), t)


def test_train_in_process_matches_chunk_by_chunk():
    cfg = _cfg("psdp.horizon=2")
    pol = psdp.train_in_process(cfg)
    assert pol.horizon == 2
    (pi2,) = _later_policies("psdp.horizon=2")
    assert pol.steps[1].same_as(pi2)
    rs = [psdp.step_chunk(cfg, 1, c, [pi2]) for c in range(psdp.n_chunks(cfg))]
    pi1, y = psdp.fit_step(cfg, rs)
    assert pol.steps[0].same_as(pi1)
    assert pol.training["steps"][0]["samples"] == cfg.psdp.m1 == y.size


# -- the learned policy beats the hand controller --------------------------------------------------

TRAIN_SEED, EVAL_SEED, EVAL_TRIALS = 0, 2024, 100


@pytest.mark.slow
def test_learned_one_step_policy_beats_hand_controller():
    """Paper sec. VI: the learned policy ends a leg with less pose uncertainty than the
    distance-optimal hand controller.  Default world, actions and noise; m1 = 150 start states;
    100 held-out trials (a seed not used in training), both controllers on the same noise."""
    cfg = load_config(None, [f"seed={TRAIN_SEED}", "psdp.horizon=1", "psdp.m1=150",
                             "psdp.chunk=50"])
    policy = psdp.train_in_process(cfg)
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, EVAL_SEED, EVAL_TRIALS, 1, extra_waypoints=cfg.lookahead - 1)
    hand = drive(sim, HandController(), sc, 1)
    learned = drive(sim, PolicyController(policy), sc, 1)
    assert learned.actions.min() >= 0  # spline actions, not the hand controller
    wins = learned.pose_uncertainty < hand.pose_uncertainty
    fraction = float(wins.mean())
    print(f"learned beats hand on pose uncertainty in {fraction:.2f} of {EVAL_TRIALS} trials "
          f"(median {np.median(learned.pose_uncertainty):.4f} vs "
          f"{np.median(hand.pose_uncertainty):.4f})")
    assert fraction > 0.75
    assert np.median(learned.pose_uncertainty) < np.median(hand.pose_uncertainty)
    assert learned.failures.sum() <= hand.failures.sum() + 5


# -- a numerical failure is never a label (reliability issue, case 7) ------------------------------

def test_non_finite_values_stop_training(monkeypatch):
    from slampilot.errors import SlampilotError
    from slampilot.sim.simulator import LegOutcome

    real = LegSimulator.run

    def nan_reward(self, *a, **k):
        out = real(self, *a, **k)
        reward = out.reward.copy()
        reward[::7] = np.nan  # what an overflowing filter gives
        return LegOutcome(out.steps, out.failed, out.distance, out.uncertainty_before,
                          out.uncertainty_after, reward)

    monkeypatch.setattr(LegSimulator, "run", nan_reward)
    with pytest.raises(SlampilotError, match="numerical failure: PSDP step 1"):
        psdp.step_chunk(_cfg(), 1, 0, [])
    with pytest.raises(SlampilotError, match="numerical failure"):
        psdp.train_in_process(_cfg())


def test_training_chunk_beyond_the_memory_limit_is_refused_up_front(monkeypatch):
    from slampilot.errors import ConfigError
    from slampilot.learning.executors import InProcess

    monkeypatch.setenv("SLAMPILOT_MEMORY_LIMIT", "1M")

    class NoWork(InProcess):
        def map(self, fn, args_list):
            raise AssertionError("work started")

    with pytest.raises(ConfigError, match="psdp.chunk"):
        psdp.run_psdp(_cfg("world.landmarks=100"), NoWork())
