"""A leg cut short (``LegSimulator.run(..., step_limit=...)``) and the exploration that cuts a
leg when its estimate jumps (``explore.stop_jump``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from slampilot import BatchState, Config, LegSimulator, Scenarios
from slampilot.config import load_config
from slampilot.controllers import from_spec
from slampilot.errors import SlampilotError
from slampilot.exploration import explore, planner_from_name
from slampilot.exploration.compare import world_seed
from slampilot.exploration.explore import drive_leg, jump_step
from slampilot.sim.reference_backend import ReferenceLegSimulator

ROOT = Path(__file__).resolve().parents[2]
CFG = Config()


def _legs(n=12, seed=4):
    sim = LegSimulator(CFG)
    sc = Scenarios.sample(CFG, seed, n, 1)
    actions = np.arange(n) * 13 % sim.n_actions
    actions[::4] = -1  # hand legs too
    return sim, sc, actions


def test_a_cut_leg_is_the_prefix_of_the_whole_leg():
    sim, sc, actions = _legs()
    whole = BatchState.fresh(CFG, sc)
    full = sim.run(whole, sc, 0, actions, record=True)
    assert full.steps.min() > 12
    limit = np.array([3, 7, 12, 1000] * 3)
    cut_state = BatchState.fresh(CFG, sc)
    cut = sim.run(cut_state, sc, 0, actions, record=True, step_limit=limit)
    for b in range(len(actions)):
        k = min(int(limit[b]), int(full.steps[b]))
        assert cut.steps[b] == k
        if k < full.steps[b]:
            assert cut.failed[b]  # cut short of its waypoint
            # the state after k steps of the whole leg, bit for bit
            np.testing.assert_array_equal(cut_state.true_pose[b], full.true_path[b, k])
            np.testing.assert_array_equal(cut_state.mu[b, :3], full.est_path[b, k])
            np.testing.assert_array_equal(cut.true_path[b, :k + 1], full.true_path[b, :k + 1])
        else:  # a limit beyond the leg changes nothing
            np.testing.assert_array_equal(cut_state.mu[b], whole.mu[b])
            np.testing.assert_array_equal(cut_state.P[b], whole.P[b])
            assert cut.failed[b] == full.failed[b]
    # no limit and a limit nobody reaches are the same run
    again = BatchState.fresh(CFG, sc)
    sim.run(again, sc, 0, actions, step_limit=10**6)
    np.testing.assert_array_equal(again.P, whole.P)
    np.testing.assert_array_equal(again.true_pose, whole.true_pose)


def test_step_limits_are_checked_and_compiled_only():
    sim, sc, actions = _legs(4)
    with pytest.raises(SlampilotError, match="step_limit must be >= 0, got -1"):
        sim.run(BatchState.fresh(CFG, sc), sc, 0, actions, step_limit=[1, 2, -1, 3])
    ref = ReferenceLegSimulator(CFG)
    with pytest.raises(SlampilotError, match="step limits need the compiled backend"):
        ref.run(BatchState.fresh(CFG, sc), sc, 0, actions, step_limit=5)


def _office(*sets):
    return load_config(ROOT / "configs" / "explore.toml",
                       [f"obstacles.file={ROOT / 'configs' / 'office.obstacles'}", *sets])


def test_an_exploration_cuts_a_leg_where_its_estimate_jumps():
    """Office world 53 (hand): a re-observation moves the estimate by metres mid-leg. With
    ``explore.stop_jump`` the leg ends after that step, the cut is counted, and the step before
    the end is the first whose estimate moved more than the threshold beyond a step."""
    cfg = _office("explore.stop_jump=1.0", "explore.obstacle_view=first")
    run = explore(cfg, planner_from_name("frontier", cfg), from_spec("hand", cfg), 150.0,
                  world_seed(14, 53), record=True)
    cut = [t for t in run.timeline if t["cut_on_jump"]]
    assert run.legs_cut == len(cut) >= 1 and run.summary()["legs_cut"] == run.legs_cut
    step = cfg.robot.speed * cfg.robot.dt
    for t in cut:
        f = run.frames[t["leg"] - 1]
        moved = np.hypot(*np.diff(f.est_path[:, :2], axis=0).T)
        assert t["failed"] and not t["collided"] and t["steps"] == len(moved)
        assert moved[-1] > step + 1.0 and np.all(moved[:-1] <= step + 1.0)
    # Off, the same world drives on: no cut.
    off = _office("explore.stop_jump=0", "explore.obstacle_view=first")
    plain = explore(off, planner_from_name("frontier", off), from_spec("hand", off), 150.0,
                    world_seed(14, 53))
    assert plain.legs_cut == 0 and not any(t["cut_on_jump"] for t in plain.timeline)


def test_jump_step_leaves_the_state_alone():
    cfg = _office()
    sim = LegSimulator(cfg, corridors=True)
    sc = Scenarios.sample(cfg, 3, 1, 2)
    state = BatchState.fresh(cfg, sc)
    before = [a.copy() for a in (state.mu, state.P, state.true_pose)]
    jump_step(sim, state, sc, 0, np.array([-1]), sc.waypoints[0, 0], 0.0)
    for x, y in zip(before, (state.mu, state.P, state.true_pose)):
        np.testing.assert_array_equal(x, y)


def test_no_cut_where_the_estimate_lands_outside_the_world():
    """A cut that would leave the robot believing it is outside the world (no cells there to
    plan from) is not made: the MRCLAM room's world 38 once stopped there with no frontier."""
    cfg = _office()
    sim = LegSimulator(cfg, corridors=True)
    sc = Scenarios.sample(cfg, 3, 1, 2)
    state = BatchState.fresh(cfg, sc)
    # Near the edge, facing out: a spline leaves along the heading, out of the world, and
    # comes back; a zero threshold would cut at the first step that moves.
    state.mu[0, :3] = [0.05, 17.0, np.pi]
    state.true_pose[0] = [0.05, 17.0, np.pi]
    wp = np.array([5.0, 17.0])
    checked = 0
    for a in range(0, sim.n_actions, 7):
        probe = state.take(np.zeros(1, dtype=np.int64))
        est = sim.run(probe, sc, 0, np.array([a]), record=True,
                      waypoints=wp[None]).path(0, "est")
        outside = (est[1:, 0] < 0.0) | (est[1:, 0] > cfg.world.size)
        if not outside[0]:
            continue
        checked += 1
        k = jump_step(sim, state, sc, 0, np.array([a]), wp, 0.0)
        assert k is None or not outside[k - 1]
        moved = np.hypot(*np.diff(est[:, :2], axis=0).T)
        first_inside = np.flatnonzero(~outside & (moved > 0.0))
        assert k == (int(first_inside[0]) + 1 if len(first_inside) else None)
    assert checked >= 3


def test_a_leg_driven_on_a_copy_is_the_leg():
    """drive_leg keeps the copy it drove when the leg is not cut, and drives a cut leg again
    with the step limit: either way the same state and outcome as driving the leg directly."""
    cfg = _office()
    sim = LegSimulator(cfg, corridors=True)
    sc = Scenarios.sample(cfg, 3, 1, 2)
    fields = ("true_pose", "mu", "P", "slot_of", "lm_of_slot", "n_seen", "sensed")
    seen = set()
    for a in range(0, sim.n_actions, 9):
        for threshold in (0.0, 0.05, 0.3):
            state, direct = BatchState.fresh(cfg, sc), BatchState.fresh(cfg, sc)
            wp = sc.waypoints[0, 0]
            k = jump_step(sim, state, sc, 0, np.array([a]), wp, threshold) if threshold else None
            out, limit = drive_leg(sim, state, sc, 0, np.array([a]), wp, threshold)
            assert limit == k
            seen.add(limit is None)
            ref = sim.run(direct, sc, 0, np.array([a]), record=True, waypoints=wp[None],
                          step_limit=None if k is None else [k])
            for f in fields:
                np.testing.assert_array_equal(getattr(state, f), getattr(direct, f))
            for f in ("steps", "failed", "distance", "true_path", "est_path", "pose_covs",
                      "collided", "corridor_exit", "deviation", "reward"):
                np.testing.assert_array_equal(getattr(out, f), getattr(ref, f))
    assert seen == {True, False}  # both branches ran
