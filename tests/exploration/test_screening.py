"""Screening a leg's spline against the mapped obstacles: the nominal splines' gaps and
corridor deviations as numerics, the gap required from the pose uncertainty, the controllers'
best allowed action, and the exploration whose first leg ran into an obstacle without it."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot import Config, OneStepClassifier, Policy
from slampilot.controllers import PolicyController, from_spec
from slampilot.controllers.hand import FixedAction
from slampilot.exploration import explore, planner_from_name
from slampilot.exploration.compare import world_seed
from slampilot.exploration.screening import (SPLINE_SAMPLES, ScreenSettings, allowed_actions,
                                             corridor_deviations, required_gap, spline_gaps)
from slampilot.models.follower import HAND
from slampilot.models.obstacles import segment_distance
from slampilot.models.splines import ActionSet, coefficients, evaluate

CFG = Config().replace(obstacles={"count": 8, "occlusion": True})  # configs/explore.toml
PARAMS = ActionSet.from_config(CFG.actions).params
S = ScreenSettings.from_config(CFG)


def test_a_straight_spline_is_the_segment():
    # m0 = m1 = 1 with the heading and arrival along the line: the Hermite curve is the
    # segment itself, sampled at t = k / (SPLINE_SAMPLES - 1).
    pose, wp = np.array([0.0, 0.0, 0.0]), np.array([9.0, 0.0])
    x = 9.0 * 21 / (SPLINE_SAMPLES - 1)
    disc = np.array([[x, 2.0, 1.0], [x, -5.0, 0.5]])
    straight = np.array([[1.0, 0.0, 1.0]])
    np.testing.assert_allclose(spline_gaps(pose, wp, straight, disc), [1.0], atol=1e-12)
    np.testing.assert_allclose(corridor_deviations(pose, wp, straight), [0.0], atol=1e-12)
    assert spline_gaps(pose, wp, straight, np.zeros((0, 3))).tolist() == [np.inf]


def test_gaps_and_deviations_agree_with_dense_sampling():
    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 1.0, 20_001)
    for _ in range(5):
        pose = np.array([*rng.uniform(5, 30, 2), rng.uniform(-np.pi, np.pi)])
        wp = pose[:2] + rng.uniform(-12, 12, 2)
        discs = np.column_stack([rng.uniform(0, 35, (6, 2)), rng.uniform(0.5, 2, 6)])
        pts = evaluate(coefficients(pose, wp, PARAMS), t)
        dense_gap = (np.hypot(pts[..., None, 0] - discs[:, 0], pts[..., None, 1] - discs[:, 1])
                     - discs[:, 2]).min(axis=(1, 2))
        dense_dev = segment_distance(pts, pose[:2], wp).max(axis=1)
        # 64 samples of a spline at most ~30 m long: within a few cm of the dense values, and
        # never below them (a sample is a point of the curve).
        gap = spline_gaps(pose, wp, PARAMS, discs)
        dev = corridor_deviations(pose, wp, PARAMS)
        assert np.all(gap >= dense_gap - 1e-6) and np.all(gap - dense_gap < 0.1)
        assert np.all(dev <= dense_dev + 1e-6) and np.all(dense_dev - dev < 0.1)


def test_the_required_gap_grows_with_sigma_up_to_the_centre_lines():
    cov = np.diag([0.25, 0.04, 0.1])  # largest position sigma 0.5 m
    assert required_gap(S, cov, 5.0) == pytest.approx(S.clearance + S.sigmas * 0.5)
    assert required_gap(S, cov, 0.6) == pytest.approx(0.6)
    off = ScreenSettings(True, 0.3, 0.0, 1.5)
    assert required_gap(off, cov, 5.0) == pytest.approx(0.3)


def test_a_robot_facing_an_obstacle_may_not_drive_into_it():
    # Heading west at a disc whose edge is 1 m away; the waypoint is north: splines that
    # start with a long tangent along the heading enter the disc, the others turn away.
    pose, wp = np.array([10.0, 10.0, np.pi]), np.array([10.0, 19.0])
    disc = np.array([[7.5, 10.0, 1.5]])
    ok = allowed_actions(S, pose, np.eye(3) * 1e-4, wp, PARAMS, disc)
    gaps = spline_gaps(pose, wp, PARAMS, disc)
    assert (gaps < 0).any() and ok.any() and not ok[gaps < 0].any()
    np.testing.assert_array_equal(ok, gaps >= S.clearance + 0.01)


def _policy():
    # A one-step policy over four actions whose votes depend on the state.
    rng = np.random.default_rng(0)
    X = rng.normal(size=(80, 3))
    y = np.array([3, 40, 77, 120])[np.argmax(X @ rng.normal(size=(3, 4)), axis=1)]
    return Policy(Config(), [OneStepClassifier.fit(X, y, 5.0, 0.5)])


def test_choose_allowed_drives_the_best_allowed_action():
    from slampilot import BatchState, LegSimulator, Scenarios

    cfg = Config()
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed=1, count=6, legs=1)
    state = BatchState.fresh(cfg, sc)
    pc = PolicyController(_policy())
    own = pc.choose(sim, state, sc, 0, 1)
    A = cfg.n_actions
    everything = np.ones((6, A), dtype=bool)
    np.testing.assert_array_equal(pc.choose_allowed(sim, state, sc, 0, 1, everything), own)
    votes = pc.policy.votes_batch(state.estimate, sc.waypoints[:, :1], 0)
    no_own = everything.copy()
    no_own[np.arange(6), own] = False
    second = np.argmax(np.where(no_own, votes, -1), axis=1)
    np.testing.assert_array_equal(pc.choose_allowed(sim, state, sc, 0, 1, no_own), second)
    only_unvoted = np.zeros((6, A), dtype=bool)
    only_unvoted[:, 0] = True  # action 0 is not one of the classifier's classes
    assert (pc.choose_allowed(sim, state, sc, 0, 1, only_unvoted) == HAND).all()
    # Controllers that cannot rank their actions: their own where allowed, else the hand's.
    fixed = FixedAction(40)
    assert (fixed.choose_allowed(sim, state, sc, 0, 1, everything) == 40).all()
    no_40 = everything.copy()
    no_40[:, 40] = False
    assert (fixed.choose_allowed(sim, state, sc, 0, 1, no_40) == HAND).all()


def test_screening_keeps_the_start_beside_an_obstacle_from_a_collision():
    # World 20 of the exploration benchmark starts 1 m from a disc, facing it, with the first
    # waypoint 95 degrees to its right: action 80 (m0 = 1 L, the corridor policy chose
    # its neighbour 78) enters the disc. Without
    # screening the first leg collides; with it the leg is driven by the hand action.
    seed = world_seed(14, 20)
    off = CFG.replace(explore={"screen_actions": False})
    bad = explore(off, planner_from_name("frontier", off), FixedAction(80), 8.0, seed)
    assert bad.timeline[0]["collided"] and bad.actions_screened == 0
    run = explore(CFG, planner_from_name("frontier", CFG), FixedAction(80), 8.0, seed)
    assert run.timeline[0]["action_screened"] and run.timeline[0]["action"] == HAND
    assert run.collisions == 0 and run.actions_screened >= 1
    hand = explore(CFG, planner_from_name("frontier", CFG), from_spec("hand", CFG), 8.0, seed)
    assert hand.actions_screened == 0
