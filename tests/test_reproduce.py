"""``slampilot reproduce``: the claims logic that decides the verdicts of the README's table, on
constructed results, the per-action figures of figure 1 against a brute force, and the whole
command at a tiny scale.

The claims are judged by :func:`slampilot.reproduce._claims`; here every threshold is checked
from both sides on results built by hand (a baseline where every claim holds, then one number at a
time moved across its threshold: exactly that claim must flip).
"""

from __future__ import annotations

import copy
import importlib
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from slampilot.cli import main
from slampilot.config import load_config
from slampilot.controllers import FixedAction, HandController, drive
from slampilot.learning.policy_file import load_policy
from slampilot.sim import LegSimulator, Scenarios

# The module, not the function of the same name that ``slampilot`` exports.
rp = importlib.import_module("slampilot.reproduce")
ceil = importlib.import_module("slampilot.evaluation.ceilings")
REPO = Path(__file__).resolve().parents[1]

CLAIMS = ["Fig. 1", "Fig. 3(a)", "Fig. 3(b)", "Fig. 3(b) SSE", "Fig. 4", "Fig. 5(a)",
          "Fig. 5(b)", "Fig. 5(b) pose vs chained", "Fig. 5(b) map vs chained",
          "beyond the paper", "timing one-step", "timing four-step", "timing SVM",
          "timing decision"]


class FakeEval:
    """What ``_claims`` reads of an :class:`~slampilot.evaluation.EvaluationReport`."""

    def __init__(self, means=None, fb=None, fb_by=None, chained_fb=None, gain=None,
                 speedup=None, decision_ms=None):
        self.means = dict(means or {})
        self.fb = dict(fb or {})
        self.fb_by = {m: dict(v) for m, v in (fb_by or {}).items()}
        self.chained_fb = chained_fb
        self.gain, self.speedup = gain, speedup
        self.decision_ms = dict(decision_ms or {})

    def mean(self, name, metric):
        return self.means[(name, metric)]

    @property
    def fraction_better(self):
        return {m: SimpleNamespace(value=v) for m, v in self.fb.items()}

    @property
    def by_landmarks(self):
        counts = sorted({n for v in self.fb_by.values() for n in v})
        return {n: SimpleNamespace(fraction_better={m: SimpleNamespace(value=v[n])
                                                    for m, v in self.fb_by.items() if n in v})
                for n in counts}

    @property
    def learned_beats(self):
        if self.chained_fb is None:
            return None
        return {"chained": {m: SimpleNamespace(value=v) for m, v in self.chained_fb.items()}}

    @property
    def oracle(self):
        return SimpleNamespace(fraction=self.gain, decision_speedup=self.speedup)

    @property
    def controllers(self):
        return {n: SimpleNamespace(decision_ms=v) for n, v in self.decision_ms.items()}


def _holding() -> dict:
    """Results under which every claim holds, each with a margin."""
    ev1 = FakeEval(
        means={("learned", "pose_uncertainty"): 0.15, ("hand", "pose_uncertainty"): 0.40,
               ("learned", "map_uncertainty"): 2350.0, ("hand", "map_uncertainty"): 2410.0,
               ("learned", "pose_error_sq"): 0.2, ("hand", "pose_error_sq"): 0.3,
               ("oracle", "pose_uncertainty"): 0.12},
        fb={"pose_uncertainty": 0.97, "map_uncertainty": 0.96},
        fb_by={"map_sse": {5: 0.62, 10: 0.70, 15: 0.80}},
        gain=0.9, speedup=1500.0, decision_ms={"learned": 0.01, "oracle": 15.0})
    ev5a = FakeEval(fb={"pose_uncertainty": 0.8, "map_uncertainty": 0.95, "map_sse": 0.5},
                    gain=0.5, speedup=2000.0)
    ev5b = FakeEval(
        means={("learned", "pose_uncertainty"): 0.30, ("chained", "pose_uncertainty"): 0.40,
               ("learned", "map_uncertainty"): 1400.0, ("chained", "map_uncertainty"): 1420.0},
        fb={"map_uncertainty": 0.95},
        fb_by={"map_sse": {5: 0.4, 10: 0.7}},
        chained_fb={"pose_uncertainty": 0.6, "map_uncertainty": 0.55})
    # Figure 1: the claim holds with landmarks; without them it is made to fail (translation
    # noisy curves), so that the verdict turns on the numbers with landmarks.
    curv = {"turn_noisy": {"length_ratio": 1.30, "turning_ratio": 1.60},
            "trans_noisy": {"length_ratio": 1.05, "turning_ratio": 1.10,
                            "hand_mean_pose_uncertainty": 0.2,
                            "best_spline": 7, "best_spline_mean_pose_uncertainty": 0.25,
                            "best_spline_mean_length_m": 12.0, "hand_mean_length_m": 10.0},
            "turn_noisy_no_landmarks": {"length_ratio": 1.45, "turning_ratio": 1.75},
            "trans_noisy_no_landmarks": {"length_ratio": 1.20, "turning_ratio": 1.20}}
    fig4 = {"learned": {"map_uncertainty": 1020.0, "map_sse": 1000.0},
            "hand": {"map_uncertainty": 1030.0, "map_sse": 1001.0}}
    ceiling = {"trials": 300, "actions": 160, "any_action_better_pose": 0.97,
               "any_action_better_map": 0.98, "any_action_better_both": 0.94,
               "best_constant_action": 143, "best_constant_better_pose": 0.94,
               "best_constant_better_map": 0.91, "best_constant_pose_uncertainty": 0.2,
               "best_mean_action": 151, "best_mean_pose_uncertainty": 0.13,
               "best_mean_better_pose": 0.7, "hindsight_pose_uncertainty": 0.09,
               "learned_top_action": 143, "learned_top_action_share": 0.9}
    return {"ev1": ev1, "ev5a": ev5a, "ev5b": ev5b, "curv": curv, "fig4": fig4,
            "timing": {"one_step": 13.0, "four_step": 196.0}, "svm_s": 1.29,
            "decision_ms": 0.1, "ceiling": ceiling}


def _verdicts(r: dict) -> list[bool]:
    claims = rp._claims(r["ev1"], r["ev5a"], r["ev5b"], r["curv"], r["fig4"], r["timing"],
                        r["svm_s"], r["decision_ms"], "quick", r["ceiling"])
    assert len(claims) == len(CLAIMS)
    return [c["holds"] for c in claims]


def test_every_claim_holds_on_the_holding_results():
    r = _holding()
    claims = rp._claims(r["ev1"], r["ev5a"], r["ev5b"], r["curv"], r["fig4"], r["timing"],
                        r["svm_s"], r["decision_ms"], "quick", r["ceiling"])
    assert [c["holds"] for c in claims] == [True] * len(CLAIMS)
    assert [c["figure"] for c in claims] == ["Fig. 1", "Fig. 3(a)", "Fig. 3(b)", "Fig. 3(b)",
                                              "Fig. 4", "Fig. 5(a)", "Fig. 5(b)", "Fig. 5(b)",
                                              "Fig. 5(b)", "beyond the paper", "timing",
                                              "timing", "timing", "timing"]
    text = [c["measured"] for c in claims]
    assert ("15 landmarks: learned/hand path length 1.300 turning noisy vs 1.050 translation "
            "noisy; total turning 1.60 vs 1.10") in text[0]
    assert "no landmarks: learned/hand path length 1.450 turning noisy vs 1.200" in text[0]
    assert "pose 0.1500 vs 0.4000" in text[1]
    assert "pose better in 97.0%, map in 96.0%" in text[2]
    assert "N=5: 62%, N=10: 70%, N=15: 80%" in text[3]
    assert "pose 80.0%, map 95.0%, SSE 50.0%" in text[5]
    assert "four-step better in 60.0% of trials" in text[7]
    assert "gain fraction 0.90" in text[9] and "1500x faster" in text[9]
    assert text[10] == "13 s at quick scale"


def _set(r, path, value):
    """Set ``r[path...]`` (dicts and FakeEval attributes) to ``value``."""
    obj = r
    for key in path[:-1]:
        obj = getattr(obj, key) if isinstance(obj, FakeEval) else obj[key]
    if isinstance(obj, FakeEval):
        setattr(obj, path[-1], value)
    else:
        obj[path[-1]] = value


# (claim index, where, value, holds): one number moved to, or across, its threshold.
EDGES = [
    (0, ("curv", "turn_noisy", "length_ratio"), 1.05, False),  # equal is not longer
    (0, ("curv", "turn_noisy", "turning_ratio"), 1.10, False),  # equal is not more turning
    (0, ("curv", "trans_noisy", "length_ratio"), 1.15, True),  # near distance-optimal: <= 1.15
    (0, ("curv", "trans_noisy", "length_ratio"), 1.151, False),
    (0, ("curv", "trans_noisy_no_landmarks", "length_ratio"), 1.10, True),  # either setting
    (1, ("ev1", "means", ("learned", "pose_uncertainty")), 0.40, False),
    (1, ("ev1", "means", ("learned", "map_uncertainty")), 2411.0, False),
    (2, ("ev1", "fb", "pose_uncertainty"), 0.95, True),
    (2, ("ev1", "fb", "pose_uncertainty"), 0.949, False),
    (2, ("ev1", "fb", "map_uncertainty"), 0.949, False),
    (3, ("ev1", "fb_by", "map_sse"), {5: 0.50, 10: 0.55, 15: 0.59}, False),  # rising, too low
    (3, ("ev1", "fb_by", "map_sse"), {5: 0.50, 10: 0.55, 15: 0.60}, True),
    (3, ("ev1", "fb_by", "map_sse"), {5: 0.80, 10: 0.70, 15: 0.62}, False),  # high, falling
    (3, ("ev1", "fb_by", "map_sse"), {5: 0.90}, False),  # one count cannot rise
    (4, ("fig4", "learned", "map_uncertainty"), 1030.0, False),
    (5, ("ev5a", "fb", "pose_uncertainty"), 0.70, True),
    (5, ("ev5a", "fb", "pose_uncertainty"), 0.69, False),
    (5, ("ev5a", "fb", "map_uncertainty"), 0.90, True),
    (5, ("ev5a", "fb", "map_uncertainty"), 0.89, False),
    (5, ("ev5a", "fb", "map_sse"), 0.0, False),
    (5, ("ev5a", "fb", "map_sse"), 0.01, True),
    (6, ("ev5b", "fb", "map_uncertainty"), 0.90, True),
    (6, ("ev5b", "fb", "map_uncertainty"), 0.89, False),
    (6, ("ev5b", "fb_by", "map_sse"), {5: 0.4, 10: 0.60}, True),
    (6, ("ev5b", "fb_by", "map_sse"), {5: 0.4, 10: 0.59}, False),
    (7, ("ev5b", "means", ("learned", "pose_uncertainty")), 0.40, False),
    (8, ("ev5b", "means", ("learned", "map_uncertainty")), 1420.0, False),
    (8, ("ev5b", "means", ("learned", "map_uncertainty")), 1419.9, True),
    (9, ("ev1", "gain"), 0.80, True),
    (9, ("ev1", "gain"), 0.79, False),
    (9, ("ev1", "speedup"), 1000.0, True),
    (9, ("ev1", "speedup"), 999.0, False),
    (9, ("ev5a", "speedup"), 1.0, True),  # the 6-leg speed-up is reported, not judged
    (10, ("timing", "one_step"), 1799.0, True),
    (10, ("timing", "one_step"), 1800.0, False),
    (11, ("timing", "four_step"), 5 * 3600 - 1.0, True),
    (11, ("timing", "four_step"), 5 * 3600.0, False),
    (12, ("svm_s",), 59.9, True),
    (12, ("svm_s",), 60.0, False),
    (13, ("decision_ms",), 9.99, True),
    (13, ("decision_ms",), 10.0, False),
]


@pytest.mark.parametrize("k, where, value, holds", EDGES,
                         ids=[f"{CLAIMS[e[0]]}-{e[1][-1]}={e[2]}".replace(" ", "_")
                              for e in EDGES])
def test_one_number_across_its_threshold_flips_one_claim(k, where, value, holds):
    r = copy.deepcopy(_holding())
    _set(r, where, value)
    want = [True] * len(CLAIMS)
    want[k] = holds
    assert _verdicts(r) == want


def test_timing_claims_of_reused_policies_hold_and_say_so():
    r = _holding()
    r["timing"] = {"reused": ["one_step", "four_step"]}
    claims = rp._claims(r["ev1"], r["ev5a"], r["ev5b"], r["curv"], r["fig4"], r["timing"],
                        r["svm_s"], r["decision_ms"], "paper", r["ceiling"])
    assert claims[10]["holds"] and claims[10]["measured"] == "reused from an earlier run"
    assert claims[11]["holds"] and claims[11]["measured"] == "reused from an earlier run"
    # with their training logs, reused policies report the time those logs hold
    r["timing"]["logged"] = {"one_step": 12.4, "four_step": 6 * 3600.0}
    claims = rp._claims(r["ev1"], r["ev5a"], r["ev5b"], r["curv"], r["fig4"], r["timing"],
                        r["svm_s"], r["decision_ms"], "paper", r["ceiling"])
    assert claims[10]["holds"] and claims[10]["measured"].startswith("12 s at paper scale (")
    assert not claims[11]["holds"] and "training log" in claims[11]["measured"]


def test_report_table_is_the_claims():
    r = _holding()
    claims = rp._claims(r["ev1"], r["ev5a"], r["ev5b"], r["curv"], r["fig4"], r["timing"],
                        r["svm_s"], r["decision_ms"], "quick", r["ceiling"])
    claims[2]["holds"] = False
    ctrl = {"pose_uncertainty": {"mean": 0.1}, "pose_error_sq": {"mean": 0.2},
            "pose_nees": {"mean": 3.0}, "map_uncertainty": {"mean": 10.0},
            "map_sse": {"mean": 5.0}, "map_nees": {"mean": None},
            "path_length_m": {"mean": 9.0}, "failures": 0, "decision_ms": 0.01}
    res = {"scale": "quick", "slampilot_version": "x", "wall_s": 1.0, "settings": {},
           "config": "the built-in defaults",
           "claims": claims, "training_s": {"one_step": 1.0}, "svm_fit_s": 0.1,
           "decision_ms_four_step": 0.1,
           **{k: {"controllers": {"learned": ctrl}} for k in ("fig3", "fig5a", "fig5b")}}
    text = rp._report(res, {"turn_noisy": "a.png", "trans_noisy": "b.png",
                            "turn_noisy_no_landmarks": "c.png",
                            "trans_noisy_no_landmarks": "d.png"})
    rows = [line for line in text.splitlines()
            if line.startswith("| ") and line.endswith((" | yes |", " | NO |"))]
    assert len(rows) == len(CLAIMS)
    for row, c in zip(rows, claims):
        assert row.startswith(f"| {c['figure']} | {c['paper']} | ")
        assert row.endswith(" | yes |" if c["holds"] else " | NO |")


# -- figure 1's per-action figures ---------------------------------------------------------------

SMALL_ACTIONS = ["actions.start_tangent=[0.5, 1.0]",
                 "actions.heading_offsets_deg=[-90.0, 0.0, 90.0]",
                 "actions.arrival_tangent=[0.5, 1.0]"]


def test_action_means_against_driving_every_action_alone():
    cfg = load_config(None, SMALL_ACTIONS + ["noise.rot=0.4", "noise.trans=0.01"])
    sim = LegSimulator(cfg)
    trials = Scenarios.sample(cfg, 8, 6, 1)
    got = ceil.action_means(sim, trials)
    hand = drive(sim, HandController(), trials)
    per = [drive(sim, FixedAction(a), trials) for a in range(sim.n_actions)]
    u = np.array([r.pose_uncertainty.mean() for r in per])
    best = int(np.argmin(u))
    assert got["hand_mean_pose_uncertainty"] == pytest.approx(hand.pose_uncertainty.mean(),
                                                              rel=1e-12)
    assert got["hand_mean_length_m"] == pytest.approx(hand.path_length_m.mean(), rel=1e-12)
    assert got["best_spline"] == best
    assert got["best_spline_mean_pose_uncertainty"] == pytest.approx(u[best], rel=1e-12)
    assert got["best_spline_mean_length_m"] == pytest.approx(per[best].path_length_m.mean(),
                                                             rel=1e-12)


def test_grid_ceiling_against_driving_every_action_alone():
    cfg = load_config(None, SMALL_ACTIONS + ["world.landmarks=6"])
    sim = LegSimulator(cfg)
    sets = [Scenarios.sample(cfg, 9, 11, 1), Scenarios.sample(cfg, 10, 5, 1)]
    got = ceil.grid_ceiling(sim, sets)
    pose, mapu, traces_by_set = [], [], []
    for trials in sets:
        hand = drive(sim, HandController(), trials)
        per = [drive(sim, FixedAction(a), trials) for a in range(sim.n_actions)]
        traces_by_set.append(per)
        pose.append(np.array([r.pose_uncertainty < hand.pose_uncertainty for r in per]).T)
        mapu.append(np.array([r.map_uncertainty < hand.map_uncertainty for r in per]).T)
    pose, mapu = np.concatenate(pose), np.concatenate(mapu)  # (trials, actions)
    assert got["trials"] == 16 and got["actions"] == sim.n_actions
    assert got["any_action_better_pose"] == pytest.approx(pose.any(axis=1).mean(), abs=1e-15)
    assert got["any_action_better_map"] == pytest.approx(mapu.any(axis=1).mean(), abs=1e-15)
    assert got["any_action_better_both"] == pytest.approx((pose & mapu).any(axis=1).mean(),
                                                          abs=1e-15)
    best = got["best_constant_action"]
    assert pose[:, best].mean() == pose.mean(axis=0).max()
    assert got["best_constant_better_pose"] == pytest.approx(pose[:, best].mean(), abs=1e-15)
    # the best action on average, and the per-trial best in hindsight, from the traces
    traces = np.array([np.concatenate([r.pose_uncertainty for r in per_set])
                       for per_set in zip(*traces_by_set)])  # (actions, trials)
    assert got["best_mean_action"] == int(np.argmin(traces.mean(axis=1)))
    assert got["best_mean_pose_uncertainty"] == pytest.approx(traces.mean(axis=1).min(),
                                                              rel=1e-12)
    assert got["hindsight_pose_uncertainty"] == pytest.approx(traces.min(axis=0).mean(),
                                                              rel=1e-12)
    assert got["hindsight_pose_uncertainty"] <= got["best_mean_pose_uncertainty"]
    # a bound: no action beats hand on both more often than some action beats it on one
    assert got["any_action_better_both"] <= min(got["any_action_better_pose"],
                                                got["any_action_better_map"])
    assert 0 < got["any_action_better_pose"] <= 1


# -- the whole command, tiny ----------------------------------------------------------------------

@pytest.mark.slow
def test_reproduce_at_a_tiny_scale(tmp_path, monkeypatch):
    """Every stage runs, writes its files, and the claims in results.json are those of the
    report; a second run reuses the four policies and measures the same."""
    tiny = rp.Scale("tiny", m1_one=12, m1_four=8, trials=6, fig1_trials=4, ceiling_select=4,
                    ceiling_judge=2)
    monkeypatch.setitem(rp.SCALES, "tiny", tiny)
    out = tmp_path / "rep"
    res = rp.reproduce("tiny", out, workers=1)
    on_disk = json.loads((out / "results.json").read_text())
    assert on_disk["claims"] == res["claims"] and len(res["claims"]) == len(CLAIMS)
    assert res["settings"] == tiny.__dict__
    assert res["fig3"]["trials"] == 6 and res["fig5a"]["legs"] == 6 and res["fig5b"]["legs"] == 4
    assert set(res["fig5b"]["controllers"]) == {"learned", "hand", "oracle", "chained"}
    report = (out / "report.md").read_text()
    for c in res["claims"]:
        assert f"| {c['figure']} | {c['paper']} | {c['measured']} | " \
               f"{'yes' if c['holds'] else 'NO'} |" in report
    for name in ("fig1_turn_noisy.png", "fig1_trans_noisy.png", "fig1_turn_noisy_no_landmarks.png",
                 "fig1_trans_noisy_no_landmarks.png", "fig3a_uncertainty.png",
                 "fig3b_fraction_better.png", "fig4_four_waypoints.png", "fig5a_chained_6.png",
                 "fig5b_four_step.png"):
        assert (out / name).stat().st_size > 1000, name
        assert f"({name})" in report
    names = ("one_step", "four_step", "turn_noisy", "trans_noisy", "turn_noisy_no_landmarks",
             "trans_noisy_no_landmarks")
    for name in names:
        assert (out / "policies" / f"{name}.policy").is_file()
        assert res["training_s"][name] > 0
    # The Fig. 1 verdict: the turning-noisy ratios higher and translation noisy <= 1.15, with
    # or without landmarks.
    def fig1(suffix):
        tn, tr = res["fig1"]["turn_noisy" + suffix], res["fig1"]["trans_noisy" + suffix]
        return (tn["length_ratio"] > tr["length_ratio"]
                and tn["turning_ratio"] > tr["turning_ratio"] and tr["length_ratio"] <= 1.15)
    assert res["claims"][0]["holds"] == (fig1("") or fig1("_no_landmarks"))
    # Rerun: policies reused, same measurements (timings aside).
    again = rp.reproduce("tiny", out, workers=1)
    assert sorted(again["training_s"]["reused"]) == sorted(names)
    logged = json.loads((out / "policies" / "one_step.policy.log.json").read_text())["steps"]
    assert again["training_s"]["logged"]["one_step"] == pytest.approx(
        sum(v["seconds"] for v in logged.values()), rel=1e-12)
    for key in ("fig1", "fig4"):
        assert again[key] == res[key]
    for key in ("fig3", "fig5a", "fig5b"):
        for name, c in res[key]["controllers"].items():
            for m in ("pose_uncertainty", "map_uncertainty", "map_sse"):
                assert again[key]["controllers"][name][m] == c[m]
    assert again["fig3_grid_ceiling"] == res["fig3_grid_ceiling"]
    assert 0 < res["fig3_grid_ceiling"]["any_action_better_pose"] <= 1
    pred = res["fig3"]["fraction_better_if_consistent"]["pose_error_sq"]
    assert (f"consistent filters with the final pose covariances would in {100 * pred:.1f}%"
            in report)
    kn = res["fig3_grid_ceiling"]["knowledge"]
    assert set(kn) == set(ceil.KNOWLEDGE) and kn["layout"]["select_draws"] == 4
    assert "### What a policy would have to know" in report
    assert "better on true pose error | pose NEES (hand's) |" in report
    assert 0 <= kn["first_look"]["rules"]["w=0.50"]["true_error"] <= 1
    assert load_policy(out / "policies" / "four_step.policy").config.psdp.start_states \
        == "hand_rollin"
    # The paper's own protocol, from its file: every policy is trained in it and the report
    # names it.
    kr = load_config(REPO / "configs" / "kollar-roy-2006.toml")
    other = rp.reproduce("tiny", tmp_path / "kr", workers=1, config=kr,
                         config_name="`configs/kollar-roy-2006.toml`")
    assert "reused" not in other["training_s"]
    assert other["base_config"]["filter"] == {"kind": "ekf", "sense_at_start": False}
    four = load_policy(tmp_path / "kr" / "policies" / "four_step.policy").config
    assert four.psdp.start_states == "fresh" and four.filter.kind == "ekf"
    assert "from `configs/kollar-roy-2006.toml`" in (tmp_path / "kr" / "report.md").read_text()
    assert other["fig3"]["controllers"]["hand"] != res["fig3"]["controllers"]["hand"]



# -- figure 3(b)'s knowledge ceilings ---------------------------------------------------------------

def _redrawn(cfg, trials, seed, draws, knowledge):
    """The documented recipe of the ceiling's draws, rebuilt here: per trial i its generator
    trial_seed(seed, N, i); per draw the motion noise, the measurement noise, the true start,
    and (first look, choosing draws only) the unseen landmarks placed anew."""
    from slampilot.sim.scenarios import sample_true_start, trial_seed

    N = trials.landmarks.shape[1]
    K, J = draws
    rep = trials.subset(np.repeat(np.arange(len(trials)), K + J))
    for i in range(len(trials)):
        rng = np.random.default_rng(trial_seed(seed, N, i))
        seen = ceil.first_look_sees(cfg, trials.start_true[i], trials.landmarks[i])
        for d in range(K + J):
            r = i * (K + J) + d
            rep.eps_motion[r] = rng.standard_normal(rep.eps_motion.shape[1:])
            rep.eps_meas[r] = rng.standard_normal(rep.eps_meas.shape[1:])
            rep.start_true[r] = sample_true_start(rng, rep.start[r], cfg.mdp.initial_pose_std)
            if knowledge == "first_look" and d < K:
                rep.landmarks[r] = ceil.unseen_moved(cfg, rng, trials.start_true[i],
                                                   trials.landmarks[i], seen)
    return rep


@pytest.mark.parametrize("knowledge", ["layout", "first_look"])
def test_knowledge_ceiling_against_driving_every_draw_alone(knowledge):
    cfg = load_config(None, SMALL_ACTIONS + ["world.landmarks=5", "sensor.max_range=8.0"])
    sim = LegSimulator(cfg)
    A, K, J = sim.n_actions, 4, 2
    sets = [Scenarios.sample(cfg, 21, 3, 1)]
    got = ceil.knowledge_ceiling(sim, sets, 77, K, J, knowledge=knowledge)
    rep = _redrawn(cfg, sets[0], 77, (K, J), knowledge)
    hand = drive(sim, HandController(), rep)
    per = [drive(sim, FixedAction(a), rep) for a in range(A)]
    bp = np.array([r.pose_uncertainty < hand.pose_uncertainty for r in per]).T.reshape(3, K + J, A)
    bm = np.array([r.map_uncertainty < hand.map_uncertainty for r in per]).T.reshape(3, K + J, A)
    bt = np.array([r.pose_error_sq < hand.pose_error_sq for r in per]).T.reshape(3, K + J, A)
    nees = np.array([r.pose_nees for r in per]).T.reshape(3, K + J, A)
    own_h = drive(sim, HandController(), sets[0])
    own = [drive(sim, FixedAction(a), sets[0]) for a in range(A)]
    op = np.array([r.pose_uncertainty < own_h.pose_uncertainty for r in own]).T
    om = np.array([r.map_uncertainty < own_h.map_uncertainty for r in own]).T
    ot = np.array([r.pose_error_sq < own_h.pose_error_sq for r in own]).T
    assert got["trials"] == 3 and got["select_draws"] == K and got["knowledge"] == knowledge
    for name, rule in got["rules"].items():
        if name == "both":
            score = (bp[:, :K] & bm[:, :K]).mean(1)
        else:
            w = float(name[2:])
            score = w * bp[:, :K].mean(1) + (1 - w) * bm[:, :K].mean(1)
        a = np.argmax(score, axis=1)
        rows = np.arange(3)
        assert rule["pose"] == pytest.approx(bp[rows, K:, a].mean(), abs=1e-15), name
        assert rule["map"] == pytest.approx(bm[rows, K:, a].mean(), abs=1e-15), name
        assert rule["both"] == pytest.approx((bp[rows, K:, a] & bm[rows, K:, a]).mean(),
                                             abs=1e-15), name
        assert rule["own_pose"] == pytest.approx(op[rows, a].mean(), abs=1e-15), name
        assert rule["own_map"] == pytest.approx(om[rows, a].mean(), abs=1e-15), name
        # on the truth: true pose error below hand's on the judging draws and the trial's own
        # noise, and the chosen spline's mean pose NEES on the judging draws
        assert rule["true_error"] == pytest.approx(bt[rows, K:, a].mean(), abs=1e-15), name
        assert rule["own_true_error"] == pytest.approx(ot[rows, a].mean(), abs=1e-15), name
        assert rule["pose_nees"] == pytest.approx(nees[rows, K:, a].mean(), rel=1e-12), name
    assert got["hand_pose_nees"] == pytest.approx(hand.pose_nees.reshape(3, K + J)[:, K:].mean(),
                                                  rel=1e-12)
    # deterministic: the same seed, the same result; another seed draws other noise
    assert ceil.knowledge_ceiling(sim, sets, 77, K, J, knowledge=knowledge) == got


def test_first_look_ceiling_is_the_layout_one_when_the_first_look_sees_everything():
    # With a range that covers the world nothing is unseen: nothing is moved, nothing extra is
    # drawn, and the two ceilings agree to the bit.
    cfg = load_config(None, SMALL_ACTIONS + ["world.landmarks=4", "sensor.max_range=80.0"])
    sim = LegSimulator(cfg)
    sets = [Scenarios.sample(cfg, 5, 2, 1)]
    a = ceil.knowledge_ceiling(sim, sets, 3, 4, 1, knowledge="layout")
    b = ceil.knowledge_ceiling(sim, sets, 3, 4, 1, knowledge="first_look")
    assert a["rules"] == b["rules"] and a["rules_quarter"] == b["rules_quarter"]


def test_unseen_landmarks_move_outside_the_first_look_and_seen_ones_stay():
    cfg = load_config(None, ["sensor.max_range=6.0", "sensor.fov_deg=120.0"])
    rng = np.random.default_rng(4)
    pose = np.array([17.0, 17.0, 0.7])
    lm = rng.uniform(0, cfg.world.size, size=(40, 2))
    seen = ceil.first_look_sees(cfg, pose, lm)
    d = lm - pose[:2]
    brg = np.arctan2(d[:, 1], d[:, 0]) - pose[2]
    brg = (brg + np.pi) % (2 * np.pi) - np.pi
    assert np.array_equal(seen, (np.hypot(*d.T) <= 6.0) & (np.abs(brg) <= np.deg2rad(60.0)))
    assert 0 < seen.sum() < len(lm)
    moved = ceil.unseen_moved(cfg, rng, pose, lm, seen)
    assert np.array_equal(moved[seen], lm[seen])
    assert not (moved[~seen] == lm[~seen]).any()
    assert not ceil.first_look_sees(cfg, pose, moved[~seen]).any()
    assert ((moved >= 0) & (moved <= cfg.world.size)).all()


def test_knowledge_ceiling_refuses_bad_arguments():
    from slampilot.errors import ArgumentError

    cfg = load_config(None, SMALL_ACTIONS)
    sim = LegSimulator(cfg)
    sets = [Scenarios.sample(cfg, 5, 1, 1)]
    with pytest.raises(ArgumentError, match="select_draws"):
        ceil.knowledge_ceiling(sim, sets, 0, 3, 1)
    with pytest.raises(ArgumentError, match="knowledge: must be one of"):
        ceil.knowledge_ceiling(sim, sets, 0, 4, 1, knowledge="everything")


def test_figure_3b_claim_and_report_carry_the_knowledge_ceilings():
    r = _holding()
    rule = {"pose": 0.952, "map": 0.941, "both": 0.9, "own_pose": 0.953, "own_map": 0.95,
            "own_both": 0.91}
    worse = {k: v - 0.2 for k, v in rule.items()}
    kc = {kind: {"knowledge": kind, "select_draws": 32, "judge_draws": 16,
                 "rules": {"w=0.25": rule, "w=1.00": worse},
                 "rules_quarter": {"w=0.25": worse, "w=1.00": worse}}
          for kind in ceil.KNOWLEDGE}
    before = _verdicts(r)
    r["ceiling"] = {**r["ceiling"], "knowledge": kc}
    assert _verdicts(r) == before  # the ceilings explain the verdict; they do not change it
    claims = rp._claims(r["ev1"], r["ev5a"], r["ev5b"], r["curv"], r["fig4"], r["timing"],
                        r["svm_s"], r["decision_ms"], "quick", r["ceiling"])
    text = [c["measured"] for c in claims if c["figure"] == "Fig. 3(b)"][0]
    assert "told only what its first look sees" in text and "rule w=0.25" in text
    assert "on pose in 95.2% and on map in 94.1%" in text
    assert ceil.best_rule(kc["layout"]) == ("w=0.25", rule)
    table = rp._knowledge_table({**r["ceiling"], "knowledge": kc},
                                {"fraction_better": {"pose_uncertainty": {"value": 0.9},
                                                     "map_uncertainty": {"value": 0.8}}})
    assert "| the start, the waypoint and every landmark (32 draws) | w=0.25 | 95.2% | 94.1% |" \
        in "\n".join(table)


def test_decision_time_on_a_fake_clock(monkeypatch):
    """The four-step policy's time per decision with a clock that moves 2 ms per decision: one
    untimed call first (it compiles or loads the kernels), then the mean of the timed ones."""
    now = [0.0]

    class Policy:
        calls = 0

        def act(self, pose, waypoints):
            Policy.calls += 1
            now[0] += 0.002

    monkeypatch.setattr(rp, "time", SimpleNamespace(perf_counter=lambda: now[0]))
    assert rp.decision_time_ms(Policy(), None, None, reps=7) == pytest.approx(2.0)
    assert Policy.calls == 8


def test_a_world_file_inside_the_output_folder_is_refused_before_any_work(tmp_path, capsys):
    """The report and its figures go into --out: a landmark file the config reads from there
    could be overwritten, so it is refused in one line, as the config file is."""
    out = tmp_path / "rep"
    out.mkdir()
    beacons = out / "beacons.txt"
    beacons.write_text("5 5\n30 5\n5 30\n30 30\n17.5 17.5\n")
    rc = main(["reproduce", "--out", str(out), "--quiet", "--set",
               f"world.landmark_file={beacons}", "--set", "world.landmarks=5"])
    err = capsys.readouterr().err
    assert rc != 0 and err.count("\n") == 1 and "(the landmark file) lies in the folder" in err
    assert sorted(p.name for p in out.iterdir()) == ["beacons.txt"]
