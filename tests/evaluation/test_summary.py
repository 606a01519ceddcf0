"""The evaluation report's numbers, recomputed from the raw comparison.

``summarize`` turns a :class:`~slampilot.evaluation.comparison.Comparison` (per controller and
landmark count, one array per metric) into means, intervals, win fractions, the oracle-gain
share and decision speed-ups.  Here the comparison is built by hand with small numbers, so every
figure of the report is known in advance (worked out in the comments); a second test recomputes
``slampilot evaluate --json`` from trials driven here, controller by controller, with ``drive``.
"""

from __future__ import annotations

import json
import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import t as student_t

from slampilot.cli import main
from slampilot.config import load_config
from slampilot.controllers import (
    Controller,
    HandController,
    OracleController,
    PolicyController,
    drive,
)
from slampilot.evaluation import METRICS, Comparison, compare, evaluation_scenarios, summarize
from slampilot.evaluation import comparison as comparison_module
from slampilot.evaluation.statistics import (bootstrap_gain_interval, fraction_better,
                                             win_probability_if_consistent)
from slampilot.learning import load_policy
from slampilot.sim import LegSimulator

# Two landmark counts, three trials and two trials.  Pose uncertainty per controller:
POSE = {
    "hand":    ([4.0, 6.0, 8.0], [10.0, 2.0]),   # mean 6 (set 0: 6, set 1: 6), median 6
    "learned": ([3.0, 6.0, 5.0], [9.0, 3.0]),    # mean 5.2 (14/3, 6), median 5
    "oracle":  ([2.0, 5.0, 4.0], [6.0, 1.0]),    # mean 3.6 (11/3, 3.5), median 4
}
# Decision time: batched seconds per landmark set (decisions = trials, one leg), single ms.
DECISION_S = {"learned": (0.002, 0.003), "hand": (0.0005, 0.0005), "oracle": (0.5, 0.5)}
SINGLE_MS = {"learned": 0.5, "hand": 0.1, "oracle": 50.0}
COV = {"learned": 1.0, "hand": 3.0, "oracle": 0.5}
FAILURES = {"learned": ([0, 0, 0], [0, 0]), "hand": ([0, 2, 0], [1, 0]),
            "oracle": ([0, 0, 0], [0, 0])}


def _result(name: str, i: int) -> SimpleNamespace:
    pose = np.array(POSE[name][i])
    n = pose.size
    offset = {"hand": 0.0, "learned": 1.0, "oracle": 2.0}[name]
    r = SimpleNamespace(
        controller=name,
        pose_uncertainty=pose,
        # learned below hand on every trial of the map, above it on the SSE: fractions 1 and 0
        map_uncertainty=100.0 - 10 * offset + np.arange(n),
        map_sse=50.0 + 10 * offset + np.arange(n),
        pose_error_sq=pose / 10,
        # undefined on the first trial of the first set (no landmark seen): NaN
        pose_nees=np.full(n, 3.0 + offset),
        map_nees=np.where(np.arange(n) == 0, np.nan, 1.0 + offset) if i == 0
        else np.full(n, 1.0 + offset),
        path_length_m=np.full(n, 8.0 + offset),
        failures=np.array(FAILURES[name][i]),
        decision_s=DECISION_S[name][i],
        decisions=n,
        # final pose covariances: position variance 1 (learned) or 3 (hand) per axis, heading
        # exactly known (a singular covariance)
        state=SimpleNamespace(P=np.tile(np.diag([COV[name], COV[name], 0.0, 7.0]), (n, 1, 1))),
    )
    return r


def _comparison() -> Comparison:
    comp = Comparison(cfg=None, legs=1, seed=123, landmark_counts=[5, 10],
                      scenarios=[[None] * 3, [None] * 2])
    for name in ("learned", "hand", "oracle"):
        comp.results[name] = [_result(name, 0), _result(name, 1)]
    comp.single_decision_ms.update(SINGLE_MS)
    return comp


def test_summary_figures_of_a_constructed_comparison():
    rep = summarize(_comparison())
    assert (rep.trials, rep.legs, rep.seed, rep.landmark_counts) == (5, 1, 123, (5, 10))
    # Means, medians and Student-t intervals over all five trials.
    for name, (a, b) in POSE.items():
        x = np.array(a + b)
        s = rep.controllers[name]["pose_uncertainty"]
        half = student_t.ppf(0.975, 4) * x.std(ddof=1) / math.sqrt(5)
        assert s.mean == pytest.approx(x.sum() / 5, rel=1e-14)
        assert s.median == pytest.approx(sorted(x)[2], rel=1e-14)
        assert s.ci95 == pytest.approx((x.mean() - half, x.mean() + half), rel=1e-12)
        assert s.n == 5
    assert rep.mean("hand", "pose_uncertainty") == pytest.approx(6.0)
    assert rep.mean("learned", "pose_uncertainty") == pytest.approx(5.2)
    assert rep.mean("oracle", "pose_uncertainty") == pytest.approx(3.6)
    # The NaN map NEES of the first trial is left out: four trials count.
    assert rep.controllers["learned"]["map_nees"].n == 4
    assert rep.controllers["learned"]["map_nees"].mean == pytest.approx(2.0)
    # Failures: hand failed 2 + 1 legs, in 2 trials.
    assert (rep.controllers["hand"].failures, rep.controllers["hand"].failed_trials) == (3, 2)
    assert rep.controllers["learned"].failures == 0
    # Decision times: learned 1e3 * 0.005 s / 5 decisions = 1 ms, oracle 1e3 * 1 / 5 = 200 ms.
    assert rep.controllers["learned"].decision_ms == pytest.approx(1.0)
    assert rep.controllers["oracle"].decision_ms == pytest.approx(200.0)
    assert rep.controllers["learned"].decision_ms_single == 0.5
    # Learned vs hand on pose: 3<4, 6=6 (a tie is not a win), 5<8, 9<10, 3>2 -> 3 of 5.
    fb = rep.fraction_better["pose_uncertainty"]
    assert (fb.value, fb.wins, fb.ties, fb.n) == (0.6, 3, 1, 5)
    assert rep.fraction_better["map_uncertainty"].value == 1.0  # learned lower everywhere
    assert rep.fraction_better["map_sse"].value == 0.0  # learned higher everywhere
    assert rep.fraction_better["map_nees"].n == 4  # the NaN trial is not compared
    # ... and against every other controller: the oracle is below learned on every trial.
    assert rep.learned_beats["oracle"]["pose_uncertainty"].value == 0.0
    assert rep.learned_beats["hand"]["pose_uncertainty"].value == 0.6
    # Per landmark count: set 0 wins 2 of 3, set 1 wins 1 of 2.
    assert rep.by_landmarks[5].trials == 3 and rep.by_landmarks[10].trials == 2
    assert rep.by_landmarks[5].fraction_better["pose_uncertainty"].value == pytest.approx(2 / 3)
    assert rep.by_landmarks[10].fraction_better["pose_uncertainty"].value == 0.5
    assert rep.by_landmarks[5].controllers["hand"]["pose_uncertainty"].mean == pytest.approx(6.0)
    assert rep.by_landmarks[10].controllers["oracle"]["pose_uncertainty"].mean == \
        pytest.approx(3.5)
    assert rep.by_landmarks[5].controllers["hand"].failures == 2
    # Oracle-gain share (hand - learned) / (hand - oracle): all trials (6 - 5.2) / (6 - 3.6) =
    # 1/3; set 0 (6 - 14/3) / (6 - 11/3) = 4/7; set 1 (6 - 6) / (6 - 3.5) = 0; medians
    # (6 - 5) / (6 - 4) = 1/2.
    assert rep.oracle.fraction == pytest.approx(1 / 3, rel=1e-12)
    assert rep.by_landmarks[5].oracle_gain_fraction == pytest.approx(4 / 7, rel=1e-12)
    assert rep.by_landmarks[10].oracle_gain_fraction == pytest.approx(0.0, abs=1e-12)
    assert rep.oracle.fraction_median == pytest.approx(0.5, rel=1e-12)
    lo, hi = rep.oracle.ci95
    assert lo <= 1 / 3 <= hi
    # Speed-up: oracle over learned, 200 / 1 batched and 50 / 0.5 alone.
    assert rep.oracle.decision_speedup == pytest.approx(200.0)
    assert rep.oracle.decision_speedup_single == pytest.approx(100.0)
    # The JSON carries the same numbers.
    d = rep.to_dict()
    assert d["oracle_gain_fraction"] == pytest.approx(1 / 3)
    assert d["decision_speedup_vs_oracle"] == pytest.approx(200.0)
    assert d["by_landmarks"]["5"]["oracle_gain_fraction"] == pytest.approx(4 / 7)
    assert d["fraction_better"]["pose_uncertainty"]["wins"] == 3
    assert d["controllers"]["hand"]["pose_uncertainty"]["mean"] == pytest.approx(6.0)
    # The true-error share consistent filters predict: with isotropic 2-d errors of variance 1
    # and 3 per axis the squared errors are exponential, P(learned < hand) = 3 / (1 + 3).
    assert d["fraction_better_if_consistent"]["pose_error_sq"] == pytest.approx(0.75, abs=0.03)
    assert rep.if_consistent == d["fraction_better_if_consistent"]
    assert summarize(_comparison()).if_consistent == rep.if_consistent  # seeded: same bits


def test_bootstrap_interval_is_paired():
    """Trials whose learned value lies exactly halfway between hand and oracle: every paired
    resample gives a gain share of exactly 1/2, so the interval is (1/2, 1/2); resampling the
    three arrays independently would spread it."""
    rng = np.random.default_rng(3)
    hand = rng.uniform(1.0, 10.0, 40)
    gap = rng.uniform(0.1, 1.0, 40)
    lo, hi = bootstrap_gain_interval(hand, hand - 0.5 * gap, hand - gap, seed=9)
    assert lo == pytest.approx(0.5, abs=1e-12) and hi == pytest.approx(0.5, abs=1e-12)
    # Same seed, same interval; an interval around an uneven share contains it.
    learned = hand - rng.uniform(0.0, 1.0, 40) * gap
    a = bootstrap_gain_interval(hand, learned, hand - gap, seed=9)
    assert a == bootstrap_gain_interval(hand, learned, hand - gap, seed=9)
    share = (hand.mean() - learned.mean()) / gap.mean()
    assert a[0] < share < a[1]


class _Clock:
    """A stand-in for ``time.perf_counter``: it moves only when a controller says so."""

    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class _Costly(Controller):
    """Takes the hand action; each decision costs a known time on the fake clock: 5 ms for a
    batch, and for a batch of one the next of ``singles`` (the first is compare's warm-up)."""

    name = "costly"

    def __init__(self, clock, singles):
        self.clock, self.singles = clock, list(singles)

    def choose(self, sim, state, scenarios, leg, legs_total):
        self.clock.t += self.singles.pop(0) if len(state) == 1 else 0.005
        return np.full(len(state), -1)


def test_decision_times_on_a_fake_clock(monkeypatch):
    """compare's timing with a clock that moves only by known decision costs: batched time per
    result is the sum of its batch decisions; one-state time is the median of the decisions
    taken alone (1, 2, 3 and 30 ms: median 2.5 ms; a mean would say 9 ms)."""
    clock = _Clock()
    monkeypatch.setattr(comparison_module, "time", SimpleNamespace(perf_counter=clock))
    cfg = load_config(None, ["world.landmarks=4"])
    ctrl = _Costly(clock, [0.0005, 0.001, 0.002, 0.003, 0.030])
    comp = compare([ctrl], cfg, trials=4, legs=2, landmark_counts=[3, 5], seed=1)
    assert ctrl.singles == []  # warm-up, then one lone decision per landmark count and leg
    assert comp.single_decision_ms["costly"] == pytest.approx(2.5)
    for r in comp.results["costly"]:
        assert r.decision_s == pytest.approx(2 * 0.005)  # two legs, one batch each
        assert r.decisions == 2 * 2
    rep = summarize(comp, reference="costly", baseline="none")
    assert rep.controllers["costly"].decision_ms == pytest.approx(1e3 * 0.02 / 8)
    assert rep.controllers["costly"].decision_ms_single == pytest.approx(2.5)


def test_win_probability_if_consistent_against_closed_forms():
    rng = np.random.default_rng(3)
    # 1-d: P(|a| < |b|) = (2 / pi) atan(sb / sa); 2-d isotropic: exponentials, sb^2/(sa^2+sb^2)
    sa, sb = np.array([0.5, 1.0, 2.0]), np.array([1.0, 1.0, 0.7])
    got = win_probability_if_consistent((sa ** 2)[:, None, None], (sb ** 2)[:, None, None],
                                        rng, draws=200_000)
    assert got == pytest.approx(2 / np.pi * np.arctan(sb / sa), abs=0.005)
    ca = np.array([np.eye(2) * v for v in (1.0, 2.0)])
    cb = np.array([np.eye(2) * v for v in (3.0, 2.0)])
    got = win_probability_if_consistent(ca, cb, rng, draws=200_000)
    assert got == pytest.approx([0.75, 0.5], abs=0.005)
    # a rotated anisotropic covariance is judged by its eigenvalues, as its diagonal is
    th = 0.6
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    c = np.diag([4.0, 0.25])
    a1 = win_probability_if_consistent((R @ c @ R.T)[None], np.eye(2)[None],
                                       np.random.default_rng(9), draws=50_000)
    a2 = win_probability_if_consistent(c[None], np.eye(2)[None], np.random.default_rng(9),
                                       draws=50_000)
    assert a1 == pytest.approx(a2, abs=0.01)  # Monte-Carlo sd about 0.002
    # not finite: NaN, not a number made up; bad shapes: an error
    bad = np.full((1, 2, 2), np.nan)
    assert np.isnan(win_probability_if_consistent(bad, np.eye(2)[None], rng)).all()
    with pytest.raises(ValueError, match="covariances"):
        win_probability_if_consistent(np.eye(2)[None], np.eye(3)[None], rng)
    with pytest.raises(ValueError, match="draws"):
        win_probability_if_consistent(np.eye(2)[None], np.eye(2)[None], rng, draws=0)


def test_win_probability_is_the_same_in_blocks(monkeypatch):
    # Trials are taken in blocks to bound memory; the blocks change no bit of the answer.
    from slampilot.evaluation import statistics

    rng = np.random.default_rng(1)
    a = rng.standard_normal((7, 3, 3))
    ca = a @ np.swapaxes(a, 1, 2)
    cb = ca[::-1] * 1.5
    whole = win_probability_if_consistent(ca, cb, np.random.default_rng(5), draws=300)
    monkeypatch.setattr(statistics, "_MC_BLOCK_ELEMENTS", 2 * 300 * 3)  # two trials a block
    assert np.array_equal(
        win_probability_if_consistent(ca, cb, np.random.default_rng(5), draws=300), whole)


def test_fraction_better_counts_strict_wins():
    fb = fraction_better([1.0, 2.0, 2.0], [2.0, 2.0, 1.0])
    assert (fb["wins"], fb["ties"], fb["n"], fb["value"]) == (1, 1, 3, 1 / 3)


# -- slampilot evaluate, recomputed from trials driven here ---------------------------------------

def test_evaluate_json_numbers_are_those_of_the_trials(policies, tmp_path, capsys):
    """The figures of ``slampilot evaluate --json`` against the same trials driven here, one
    controller at a time, with the statistics worked out from the raw arrays."""
    p1, _ = policies
    out = tmp_path / "r.json"
    counts, trials, seed, legs = [3, 9], 6, 4, 1
    assert main(["evaluate", str(p1), "--trials", str(trials), "--landmarks", "3,9",
                 "--seed", str(seed), "--json", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    rep = json.loads(out.read_text())
    # The printed fractions (value [lo, hi] per metric, three decimals) are the JSON's.
    rows = {line.split()[0]: line for line in text.splitlines()
            if line.startswith(("3 (", "9 (", "all "))}
    for label, fb in (("3", rep["by_landmarks"]["3"]["fraction_better"]),
                      ("9", rep["by_landmarks"]["9"]["fraction_better"]),
                      ("all", rep["fraction_better"])):
        printed = re.findall(r"(-?\d+\.\d+) \[(-?\d+\.\d+), (-?\d+\.\d+)\]", rows[label])
        assert len(printed) == len(METRICS)
        for (v, lo, hi), m in zip(printed, METRICS):
            assert (float(v), float(lo), float(hi)) == pytest.approx(
                (fb[m]["value"], *fb[m]["ci95"]), abs=5e-4), (label, m)
    policy = load_policy(p1)
    cfg = policy.config
    sim = LegSimulator(cfg)
    scen = evaluation_scenarios(cfg, trials, legs, counts, seed, policy.lookahead)
    assert [len(s) for s in scen] == [3, 3]
    ctrls = {"learned": PolicyController(policy), "hand": HandController(),
             "oracle": OracleController()}
    raw = {name: [drive(sim, c, s, legs) for s in scen] for name, c in ctrls.items()}

    def metric(name, m, i=None):
        rs = raw[name] if i is None else [raw[name][i]]
        return np.concatenate([getattr(r, m) for r in rs])

    for name in ctrls:
        for m in METRICS:
            x = metric(name, m)
            x = x[np.isfinite(x)]
            got = rep["controllers"][name][m]
            assert got["mean"] == pytest.approx(x.mean(), rel=1e-12), (name, m)
            assert got["median"] == pytest.approx(np.median(x), rel=1e-12), (name, m)
        fails = metric(name, "failures")
        assert rep["controllers"][name]["failures"] == int(fails.sum())
        for i, n in enumerate(counts):
            x = metric(name, "pose_uncertainty", i)
            assert rep["by_landmarks"][str(n)]["controllers"][name]["pose_uncertainty"]["mean"] \
                == pytest.approx(x.mean(), rel=1e-12)
    for m in METRICS:
        a, b = metric("learned", m), metric("hand", m)
        ok = np.isfinite(a) & np.isfinite(b)
        assert rep["fraction_better"][m]["wins"] == int(np.sum(a[ok] < b[ok])), m
        assert rep["fraction_better"][m]["n"] == int(ok.sum())
        for i, n in enumerate(counts):
            a, b = metric("learned", m, i), metric("hand", m, i)
            ok = np.isfinite(a) & np.isfinite(b)
            assert rep["by_landmarks"][str(n)]["fraction_better"][m]["wins"] == \
                int(np.sum(a[ok] < b[ok]))
    h, lrn, o = (metric(c, "pose_uncertainty").mean() for c in ("hand", "learned", "oracle"))
    assert rep["oracle_gain_fraction"] == pytest.approx((h - lrn) / (h - o), rel=1e-9)
    # The consistent-filter prediction, from the same trials' final pose covariances with the
    # report's own stream, and its printed line.
    covs = {c: np.concatenate([r.state.P[:, :3, :3] for r in raw[c]]) for c in ("learned", "hand")}
    pred = win_probability_if_consistent(
        covs["learned"], covs["hand"],
        np.random.default_rng(np.random.SeedSequence([seed, 0x1F_C0_45])))
    assert rep["fraction_better_if_consistent"]["pose_error_sq"] == pytest.approx(
        pred.mean(), abs=1e-12)
    assert f"consistent filters with the final pose covariances would in {pred.mean():.3f}" \
        in text
    for i, n in enumerate(counts):
        h, lrn, o = (metric(c, "pose_uncertainty", i).mean()
                     for c in ("hand", "learned", "oracle"))
        assert rep["by_landmarks"][str(n)]["oracle_gain_fraction"] == \
            pytest.approx((h - lrn) / (h - o), rel=1e-9)
    # The learned controller really is the policy file's, on every trial.
    acts = np.concatenate([r.actions[:, 0] for r in raw["learned"]])
    assert acts.min() >= 0


@pytest.mark.slow
def test_the_gain_interval_covers_the_share():
    """Coverage, by Monte Carlo: paired trials whose population gain share is exactly 0.5
    (hand log-normal, oracle a uniform 40-90% of it, learned halfway with noise of mean 0).
    Measured 0.899 at 10 trials (the percentile bootstrap's small-sample shortfall, said in the
    docstring), 0.941 at 100; 400 data sets give a standard error of 0.011."""
    rng = np.random.default_rng(0)

    def coverage(n, sets=400):
        hit = 0
        for r in range(sets):
            h = rng.lognormal(0.0, 0.5, n)
            o = h * rng.uniform(0.4, 0.9, n)
            lrn = h - 0.5 * (h - o) + rng.normal(0.0, 0.15, n) * h
            lo, hi = bootstrap_gain_interval(h, lrn, o, seed=r, n_boot=1000)
            hit += lo <= 0.5 <= hi
        return hit / sets

    assert 0.91 <= coverage(100) <= 0.98
    assert 0.84 <= coverage(10) <= 0.95
