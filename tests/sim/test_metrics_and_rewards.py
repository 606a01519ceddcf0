"""The judging metrics as the simulator reports them, and the reward of a leg, against numbers
worked out by hand.

:mod:`slampilot.models.metrics` owns the formulas; these tests check what reaches the user
through ``BatchState.metrics``, ``drive`` and ``LegSimulator.run``, with expectations computed
here from first principles (loops over the slots, ``np.linalg.det`` and ``np.linalg.inv``, literal
priors), never through the metrics module:

* a landmark never seen counts at its uniform prior over the ``W x W`` world: variance
  ``W^2 / 12`` per axis in the map uncertainty, expected squared error ``W^2 / 6`` in the map SSE;
* a leg's reward is the decrease of the configured measure (``trace``, ``logdet``, ``map_trace``,
  ``true_error``) less ``mdp.failure_penalty`` when the leg failed (paper sec. IV).

Every random number comes from a fixed seed.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from slampilot.config import load_config
from slampilot.controllers import FixedAction, HandController, drive
from slampilot.models.follower import HAND
from slampilot.sim import BatchState, LegSimulator, Scenarios


def _cfg(**overrides):
    return load_config(None, [f"{k}={v}" for k, v in overrides.items()])


def _wrap(a: float) -> float:
    """An angle in [-pi, pi), written out here rather than taken from the package."""
    a = math.fmod(a + math.pi, 2 * math.pi)
    if a < 0:
        a += 2 * math.pi
    return a - math.pi


# -- a hand-built batch state -------------------------------------------------------------------

W = 20.0  # world side: unseen prior 2 * 400 / 12 = 66.666... per landmark, SSE 400 / 6 = 66.666...
N = 4


def _hand_built_state() -> tuple[BatchState, Scenarios]:
    """Two pairs in a 4-landmark world.

    Pair 0 has seen landmarks 3 and 1 (in that order: slots 0 and 1), pair 1 has seen nothing.
    Covariances are diagonal in the map part so every expectation below is a sum of literals.
    """
    D = 3 + 2 * N
    truth = np.array([[1.0, 1.0], [5.0, 2.0], [9.0, 9.0], [15.0, 4.0]])
    mu = np.zeros((2, D))
    P = np.zeros((2, D, D))
    # pair 0: estimate (2, 3, pi - 0.1), true pose (2.5, 2, -pi + 0.2): heading error 0.3 wrapped
    mu[0, :3] = [2.0, 3.0, math.pi - 0.1]
    P[0, :3, :3] = [[0.04, 0.01, 0.0], [0.01, 0.09, 0.0], [0.0, 0.0, 0.01]]
    mu[0, 3:5] = [15.5, 4.0]   # slot 0 = landmark 3, error (0.5, 0)
    mu[0, 5:7] = [5.0, 1.0]    # slot 1 = landmark 1, error (0, -1)
    P[0, 3, 3], P[0, 4, 4] = 0.25, 0.5
    P[0, 5, 5], P[0, 6, 6] = 1.0, 2.0
    P[0, 3, 5] = P[0, 5, 3] = 0.1  # a cross term: in the NEES, not in the trace
    # pair 1: nothing seen; estimate (10, 10, 0), true pose (10, 11, 0.5)
    mu[1, :3] = [10.0, 10.0, 0.0]
    P[1, :3, :3] = np.diag([0.5, 0.25, 0.125])
    true_pose = np.array([[2.5, 2.0, -math.pi + 0.2], [10.0, 11.0, 0.5]])
    slot_of = np.array([[-1, 1, -1, 0], [-1, -1, -1, -1]])
    lm_of_slot = np.array([[3, 1, -1, -1], [-1, -1, -1, -1]])
    n_seen = np.array([2, 0])
    state = BatchState(true_pose, mu, P, slot_of, lm_of_slot, n_seen, np.array([0, 0]),
                       np.array([True, True]))
    M = 3
    sc = Scenarios(truth[None], np.zeros((1, 3)), np.zeros((1, 1, 2)), np.zeros((1, 1, M, 2)),
                   np.zeros((1, 1, M, N, 2)), np.zeros((1, 3)))
    return state, sc


def test_metrics_of_a_hand_built_state_with_unseen_landmarks():
    state, sc = _hand_built_state()
    m = state.metrics(sc, W)
    prior_var = 2 * W**2 / 12  # both axes of one unseen landmark
    prior_sq = W**2 / 6
    assert prior_var == pytest.approx(66.6666666667) and prior_sq == pytest.approx(66.6666666667)

    np.testing.assert_allclose(m["pose_uncertainty"], [0.14, 0.875], rtol=1e-14)
    # pair 0: seen variances 0.25 + 0.5 + 1 + 2, two unseen; pair 1: four unseen
    np.testing.assert_allclose(m["map_uncertainty"], [3.75 + 2 * prior_var, 4 * prior_var],
                               rtol=1e-14)
    # pair 0: landmark 3 off by 0.5, landmark 1 off by 1, two unseen; pair 1: four unseen
    np.testing.assert_allclose(m["map_sse"], [0.25 + 1.0 + 2 * prior_sq, 4 * prior_sq],
                               rtol=1e-14)
    # position error (0.5, -1) and (0, 1); heading error wrapped: 0.3 (not 0.3 - 2 pi) and 0.5
    np.testing.assert_allclose(m["position_error_sq"], [1.25, 1.0], rtol=1e-14)
    np.testing.assert_allclose(m["heading_error_sq"], [0.09, 0.25], rtol=1e-9)
    np.testing.assert_allclose(m["pose_error_sq"], [1.34, 1.25], rtol=1e-9)
    # pose NEES with the wrapped heading error, through an explicit inverse
    e0 = np.array([0.5, -1.0, 0.3])
    want0 = e0 @ np.linalg.inv(state.P[0, :3, :3]) @ e0
    want1 = 0.0**2 / 0.5 + 1.0**2 / 0.25 + 0.5**2 / 0.125
    np.testing.assert_allclose(m["pose_nees"], [want0, want1], rtol=1e-9)
    # map NEES per degree of freedom over the seen landmarks jointly (4 dof); none seen: NaN
    d = np.array([15.0 - 15.5, 4.0 - 4.0, 5.0 - 5.0, 2.0 - 1.0])  # landmark 3 then 1
    C = np.array([[0.25, 0, 0.1, 0], [0, 0.5, 0, 0], [0.1, 0, 1.0, 0], [0, 0, 0, 2.0]])
    assert m["map_nees"][0] == pytest.approx(d @ np.linalg.inv(C) @ d / 4, rel=1e-12)
    assert math.isnan(m["map_nees"][1])


def test_landmark_estimates_follow_the_slots():
    state, _ = _hand_built_state()
    est = state.landmark_estimates()
    np.testing.assert_array_equal(est[0, 3], [15.5, 4.0])
    np.testing.assert_array_equal(est[0, 1], [5.0, 1.0])
    assert np.isnan(est[0, [0, 2]]).all() and np.isnan(est[1]).all()


# -- the same through drive: a real trial, with landmarks it never sees --------------------------

def _by_hand(state: BatchState, landmarks: np.ndarray, world: float) -> dict[str, np.ndarray]:
    """The paper's three metrics of every pair, from the raw arrays, one loop per landmark."""
    B, n = state.slot_of.shape
    pose, mp, sse = np.zeros(B), np.zeros(B), np.zeros(B)
    for b in range(B):
        pose[b] = state.P[b, 0, 0] + state.P[b, 1, 1] + state.P[b, 2, 2]
        for j in range(n):
            s = state.slot_of[b, j]
            if s < 0:
                mp[b] += world * world / 12 + world * world / 12
                sse[b] += world * world / 6
                continue
            x, y = state.mu[b, 3 + 2 * s], state.mu[b, 4 + 2 * s]
            mp[b] += state.P[b, 3 + 2 * s, 3 + 2 * s] + state.P[b, 4 + 2 * s, 4 + 2 * s]
            sse[b] += (x - landmarks[b, j, 0]) ** 2 + (y - landmarks[b, j, 1]) ** 2
    return {"pose_uncertainty": pose, "map_uncertainty": mp, "map_sse": sse}


def test_drive_reports_the_metrics_of_its_final_state_with_unseen_priors():
    # 40 landmarks in the default 35 m world with a short sensor: some are seen, most are not.
    cfg = _cfg(**{"world.landmarks": 40, "sensor.max_range": 4})
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, 17, 8, 2)
    for controller in (HandController(), FixedAction(7)):
        res = drive(sim, controller, sc)
        seen = (res.state.slot_of >= 0).sum(axis=1)
        assert seen.min() > 0 and seen.max() < 40  # both kinds of landmark in every trial
        want = _by_hand(res.state, sc.landmarks[res.state.scenario], cfg.world.size)
        for name, v in want.items():
            np.testing.assert_allclose(getattr(res, name), v, rtol=1e-12, err_msg=name)
        # ... and the summary of one trial is the same numbers.
        s = res.summary(3)
        for name, v in want.items():
            assert s[name] == pytest.approx(v[3], rel=1e-12)
        # The reward of a trial is the sum of its legs' rewards.
        np.testing.assert_allclose(res.reward, res.legs[0].reward + res.legs[1].reward,
                                   rtol=1e-12)


# -- the reward of a leg --------------------------------------------------------------------------

def _measure(kind: str, state: BatchState, world_size: float) -> np.ndarray:
    """The reward measure of every pair, worked out from the raw arrays."""
    out = np.zeros(len(state))
    for b in range(len(state)):
        pose = state.P[b, :3, :3]
        if kind == "trace":
            out[b] = pose[0, 0] + pose[1, 1] + pose[2, 2]
        elif kind == "logdet":
            out[b] = math.log(np.linalg.det(pose))
        elif kind == "map_trace":
            out[b] = pose[0, 0] + pose[1, 1] + pose[2, 2]
            for s in state.slot_of[b][state.slot_of[b] >= 0]:
                out[b] += state.P[b, 3 + 2 * s, 3 + 2 * s] + state.P[b, 4 + 2 * s, 4 + 2 * s]
        elif kind == "map_uncertainty":
            # seen landmarks at their variances, each unseen one at the uniform prior 2 W^2 / 12
            out[b] = pose[0, 0] + pose[1, 1] + pose[2, 2]
            for j in range(state.slot_of.shape[1]):
                s = state.slot_of[b, j]
                if s >= 0:
                    out[b] += state.P[b, 3 + 2 * s, 3 + 2 * s] + state.P[b, 4 + 2 * s, 4 + 2 * s]
                else:
                    out[b] += 2 * world_size ** 2 / 12
        elif kind == "true_error":
            dx, dy = state.true_pose[b, :2] - state.mu[b, :2]
            out[b] = dx * dx + dy * dy + _wrap(state.true_pose[b, 2] - state.mu[b, 2]) ** 2
        else:
            raise AssertionError(kind)
    return out


# A tight step cap and noisy turning: many legs fail, so the penalty is exercised both ways.
TIGHT = {"controller.step_factor": 1, "controller.step_margin": 0, "noise.rot": 0.5,
         "world.landmarks": 10}


@functools.lru_cache(maxsize=None)
def _tight_sim(kind: str, penalty: float):
    cfg = _cfg(**TIGHT, **{"mdp.reward": f'"{kind}"', "mdp.failure_penalty": penalty})
    return cfg, LegSimulator(cfg)


@pytest.mark.parametrize("kind", ["trace", "logdet", "map_trace", "map_uncertainty",
                                  "true_error"])
def test_leg_reward_is_the_decrease_of_the_measure_less_the_failure_penalty(kind):
    penalty = 7.5
    cfg, sim = _tight_sim(kind, penalty)
    sc = Scenarios.sample(cfg, 41, 40, 2)
    rng = np.random.default_rng(41)
    state = BatchState.fresh(cfg, sc)
    failed_any = []
    for leg in range(2):
        actions = rng.integers(HAND, sim.n_actions, len(sc))
        before = _measure(kind, state, cfg.world.size)
        out = sim.run(state, sc, leg, actions)
        after = _measure(kind, state, cfg.world.size)
        np.testing.assert_allclose(out.uncertainty_before, before, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(out.uncertainty_after, after, rtol=1e-10, atol=1e-12)
        want = before - after - penalty * out.failed
        np.testing.assert_allclose(out.reward, want, rtol=1e-10, atol=1e-10)
        failed_any.append(out.failed)
    failed_any = np.concatenate(failed_any)
    assert 0 < failed_any.mean() < 1  # failing and arriving legs both compared


def test_a_failing_leg_pays_the_penalty_and_only_it():
    """The same legs under penalties 0 and 10: the rewards differ by exactly 10 on the failed legs
    and not at all on the others (a failed leg is worse, never better)."""
    _, sim0 = _tight_sim("trace", 0.0)
    cfg, sim10 = _tight_sim("trace", 10.0)
    sc = Scenarios.sample(cfg, 43, 30, 1)
    actions = np.random.default_rng(43).integers(HAND, sim0.n_actions, len(sc))
    o0 = sim0.run(BatchState.fresh(cfg, sc), sc, 0, actions)
    o10 = sim10.run(BatchState.fresh(cfg, sc), sc, 0, actions)
    np.testing.assert_array_equal(o0.failed, o10.failed)
    assert o0.failed.any() and not o0.failed.all()
    np.testing.assert_allclose(o0.reward - o10.reward, np.where(o0.failed, 10.0, 0.0), atol=1e-12)
    assert np.all(o10.reward[o10.failed] < o0.reward[o0.failed])


def test_reward_measures_differ_as_they_should():
    """On the same legs: logdet is not trace; map_trace adds what the map gained, so it exceeds
    trace where landmarks were seen; true_error looks at the truth and nothing else."""
    out = {}
    for kind in ("trace", "logdet", "map_trace", "map_uncertainty", "true_error"):
        cfg = _cfg(**{"mdp.reward": f'"{kind}"', "world.landmarks": 12})
        sim = LegSimulator(cfg)
        sc = Scenarios.sample(cfg, 5, 10, 1)
        state = BatchState.fresh(cfg, sc)
        out[kind] = sim.run(state, sc, 0, np.full(10, 3))
    t, lg, mt, mu, te = (out[k] for k in ("trace", "logdet", "map_trace", "map_uncertainty",
                                          "true_error"))
    np.testing.assert_array_equal(t.failed, lg.failed)
    # a fresh filter: log det of diag(0.05^2, 0.05^2, 0.02^2)
    assert lg.uncertainty_before[0] == pytest.approx(math.log(0.05**4 * 0.02**2), rel=1e-12)
    assert t.uncertainty_before[0] == pytest.approx(2 * 0.05**2 + 0.02**2, rel=1e-12)
    # map trace: the map only starts to count once a landmark is in it
    assert np.all(mt.uncertainty_after > t.uncertainty_after)
    np.testing.assert_allclose(mt.uncertainty_before, t.uncertainty_before, rtol=1e-12)
    # map uncertainty: every landmark starts at its prior, and a leg that maps some is paid
    np.testing.assert_allclose(mu.uncertainty_before,
                               t.uncertainty_before + 12 * 2 * cfg.world.size ** 2 / 12,
                               rtol=1e-12)
    assert np.all(mu.reward > 100)
    # the truth: the start error is the seeded draw from the prior
    assert np.all(te.uncertainty_before > 0) and not np.allclose(te.reward, t.reward)
