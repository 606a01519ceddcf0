"""Screening a leg's spline against the mapped obstacles: the nominal splines' gaps and
corridor deviations as numerics, the driven paths of the filter's noiseless model, the gap
required from the pose uncertainty, the controllers' best allowed action, and the explorations
that ran into an obstacle without it."""

from __future__ import annotations

import numpy as np
import pytest

from slampilot import Config, OneStepClassifier, Policy
from slampilot.controllers import PolicyController, from_spec
from slampilot.controllers.hand import FixedAction
from slampilot.exploration import explore, planner_from_name
from slampilot.exploration.compare import world_seed
from slampilot.exploration.screening import (SPLINE_SAMPLES, ScreenSettings, allowed_actions,
                                             corridor_deviations, driven_paths,
                                             nominal_splines, path_deviations, required_gap,
                                             screen_action, spline_gaps)
from slampilot.models.follower import HAND
from slampilot.models.obstacles import polylines_clearance, segment_distance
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


def _standing(cfg, pose):
    """A fresh one-pair state whose estimate and truth are ``pose``."""
    from slampilot import BatchState, LegSimulator, Scenarios

    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed=1, count=1, legs=1)
    state = BatchState.fresh(cfg, sc)
    state.mu[0, :3] = pose
    state.true_pose[0] = pose
    return sim, sc, state


# A waypoint 4 m away at 160 degrees from the heading: every spline doubles back.
POSE = np.array([10.0, 10.0, 0.0])
BEHIND = POSE[:2] + 4.0 * np.array([np.cos(np.radians(160)), np.sin(np.radians(160))])


def test_driven_paths_are_the_noiseless_legs_of_the_model():
    sim, sc, state = _standing(CFG, POSE)
    before = state.mu.copy(), state.P.copy()
    paths, n = driven_paths(sim, state, BEHIND, [HAND, 3, 80])
    np.testing.assert_array_equal(state.mu, before[0])  # the state is not touched
    np.testing.assert_array_equal(state.P, before[1])
    np.testing.assert_allclose(paths[:, 0], np.repeat(POSE[None, :2], 3, axis=0))
    for c in range(3):  # each arrives within the arrival radius
        assert np.hypot(*(paths[c, n[c] - 1] - BEHIND)) <= CFG.controller.arrival_radius + 1e-9
    # A continuous spline is driven as the indexed one with the same parameters, bit for bit.
    p3, n3 = driven_paths(sim, state, BEHIND, [0], action_params=sim.actions.params[[3]])
    assert n3[0] == n[1]
    np.testing.assert_array_equal(p3[0, :n3[0]], paths[1, :n[1]])
    # Deviations: the driven hand path turns on the spot, then keeps to the line.
    dev = path_deviations(paths, n, POSE[:2], BEHIND)
    assert dev[0] < 0.05 < dev[1]


def test_a_hairpin_is_driven_as_a_loop_the_nominal_screen_misses():
    # Action 3 doubles back: the follower, held to the turn-rate limit, drives a loop that
    # passes about 1 m from the spline curve.  A disc put on the loop is 0.7 m clear of the
    # curve, so the nominal screen lets the action drive into it; the driven screen does not.
    sim, sc, state = _standing(CFG, POSE)
    paths, n = driven_paths(sim, state, BEHIND, [3])
    curve = nominal_splines(POSE, BEHIND, sim.actions.params[[3]])[0]
    p = paths[0, :n[0]]
    off = np.min(np.hypot(p[:, None, 0] - curve[:, 0], p[:, None, 1] - curve[:, 1]), axis=1)
    assert off.max() > 0.9
    disc = np.array([[*p[np.argmax(off)], 0.3]])
    assert spline_gaps(POSE, BEHIND, sim.actions.params[[3]], disc)[0] > 0.5
    driven = screen_action(S, FixedAction(3), sim, state, sc, 0, 1, np.array([3]), disc, BEHIND)
    assert driven[1] and int(np.asarray(driven[0])[0]) == HAND
    nominal = ScreenSettings(True, S.clearance, S.sigmas, S.half_width, "nominal")
    kept = screen_action(nominal, FixedAction(3), sim, state, sc, 0, 1, np.array([3]), disc,
                         BEHIND)
    assert not kept[1] and int(np.asarray(kept[0])[0]) == 3
    # The same action with the disc off its loop is driven as chosen.
    far = disc + [[0.0, 5.0, 0.0]]
    assert not screen_action(S, FixedAction(3), sim, state, sc, 0, 1, np.array([3]), far,
                             BEHIND)[1]


def test_screening_keeps_the_corridor_policys_u_turn_off_an_obstacle():
    # World 38 of the exploration benchmark, leg 11 of the corridor policy (docs/exploration.md):
    # the robot stands 0.8 m from a mapped disc with its waypoint behind it; the spline chosen
    # under the nominal screen (action 74) keeps 0.58 m from the disc as a curve but its driven
    # loop enters it, and the leg collided.  From that leg's start estimate, its covariance and
    # the disc as mapped: the nominal screen allows 74, the driven screen does not.
    cfg = CFG
    sim, sc, state = _standing(cfg, np.array([7.03, 2.83, 1.07]))
    state.P[0, :3, :3] = [[0.5044, -0.1463, -0.0606], [-0.1463, 0.1669, 0.0367],
                          [-0.0606, 0.0367, 0.0468]]
    disc = np.array([[4.66, 3.41, 1.61]])
    wp = np.array([5.25, 1.25])
    assert spline_gaps(state.mu[0, :3], wp, sim.actions.params[[74]], disc)[0] > 0.4
    nominal = ScreenSettings(True, S.clearance, S.sigmas, S.half_width, "nominal")
    assert not screen_action(nominal, FixedAction(74), sim, state, sc, 0, 1, np.array([74]),
                             disc, wp)[1]
    paths, n = driven_paths(sim, state, wp, [74])
    assert polylines_clearance(disc, paths, n)[0] < 0.0
    assert screen_action(S, FixedAction(74), sim, state, sc, 0, 1, np.array([74]), disc, wp)[1]
