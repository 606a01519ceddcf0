"""Ablation of PSDP's choices against the paper's claims, at paper scale.

    python benchmarks/ablation.py [--out DIR] [--m1 1000] [--trials 300]

Trains, with the paper's protocol (m1 start states, 160 actions, m2 = 1) and the default
consistent filter, one-step policies with each labelling (``psdp.labels``: the paper's argmax,
labels smoothed over the 50 nearest start states, regret-weighted samples), with more roll-outs
per action (``psdp.m2 = 3``, with and without new landmarks per roll-out), with more start
states (m1 = 2000) and with each other reward (``mdp.reward``: the map-aware
``map_uncertainty``, the truth's ``true_error``), and four-step policies with each start
distribution (``psdp.start_states``: the paper's fresh filters, or the states reached by driving
the earlier legs with the hand controller), with the lookahead features cut to one waypoint
and with the map-aware reward.  Every policy is judged on the same seeded trials as
``slampilot reproduce`` (figure 3: one leg; figure 5(b): four legs, against the chained
one-step policy), on belief and truth; figure 1's path-length and turning ratios are measured
for each labelling.  Writes ``docs/ablation.md`` and ``DIR/ablation.json``; policies are kept in
``DIR`` and reused by a rerun.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from slampilot.config import Config
from slampilot.controllers import HandController, PolicyController, drive
from slampilot.evaluation import evaluate
from slampilot.learning.policy_file import load_policy
from slampilot.learning.training import train
from slampilot.evaluation.comparison import evaluation_scenarios
from slampilot.evaluation.ceilings import grid_ceiling
from slampilot.reproduce import TRANS_NOISY, TURN_NOISY, path_shape
from slampilot.sim import LegSimulator, Scenarios

ROOT = Path(__file__).resolve().parents[1]
SEED = 20060515  # the evaluation seeds of slampilot reproduce
LABELS = {"argmax": {}, "smoothed": {"psdp": {"labels": "smoothed", "smooth_k": 50}},
          "regret_weighted": {"psdp": {"labels": "regret_weighted"}}}
# One-step choices beyond the labels: each row changes one thing from the argmax row.
ONE_STEP = {"m2 = 3": {"psdp": {"m2": 3}},
            "m2 = 3, new landmarks per roll-out": {"psdp": {"m2": 3,
                                                            "resample_landmarks": True}},
            "m1 = 2000": {"psdp": {"m1": 2000}},
            "reward map_uncertainty": {"mdp": {"reward": "map_uncertainty"}},
            "reward true_error": {"mdp": {"reward": "true_error"}}}
# The filter protocol under the one-step policy: the textbook EKF or the right-invariant one,
# with or without a first measurement from the start pose (the paper: textbook, none).
FILTERS = {"inekf, first look (default)": {},
           "inekf, no first look": {"filter": {"sense_at_start": False}},
           "textbook ekf, first look": {"filter": {"kind": "ekf"}},
           "textbook ekf, no first look (the paper)": {"filter": {"kind": "ekf",
                                                                  "sense_at_start": False}}}
# Four-step choices: the start distribution, then from the default (hand roll-in) one change.
FOUR_STEP = {"fresh (the paper)": {"psdp": {"start_states": "fresh"}},
             "hand_rollin (default)": {"psdp": {"start_states": "hand_rollin"}},
             "hand_rollin, lookahead 1": {"psdp": {"start_states": "hand_rollin"},
                                          "mdp": {"lookahead": 1}},
             "hand_rollin, reward map_uncertainty": {"psdp": {"start_states": "hand_rollin"},
                                                     "mdp": {"reward": "map_uncertainty"}}}


SECTIONS = ("one_step", "fig1", "four_step", "filters")


def _with(base: Config, over: dict, **psdp) -> Config:
    """``base`` with the sections of ``over`` and the given psdp keys replaced."""
    sections = {k: dict(v) for k, v in over.items()}
    sections["psdp"] = {**psdp, **sections.get("psdp", {})}
    return base.replace(**sections)


def _file(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name).strip("_")


def _policy(cfg: Config, path: Path, log: dict, name: str):
    if path.exists():
        pol = load_policy(path)
        if pol.config == cfg:
            return pol
    t0 = time.perf_counter()
    pol = train(cfg, path, workers=2)
    log[name] = time.perf_counter() - t0
    sys.stderr.write(f"trained {name} in {log[name]:.0f} s\n")
    return pol


def _summary(rep, names=("learned", "hand", "chained")) -> dict:
    """Means (with Student-t 95% intervals) and fractions better (with Wilson 95% intervals)."""
    d = rep.to_dict()
    out = {}
    for n in names:
        if n in d["controllers"]:
            c = d["controllers"][n]
            out[n] = {m: c[m]["mean"] for m in ("pose_uncertainty", "pose_error_sq", "pose_nees",
                                                 "map_uncertainty", "map_sse")}
            out[n + "_ci95"] = {m: c[m]["ci95"] for m in ("pose_uncertainty", "pose_error_sq",
                                                           "map_uncertainty")}
    frac = ("pose_uncertainty", "map_uncertainty", "map_sse", "pose_error_sq")
    out["fraction_better"] = {m: d["fraction_better"][m]["value"] for m in frac}
    out["fraction_better_ci95"] = {m: d["fraction_better"][m]["ci95"] for m in frac}
    if "chained" in d["controllers"]:
        beats = d["learned_beats"]["chained"]
        chained = ("pose_uncertainty", "map_uncertainty", "pose_error_sq")
        out["beats_chained"] = {m: beats[m]["value"] for m in chained}
        out["beats_chained_ci95"] = {m: beats[m]["ci95"] for m in chained}
        out["ties_chained"] = {m: beats[m]["ties"] for m in chained}
    return out


def _pct(d: dict, key: str, m: str) -> str:
    """A fraction with its interval: ``92.7% [89.1, 95.1]``."""
    lo, hi = d[key + "_ci95"][m]
    return f"{100 * d[key][m]:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"


def _mean(d: dict, who: str, m: str, fmt: str = ".4f") -> str:
    """A mean with the half-width of its interval: ``0.2087 +- 0.0913``."""
    lo, hi = d[who + "_ci95"][m]
    return f"{format(d[who][m], fmt)} +- {format((hi - lo) / 2, fmt)}"


def _fig1(pol, cfg, trials: int) -> dict:
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, SEED + 3, trials, legs=1)
    return path_shape(drive(sim, PolicyController(pol), sc, record=True),
                      drive(sim, HandController(), sc, record=True))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="ablation-out")
    p.add_argument("--m1", type=int, default=1000)
    p.add_argument("--trials", type=int, default=300)
    p.add_argument("--doc", default=str(ROOT / "docs" / "ablation.md"))
    p.add_argument("--sections", default=",".join(SECTIONS),
                   help="which tables to (re)measure, comma-separated (default: all); the "
                        "others keep an earlier run's results from OUT/ablation.json")
    p.add_argument("--from-json", default=None, metavar="FILE",
                   help="only write the doc again from an earlier run's ablation.json")
    args = p.parse_args(argv)
    if args.from_json:
        Path(args.doc).write_text(report(json.loads(Path(args.from_json).read_text())))
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sections = [x for x in args.sections.split(",") if x]
    unknown = sorted(set(sections) - set(SECTIONS))
    if unknown:
        p.error(f"unknown section(s) {', '.join(unknown)}; choose from {', '.join(SECTIONS)}")
    t_start = time.perf_counter()
    base = Config()
    counts = list(base.eval.landmarks)
    log: dict = {}
    # A run of some sections keeps the others' results from an earlier run in the same folder.
    previous = out / "ablation.json"
    res: dict = json.loads(previous.read_text()) if previous.exists() else {}
    for key in SECTIONS:
        res.setdefault(key, {})

    def one_step_argmax():
        cfg = _with(base, {}, m1=args.m1)
        return cfg, _policy(cfg, out / "one_argmax.policy", log, "one_argmax")

    if "one_step" in sections:
        for name, over in {**LABELS, **ONE_STEP}.items():
            cfg = _with(base, over, m1=args.m1)  # a row's own psdp.m1 wins
            pol = _policy(cfg, out / f"one_{_file(name)}.policy", log, f"one_{name}")
            res["one_step"][name] = _summary(evaluate(pol, cfg, args.trials, 1, counts, SEED))
    if "fig1" in sections:
        for name, over in LABELS.items():
            fig = {}
            for regime, noise in (("turn_noisy", TURN_NOISY), ("trans_noisy", TRANS_NOISY)):
                for lm in (15, 0):
                    c = _with(base, {**over, "noise": noise, "world": {"landmarks": lm}},
                              m1=args.m1)
                    pr = _policy(c, out / f"fig1_{name}_{regime}_{lm}.policy", log,
                                 f"fig1_{name}_{regime}_{lm}")
                    fig[f"{regime}_{lm}"] = _fig1(pr, c, args.trials)
            res["fig1"][name] = fig
    if "four_step" in sections:
        _, chained = one_step_argmax()
        for name, over in FOUR_STEP.items():
            cfg = _with(base, over, m1=args.m1, horizon=4)
            pol = _policy(cfg, out / f"four_{_file(name)}.policy", log, f"four_{name}")
            rep = evaluate(pol, cfg, args.trials, 4, counts, SEED + 2, chained_policy=chained)
            res["four_step"][name] = _summary(rep)
    if "filters" in sections:
        for name, over in FILTERS.items():
            cfg = _with(base, over, m1=args.m1)
            pol = _policy(cfg, out / f"filter_{_file(name)}.policy", log, f"filter_{name}")
            res["filters"][name] = {
                **_summary(evaluate(pol, cfg, args.trials, 1, counts, SEED)),
                "bound": grid_ceiling(LegSimulator(cfg),
                                      evaluation_scenarios(cfg, args.trials, 1, counts, SEED))}
    res.setdefault("training_s", {}).update(log)
    res.setdefault("wall_s_by_section", {})[args.sections] = time.perf_counter() - t_start
    res["wall_s"] = sum(res["wall_s_by_section"].values())
    res["settings"] = {"m1": args.m1, "trials": args.trials}
    (out / "ablation.json").write_text(json.dumps(res, indent=1))
    Path(args.doc).write_text(report(res))
    sys.stdout.write(Path(args.doc).read_text())
    return 0


def report(res: dict) -> str:
    s = res["settings"]
    lines = ["# Ablation: PSDP's choices against the paper's claims", "",
             f"Made by `python benchmarks/ablation.py` (m1 = {s['m1']}, 160 actions, m2 = 1 unless a row says otherwise, "
             f"{s['trials']} evaluation trials on the seeds of `slampilot reproduce`, the default "
             f"consistent filter; {res['wall_s']:.0f} s on a shared 2-core machine).", "",
             "## One-step policy (figure 3 trials, one leg)", "",
             "Each row changes one thing from the paper's protocol (argmax labels, m2 = 1, "
             "m1 = 1000, the pose-trace reward). Fractions are of trials in which learned beats "
             "hand; with 300 trials a fraction near 90% has a Wilson 95% interval of about "
             "+-3.5 points.", "",
             "| one-step choice | pose trace learned / hand | true pose error^2 learned / hand | "
             "better on pose | better on map | better on SSE | better on true error |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, d in res["one_step"].items():
        lines.append(f"| {name} | {_mean(d, 'learned', 'pose_uncertainty')} / "
                     f"{d['hand']['pose_uncertainty']:.4f} | "
                     f"{_mean(d, 'learned', 'pose_error_sq')} / {d['hand']['pose_error_sq']:.4f} | "
                     + " | ".join(_pct(d, "fraction_better", m) for m in
                                  ("pose_uncertainty", "map_uncertainty", "map_sse",
                                   "pose_error_sq")) + " |")
    lines += ["", "## Figure 3(b) by filter protocol (one-step policy, one leg)", "",
              "The bound: on the same trials, how often the best of the 160 splines in "
              "hindsight (chosen per trial, knowing its noise) beats hand; no policy over the "
              "action set can do better.", "",
              "| filter | pose trace learned / hand | true pose error^2 learned / hand | "
              "better on pose | better on map | bound: pose | bound: map | best spline on "
              "average: its mean pose trace |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, d in res.get("filters", {}).items():
        b = d["bound"]
        lines.append(f"| {name} | {_mean(d, 'learned', 'pose_uncertainty')} / "
                     f"{d['hand']['pose_uncertainty']:.4f} | "
                     f"{_mean(d, 'learned', 'pose_error_sq')} / {d['hand']['pose_error_sq']:.4f} | "
                     f"{_pct(d, 'fraction_better', 'pose_uncertainty')} | "
                     f"{_pct(d, 'fraction_better', 'map_uncertainty')} | "
                     f"{100 * b['any_action_better_pose']:.1f}% | "
                     f"{100 * b['any_action_better_map']:.1f}% | "
                     f"spline {b['best_mean_action']}: {b['best_mean_pose_uncertainty']:.4f} |")
    lines += ["", "## Figure 1 by labels (path length and total turning, learned over hand)", "",
              "| labels | turning noisy, 15 lm | translation noisy, 15 lm | turning noisy, none "
              "| translation noisy, none |", "| --- | --- | --- | --- | --- |"]
    for name, fig in res["fig1"].items():
        cells = [f"{fig[k]['length_ratio']:.3f} / {fig[k]['turning_ratio']:.2f}"
                 for k in ("turn_noisy_15", "trans_noisy_15", "turn_noisy_0", "trans_noisy_0")]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "Each cell: length ratio / turning ratio. The paper's claim: the turning-noisy "
              "ratios higher, the translation-noisy length ratio near 1 (<= 1.15).", "",
              "## Four-step policy (figure 5(b) trials, four legs)", "",
              "| four-step choice | pose trace four-step / chained / hand | map uncertainty "
              "four-step / chained | true pose error^2 four-step / chained | four-step beats "
              "chained: pose | map | true error |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for name, d in res["four_step"].items():
        lrn, ch, h = d["learned"], d["chained"], d["hand"]
        lines.append(f"| {name} | {_mean(d, 'learned', 'pose_uncertainty')} / "
                     f"{ch['pose_uncertainty']:.4f} / {h['pose_uncertainty']:.4f} | "
                     f"{_mean(d, 'learned', 'map_uncertainty', '.1f')} / "
                     f"{ch['map_uncertainty']:.1f} | {_mean(d, 'learned', 'pose_error_sq')} / "
                     f"{ch['pose_error_sq']:.4f} | "
                     + " | ".join(_pct(d, "beats_chained", m) for m in
                                  ("pose_uncertainty", "map_uncertainty", "pose_error_sq"))
                     + " |")
    lines += ["", "The chained one-step policy is the argmax-labelled one of the first table, the "
              "same for every row; fractions count ties as not better (a four-step and a chained "
              "policy that take the same actions tie).", ""]
    a, sm, rw = (res["one_step"][k] for k in ("argmax", "smoothed", "regret_weighted"))
    fa, fs = res["fig1"]["argmax"], res["fig1"]["smoothed"]
    fr, hr = res["four_step"]["fresh (the paper)"], res["four_step"]["hand_rollin (default)"]
    l1 = res["four_step"]["hand_rollin, lookahead 1"]
    m4 = res["four_step"]["hand_rollin, reward map_uncertainty"]
    mu, te = res["one_step"]["reward map_uncertainty"], res["one_step"]["reward true_error"]
    filt = res["filters"]
    fd, fi = filt["inekf, first look (default)"], filt["inekf, no first look"]
    fe, fk = filt["textbook ekf, first look"], filt["textbook ekf, no first look (the paper)"]
    db = fd["bound"]
    lines += [
        "## What the numbers say", "",
        f"- **The start distribution accounts for the four-step policy's loss to the chained one "
        f"on the map.** "
        f"Trained on the states the robot reaches after the earlier legs (hand roll-in) "
        f"instead of fresh filters, the four-step policy's map uncertainty is "
        f"{hr['learned']['map_uncertainty']:.1f} against the chained policy's "
        f"{hr['chained']['map_uncertainty']:.1f} (fresh: {fr['learned']['map_uncertainty']:.1f}), "
        f"and it beats chained on the map in {100 * hr['beats_chained']['map_uncertainty']:.1f}% "
        f"of trials against {100 * fr['beats_chained']['map_uncertainty']:.1f}%; on the truth its "
        f"squared pose error is {hr['learned']['pose_error_sq']:.4f} against "
        f"{hr['chained']['pose_error_sq']:.4f}. Its mean pose trace stays below the chained "
        f"policy's ({hr['learned']['pose_uncertainty']:.4f} against "
        f"{hr['chained']['pose_uncertainty']:.4f}), a little above the fresh-trained one's "
        f"({fr['learned']['pose_uncertainty']:.4f}). This is PSDP's own condition (Bagnell et "
        f"al. 2003): its guarantee holds for start distributions that match the states each "
        f"step meets.",
        f"- **Labels trade the typical trial for the mean.** Smoothed labels (values averaged "
        f"over the 50 nearest start states) cut the one-step policy's mean pose trace from "
        f"{a['learned']['pose_uncertainty']:.4f} to {sm['learned']['pose_uncertainty']:.4f} and "
        f"its mean true squared pose error from {a['learned']['pose_error_sq']:.4f} to "
        f"{sm['learned']['pose_error_sq']:.4f} (hand {a['hand']['pose_error_sq']:.4f}), but it "
        f"beats hand on the trace in only {100 * sm['fraction_better']['pose_uncertainty']:.1f}% "
        f"of trials against {100 * a['fraction_better']['pose_uncertainty']:.1f}% with the "
        f"paper's argmax labels; regret weights behave alike "
        f"({rw['learned']['pose_uncertainty']:.4f}, "
        f"{100 * rw['fraction_better']['pose_uncertainty']:.1f}%). The grid on the same trials "
        f"says why (filter table, default row): the spline that beats hand most often, "
        f"{db['best_constant_action']}, beats it in {100 * db['best_constant_better_pose']:.1f}% "
        f"of trials with a mean trace of {db['best_constant_pose_uncertainty']:.4f}, while the "
        f"best spline on average, {db['best_mean_action']}, has "
        f"{db['best_mean_pose_uncertainty']:.4f} but beats hand in only "
        f"{100 * db['best_mean_better_pose']:.1f}%. Argmax labels from one roll-out teach the "
        f"most frequent winner, smoothed labels the best on average. The paper's claims are "
        f"fractions, so argmax stays the default.",
        f"- **More roll-outs, more start states, other rewards do not move the fractions.** "
        f"m2 = 3 gives {_pct(res['one_step']['m2 = 3'], 'fraction_better', 'pose_uncertainty')} "
        f"better on pose (new landmarks per roll-out: "
        f"{_pct(res['one_step']['m2 = 3, new landmarks per roll-out'], 'fraction_better', 'pose_uncertainty')}), "
        f"m1 = 2000 {_pct(res['one_step']['m1 = 2000'], 'fraction_better', 'pose_uncertainty')}. "
        f"The map-aware reward lowers the mean map uncertainty to "
        f"{mu['learned']['map_uncertainty']:.1f} (argmax on the trace: "
        f"{a['learned']['map_uncertainty']:.1f}) but is better than hand on the map in "
        f"{_pct(mu, 'fraction_better', 'map_uncertainty')} of trials and on pose in "
        f"{_pct(mu, 'fraction_better', 'pose_uncertainty')}; the truth as reward is worse on "
        f"every fraction ({_pct(te, 'fraction_better', 'pose_uncertainty')} on pose). The "
        f"features cannot see the landmarks, so no label or reward lets the policy choose, "
        f"trial by trial, the path that sees more of them.",
        f"- **Figure 3(b)'s pose fraction depends on the filter's first look.** Without a "
        f"measurement before the first command the hand controller turns in place with nothing "
        f"to anchor its heading: its mean trace is {fk['hand']['pose_uncertainty']:.4f} with "
        f"the textbook EKF and {fi['hand']['pose_uncertainty']:.4f} with the invariant one, "
        f"against {fd['hand']['pose_uncertainty']:.4f} with the default first look, and the "
        f"learned policy beats it in {100 * fk['fraction_better']['pose_uncertainty']:.1f}% and "
        f"{100 * fi['fraction_better']['pose_uncertainty']:.1f}% of trials (the paper: about "
        f"98%). With the first look the bound itself, the best spline in hindsight, beats hand "
        f"on pose in only {100 * fd['bound']['any_action_better_pose']:.1f}% (invariant) and "
        f"{100 * fe['bound']['any_action_better_pose']:.1f}% (textbook) of trials. The kind of "
        f"update matters less than the first look for this figure.",
        f"- **The four-step policy needs the later waypoints, and gains most from the map-aware "
        f"reward.** With the features of one waypoint instead of four, the hand-roll-in "
        f"four-step policy loses to the chained one on its own trials (a lookahead of one draws "
        f"fewer waypoints, so that row's trials differ): pose trace "
        f"{l1['learned']['pose_uncertainty']:.4f} against {l1['chained']['pose_uncertainty']:.4f}, "
        f"map {l1['learned']['map_uncertainty']:.1f} against "
        f"{l1['chained']['map_uncertainty']:.1f}. With the map-aware reward it is the best "
        f"four-step policy on every mean: pose trace {m4['learned']['pose_uncertainty']:.4f}, "
        f"map {m4['learned']['map_uncertainty']:.1f}, true squared pose error "
        f"{m4['learned']['pose_error_sq']:.4f} (chained {m4['chained']['pose_uncertainty']:.4f}, "
        f"{m4['chained']['map_uncertainty']:.1f}, {m4['chained']['pose_error_sq']:.4f}). One "
        f"reward serves every horizon in a config, and for the one-step policy the map-aware "
        f"reward costs figure 3(b)'s fractions (above), so the default stays the paper's trace; "
        f"`--set mdp.reward=map_uncertainty` is the choice for multi-leg policies.",
        f"- **Figure 1 with landmarks.** Smoothed labels bring the translation-noisy length "
        f"ratio with 15 landmarks from {fa['trans_noisy_15']['length_ratio']:.3f} to "
        f"{fs['trans_noisy_15']['length_ratio']:.3f} (the claim asks <= 1.15) while the "
        f"turning-noisy one rises to {fs['turn_noisy_15']['length_ratio']:.3f}: the label noise "
        f"from where a path passes landmarks is part of why the learner curves there. Without "
        f"landmarks every labelling shows the paper's effect.",
        "",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
