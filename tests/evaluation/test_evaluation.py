"""Evaluation against the hand controller and the planning oracle (:mod:`slampilot.evaluation`):
Wilson intervals against published values, common random numbers, the oracle's choice against a
brute-force search, and ``slampilot evaluate`` end to end and on bad input.

Every random number comes from a fixed seed, so the suite is deterministic.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from slampilot.cli import main
from slampilot.config import load_config
from slampilot.controllers import Controller, FixedAction, HandController, drive, from_spec
from slampilot.controllers.oracle import FAR_AWAY, OracleController
from slampilot.controllers.registry import known_specs
from slampilot.errors import SlampilotError
from slampilot.evaluation import METRICS, compare, evaluation_scenarios
from slampilot.evaluation.comparison import split_trials
from slampilot.evaluation.statistics import (
    fraction_better,
    gain_fraction,
    mean_interval,
    wilson_interval,
)
from slampilot.models.follower import HAND
from slampilot.sim import BatchState, LegSimulator, Scenarios


def _cfg(**overrides):
    return load_config(None, [f"{k}={v}" for k, v in overrides.items()])


# -- Wilson score interval ------------------------------------------------------------------------

@pytest.mark.parametrize("s, n, lo, hi", [
    # Newcombe (1998), Stat. Med. 17:857, table I, method 3 (score interval without correction).
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0000, 0.1611),
    (1, 29, 0.0061, 0.1718),
    # Small-n values of the same formula (as tabulated e.g. by Brown, Cai & DasGupta 2001).
    (0, 10, 0.0000, 0.2775),
    (10, 10, 0.7225, 1.0000),
    (5, 10, 0.2366, 0.7634),
])
def test_wilson_published_values(s, n, lo, hi):
    got = wilson_interval(s, n)
    assert got == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_properties():
    assert wilson_interval(0, 7)[0] == 0.0 and wilson_interval(7, 7)[1] == 1.0
    for n in (1, 2, 9, 100):
        for s in range(n + 1):
            lo, hi = wilson_interval(s, n)
            assert 0.0 <= lo <= s / n <= hi <= 1.0
            # Symmetric under swapping successes and failures.
            lo2, hi2 = wilson_interval(n - s, n)
            assert lo == pytest.approx(1 - hi2, abs=1e-12)
            assert hi == pytest.approx(1 - lo2, abs=1e-12)
    # Wider at 99 % than at 95 %.
    a, b = wilson_interval(30, 100), wilson_interval(30, 100, z=2.5758)
    assert b[0] < a[0] and b[1] > a[1]
    for bad in ((1, 0), (-1, 5), (6, 5)):
        with pytest.raises(ValueError):
            wilson_interval(*bad)


def test_small_statistics():
    m, (lo, hi) = mean_interval([1.0, 2.0, 3.0, 4.0])
    # t_{0.975, 3} = 3.182446; s = 1.290994
    assert m == 2.5 and (hi - lo) / 2 == pytest.approx(3.182446 * 1.290994 / 2, rel=1e-5)
    assert all(math.isnan(v) for v in mean_interval([1.0])[1])
    fb = fraction_better([1.0, 2.0, 3.0, 3.0], [2.0, 1.0, 4.0, 3.0])
    assert (fb["value"], fb["wins"], fb["ties"], fb["n"]) == (0.5, 2, 1, 4)
    assert gain_fraction(1.0, 0.5, 0.0) == 0.5 and math.isnan(gain_fraction(1.0, 0.5, 1.0))
    assert split_trials(10, [5, 10, 15]) == [4, 3, 3]
    with pytest.raises(SlampilotError):
        split_trials(2, [5, 10, 15])


# -- common random numbers ------------------------------------------------------------------------

class Spy(Controller):
    """Drives like another controller and records what trials it was shown."""

    def __init__(self, name, inner):
        self.name, self.inner, self.seen = name, inner, []

    def choose(self, sim, state, scenarios, leg, legs_total):
        self.seen.append((leg, scenarios.landmarks.copy(), scenarios.start.copy(),
                          scenarios.waypoints.copy(), scenarios.eps_motion.copy(),
                          state.scenario.copy()))
        return self.inner.choose(sim, state, scenarios, leg, legs_total)


@pytest.fixture(scope="module")
def small():
    cfg = _cfg(**{"world.landmarks": 8})
    return cfg, LegSimulator(cfg)


def _kw(sim):
    return dict(trials=6, legs=2, landmark_counts=[4, 12], seed=11, sim=sim)


def test_controllers_see_the_same_trials(small):
    cfg, sim = small
    a, b = Spy("a", HandController()), Spy("b", FixedAction(17))
    compare([a, b], cfg, **_kw(sim))
    # The warm-up trial, then per landmark count and leg a timed single decision (a batch of
    # one) and the batch's decision.
    assert len(a.seen) == len(b.seen) == 1 + 2 * 2 * 2
    assert [len(r[-1]) for r in a.seen] == [1] + [1, 3] * 4
    for ra, rb in zip(a.seen, b.seen):
        assert ra[0] == rb[0]
        for x, y in zip(ra[1:], rb[1:]):
            np.testing.assert_array_equal(x, y)
    # The sets really differ between landmark counts, and have the right sizes.
    sc = evaluation_scenarios(cfg, 6, 2, [4, 12], 11)
    assert [s.landmarks.shape[:2] for s in sc] == [(3, 4), (3, 12)]
    assert not np.array_equal(sc[0].start, sc[1].start)


def test_same_controller_twice_is_identical(small):
    cfg, sim = small
    c1, c2 = FixedAction(40), FixedAction(40)
    c2.name = "again"
    comp = compare([c1, c2], cfg, **_kw(sim))
    for m in METRICS + ("steps", "failures"):
        np.testing.assert_array_equal(comp.metric(c1.name, m), comp.metric("again", m))


def test_changing_one_controller_leaves_the_others(small):
    cfg, sim = small
    one = compare([HandController(), FixedAction(3)], cfg, **_kw(sim))
    two = compare([FixedAction(99), HandController()], cfg, **_kw(sim))
    for m in METRICS + ("steps",):
        np.testing.assert_array_equal(one.metric("hand", m), two.metric("hand", m))
    assert not np.array_equal(one.metric("action:3", "path_length_m"),
                              two.metric("action:99", "path_length_m"))
    # Timing single decisions on the side changes nothing.
    quiet = compare([HandController(), FixedAction(3)], cfg, **{**_kw(sim), "single": False})
    for m in METRICS:
        np.testing.assert_array_equal(one.metric("action:3", m), quiet.metric("action:3", m))
    # More trials keep the first ones.
    more = compare([HandController()], cfg, **{**_kw(sim), "trials": 10})
    np.testing.assert_array_equal(more.results["hand"][0].pose_uncertainty[:3],
                                  one.results["hand"][0].pose_uncertainty)


# -- the oracle -----------------------------------------------------------------------------------

def _mid_trial(cfg, sim, n=3, landmarks=10, seed=5):
    """States after one hand-driven leg (so the filters have maps), and their scenarios."""
    sc = Scenarios.sample(cfg, seed, n, 2, n_landmarks=landmarks)
    state = BatchState.fresh(cfg, sc)
    sim.run(state, sc, 0, HAND)
    assert state.n_seen.min() > 0
    return sc, state


def _in_the_oracles_model(sim, sc, state, b, wps, cand):
    """State ``b`` driven with every candidate, one at a time, through the public
    ``LegSimulator.run``: the world is the filter's map with no noise, the truth its estimate.
    Returns the driven states and the outcome."""
    N = sc.landmarks.shape[1]
    M = sc.eps_motion.shape[2]
    lm = state.landmark_estimates()[b]
    lm[np.isnan(lm)] = FAR_AWAY
    world = Scenarios(lm[None], state.mu[b:b + 1, :3].copy(), wps[b:b + 1, None].copy(),
                      np.zeros((1, 1, M, 2)), np.zeros((1, 1, M, N, 2)),
                      state.mu[b:b + 1, :3].copy())
    trial = state.take(np.full(len(cand), b))
    trial.scenario[:] = 0
    trial.true_pose = trial.mu[:, :3].copy()
    return trial, sim.run(trial, world, 0, cand)


def test_oracle_prediction_matches_brute_force(small):
    cfg, sim = small
    sc, state = _mid_trial(cfg, sim)
    before = [a.copy() for a in (state.true_pose, state.mu, state.P, state.slot_of)]
    oracle = OracleController()
    wps = sc.waypoints[:, 1]
    values, failed, cand = oracle.predict(sim, state, wps)
    for x, y in zip(before, (state.true_pose, state.mu, state.P, state.slot_of)):
        np.testing.assert_array_equal(x, y)  # the real filters are untouched
    assert cand[0] == HAND and len(cand) == sim.n_actions + 1
    chosen = oracle.choose(sim, state, sc, 1, 2)
    for b in range(len(state)):
        trial, out = _in_the_oracles_model(sim, sc, state, b, wps, cand)
        brute = np.einsum("bii->b", trial.P[:, :3, :3])
        np.testing.assert_allclose(values[b], brute, rtol=1e-12, atol=0)
        np.testing.assert_array_equal(failed[b], out.failed)
        ok = ~out.failed
        best = cand[ok][np.argmin(brute[ok])]
        assert chosen[b] == best
        assert brute[cand == chosen[b]][0] <= brute[ok].min()


def test_oracle_that_knows_the_unseen_landmarks(small):
    cfg, sim = small
    sc, state = _mid_trial(cfg, sim, n=3, seed=9)
    wps = sc.waypoints[:, 1]
    known = OracleController(knows_unseen=True)
    assert known.name == "oracle_known_map"
    v_map = OracleController().predict(sim, state, wps)[0]
    truth = sc.landmarks[state.scenario]
    v_known, f_known, cand = known.predict(sim, state, wps, truth)
    np.testing.assert_array_equal(known.choose(sim, state, sc, 1, 2),
                                  known.pick(v_known, f_known, cand))
    assert not np.array_equal(v_map, v_known)  # new landmarks come into view on some legs


def test_oracle_knows_nothing_of_landmarks_it_has_not_seen():
    """A filter that has seen nothing (and has had its first look): the oracle's predictions are
    those of a world with no landmarks at all, even when it plans near the origin, around the
    robot and the waypoint (a landmark it does not know cannot be sensed in its model)."""
    cfg = _cfg(**{"world.landmarks": 10})
    sim = LegSimulator(cfg)
    pose = np.array([4.0, 4.0, -0.75 * np.pi])  # looking at the origin
    wps = np.array([[1.0, 1.5]])
    preds = []
    for n in (10, 0):
        sc = Scenarios.sample(cfg, 12, 1, 1, n_landmarks=n)
        sc.start[:] = pose
        sc.start_true[:] = pose
        state = BatchState.fresh(cfg, sc)
        state.sensed[:] = True  # the first look is over; it saw nothing
        preds.append(OracleController().predict(sim, state, wps))
    (v10, f10, c10), (v0, f0, c0) = preds
    np.testing.assert_array_equal(c10, c0)
    np.testing.assert_array_equal(f10, f0)
    np.testing.assert_array_equal(v10, v0)


def test_oracle_map_trace_objective_is_the_whole_covariance_trace(small):
    """``oracle:map_trace`` scores each candidate by the trace of the whole predicted covariance
    (pose and seen landmarks), checked against each candidate driven in the oracle's model; the
    pose-trace oracle's values are the pose block's part of the same predictions."""
    cfg, sim = small
    sc, state = _mid_trial(cfg, sim, n=3, seed=5)
    wps = sc.waypoints[:, 1]
    whole = from_spec("oracle:map_trace", cfg)
    assert whole.name == "oracle:map_trace" and whole.objective == "map_trace"
    v_whole, f_whole, cand = whole.predict(sim, state, wps)
    v_pose, f_pose, _ = OracleController().predict(sim, state, wps)
    np.testing.assert_array_equal(f_whole, f_pose)
    for b in range(len(state)):
        trial, _ = _in_the_oracles_model(sim, sc, state, b, wps, cand)
        np.testing.assert_allclose(v_whole[b], np.einsum("bii->b", trial.P), rtol=1e-12)
        np.testing.assert_allclose(v_pose[b], np.einsum("bii->b", trial.P[:, :3, :3]),
                                   rtol=1e-12)
    # The map block counts: the two objectives differ, and the map part is positive.
    assert np.all(v_whole > v_pose)
    np.testing.assert_array_equal(whole.choose(sim, state, sc, 1, 2),
                                  whole.pick(v_whole, f_whole, cand))


def test_oracle_objective_is_checked():
    with pytest.raises(ValueError, match="oracle objective 'logdet'"):
        OracleController(objective="logdet")
    with pytest.raises(SlampilotError, match="oracle:OBJECTIVE with OBJECTIVE one of trace"):
        from_spec("oracle:logdet", _cfg())
    assert from_spec("oracle:trace", _cfg()).name == "oracle"


def test_controller_specs_name_their_arguments():
    assert known_specs() == ["hand", "oracle[:OBJECTIVE]", "action:K", "policy:FILE"]
    for spec, message in [("hand:3", "hand takes no argument"), ("action", "expected action:K"),
                          ("policy", "expected policy:FILE"),
                          ("nope", "expected hand, oracle[:OBJECTIVE], action:K, policy:FILE")]:
        with pytest.raises(SlampilotError, match=re.escape(message)):
            from_spec(spec, _cfg())


def test_oracle_chunked_equals_one_call(small):
    cfg, sim = small
    sc, state = _mid_trial(cfg, sim, n=3, seed=8)
    a = OracleController().predict(sim, state, sc.waypoints[:, 1])
    b = OracleController(max_bytes=1).predict(sim, state, sc.waypoints[:, 1])
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_oracle_is_best_in_a_world_it_knows():
    """No landmarks and no noise: the oracle's model is the world, so what it predicts happens,
    and no action (nor hand) ends a leg with less pose uncertainty."""
    cfg = _cfg()
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, 3, 4, 1, n_landmarks=0)
    sc.eps_motion[:] = 0.0
    oracle = OracleController()
    res = drive(sim, oracle, sc, 1)
    values, failed, cand = oracle.predict(sim, BatchState.fresh(cfg, sc), sc.waypoints[:, 0])
    np.testing.assert_allclose(res.pose_uncertainty, values.min(axis=1), rtol=1e-12)
    # Every candidate, truly driven.
    C = len(cand)
    state = BatchState.fresh(cfg, sc, np.repeat(np.arange(len(sc)), C))
    sim.run(state, sc, 0, np.tile(cand, len(sc)))
    real = np.einsum("bii->b", state.P[:, :3, :3]).reshape(len(sc), C)
    assert np.all(res.pose_uncertainty <= real.min(axis=1) * (1 + 1e-12))
    assert np.all(res.pose_uncertainty <= real[:, 0])  # candidate 0 is hand


def test_oracle_pick_rules():
    cand = np.array([-1, 0, 1, 2])
    v = np.array([[3.0, 1.0, 1.0, 2.0], [1.0, 5.0, 0.5, 0.1], [2.0, 1.0, 0.5, 3.0]])
    f = np.array([[0, 0, 0, 0], [0, 0, 1, 1], [1, 1, 1, 1]], dtype=bool)
    # tie -> lowest index; failures skipped; all failing -> least value anyway
    np.testing.assert_array_equal(OracleController.pick(v, f, cand), [0, -1, 1])
    cfg = _cfg()
    assert OracleController(include_hand=False).candidates(LegSimulator(cfg))[0] == 0


def test_drive_command_with_oracle(tmp_path, capsys):
    out = tmp_path / "d.json"
    assert main(["drive", "--controller", "oracle", "--legs", "2", "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["controller"] == "oracle" and len(d["actions"]) == 2
    assert all(-1 <= a < 160 for a in d["actions"])


# -- slampilot evaluate ---------------------------------------------------------------------------

def _all_finite(x, where="report"):
    if isinstance(x, dict):
        for k, v in x.items():
            _all_finite(v, f"{where}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            _all_finite(v, f"{where}[{i}]")
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        assert math.isfinite(x), where


def test_evaluate_end_to_end(policies, tmp_path, capsys):
    p1, _ = policies
    out, plots = tmp_path / "r.json", tmp_path / "plots"
    rc = main(["evaluate", str(p1), "--trials", "6", "--landmarks", "3,9", "--seed", "4",
               "--json", str(out), "--plots", str(plots), "--quiet"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "fraction of trials in which learned beats hand" in text
    rep = json.loads(out.read_text())
    assert rep["trials"] == 6
    assert set(rep["controllers"]) == {"learned", "hand", "oracle"}
    for name, c in rep["controllers"].items():
        for m in METRICS:
            assert math.isfinite(c[m]["mean"]) and len(c[m]["ci95"]) == 2
            assert c[m]["ci95"][0] <= c[m]["mean"] <= c[m]["ci95"][1]
        assert isinstance(c["failures"], int) and math.isfinite(c["decision_ms"])
    for m in METRICS:
        fb = rep["fraction_better"][m]
        assert 0 <= fb["value"] <= 1 and fb["ci95"][0] <= fb["value"] <= fb["ci95"][1]
        for n in ("3", "9"):
            assert 0 <= rep["by_landmarks"][n]["fraction_better"][m]["value"] <= 1
            assert len(rep["by_landmarks"][n]["fraction_better"][m]["ci95"]) == 2
    for k in ("oracle_gain_fraction", "decision_speedup_vs_oracle"):
        assert math.isfinite(rep[k])
    _all_finite(rep)
    # The oracle plans: it deliberates longer than a lookup in the SVM.
    assert rep["decision_speedup_vs_oracle"] > 1
    for f in ("metrics.png", "fraction_better.png", "trajectory.png"):
        assert (plots / f).stat().st_size > 1000


def test_evaluate_with_no_landmarks_prints_its_table(policies, tmp_path, capsys):
    # With no landmark nothing is mapped: map NEES has no value and no fraction, which the
    # table shows as a dash (it used to end the command with a traceback after the JSON).
    p1, _ = policies
    out = tmp_path / "r.json"
    assert main(["evaluate", str(p1), "--trials", "3", "--landmarks", "0", "--json", str(out),
                 "--quiet"]) == 0
    rep = json.loads(out.read_text())
    assert rep["fraction_better"]["map_nees"]["value"] is None
    rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("all ")]
    assert len(rows) == 1 and "- [    -,     -]" in rows[0]
    assert rows[0].count("[") == len(METRICS)


def test_evaluate_multistep_has_chained(policies, tmp_path, capsys):
    p1, p2 = policies
    out = tmp_path / "r.json"
    assert main(["evaluate", str(p2), "--trials", "2", "--landmarks", "5", "--legs", "3",
                 "--json", str(out), "--quiet"]) == 0
    rep = json.loads(out.read_text())
    assert set(rep["controllers"]) == {"learned", "hand", "oracle", "chained"}
    # A separately trained one-step policy as the chained one: the rest is unchanged.
    out2 = tmp_path / "r2.json"
    assert main(["evaluate", str(p2), "--trials", "2", "--landmarks", "5", "--legs", "3",
                 "--chained", str(p1), "--json", str(out2), "--quiet"]) == 0
    rep2 = json.loads(out2.read_text())
    for name in ("learned", "hand", "oracle"):
        for m in METRICS:
            assert rep2["controllers"][name][m]["mean"] == rep["controllers"][name][m]["mean"]


def test_evaluate_drives_a_policys_own_horizon_unless_told(policies, tmp_path):
    """Without ``--legs`` (and ``eval.legs`` left at 0), a T-step policy is judged on trials
    of T legs, the protocol it was trained for; ``eval.legs`` and ``--legs`` override it."""
    _, p2 = policies
    out = tmp_path / "r.json"
    for extra, legs in (([], 2), (["--set", "eval.legs=3"], 3), (["--legs", "1"], 1)):
        assert main(["evaluate", str(p2), "--trials", "2", "--landmarks", "5", *extra,
                     "--json", str(out), "--quiet"]) == 0
        assert json.loads(out.read_text())["legs"] == legs, extra


@pytest.mark.parametrize("argv, needle", [
    (["--trials", "0"], "--trials"),
    (["--trials", "3", "--landmarks", "5,x"], "--landmarks"),
    (["--trials", "3", "--landmarks", "5,5"], "distinct"),
    (["--trials", "3", "--landmarks=5,-2"], "--landmarks"),
    (["--trials", "3", "--landmarks", ""], "--landmarks"),
    (["--trials", "1", "--landmarks", "5,10"], "at least one trial"),
    (["--legs", "0"], "--legs"),
    (["--set", "noise.rot"], "expected key=value"),
    (["--set", "noise.rot=-1"], "noise.rot"),
])
def test_evaluate_bad_input(policies, capsys, argv, needle):
    p1, _ = policies
    assert main(["evaluate", str(p1), "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_evaluate_bad_policy_file(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path / "missing.policy"), "--trials", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("slampilot: error:") and err.count("\n") == 1
    hostile = tmp_path / "hostile.policy"
    hostile.write_bytes(b"PK\x03\x04" + b"\xff" * 200)
    assert main(["evaluate", str(hostile), "--trials", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("slampilot: error:") and err.count("\n") == 1


def test_evaluate_rejects_other_actions(policies, capsys):
    p1, _ = policies
    rc = main(["evaluate", str(p1), "--trials", "2", "--landmarks", "5", "--quiet",
               "--set", "actions.arrival_tangent=[1.0]"])
    assert rc == 2
    assert "actions" in capsys.readouterr().err


def test_evaluate_names_where_too_few_trials_came_from(policies, capsys):
    """A count from the config was blamed on the --trials flag the user never gave."""
    p1, _ = policies
    for args, needle in ((["--set", "eval.trials=1"], "eval.trials 1: need at least one trial"),
                         (["--trials", "1"], "--trials 1: need at least one trial")):
        assert main(["evaluate", str(p1), "--quiet", *args]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err


# -- what a trial depends on ----------------------------------------------------------------------

def _first_leg(sc):
    """What leg 0 of each trial drives in: the world, its start, its first waypoint, leg 0's
    noise."""
    return (sc.landmarks, sc.start, sc.start_true, sc.waypoints[:, :1], sc.eps_motion[:, :1],
            sc.eps_meas[:, :1])


def _same_first_legs(a, b) -> bool:
    return all(np.array_equal(x, y) for sa, sb in zip(a, b)
               for x, y in zip(_first_leg(sa), _first_leg(sb)))


@pytest.mark.parametrize("streams", [
    "counter",
    pytest.param("tables", marks=pytest.mark.xfail(
        strict=True, raises=AssertionError,
        reason="with noise tables a trial's waypoints come from its stream before its noise "
               "and start, and their number is legs + the largest lookahead compared - 1; "
               "mending it changes every seeded figure")),
])
def test_a_trials_first_leg_does_not_depend_on_the_legs_or_the_lookahead(streams):
    """A controller's figures should not move with what is compared beside it (a policy with a
    lookahead of 2 needs one waypoint more) or with how many legs the trials have."""
    cfg = _cfg(**{"noise.streams": streams})
    base = evaluation_scenarios(cfg, 6, 1, [4, 12], 11)
    assert _same_first_legs(base, evaluation_scenarios(cfg, 6, 1, [4, 12], 11))
    assert _same_first_legs(base, evaluation_scenarios(cfg, 6, 1, [4, 12], 11, lookahead=2))
    assert _same_first_legs(base, evaluation_scenarios(cfg, 6, 3, [4, 12], 11))


def test_a_comparison_is_the_same_on_one_numba_thread_and_on_two(small):
    """``evaluate`` drives its batches on the kernel's threads; each trial is one thread's, so
    the figures do not depend on how many there are."""
    cfg, _ = small
    kw = {k: v for k, v in _kw(None).items() if k != "sim"}
    ctl = [HandController(), FixedAction(3), OracleController()]
    one = compare(ctl, cfg, sim=LegSimulator(cfg, threads=1), **kw)
    two = compare(ctl, cfg, sim=LegSimulator(cfg, threads=2), **kw)
    for c in ctl:
        for m in METRICS + ("steps", "failures"):
            np.testing.assert_array_equal(one.metric(c.name, m), two.metric(c.name, m))
