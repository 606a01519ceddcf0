"""The leg simulator (:mod:`slampilot.sim.simulator`): agreement with the NumPy reference, controller
geometry, arrival/failure, determinism, common random numbers, ``slampilot drive`` errors, and
the paper's turning claim (against a control without turning noise).

Every random number comes from a NumPy Generator or SeedSequence with a fixed seed, and the
hypothesis tests are derandomized, so the suite is deterministic.
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from slampilot.cli import main
from slampilot.config import Config, load_config
from slampilot.controllers import FixedAction, HandController, drive
from slampilot.models.ekf import to_landmark_order
from slampilot.models.follower import HAND, SPLINE_RESOLUTION, heading_error, step_cap
from slampilot.models.geometry import wrap_angle
from slampilot.models.motion import OdometryModel
from slampilot.models.reference import ReferenceEKF, run_leg
from slampilot.models.sensor import RangeBearingSensor
from slampilot.models.splines import spline_polyline
from slampilot.sim import BatchState, LegSimulator, Scenarios

TOL = 1e-9  # engine vs reference (both float64; they differ only in the order of operations)


def props(max_examples: int):
    """Hypothesis settings: derandomized (a fixed seed), no example database, no deadline."""
    return settings(derandomize=True, deadline=None, database=None, max_examples=max_examples,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def _cfg(**overrides):
    return load_config(None, [f"{k}={v}" for k, v in overrides.items()])


@functools.lru_cache(maxsize=None)
def _default():
    cfg = load_config()
    return cfg, LegSimulator(cfg)


def _same_state(a: BatchState, ia, b: BatchState, ib) -> None:
    """Pairs ``ia`` of ``a`` and ``ib`` of ``b`` are bit for bit the same."""
    for name in ("true_pose", "mu", "P", "slot_of", "lm_of_slot", "n_seen"):
        np.testing.assert_array_equal(getattr(a, name)[ia], getattr(b, name)[ib], err_msg=name)


def _same_outcome(a, ia, b, ib) -> None:
    for name in ("steps", "failed", "distance", "uncertainty_before", "uncertainty_after",
                 "reward", "true_path", "est_path", "pose_covs"):
        va, vb = getattr(a, name), getattr(b, name)
        if va is None:
            assert vb is None
            continue
        np.testing.assert_array_equal(va[ia], vb[ib], err_msg=name)


# == 1. the compiled engine agrees with the plain NumPy reference ================================

# Small worlds keep the reference (dense matrices, Python loops) affordable; each case changes a
# different part of the model so that every branch of the kernel is compared.
_SMALL = {"world.size": 12, "world.landmarks": 4, "mdp.min_leg": 2, "mdp.max_leg": 4,
          "sensor.max_range": 5}
EQUIV_CASES = [
    # name, overrides, scenarios (each drives 2 legs: a fresh filter, then a used one), seed
    ("small", _SMALL, 160, 11),
    ("small-plain-ekf-no-first-look", {**_SMALL, "filter.kind": '"ekf"',
                                       "filter.sense_at_start": "false"}, 120, 15),
    ("small-fov-mismatch-cross-bias",
     {**_SMALL, "sensor.fov_deg": 120, "noise.filter_scale": 1.5, "noise.trans_from_rot": 0.02,
      "noise.rot_from_trans": 0.03, "noise.trans_bias": 0.05, "noise.rot_bias": -0.05}, 120, 12),
    # step_factor 1 and no margin: many legs hit the step cap, so `failed` is compared both ways.
    ("small-tight-cap", {**_SMALL, "controller.step_factor": 1, "controller.step_margin": 0,
                         "noise.rot": 0.5}, 120, 13),
    ("small-zero-noise-narrow-fov", {**_SMALL, "noise.trans": 0, "noise.rot": 0,
                                     "sensor.fov_deg": 60}, 60, 14),
    ("medium-gains", {"world.size": 20, "world.landmarks": 8, "mdp.min_leg": 3,
                      "mdp.max_leg": 6, "sensor.max_range": 7, "controller.kd": 0,
                      "controller.lookahead": 0.5, "controller.turn_tolerance_deg": 5,
                      "controller.arrival_radius": 0.3}, 40, 15),
    ("default", {}, 40, 16),
]
EQUIV_LEGS = 2


def test_equivalence_covers_enough_legs():
    assert sum(n for _, _, n, _ in EQUIV_CASES) * EQUIV_LEGS >= 1000


def _reference_filter(cfg, n_landmarks, pose) -> ReferenceEKF:
    return ReferenceEKF(n_landmarks, OdometryModel.from_config(cfg.noise),
                        RangeBearingSensor.from_config(cfg.sensor).R, pose,
                        np.diag(np.asarray(cfg.mdp.initial_pose_std) ** 2),
                        cfg.noise.filter_scale, kind=cfg.filter.kind)


def _assert_angle_close(a, b, what):
    d = np.abs(wrap_angle(np.asarray(a) - np.asarray(b)))
    assert np.all(d <= TOL), f"{what}: angle differs by {np.max(d):.3g}"


@pytest.mark.slow
@pytest.mark.parametrize("name, overrides, n_scen, seed", EQUIV_CASES,
                         ids=[c[0] for c in EQUIV_CASES])
def test_engine_matches_reference(name, overrides, n_scen, seed):
    cfg = _cfg(**overrides)
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed, n_scen, EQUIV_LEGS)
    N = sc.landmarks.shape[1]
    rng = np.random.default_rng([seed, 2006])
    state = BatchState.fresh(cfg, sc)
    poses = [sc.start_true[i].copy() for i in range(n_scen)]
    ekfs = [_reference_filter(cfg, N, sc.start[i]) for i in range(n_scen)]
    failed_seen, hand_legs = [], 0
    for leg in range(EQUIV_LEGS):
        actions = rng.integers(HAND, sim.n_actions, n_scen)
        actions[rng.random(n_scen) < 0.25] = HAND  # the hand controller on a quarter of legs
        hand_legs += int(np.sum(actions == HAND))
        out = sim.run(state, sc, leg, actions)
        for i in range(n_scen):
            where = f"{name}: scenario {i}, leg {leg}, action {actions[i]}"
            poses[i], steps, failed, dist = run_leg(
                cfg, poses[i], ekfs[i], sc.landmarks[i], sc.waypoints[i, leg], int(actions[i]),
                sim.actions.params, sc.eps_motion[i, leg], sc.eps_meas[i, leg])
            assert int(out.steps[i]) == steps, where
            assert bool(out.failed[i]) == failed, where
            np.testing.assert_allclose(out.distance[i], dist, rtol=TOL, atol=TOL, err_msg=where)
            np.testing.assert_allclose(state.true_pose[i, :2], poses[i][:2], rtol=TOL, atol=TOL,
                                       err_msg=where)
            _assert_angle_close(state.true_pose[i, 2], poses[i][2], where)
            mean, cov = to_landmark_order(state.mu[i], state.P[i], state.slot_of[i])
            ref = ekfs[i]
            np.testing.assert_array_equal(state.slot_of[i] >= 0, ref.seen, err_msg=where)
            seen = np.concatenate([[True] * 3, np.repeat(ref.seen, 2)])
            assert np.all(np.isnan(mean[~seen])), where
            np.testing.assert_allclose(mean[[0, 1]], ref.mu[[0, 1]], rtol=TOL, atol=TOL,
                                       err_msg=where)
            _assert_angle_close(mean[2], ref.mu[2], where)
            np.testing.assert_allclose(mean[3:][seen[3:]], ref.mu[3:][seen[3:]], rtol=TOL,
                                       atol=TOL, err_msg=where)
            np.testing.assert_allclose(cov, ref.P, rtol=TOL, atol=TOL, err_msg=where)
            failed_seen.append(failed)
    assert hand_legs > 0
    if name == "small-tight-cap":  # both outcomes were compared
        assert 0 < np.mean(failed_seen) < 1


# == 2. properties =================================================================================

@functools.lru_cache(maxsize=None)
def _template(cfg, n_landmarks):
    return Scenarios.sample(cfg, 0, 1, 1, n_landmarks=n_landmarks)


def _single(cfg, start, waypoint, n_landmarks=None) -> Scenarios:
    """One scenario with the given start and first waypoint (landmarks and noise of seed 0)."""
    t = _template(cfg, n_landmarks)
    sc = Scenarios(t.landmarks, t.start.copy(), t.waypoints.copy(), t.eps_motion, t.eps_meas,
                   t.start_true.copy())
    sc.start[0] = start
    sc.start_true[0] = start
    sc.waypoints[0, 0] = waypoint
    return sc


def _bearing_error(pose, wp) -> float:
    return float(heading_error(float(pose[0]), float(pose[1]), float(pose[2]), float(wp[0]),
                               float(wp[1])))


@functools.lru_cache(maxsize=None)
def _zero_noise():
    cfg = _cfg(**{"noise.trans": 0, "noise.rot": 0})
    return cfg, LegSimulator(cfg)


@props(150)
@given(x=st.floats(0, 35), y=st.floats(0, 35), th=st.floats(-np.pi, np.pi, exclude_max=True),
       dist=st.floats(7, 15), direction=st.floats(-np.pi, np.pi))
def test_hand_is_point_turn_then_straight_without_noise(x, y, th, dist, direction):
    """No motion noise and no landmarks: the estimate is dead reckoning, which equals the truth,
    and the hand controller's path is a point turn followed by a straight segment."""
    cfg, sim = _zero_noise()
    wp = np.array([x + dist * np.cos(direction), y + dist * np.sin(direction)])
    assume(np.all((wp >= 0) & (wp <= cfg.world.size)))
    start = np.array([x, y, th])
    sc = _single(cfg, start, wp, n_landmarks=0)
    state = BatchState.fresh(cfg, sc)
    out = sim.run(state, sc, 0, [HAND], record=True)
    path = out.path(0, "est")
    np.testing.assert_array_equal(path, out.path(0, "true"))  # filter prediction == motion
    c, r = cfg.controller, cfg.robot
    tol, max_turn, dtrans = np.deg2rad(c.turn_tolerance_deg), r.omega_max * r.dt, r.speed * r.dt
    move = np.hypot(*np.diff(path[:, :2], axis=0).T)
    turn = wrap_angle(np.diff(path[:, 2]))
    k = int(np.argmax(move > 0))  # steps of the first phase
    e0 = abs(_bearing_error(start, wp))
    # Phase 1: position exactly fixed, heading turning at the rate limit until within tolerance.
    assert k == (int(np.ceil((e0 - tol) / max_turn)) if e0 > tol else 0)
    assert np.all(move[:k] == 0)
    np.testing.assert_array_equal(path[:k + 1, :2], np.broadcast_to(start[:2], (k + 1, 2)))
    assert np.all(np.abs(turn[:k]) > 0) and np.all(np.abs(turn[:k]) <= max_turn + 1e-12)
    assert abs(_bearing_error(path[k], wp)) <= tol + 1e-12
    # Phase 2: full-speed steps with small P-D heading corrections only.
    np.testing.assert_allclose(move[k:], dtrans, rtol=1e-12)
    assert np.all(np.abs(turn[k:]) <= (c.kp + 2 * c.kd) * tol + 1e-12)
    # ... along the straight line from the start to the waypoint (uncorrected, a 1-degree error
    # would drift at most dist * sin(tol) sideways).
    u = (wp - start[:2]) / dist
    lateral = np.abs((path[:, 0] - x) * u[1] - (path[:, 1] - y) * u[0])
    assert lateral.max() <= min(dist * np.sin(tol), c.arrival_radius)
    # It stops at the first step within the arrival radius.
    assert not out.failed[0]
    assert np.hypot(*(path[-1, :2] - wp)) <= c.arrival_radius
    assert np.hypot(*(path[-2, :2] - wp)) > c.arrival_radius
    np.testing.assert_allclose(out.distance[0], (len(move) - k) * dtrans, rtol=1e-12)


@props(40)
@given(seed=st.integers(0, 2**32 - 1))
def test_hand_turns_in_place_then_never_stops_with_noise(seed):
    """With noise and landmarks: the true position stays exactly put while the hand controller
    turns (its translation command, hence its translation noise, is zero), the estimated heading
    error is within tolerance when it starts to drive, and it never turns in place again."""
    cfg, sim = _default()
    sc = Scenarios.sample(cfg, seed, 6, 1)
    state = BatchState.fresh(cfg, sc)
    out = sim.run(state, sc, 0, np.r_[[HAND] * 5, 17], record=True)
    tol = np.deg2rad(cfg.controller.turn_tolerance_deg)
    for b in range(6):
        true = out.path(b, "true")
        est = out.path(b, "est")
        move = np.hypot(*np.diff(true[:, :2], axis=0).T)
        turn = wrap_angle(np.diff(true[:, 2]))
        k = int(np.argmax(move > 0))
        assert np.all(move[k:] > 0)  # driving never stops
        if b == 5:  # a spline action drives from the first step
            assert k == 0
            continue
        assert np.all(turn[:k] != 0)
        if abs(_bearing_error(est[0], sc.waypoints[b, 0])) > tol:
            assert k >= 1
        assert abs(_bearing_error(est[k], sc.waypoints[b, 0])) <= tol + 1e-12


def _cap(length: float, dtrans: float, factor: float, margin: float) -> int:
    """SPEC: a leg fails after ``step_factor * length / dtrans + step_margin`` steps (the
    product truncated, as the kernel does); written out here, not taken from the package."""
    return int(factor * length / dtrans) + int(margin)


def test_step_cap_formula():
    assert step_cap(10.0, 0.1, 2.0, 5.0) == _cap(10.0, 0.1, 2.0, 5) == 205
    assert step_cap(3.3, 0.1, 1.5, 0.0) == _cap(3.3, 0.1, 1.5, 0) == 49
    assert step_cap(0.0, 0.1, 2.0, 7.0) == 7


def _step_caps(cfg, state: BatchState, waypoints, actions, params) -> np.ndarray:
    """The step cap of each leg, from the estimate at its start (as the controller sees it)."""
    caps = np.empty(len(actions), dtype=np.int64)
    pts = np.empty((SPLINE_RESOLUTION, 2))
    for b, a in enumerate(actions):
        x, y, th = state.mu[b, :3]
        if a == HAND:
            total = float(np.hypot(waypoints[b, 0] - x, waypoints[b, 1] - y))
        else:
            total = spline_polyline(x, y, th, waypoints[b, 0], waypoints[b, 1], *params[a], pts)
        caps[b] = _cap(total, cfg.robot.speed * cfg.robot.dt, cfg.controller.step_factor,
                       cfg.controller.step_margin)
    return caps


def _check_arrive_or_fail(cfg, sim, sc, rng, legs=2):
    state = BatchState.fresh(cfg, sc)
    failed_all = []
    for leg in range(legs):
        actions = rng.integers(HAND, sim.n_actions, len(sc))
        actions[rng.random(len(sc)) < 0.3] = HAND
        wps = sc.waypoints[:, leg]
        caps = _step_caps(cfg, state, wps, actions, sim.actions.params)
        out = sim.run(state, sc, leg, actions)
        miss = np.hypot(*(state.mu[:, :2] - wps).T)
        r = cfg.controller.arrival_radius
        assert np.all(out.steps <= caps)
        assert np.all(out.steps >= 1)
        np.testing.assert_array_equal(out.failed, miss > r)
        assert np.all(out.steps[out.failed] == caps[out.failed])
        assert np.all(miss[~out.failed] <= r)
        failed_all.append(out.failed)
    return np.concatenate(failed_all)


@functools.lru_cache(maxsize=None)
def _tight():
    cfg = _cfg(**{"controller.step_factor": 1, "controller.step_margin": 0, "noise.rot": 0.5})
    return cfg, LegSimulator(cfg)


@props(30)
@given(seed=st.integers(0, 2**32 - 1), tight=st.booleans())
def test_legs_arrive_or_fail_at_the_cap(seed, tight):
    cfg, sim = _tight() if tight else _default()
    _check_arrive_or_fail(cfg, sim, Scenarios.sample(cfg, seed, 16, 2),
                          np.random.default_rng(seed))


def test_arrive_or_fail_exercises_both_outcomes():
    cfg, sim = _tight()
    failed = _check_arrive_or_fail(cfg, sim, Scenarios.sample(cfg, 404, 64, 2),
                                   np.random.default_rng(404))
    assert 0 < failed.mean() < 1


@functools.lru_cache(maxsize=None)
def _composition_base():
    """12 legs of reference (each scenario alone in its own slot), 2 legs deep, recorded."""
    cfg, sim = _default()
    sc = Scenarios.sample(cfg, 77, 20, 2)
    rng = np.random.default_rng(77)
    actions = rng.integers(HAND, sim.n_actions, (12, 2))
    actions[::3] = HAND
    state = BatchState.fresh(cfg, sc, np.arange(12))
    outs = [sim.run(state, sc, leg, actions[:, leg], record=True) for leg in range(2)]
    return sc, actions, state, outs


@props(25)
@given(data=st.data())
def test_results_do_not_depend_on_batch_composition_or_order(data):
    cfg, sim = _default()
    sc, actions, ref_state, ref_outs = _composition_base()
    chosen = data.draw(st.lists(st.integers(0, 11), min_size=1, max_size=12, unique=True))
    chosen = data.draw(st.permutations(chosen))
    # Other legs mixed in: other scenarios, and the chosen scenarios with other actions.
    extra_sc = data.draw(st.lists(st.integers(0, 19), max_size=8))
    extra_act = data.draw(st.lists(st.integers(HAND, sim.n_actions - 1), min_size=len(extra_sc),
                                   max_size=len(extra_sc)))
    rows = [(i, actions[i]) for i in chosen] + [(s, np.array([a, a])) for s, a in
                                                zip(extra_sc, extra_act)]
    order = data.draw(st.permutations(range(len(rows))))
    rows = [rows[o] for o in order]
    scen = np.array([r[0] for r in rows])
    acts = np.array([r[1] for r in rows])
    state = BatchState.fresh(cfg, sc, scen)
    outs = [sim.run(state, sc, leg, acts[:, leg], record=True) for leg in range(2)]
    for pos, o in enumerate(order):
        if o >= len(chosen):
            continue
        i = chosen[o]
        for leg in range(2):
            _same_outcome(outs[leg], pos, ref_outs[leg], i)
        _same_state(state, pos, ref_state, i)


def test_results_do_not_depend_on_thread_count():
    import numba

    cfg, _ = _default()
    sc = Scenarios.sample(cfg, 5, 48, 2)
    rng = np.random.default_rng(5)
    actions = rng.integers(HAND, 160, (48, 2))
    results = []
    for threads in (1, None, numba.config.NUMBA_NUM_THREADS):
        sim = LegSimulator(cfg, threads=threads)
        state = BatchState.fresh(cfg, sc)
        outs = [sim.run(state, sc, leg, actions[:, leg], record=True) for leg in range(2)]
        results.append((state, outs))
    idx = np.arange(48)
    for state, outs in results[1:]:
        _same_state(state, idx, results[0][0], idx)
        for a, b in zip(outs, results[0][1]):
            _same_outcome(a, idx, b, idx)


@pytest.mark.parametrize("extra", [[], ["--controller", "action:37", "--legs", "2"]],
                         ids=["hand", "action-2-legs"])
def test_seeded_drive_reproduces_bit_for_bit(tmp_path, capsys, extra):
    blobs = []
    for k in range(2):
        path = tmp_path / f"run{k}.json"
        assert main(["drive", "--seed", "31", "--json", str(path), *extra]) == 0
        blobs.append(path.read_bytes())
    stdout = capsys.readouterr().out
    assert blobs[0] == blobs[1]
    assert stdout.count("pose_uncertainty") == 2
    lines = stdout.splitlines()
    assert lines[: len(lines) // 2] == lines[len(lines) // 2:]
    # ... and the JSON is the trial the library drives for that seed.
    cfg, sim = _default()
    legs = 2 if extra else 1
    controller = FixedAction(37) if extra else HandController()
    res = drive(sim, controller, Scenarios.sample(cfg, 31, 1, legs), legs)
    d = json.loads(blobs[0])
    assert d["pose_uncertainty"] == float(res.pose_uncertainty[0])
    # The truth beside the belief, recomputed here from the final state.
    st = res.state
    e = st.true_pose[0] - st.mu[0, :3]
    e[2] = wrap_angle(e[2])
    assert d["position_error_sq"] == pytest.approx(e[0] ** 2 + e[1] ** 2, rel=1e-12)
    assert d["heading_error_sq"] == pytest.approx(e[2] ** 2, rel=1e-12)
    assert d["pose_error_sq"] == pytest.approx(e @ e, rel=1e-12)
    assert d["pose_nees"] == pytest.approx(e @ np.linalg.solve(st.P[0, :3, :3], e), rel=1e-9)
    seen = np.nonzero(st.slot_of[0] >= 0)[0]
    idx = np.ravel([[3 + 2 * st.slot_of[0, j], 4 + 2 * st.slot_of[0, j]] for j in seen])
    dl = Scenarios.sample(cfg, 31, 1, legs).landmarks[0, seen].ravel() - st.mu[0, idx]
    want = dl @ np.linalg.solve(st.P[0][np.ix_(idx, idx)], dl) / idx.size
    assert d["map_nees"] == pytest.approx(want, rel=1e-9)
    assert main(["drive", "--seed", "32", "--json", str(tmp_path / "other.json"), *extra]) == 0
    assert (tmp_path / "other.json").read_bytes() != blobs[0]


@pytest.mark.parametrize("seed", [0, 12345, "ss"])
def test_scenario_does_not_depend_on_how_many_are_drawn(seed):
    cfg, _ = _default()
    # A SeedSequence (like a Generator) is stateful: each spawn hands out new children, so a
    # fresh one is made for each call.
    fresh = (lambda: np.random.SeedSequence(99)) if seed == "ss" else (lambda: seed)
    small = Scenarios.sample(cfg, fresh(), 3, 2, extra_waypoints=1)
    large = Scenarios.sample(cfg, fresh(), 9, 2, extra_waypoints=1)
    for name in ("landmarks", "start", "waypoints", "eps_motion", "eps_meas"):
        np.testing.assert_array_equal(getattr(small, name), getattr(large, name)[:3],
                                      err_msg=name)
    gen_small = Scenarios.sample(cfg, np.random.default_rng(8), 3, 1)
    gen_large = Scenarios.sample(cfg, np.random.default_rng(8), 9, 1)
    np.testing.assert_array_equal(gen_small.eps_meas, gen_large.eps_meas[:3])
    np.testing.assert_array_equal(gen_small.landmarks, gen_large.landmarks[:3])


def test_common_random_numbers_across_controllers():
    cfg, sim = _default()
    sc = Scenarios.sample(cfg, 2024, 4, 2)
    before = {n: getattr(sc, n).copy() for n in ("landmarks", "start", "waypoints", "eps_motion",
                                                   "eps_meas")}
    # The same action twice on the same scenario, side by side: identical results.
    for action in (HAND, 0, 93):
        state = BatchState.fresh(cfg, sc, [1, 1, 3, 1])
        out = sim.run(state, sc, 0, [action, action, action, action], record=True)
        for b in (1, 3):
            _same_outcome(out, 0, out, b)
            _same_state(state, 0, state, b)
    # Driving one controller leaves the scenarios untouched for the next one, and a controller's
    # results do not depend on which controller was driven before.
    hand1 = drive(sim, HandController(), sc, record=True)
    spline = drive(sim, FixedAction(120), sc, record=True)
    hand2 = drive(sim, HandController(), sc, record=True)
    for n, v in before.items():
        np.testing.assert_array_equal(getattr(sc, n), v, err_msg=n)
    for leg in range(2):
        _same_outcome(hand1.legs[leg], slice(None), hand2.legs[leg], slice(None))
        # both start every trial from the same true pose
        np.testing.assert_array_equal(hand1.legs[0].true_path[:, 0], spline.legs[0].true_path[:, 0])
    np.testing.assert_array_equal(hand1.pose_uncertainty, hand2.pose_uncertainty)
    assert not np.array_equal(hand1.pose_uncertainty, spline.pose_uncertainty)


# == 3. bad input to `slampilot drive` =============================================================

@pytest.mark.parametrize("args, fragment", [
    (["--controller", "action:160"], "out of range"),
    (["--controller", "action:-2"], "out of range"),
    (["--controller", "action:x"], "action:K"),
    (["--legs", "1", "--waypoints", "40,10"], "outside"),
    (["--legs", "1", "--waypoints", "10,-0.5"], "outside"),
    (["--legs", "1", "--start", "10,10,0", "--waypoints", "10,10"], "zero-length leg"),
    (["--legs", "1", "--start", "10,10,0", "--waypoints", "10.2,10"], "zero-length leg"),
    (["--legs", "2", "--start", "10,10,0", "--waypoints", "20,10;20,10"], "zero-length leg"),
    (["--start", "1,2"], "--start"),
    (["--start", "a,b,c"], "--start"),
    (["--start", "1,2,nan"], "--start"),
    (["--start", "1,,2"], "--start"),
    (["--start=-5,3,0"], "outside"),  # "=": argparse takes a bare "-5,..." for an option
    (["--start=40,3,0"], "outside"),
], ids=["action-too-big", "action-negative", "action-not-int", "waypoint-outside",
        "waypoint-below", "zero-leg", "leg-inside-radius", "zero-second-leg", "start-two",
        "start-words", "start-nan", "start-empty-field", "start-negative-outside", "start-outside"])
def test_drive_rejects_bad_input(tmp_path, capsys, args, fragment):
    out_json = tmp_path / "out.json"
    rc = main(["drive", "--seed", "1", "--json", str(out_json), *args])
    captured = capsys.readouterr()
    assert rc == 2
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("slampilot: error:")
    assert fragment in lines[0]
    assert "Traceback" not in captured.err + captured.out
    assert captured.out == ""
    assert not out_json.exists()


# == 4. the turning claim (the acceptance test) ============================================

# High rotation noise (0.4 std per radian commanded, twice the default), low translation noise
# (0.01 std per metre, a fifth of it). Rotation noise is per step and proportional to the step's
# turn, so a point turn of angle a in steps of 0.4 rad adds heading variance 0.4^2 * 0.4 a, while
# the same turn spread over n driving steps adds 0.4^2 * a^2 / n; driving further is nearly free.
# A spline that turns gradually while driving, even a longer one, should then end the leg more
# certain than turning in place and driving straight (the paper's motivating claim).
TURN_NOISE = {"noise.rot": 0.4, "noise.trans": 0.01}
# The control: the same legs with no turning noise at all.  Best-of-160 still beats hand on most
# legs there (selection over many actions, landmarks seen on the way), so "beats hand" alone does
# not test the claim; how much it gains does.
NO_TURN_NOISE = {"noise.rot": 0.0, "noise.trans": 0.01}
TURN_LEGS = 60


def turning_comparison(n_legs=TURN_LEGS, seed=2006, min_turn_deg=45.0, noise=None):
    """The hand controller and all spline actions on seeded legs that need a big turn.

    Returns the scenarios, which scenarios were used, and per leg the hand's and the best spline
    action's final pose uncertainty (trace of the pose covariance) and that best action.
    """
    cfg = _cfg(**(TURN_NOISE if noise is None else noise))
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed, 4 * n_legs, 1)
    turn = np.array([abs(_bearing_error(sc.start[i], sc.waypoints[i, 0])) for i in range(len(sc))])
    legs = np.nonzero(turn > np.deg2rad(min_turn_deg))[0][:n_legs]
    assert len(legs) == n_legs
    A = sim.n_actions
    controllers = np.arange(HAND, A)  # -1 (hand), 0..A-1
    state = BatchState.fresh(cfg, sc, np.repeat(legs, A + 1))
    out = sim.run(state, sc, 0, np.tile(controllers, n_legs))
    trace = np.einsum("bii->b", state.pose_cov).reshape(n_legs, A + 1)
    failed = out.failed.reshape(n_legs, A + 1)
    spline = np.where(failed[:, 1:], np.inf, trace[:, 1:])  # a leg that did not arrive cannot win
    return sc, legs, trace[:, 0], spline.min(axis=1), spline.argmin(axis=1), failed[:, 0]


@pytest.mark.slow
def test_best_spline_beats_hand_controller_on_big_turns(record_property):
    """The turning claim: when turning is noisy, a spline that turns while it drives ends a big
    turn clearly more certain than a point turn (median gain >= 10 %, measured 14 %); on the same
    legs without turning noise the gain all but vanishes (<= 4 %, measured 1 %), so it is the
    turning noise that the curves avoid."""
    _, legs, hand, best, _, hand_failed = turning_comparison()
    _, legs0, hand0, best0, _, _ = turning_comparison(noise=NO_TURN_NOISE)
    np.testing.assert_array_equal(legs, legs0)  # the same legs
    wins = best < hand
    fraction = float(wins.mean())
    gain = float(np.median((hand - best) / hand))
    gain0 = float(np.median((hand0 - best0) / hand0))
    record_property("turning_fraction", fraction)
    record_property("turning_median_gain", gain)
    record_property("no_turn_noise_median_gain", gain0)
    print(f"best of 160 actions beats the hand controller on {wins.sum()}/{len(wins)} legs "
          f"({fraction:.0%}); median gain {gain:.1%} with turning noise, {gain0:.1%} without; "
          f"the hand controller failed on {hand_failed.sum()}")
    assert np.all(np.isfinite(best))
    assert fraction > 0.9
    assert gain >= 0.10
    assert gain0 <= 0.04


# == 5. the benchmark runs, on legs that the two implementations agree on =========================

def test_bench_legs_smoke():
    from slampilot.bench import bench_legs

    r = bench_legs(_cfg(**_SMALL), n_engine_legs=40, n_reference_legs=6, seed=3, chunk=16)
    assert r["agree"] and r["max_abs_diff"] <= TOL
    assert (r["engine_legs"], r["reference_legs"], r["batch"]) == (40, 6, 16)
    for key in ("legs_per_second", "reference_legs_per_second", "speedup_vs_reference",
                "threads", "engine_steps_per_second", "reference_steps_per_second"):
        assert r[key] > 0, key
    json.dumps(r)  # plain types only


# -- memory is bounded before allocating (reliability issue, case 3) -------------------------------

def test_memory_limit_parsing(monkeypatch):
    from slampilot.errors import ConfigError
    from slampilot.sim import memory

    monkeypatch.delenv(memory.ENV, raising=False)
    assert memory.limit() == memory.DEFAULT_LIMIT
    for text, value in (("1024", 1024), ("8G", 8 << 30), ("500M", 500 << 20), ("1.5k", 1536),
                        ("2GiB", 2 << 30), ("3gb", 3 << 30)):
        monkeypatch.setenv(memory.ENV, text)
        assert memory.limit() == value, text
    for text in ("lots", "-1", "0", "1X", "nan"):
        monkeypatch.setenv(memory.ENV, text)
        with pytest.raises(ConfigError, match=memory.ENV):
            memory.limit()


def test_noise_streams_beyond_the_limit_are_refused_before_allocating(monkeypatch):
    from slampilot.errors import ConfigError
    from slampilot.sim import memory

    monkeypatch.delenv(memory.ENV, raising=False)
    cfg = _cfg(**{"robot.dt": 1e-6})  # 79 million steps per leg: 38 GiB of noise for one trial
    allocated = []
    real_empty = np.empty
    monkeypatch.setattr(np, "empty", lambda *a, **k: allocated.append(a) or real_empty(*a, **k))
    with pytest.raises(ConfigError) as exc:
        Scenarios.sample(cfg, seed=0, count=1, legs=1)
    assert all(np.prod(a[0]) < 10**6 for a in allocated), allocated  # nothing large
    msg = str(exc.value)
    assert "robot.dt" in msg and "GiB" in msg and memory.ENV in msg and "\n" not in msg


def test_filters_and_copies_beyond_the_limit_are_refused(monkeypatch):
    from slampilot.errors import ConfigError
    from slampilot.sim import memory

    cfg = _cfg(**{"world.landmarks": 50})
    sc = Scenarios.sample(cfg, seed=0, count=2, legs=1)
    monkeypatch.setenv(memory.ENV, "1M")  # 100 filters over 50 landmarks: about 8 MB
    with pytest.raises(ConfigError, match="filter"):
        BatchState.fresh(cfg, sc, np.zeros(100, dtype=np.int64))
    with pytest.raises(ConfigError, match="noise streams"):
        sc.subset(np.zeros(100, dtype=np.int64))
    state = BatchState.fresh(cfg, sc)
    with pytest.raises(ConfigError, match="filter"):
        state.take(np.zeros(100, dtype=np.int64))
    with pytest.raises(ConfigError, match="recordings"):
        monkeypatch.setenv(memory.ENV, "1K")
        LegSimulator(cfg).run(state, sc, 0, np.full(2, HAND), record=True)


def test_memory_estimate_matches_the_arrays():
    from slampilot.sim import memory

    cfg = _cfg(**{"world.landmarks": 4})
    sc = Scenarios.sample(cfg, seed=0, count=3, legs=2)
    M = sc.eps_meas.shape[2]
    assert sc.eps_motion.nbytes + sc.eps_meas.nbytes == memory.noise_bytes(3, 2, M, 4)
    st_ = BatchState.fresh(cfg, sc)
    assert st_.P.nbytes + st_.mu.nbytes <= memory.filter_bytes(3, 4)
    # A recorded leg holds (M + 1) rows of true pose, estimate and pose covariance per pair.
    sim = LegSimulator(cfg)
    out = sim.run(st_, sc, 0, np.full(3, HAND), record=True)
    recorded = out.true_path.nbytes + out.est_path.nbytes + out.pose_covs.nbytes
    assert recorded == memory.recording_bytes(3, sim.max_steps)


# -- non-finite results are errors (reliability issue, case 7) -------------------------------------

def test_drive_refuses_non_finite_metrics(monkeypatch):
    from slampilot.errors import SlampilotError

    cfg, sim = _default()
    sc = Scenarios.sample(cfg, seed=0, count=2, legs=1)
    real = BatchState.metrics

    def with_nan(self, scenarios, world_size):
        m = real(self, scenarios, world_size)
        m["pose_uncertainty"] = m["pose_uncertainty"].copy()
        m["pose_uncertainty"][1] = np.inf
        return m

    monkeypatch.setattr(BatchState, "metrics", with_nan)
    with pytest.raises(SlampilotError, match=r"numerical failure.*pose_uncertainty of trial 1"):
        drive(sim, HandController(), sc)


# -- negative seeds (reliability issue, case 11) ---------------------------------------------------

def test_negative_seed_is_an_argument_error():
    from slampilot.controllers import make_trial
    from slampilot.errors import ArgumentError

    cfg, _ = _default()
    for seed in (-1, [0, -2], 1.5):
        with pytest.raises(ArgumentError) as exc:
            Scenarios.sample(cfg, seed=seed, count=1, legs=1)
        assert exc.value.param == "seed"
    with pytest.raises(ArgumentError):
        make_trial(cfg, -1, 1)


def test_seeds_are_one_32_bit_word_so_no_seed_names_another_seeds_streams():
    """NumPy's ``SeedSequence`` reads integers as 32-bit words and pads with zero words: a seed
    of k * 2**32 + 5 is the words of [5, k], which world k of seed 5 draws from
    (``exploration.compare.world_seed``). The library takes one word per seed."""
    from slampilot.config import MAX_SEED, Config
    from slampilot.errors import ArgumentError, ConfigError
    from slampilot.exploration.compare import world_seed

    def words(seed):
        return np.random.SeedSequence(seed).generate_state(8)

    # the alias the rule rules out
    np.testing.assert_array_equal(words(3 * 2**32 + 5), words(world_seed(5, 3)))
    np.testing.assert_array_equal(words([3 * 2**32 + 5, 0]), words(world_seed(5, 3)))
    cfg, _ = _default()
    assert MAX_SEED == 2**32 - 1
    Scenarios.sample(cfg, seed=MAX_SEED, count=1, legs=1)
    Scenarios.sample(cfg, seed=[MAX_SEED, 7], count=1, legs=1)
    for seed in (2**32, 3 * 2**32 + 5, [5, 2**32], [2**32 + 5, 0]):
        with pytest.raises(ArgumentError, match=r"at most 4294967295 \(2\*\*32 - 1\)") as exc:
            Scenarios.sample(cfg, seed=seed, count=1, legs=1)
        assert exc.value.param == "seed"
    Config().with_overrides([f"seed={MAX_SEED}"])
    with pytest.raises(ConfigError, match="seed"):
        Config().with_overrides([f"seed={2**32}"])


@settings(max_examples=200, deadline=None)
@given(high=st.one_of(st.just(0xE7A1), st.integers(0, 500), st.integers(1, 2**31 - 1)),
       seed=st.integers(0, 2**32 - 1), n=st.integers(0, 500), n_other=st.integers(0, 500),
       i=st.integers(0, 2**20))
def test_a_large_sub_environment_seed_names_no_config_seeds_trial(high, seed, n, n_other, i):
    """Sub-environment seeds go up to 2**63 - 1 (deep-RL training seeds them from 10**9 +
    1000 x the config's seed): two words, ``[seed, high]``, but the constant that follows the
    seed in ``trial_seed`` keeps them apart from every one-word seed's trials. Without it,
    ``[seed, high, n]`` would be ``[seed, n_other]`` padded wherever ``high = n_other``, n = 0."""
    from slampilot.sim.scenarios import trial_seed

    env_seed = high * 2**32 + seed if high else 2**32 + seed
    a = trial_seed(env_seed, n, i).generate_state(8)
    b = trial_seed(seed, n_other, i).generate_state(8)
    assert not np.array_equal(a, b)
    c = trial_seed(high * 2**32 + seed if high else 2**32, 0, i).generate_state(8)
    assert not np.array_equal(c, trial_seed(seed, high % 501, i).generate_state(8))


def test_steps_out_of_sight_counts_the_steps_without_a_landmark_in_view():
    """``LegOutcome.steps_out_of_sight`` against ``sensor.visible`` step by step on the
    recorded paths (a camera-like field of view, so that the bearing test counts too)."""
    from slampilot.models.sensor import RangeBearingSensor

    cfg = Config().replace(sensor={"fov_deg": 90.0, "max_range": 6.0})
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, 3, 30, 1)
    out = sim.run(BatchState.fresh(cfg, sc), sc, 0, np.full(30, HAND), record=True)
    sensor = RangeBearingSensor.from_config(cfg.sensor)
    got = out.steps_out_of_sight(sc.landmarks, sensor)
    want = [sum(not sensor.visible(p, sc.landmarks[b]).any() for p in out.path(b)[1:])
            for b in range(30)]
    np.testing.assert_array_equal(got, want)
    assert 0 < got.sum() < out.steps.sum()
    with pytest.raises(ValueError, match="record=True"):
        sim.run(BatchState.fresh(cfg, sc), sc, 0, np.full(30, HAND)).steps_out_of_sight(
            sc.landmarks, sensor)
