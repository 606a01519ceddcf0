"""PSDP against deep-RL baselines at equal budgets of legs simulated; writes docs/baselines.md.

``python benchmarks/baselines.py --horizon 1 [--horizon 4] [--scale 1.0] [--trials 300]``

For each horizon ``T`` it trains, in this process, one after the other on the same machine:

* PSDP (the paper's learner, ``train_in_process``) at ``m1 = scale x 1000 x {1/8, 1/4, 1/2, 1}``
  start states: ``m1 x 160 x T (T + 1) / 2`` legs each (160,000 legs for T = 1 at scale 1);
* PPO and DQN on the discrete environment, PPO and SAC on the continuous one
  (``slampilot.learning.deep_rl.train_network``), each for the budget of the largest PSDP run,
  exported at 1/8, 1/4 and 1/2 of it and at the end.

Every policy is judged on the same held-out trials, those ``slampilot evaluate`` draws at the
config's seed (``eval.trials`` split over ``eval.landmarks``; none of them is a training
episode), beside the hand controller and the one-step planning oracle, which chooses among the
160 splines in its own model: the best the grid offers a one-step planner.  Reported: mean pose
uncertainty (trace of the pose covariance) and mean true squared pose error after ``T`` legs,
with Student-t 95 % intervals; the fraction of trials on which each learner beats PSDP
(Wilson 95 %); training wall time; decision time (one decision alone, median).

The results go to ``benchmarks/results/baselines_T{T}.json``; the document is written from every
such file present (``--report-only`` rewrites it without training).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from slampilot.config import Config
from slampilot.controllers import HandController, OracleController, PolicyController
from slampilot.evaluation.comparison import compare, split_trials
from slampilot.evaluation.statistics import fraction_better, mean_interval
from slampilot.learning import train_in_process
from slampilot.learning.deep_rl import DeepRLSettings, psdp_legs, train_network

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
DOC = ROOT / "docs" / "baselines.md"
FRACTIONS = (0.125, 0.25, 0.5, 1.0)
LEARNERS = [("ppo", False), ("dqn", False), ("ppo", True), ("sac", True)]
METRICS = ("pose_uncertainty", "pose_error_sq")
# Reported beside the ranked metrics, not ranked: a NEES is right near the state's dimension
# (3 for the pose), not when low.
NOT_RANKED = ("pose_nees",)
NEES_BAND = tuple(float(v) for v in chi2.ppf([0.025, 0.975], 3))
"""Where 95 % of a consistent filter's 3-dof pose NEES values fall."""
NEES_MEDIAN = float(chi2.median(3))


# PSDP as the paper runs it, every step from a fresh filter: the setting the saved results were
# made with (before the hand roll-in became the default; docs/ablation.md measures the two).
BASE = Config().replace(psdp={"start_states": "fresh"})

def label(algo: str, continuous: bool) -> str:
    return f"{algo}-{'continuous' if continuous else 'discrete'}" if algo == "ppo" else algo


def judge(cfg, controllers: dict, trials: int, T: int, single: bool) -> dict:
    """Every controller on the same held-out trials: per-trial metrics and decision times."""
    ctrls = [PolicyController(p, name=n) if not hasattr(p, "choose") else p
             for n, p in controllers.items()]
    comp = compare(ctrls, cfg, trials, T, list(cfg.eval.landmarks), cfg.seed, single=single)
    out = {}
    for c in ctrls:
        out[c.name] = {m: comp.metric(c.name, m).tolist() for m in METRICS + NOT_RANKED}
        out[c.name]["failures"] = int(comp.metric(c.name, "failures").sum())
        if c.name in comp.single_decision_ms:
            out[c.name]["decision_ms"] = comp.single_decision_ms[c.name]
    return out


def keep_policy(keep: Path | None, T: int, name: str, policy) -> None:
    """Save a final policy as ``keep/T{T}_{name}.policy`` (slampilot's own no-pickle format), so
    that new metrics can be judged later without training again."""
    if keep is not None:
        try:
            keep.mkdir(parents=True, exist_ok=True)
            policy.save(keep / f"T{T}_{name}.policy")
        except OSError as e:
            sys.exit(f"baselines: cannot save into --keep {keep}: {e.strerror or e}")


def write_results(path: Path, r: dict) -> None:
    """Write one run's results to ``path`` whole or not at all (a temporary file beside it,
    then renamed); an OS error ends the script in one line."""
    tmp = path.with_suffix(".json.tmp")
    try:
        tmp.write_text(json.dumps(r, indent=1))
        tmp.replace(path)
    except OSError as e:
        sys.exit(f"baselines: cannot write {path}: {e.strerror or e}")


SETTINGS = DeepRLSettings(gradient_steps=8)
"""The deep-RL learners' settings in every run of this script."""


def train_learners(cfg, learners, budget: int, trials: int, say, keep, runs: dict,
                   finals: dict, walls: dict) -> None:
    """Train each deep-RL learner for ``budget`` legs, judge its snapshots and its final
    policy on the held-out trials, and record them in ``runs``, ``finals`` and ``walls``."""
    T = cfg.psdp.horizon
    for algo, cont in learners:
        name = label(algo, cont)
        t0 = time.perf_counter()
        tr = train_network(cfg, algo, cont, legs=budget, settings=SETTINGS,
                           snapshot_legs=[int(budget * f) for f in FRACTIONS[:-1]])
        wall = time.perf_counter() - t0
        say(f"T={T} {name}: {tr.legs} legs in {wall:.0f} s")
        runs[name] = []
        for legs, pol in tr.snapshots + [(tr.legs, tr.policy)]:
            res = judge(cfg, {name: pol}, trials, T, single=False)[name]
            runs[name].append({"legs": int(legs), **summary(res)})
        runs[name][-1]["wall_s"] = wall
        finals[name], walls[name] = tr.policy, wall
        keep_policy(keep, T, name, tr.policy)


def extend_horizon(path: Path, learners, say, keep: Path | None = None,
                   replace: bool = False) -> None:
    """Add deep-RL ``learners`` to the saved results ``path``, at its budget and on its trials
    (PSDP, hand and the oracle are not run again); with ``replace``, train and judge them again
    where they are saved already."""
    r = json.loads(path.read_text())
    T = r["horizon"]
    cfg = BASE.with_overrides([f"psdp.horizon={T}"])
    again = []
    if replace:
        again = [label(a, c) for a, c in learners if label(a, c) in r["final"]]
        for name in again:
            for key in ("final", "curves", "wall_s"):
                r[key].pop(name, None)
        if again:
            r.setdefault("replacements", []).append(again)
    new = [(a, c) for a, c in learners if label(a, c) not in r["final"]]
    finals: dict = {}
    train_learners(cfg, new, r["budget_legs"], r["trials"], say, keep, r["curves"], finals,
                   r["wall_s"])
    r["final"].update(judge(cfg, finals, r["trials"], T, single=True))
    saved = r.get("learners", [label(a, c) for a, c in LEARNERS])  # older files: all of them
    r["learners"] = [label(a, c) for a, c in LEARNERS
                     if label(a, c) in saved or (a, c) in new]
    added = [label(a, c) for a, c in new if label(a, c) not in again]
    if added:
        r.setdefault("extensions", []).append(added)
    r["seeded_apart"] = sorted(set(r.get("seeded_apart", [])) | {label(a, c) for a, c in new})
    write_results(path, r)
    say(f"extended {path}")


def run_horizon(T: int, scale: float, trials: int, say, keep: Path | None = None,
                learners=None) -> dict:
    """Train PSDP and the deep-RL ``learners`` (default: all of :data:`LEARNERS`) at budgets up
    to ``scale`` x the paper's m1 and judge them (the saved results' structure)."""
    learners = LEARNERS if learners is None else learners
    cfg = BASE.with_overrides([f"psdp.horizon={T}"])
    m1_full = max(8, int(round(1000 * scale)))
    runs: dict = {"psdp": [], **{label(a, c): [] for a, c in learners}}
    finals: dict = {}
    walls: dict = {}
    # PSDP: one run per budget (PSDP has no anytime policy: m1 fixes the budget).
    for f in FRACTIONS:
        m1 = max(8, int(round(m1_full * f)))
        c = cfg.with_overrides([f"psdp.m1={m1}"])
        t0 = time.perf_counter()
        pol = train_in_process(c)
        wall = time.perf_counter() - t0
        legs = int(pol.training.get("legs", psdp_legs(c)))
        say(f"T={T} psdp m1={m1}: {legs} legs in {wall:.0f} s")
        res = judge(cfg, {"psdp": pol}, trials, T, single=False)["psdp"]
        runs["psdp"].append({"legs": legs, "wall_s": wall, **summary(res)})
        if f == 1.0:
            finals["psdp"], walls["psdp"] = pol, wall
            keep_policy(keep, T, "psdp", pol)
    budget = runs["psdp"][-1]["legs"]
    train_learners(cfg, learners, budget, trials, say, keep, runs, finals, walls)
    # The final policies side by side on the same trials, with hand and the oracle.
    finals_res = judge(cfg, {**finals, "hand": HandController(), "oracle": OracleController()},
                       trials, T, single=True)
    return {"horizon": T, "scale": scale, "budget_legs": budget, "trials": trials,
            "learners": [label(a, c) for a, c in learners],
            "seeded_apart": [label(a, c) for a, c in learners],
            "settings": {k: (list(v) if isinstance(v, tuple) else v)
                         for k, v in SETTINGS.__dict__.items()},
            "curves": runs, "wall_s": walls, "final": finals_res,
            "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                        "load_after": os.getloadavg()[0]}}


def add_psdp_variant(T: int, labels: str, say, keep: Path | None = None) -> None:
    """Train PSDP with ``psdp.labels = labels`` at the largest budget of the saved results of
    ``T`` and judge it on the same held-out trials (a row of its own in the final table)."""
    path = RESULTS / f"baselines_T{T}.json"
    r = json.loads(path.read_text())
    cfg = BASE.with_overrides([f"psdp.horizon={T}"])
    m1 = max(8, int(round(1000 * r["scale"])))
    c = cfg.with_overrides([f"psdp.m1={m1}", f"psdp.labels={labels}"])
    t0 = time.perf_counter()
    pol = train_in_process(c)
    wall = time.perf_counter() - t0
    name = f"psdp-{labels.replace('_', '-')}"
    say(f"T={T} {name} m1={m1}: {pol.training.get('legs')} legs in {wall:.0f} s")
    keep_policy(keep, T, name, pol)
    r["final"][name] = judge(cfg, {name: pol}, r["trials"], T, single=True)[name]
    r["wall_s"][name] = wall
    write_results(path, r)


def summary(res: dict) -> dict:
    out = {}
    for m in METRICS + tuple(n for n in NOT_RANKED if n in res):  # older results lack NEES
        mean, ci = mean_interval(res[m])
        out[m] = [mean, ci[0], ci[1]]
    out["failures"] = res["failures"]
    return out


# -- the document -------------------------------------------------------------------------------

def fmt_ci(v) -> str:
    return f"{v[0]:.4f} [{v[1]:.4f}, {v[2]:.4f}]"


def median(x) -> float:
    return float(np.median(np.asarray(x, dtype=float)))


def section(r: dict) -> list[str]:
    T, fin = r["horizon"], r["final"]
    names = list(r["curves"])
    nees = all("pose_nees" in v for v in fin.values())
    lines = [f"## T = {T}: {r['budget_legs']:,} legs each", "",
             f"Held-out: {r['trials']} trials of `evaluate` at the config's seed over "
             f"{len(Config().eval.landmarks)} landmark counts, {T} leg(s) each. Mean with its "
             f"Student-t 95 % interval, and the median; `beats PSDP`: the fraction of trials "
             f"on which the controller ends with the lower value (paired, Wilson 95 %)."
             + (" Pose NEES: the final pose error's NEES against the filter's own pose "
                f"covariance: its mean (3 for a consistent filter), its median ({NEES_MEDIAN:.2f}) and the share of "
                "trials inside the chi-square (3 dof) 95 % band "
                f"[{NEES_BAND[0]:.3f}, {NEES_BAND[1]:.2f}] (0.95 for a consistent filter); "
                "not ranked." if nees else ""), "",
             "| controller | pose uncertainty: mean | median | beats PSDP | true pose error "
             "(m^2 + rad^2): mean | median | beats PSDP | "
             + ("pose NEES: mean | median | in band | " if nees else "")
             + "failed legs | training wall, s | decision, ms |",
             "|---|---|---:|---|---|---:|---|" + ("---:|---:|---:|" if nees else "")
             + "---:|---:|---:|"]
    extra = [n for n in fin if n not in names and n not in ("hand", "oracle")]
    for n in names + extra + ["hand", "oracle"]:
        s = summary(fin[n])
        cells = []
        for m in METRICS:
            x = fraction_better(fin[n][m], fin["psdp"][m])
            beat = "-" if n == "psdp" else \
                f"{x['value']:.2f} [{x['ci95'][0]:.2f}, {x['ci95'][1]:.2f}]"
            cells += [fmt_ci(s[m]), f"{median(fin[n][m]):.4f}", beat]
        if nees:
            cells += [f"{s['pose_nees'][0]:.2f}", f"{median(fin[n]['pose_nees']):.2f}",
                      f"{in_band(fin[n]['pose_nees']):.2f}"]
        wall = r["wall_s"].get(n)
        lines.append(f"| {n} | " + " | ".join(cells) + f" | {s['failures']} | "
                     f"{'-' if wall is None else f'{wall:.0f}'} | "
                     f"{fin[n].get('decision_ms', float('nan')):.3f} |")
    counts = list(Config().eval.landmarks)
    per = np.cumsum([0] + split_trials(r["trials"], counts))
    lines += ["", f"By landmark count (T = {T}): mean pose uncertainty, and in brackets the "
                  f"fraction of those trials on which PSDP ends lower.", "",
              "| controller | " + " | ".join(f"N = {n}" for n in counts) + " |",
              "|---|" + "---:|" * len(counts)]
    p = np.asarray(fin["psdp"]["pose_uncertainty"])
    for n in names + extra + ["hand", "oracle"]:
        x = np.asarray(fin[n]["pose_uncertainty"])
        cells = [f"{x[a:b].mean():.3f}" + ("" if n == "psdp" else
                                           f" ({np.mean(p[a:b] < x[a:b]):.2f})")
                 for a, b in zip(per[:-1], per[1:])]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    lines += ["", f"Learning curves (T = {T}): legs simulated against the held-out mean pose "
                  f"uncertainty / mean true pose error (PSDP: one run per budget, m1 = "
                  f"budget / (160 T (T + 1) / 2); the others: one run, its policy exported at "
                  f"each budget, within one vector step or one PPO roll-out of PSDP's legs; "
                  f"exact legs and 95 % intervals in the JSON).", "",
              "| learner | " + " | ".join(f"{p['legs']:,} legs" for p in r["curves"]["psdp"])
              + " |", "|---|" + "---|" * len(r["curves"]["psdp"])]
    for n in names:
        cells = [f"{p['pose_uncertainty'][0]:.4f} / {p['pose_error_sq'][0]:.4f}"
                 for p in r["curves"][n]]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines + [""]


def order(r: dict) -> tuple[int, int]:
    """Sections by horizon, then budget."""
    return r["horizon"], r["budget_legs"]


def deep_rl_minutes(r: dict) -> float:
    """Training wall time of the deep-RL learners of one horizon, minutes."""
    return sum(v for k, v in r["wall_s"].items() if not k.startswith("psdp")) / 60


def budget_note(results: list[dict], paper: dict) -> str:
    """Which horizons were run at ten times the paper's budget, and what the others cost."""
    big = [r for r in results if r["budget_legs"] >= 10 * paper[r["horizon"]]]
    rest = [r for r in results if r not in big]
    note = " ".join(f"Ten times the paper's budget was run for T = {r['horizon']} with "
                    f"{', '.join(r['learners'])} against PSDP (its own section below; "
                    f"{deep_rl_minutes(r):.0f} min of deep-RL training)." for r in big)
    if rest:
        cpus = rest[0]["machine"]["cpus"]
        took = " and ".join(f"{deep_rl_minutes(r):.0f} min" for r in sorted(rest, key=order))
        note += (f" At the other budgets the deep-RL runs took {took} on the same {cpus}-core "
                 f"machine." if big else
                 f"Ten times the paper's budget was not run: the deep-RL runs alone took {took} "
                 f"at these budgets on the {cpus}-core machine.")
    return note.strip()


def write_doc(results: list[dict]) -> None:
    head = [
        "# Deep RL against PSDP at equal budgets",
        "",
        "Written by `python benchmarks/baselines.py` (see its docstring; `--report-only` "
        "rewrites this file from `benchmarks/results/baselines_T*.json`). Every learner is "
        "trained on the same machine, one after the other, for the same number of legs "
        "simulated (one environment step is one leg; PSDP's roll-outs are counted leg by leg), "
        "in the same training world (`world.landmarks` = 15 landmarks, fresh filters), and "
        "judged on the same held-out trials. PSDP chooses among the 160 splines of the "
        "action set with one SVM per step; `ppo-discrete` and `dqn` choose among the same 160; "
        "`ppo-continuous` and `sac` choose the spline's parameters `(m0, delta, m1)` anywhere in "
        "the box around the grid; `oracle` is the one-step planning oracle over the grid (every "
        "spline tried in its own noiseless model of its map), `hand` turns, then drives "
        "straight. Lower is better in every column but `beats PSDP`. The deep-RL learners see "
        "the legs remaining (over T) beside the features when T > 1; PSDP has one classifier "
        "per step instead.",
        "",
    ]
    cmds = []
    for r in sorted(results, key=order):
        added = [n for ext in r.get("extensions", []) for n in ext]
        subset = [n for n in r.get("learners", [label(a, c) for a, c in LEARNERS])
                  if n not in added]
        suffix = f" --suffix {r['suffix']}" if r.get("suffix") else ""
        cmds.append(f"python benchmarks/baselines.py --horizon {r['horizon']} --scale "
                    f"{r['scale']:g} --trials {r['trials']}"
                    + (f" --learners {','.join(subset)}"
                       if subset != [label(a, c) for a, c in LEARNERS] else "") + suffix)
        cmds += [f"python benchmarks/baselines.py --horizon {r['horizon']} --extend "
                 f"--learners {','.join(ext)}{suffix}" for ext in r.get("extensions", [])]
        cmds += [f"python benchmarks/baselines.py --horizon {r['horizon']} --extend --replace "
                 f"--learners {','.join(ext)}{suffix}" for ext in r.get("replacements", [])]
        if "psdp-regret-weighted" in r["final"]:
            cmds.append(f"python benchmarks/baselines.py --horizon {r['horizon']} "
                        f"--psdp-labels regret_weighted")
    paper = {r["horizon"]: psdp_legs(BASE.with_overrides([f"psdp.horizon={r['horizon']}"]))
             for r in results}
    head += ["The results below were made by", "", "```", *cmds, "```", "",
             "PSDP here starts every step from a fresh filter (`psdp.start_states = \"fresh\"`, "
             "the paper's protocol), as it did when these results were made; the default hand "
             "roll-in is measured in [`ablation.md`](ablation.md).", "",
             "Torch runs on `torch_threads` thread(s) (the settings below). Before commit "
             "006cbc3 a PPO training ran torch on numba's thread count whatever the settings "
             "said (the first environment step started numba's OpenMP pool, which set torch's "
             "count too); the networks are the same bit for bit on one thread and on two "
             "(`tests/learning/test_deep_rl.py::test_the_network_does_not_depend_on_torch_"
             "threads`), so only the wall times of PPO runs made before it can differ.", "",
             "Budgets: " + "; ".join(
                 f"T = {r['horizon']}: {r['budget_legs']:,} legs per learner "
                 f"({r['budget_legs'] / paper[r['horizon']]:.3g} x the paper's "
                 f"{paper[r['horizon']]:,})" for r in sorted(results, key=order))
             + ". " + budget_note(results, paper), ""]
    body = []
    for r in sorted(results, key=order):
        body += section(r)
        body += [f"Settings: {json.dumps(r['settings'], sort_keys=True)}; scale {r['scale']} "
                 f"(m1 = {int(round(1000 * r['scale']))} for the largest PSDP run); machine: "
                 f"{r['machine']['cpus']} cores, load {r['machine']['load_after']:.1f} at the "
                 f"end (the wall times are of a loaded machine; compare them with each other).",
                 ""]
        body += seeding_note(r) + replacement_note(r)
    DOC.write_text("\n".join(head + body + verdict(results) + reading(results)) + "\n")


def seeding_note(r: dict) -> list[str]:
    """Which deep-RL learners of ``r`` were trained before their sub-environments' seeds were
    set apart from the evaluation's (then the learner's constructor reseeded sub-environment
    ``j`` with ``seed + j``, so sub-environment 0 drove evaluate's own trials)."""
    old = [n for n in r["curves"] if n != "psdp" and n in r["final"]
           and n not in r.get("seeded_apart", [])]
    if not old:
        return []
    cfg = BASE.with_overrides([f"psdp.horizon={r['horizon']}"])
    counts = list(cfg.eval.landmarks)
    per_count = split_trials(r["trials"], counts)[counts.index(cfg.world.landmarks)] \
        if cfg.world.landmarks in counts else 0
    episodes = r["budget_legs"] // (r["settings"]["envs"] * r["horizon"])
    return [f"Trained before the deep-RL sub-environments' seeds were set apart from the "
            f"evaluation's: {', '.join(old)}. Their learner's constructor reseeded "
            f"sub-environment j with the config's seed + j, so sub-environment 0 of "
            f"{r['settings']['envs']} drove `evaluate`'s own trials over "
            f"{cfg.world.landmarks} landmarks: the {per_count} held-out trials of that count "
            f"were {per_count} of its {episodes:,} training episodes (of "
            f"{episodes * r['settings']['envs']:,} in all). Not run again.", ""]


def replacement_note(r: dict) -> list[str]:
    """Which learners of ``r`` a later run trained again (``--extend --replace``): their wall
    times are that run's, the others' earlier runs', perhaps on another machine or day."""
    again = sorted({n for names in r.get("replacements", []) for n in names})
    if not again:
        return []
    kept = [n for n in r["wall_s"] if n not in again]
    others = f"those of {', '.join(kept)} come from earlier runs" if kept else "no others"
    return [f"Trained again by a later run (`--extend --replace`): {', '.join(again)}. Their "
            f"training walls are that run's; {others}, perhaps on another machine or day, so "
            f"walls compare within one run.", ""]


def reading(results: list[dict]) -> list[str]:
    """Why: the figures that explain the pattern, quoted from the results."""
    out: list[str] = []
    for r in sorted(results, key=order):
        if "psdp-regret-weighted" in r["final"]:
            out += reading_one(r)
        base = [b for b in results if b["horizon"] == r["horizon"]
                and b["budget_legs"] < r["budget_legs"] and "psdp-regret-weighted" in b["final"]]
        if base and r["budget_legs"] >= 5 * base[0]["budget_legs"]:
            out += reading_scaled(r, base[0])
    return out


CONTINUOUS = ("ppo-continuous", "sac")
"""The learners that choose the spline's parameters anywhere in the box."""


def paired_difference(a, b) -> list[float]:
    """Mean of ``a - b`` over the same trials, with its Student-t 95 % interval."""
    mean, ci = mean_interval(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))
    return [mean, ci[0], ci[1]]


def reading_scaled(r: dict, base: dict) -> list[str]:
    """What a larger budget changed, against the saved results at the smaller one."""
    T, m = r["horizon"], "pose_uncertainty"
    fin, fin0 = r["final"], base["final"]
    times = r["budget_legs"] / base["budget_legs"]
    rows = []
    for n in r["learners"] + ["psdp"]:
        now, then = summary(fin[n]), summary(fin0[n]) if n in fin0 else None
        rows.append(f"{n} {then[m][0]:.4f} -> {now[m][0]:.4f} (true pose error "
                    f"{then['pose_error_sq'][0]:.4f} -> {now['pose_error_sq'][0]:.4f})"
                    if then else f"{n} {now[m][0]:.4f}")
    out = [f"## Reading (T = {T}, {times:.0f} x the budget)", "",
           f"- **Mean pose uncertainty, {base['budget_legs']:,} -> {r['budget_legs']:,} "
           f"legs:** " + "; ".join(rows) + "."]
    cont = [n for n in r["learners"] if n in CONTINUOUS]
    disc = [n for n in r["learners"] if n not in CONTINUOUS]
    typical, on_mean = [], []
    for n in cont:
        parts = []
        for ref in ("psdp", "oracle"):
            x = fraction_better(fin[n][m], fin[ref][m])
            d = paired_difference(fin[n][m], fin[ref][m])
            parts.append(f"against {'PSDP' if ref == 'psdp' else 'the one-step oracle'} it "
                         f"ends lower on {x['value']:.2f} [{x['ci95'][0]:.2f}, "
                         f"{x['ci95'][1]:.2f}] of the trials, and its mean is "
                         f"{'lower' if d[0] < 0 else 'higher'} by {abs(d[0]):.4f} (paired "
                         f"interval of the difference [{d[1]:.4f}, {d[2]:.4f}])")
            if ref == "psdp":
                typical.append(x["ci95"][0] > 0.5)
                on_mean.append(d[2] < 0)
        true = fraction_better(fin[n]["pose_error_sq"], fin["psdp"]["pose_error_sq"])
        out.append(f"- **{n} (any spline) against the grid.** Pose uncertainty: "
                   + "; ".join(parts) + f". On true pose error it ends below PSDP on "
                   f"{true['value']:.2f} [{true['ci95'][0]:.2f}, {true['ci95'][1]:.2f}].")
    if cont:
        won = [n for n, w in zip(cont, typical) if w]
        mean_won = [n for n, w in zip(cont, on_mean) if w]
        out.append("- **So, at this budget:** "
                   + (f"{' and '.join(won)} beat{'s' if len(won) == 1 else ''} the grid's "
                      f"PSDP on the typical trial" if won else
                      "no learner that chooses any spline beats the grid's PSDP on the "
                      "typical trial (no Wilson interval above 0.5)")
                   + ("; on the mean, " + " and ".join(mean_won) + " "
                      + ("is" if len(mean_won) == 1 else "are") + " below PSDP with a paired "
                      "interval that excludes 0" if mean_won else
                      "; no continuous learner's mean is below PSDP's with a paired interval "
                      "that excludes 0") + ".")
    if disc:
        out.append("- **The discrete learners** (the grid's 160 splines): PSDP ends lower than "
                   + ", ".join(f"{n} on {fraction_better(fin['psdp'][m], fin[n][m])['value']:.2f}"
                               for n in disc) + " of the trials.")
    return out + [""]


def reading_one(r1: dict) -> list[str]:
    """The reading of one horizon's results."""
    fin, T = r1["final"], r1["horizon"]
    m = "pose_uncertainty"
    deep = [n for n in r1["curves"] if n != "psdp"]
    win = {n: fraction_better(fin["psdp"][m], fin[n][m])["value"] for n in deep}
    rw = summary(fin["psdp-regret-weighted"])[m]
    rw_vs = fraction_better(fin["psdp-regret-weighted"][m], fin["psdp"][m])["value"]
    p = summary(fin["psdp"])[m]
    cont = fraction_better(fin["ppo-continuous"][m], fin["ppo-discrete"][m])["value"]
    walls = r1["wall_s"]
    overlap = all(summary(fin[n])[m][1] <= p[2] and p[1] <= summary(fin[n])[m][2]
                  for n in deep)
    err = {n: fraction_better(fin[n]["pose_error_sq"], fin["psdp"]["pose_error_sq"])
           for n in deep}
    err_lo = min(x["ci95"][0] for x in err.values())
    err_hi = max(x["ci95"][1] for x in err.values())
    lowest_mean = min(fin, key=lambda n: summary(fin[n])[m][0])
    lowest_median = min(fin, key=lambda n: median(fin[n][m]))
    grid_beats = {n: fraction_better(fin["psdp"][m], fin[n][m])["value"]
                  for n in ("ppo-continuous", "sac")}
    below = [n for n in deep if summary(fin[n])[m][0] < p[0]]
    above = [n for n in deep if n not in below]
    rw_moves = rw[0] < 0.9 * p[0] and rw_vs < 0.3
    curve = [c["pose_uncertainty"][0] for c in r1["curves"]["psdp"]]
    flat = max(curve) - min(curve) < 0.01 * max(curve)
    ties = np.mean(np.asarray(fin["psdp-regret-weighted"][m]) == np.asarray(fin["psdp"][m]))
    mean_text = (f"mean below PSDP's: {', '.join(below) or 'none'}; above: "
                 f"{', '.join(above) or 'none'}")
    if rw_moves:
        why = (f"PSDP with `psdp.labels = \"regret_weighted\"` (each state weighted by its "
               f"best value minus its mean value) at the same {r1['budget_legs']:,} legs takes "
               f"the deep-RL learners' profile: mean {rw[0]:.4f} [{rw[1]:.4f}, {rw[2]:.4f}] "
               f"against argmax-PSDP's {p[0]:.4f}, and it ends lower than argmax-PSDP on only "
               f"{rw_vs:.0%} of the trials. So what separates PSDP from the deep-RL learners "
               f"here is the objective, not the learner: the classifier counts every start "
               f"state once whatever is at stake, while PPO, DQN and SAC maximise the expected "
               f"reward, which the few high-stakes states dominate.")
    else:
        why = (f"PSDP with `psdp.labels = \"regret_weighted\"` at the same "
               f"{r1['budget_legs']:,} legs changes little here (mean {rw[0]:.4f} [{rw[1]:.4f}, "
               f"{rw[2]:.4f}] against {p[0]:.4f}; the same result on {ties:.0%} of the trials)"
               + (": PSDP's T-step policy hardly moves with its budget either (its learning "
                  "curve is flat), so the weighting of its labels has little to move."
                  if flat else "."))
    return [
        f"## Reading (T = {T})",
        "",
        f"- **Typical trial and mean.** PSDP ends with the lower pose uncertainty on "
        f"{min(win.values()):.0%} to {max(win.values()):.0%} of the held-out trials against "
        f"every deep-RL learner; the lowest median of all controllers is {lowest_median}'s. "
        f"The means are driven by the few trials with a large uncertainty (the sparse worlds, "
        f"N = 5 and 10: table by landmark count): {mean_text}; "
        f"{'every' if overlap else 'not every'} deep-RL mean interval overlaps PSDP's. "
        + why,
        f"- **True pose error** (which no learner sees in training: the reward is the trace's "
        f"decrease): a deep-RL learner ends below PSDP on "
        f"{min(x['value'] for x in err.values()):.2f} to "
        f"{max(x['value'] for x in err.values()):.2f} of the trials (Wilson intervals within "
        f"[{err_lo:.2f}, {err_hi:.2f}]){': no clear separation' if err_lo < 0.5 < err_hi else ''}.",
        *nees_reading(fin),
        f"- **Any spline against the grid.** With the same learner and budget, choosing the "
        f"spline's parameters in the box "
        f"{'beats' if cont > 0.5 else 'does not beat'} choosing among the 160 grid splines on "
        f"the typical trial: ppo-continuous ends lower than ppo-discrete on {cont:.0%} of the "
        f"trials. Against the grid's best: argmax-PSDP on the 160 splines ends lower than "
        f"ppo-continuous on {grid_beats['ppo-continuous']:.0%} and than sac on "
        f"{grid_beats['sac']:.0%} of the trials, and the lowest mean of all controllers is "
        f"{lowest_mean}'s (table). "
        + ("At this budget a learner that can choose any spline does not beat the best grid "
           "policy." if max(1 - v for v in grid_beats.values()) < 0.5 and lowest_mean not in
           ("ppo-continuous", "sac") else "The continuous learners win somewhere: see the "
           "table."),
        f"- **Cost.** At equal legs PSDP trains in {walls['psdp']:.0f} s against "
        f"{min(walls[n] for n in deep):.0f} to {max(walls[n] for n in deep):.0f} s for the "
        f"deep-RL learners on the same machine: PSDP rolls all 160 actions out from each "
        f"start state on that state's noise (one scenario drawn for 160 roll-outs, common "
        f"random numbers), an environment draws a scenario for every episode of T legs (see "
        f"benchmarks.md: the draws cost more than the legs), and the learners add their "
        f"gradient steps. Decisions cost about the same (column `decision`: a 64 x 64 network "
        f"in NumPy against the SVM); the oracle's cost "
        f"{fin['oracle']['decision_ms'] / fin['psdp']['decision_ms']:.0f} times PSDP's.",
        "",
    ]


def in_band(nees) -> float:
    """Share of the NEES values inside :data:`NEES_BAND`."""
    x = np.asarray(nees, dtype=float)
    return float(np.mean((x >= NEES_BAND[0]) & (x <= NEES_BAND[1])))


def nees_reading(fin: dict) -> list[str]:
    """One bullet on the filters' consistency at the end of the held-out trials (none for
    results saved before the NEES was recorded)."""
    if not all("pose_nees" in v for v in fin.values()):
        return []
    med = {n: median(v["pose_nees"]) for n, v in fin.items()}
    band = {n: in_band(v["pose_nees"]) for n, v in fin.items()}
    worst = max(fin, key=lambda n: float(np.max(fin[n]["pose_nees"])))
    top = float(np.max(fin[worst]["pose_nees"]))
    mean = summary(fin[worst])["pose_nees"][0]
    return [f"- **Consistency.** Across the controllers the final pose NEES has a median "
            f"from {min(med.values()):.2f} to {max(med.values()):.2f} ({NEES_MEDIAN:.2f} for a "
            f"consistent filter) and {min(band.values()):.0%} to {max(band.values()):.0%} of "
            f"the trials inside the 95 % band. The largest single NEES is {worst}'s, "
            f"{top:,.0f}, which alone adds {top / len(fin[worst]['pose_nees']):.1f} to its "
            f"mean of {mean:.2f}. The trace is the filter's own belief; a NEES above 3 means the belief "
            f"is tighter than the truth, which is why the true pose error is reported beside "
            f"it."]


def verdict(results: list[dict]) -> list[str]:
    """Who wins where, computed from the results (the reading of it is in the docstring of
    this section, written beside the figures)."""
    lines = ["## Who wins where (computed)", ""]
    for r in sorted(results, key=order):
        fin, T = r["final"], r["horizon"]
        shared = sum(x["horizon"] == T for x in results) > 1
        tag = f"T = {T}" + (f" ({r['budget_legs']:,} legs)" if shared else "")
        learners = list(r["curves"])
        for m, what in zip(METRICS, ("pose uncertainty", "true pose error")):
            by_mean = min(learners, key=lambda n: summary(fin[n])[m][0])
            by_median = min(learners, key=lambda n: median(fin[n][m]))
            sb = summary(fin[by_mean])[m]
            rivals = [n for n in learners if n != by_mean and summary(fin[n])[m][1] <= sb[2]]
            wins = {n: fraction_better(fin["psdp"][m], fin[n][m]) for n in learners
                    if n != "psdp"}
            w = ", ".join(f"{n} {x['value']:.2f} [{x['ci95'][0]:.2f}, {x['ci95'][1]:.2f}]"
                          for n, x in wins.items())
            lines.append(f"- {tag}, {what}: lowest mean **{by_mean}** ({sb[0]:.4f}; "
                         + (f"its interval overlaps {', '.join(rivals)}" if rivals else
                            "no other learner's interval overlaps it")
                         + f"); lowest median **{by_median}** ({median(fin[by_median][m]):.4f}); "
                         f"PSDP ends lower than each on this fraction of the trials: {w}.")
        m = "pose_uncertainty"
        for cont, grid in (("ppo-continuous", "ppo-discrete"), ("sac", "psdp"),
                           ("ppo-continuous", "psdp"), ("sac", "oracle")):
            if cont not in fin or grid not in fin:
                continue
            fb = fraction_better(fin[cont][m], fin[grid][m])
            a, g = summary(fin[cont])[m], summary(fin[grid])[m]
            lines.append(f"- {tag}, any spline against the grid, pose uncertainty: {cont} "
                         f"mean {a[0]:.4f} [{a[1]:.4f}, {a[2]:.4f}], median "
                         f"{median(fin[cont][m]):.4f}, against {grid} {g[0]:.4f} "
                         f"[{g[1]:.4f}, {g[2]:.4f}], median {median(fin[grid][m]):.4f}; "
                         f"{cont} ends lower on {fb['value']:.2f} [{fb['ci95'][0]:.2f}, "
                         f"{fb['ci95'][1]:.2f}] of the trials.")
    return lines + [""]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=int, action="append", default=None)
    ap.add_argument("--scale", type=float, default=1.0,
                    help="m1 of the largest PSDP run / 1000 (1.0: the paper's 160,000 legs "
                         "for T = 1)")
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--keep", type=Path, default=None, metavar="DIR",
                    help="also save every final policy into DIR (slampilot policy files)")
    ap.add_argument("--learners", default=None, metavar="NAMES",
                    help="only these deep-RL learners, comma-separated (default: "
                         + ",".join(label(a, c) for a, c in LEARNERS) + ")")
    ap.add_argument("--suffix", default="", metavar="S",
                    help="write benchmarks/results/baselines_T{T}{S}.json (default: no suffix)")
    ap.add_argument("--extend", action="store_true",
                    help="add the --learners to the saved results of each --horizon (and "
                         "--suffix) instead of a new run")
    ap.add_argument("--replace", action="store_true",
                    help="with --extend: train and judge the --learners again where they are "
                         "saved already")
    ap.add_argument("--psdp-labels", default=None, metavar="LABELS",
                    help="instead: add PSDP with psdp.labels=LABELS (e.g. regret_weighted) at "
                         "the largest budget to the saved results of each --horizon")
    args = ap.parse_args(argv)
    names = {label(a, c): (a, c) for a, c in LEARNERS}
    learners = None
    if args.learners:
        try:
            learners = [names[n] for n in args.learners.split(",")]
        except KeyError as e:
            ap.error(f"--learners: unknown learner {e.args[0]!r} (one of {', '.join(names)})")
    if args.replace and not args.extend:
        ap.error("--replace needs --extend")
    if not all(c.isalnum() or c in "_-" for c in args.suffix):
        ap.error("--suffix: letters, digits, '_' and '-' only")

    def say(msg: str) -> None:
        sys.stderr.write(f"baselines: {time.strftime('%H:%M:%S')} {msg}\n")

    RESULTS.mkdir(parents=True, exist_ok=True)
    if args.extend:
        if learners is None:
            ap.error("--extend needs --learners")
        for T in args.horizon or [1]:
            path = RESULTS / f"baselines_T{T}{args.suffix}.json"
            if not path.is_file():
                ap.error(f"--extend: no saved results {path.name}")
            extend_horizon(path, learners, say, args.keep, args.replace)
    elif args.psdp_labels:
        for T in args.horizon or [1]:
            add_psdp_variant(T, args.psdp_labels, say, args.keep)
    elif not args.report_only:
        for T in args.horizon or [1]:
            r = run_horizon(T, args.scale, args.trials, say, args.keep, learners)
            r["suffix"] = args.suffix
            out = RESULTS / f"baselines_T{T}{args.suffix}.json"
            write_results(out, r)
            say(f"wrote {out}")
    found = [json.loads(p.read_text()) for p in sorted(RESULTS.glob("baselines_T*.json"))]
    write_doc(found)
    say(f"wrote {DOC}")


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
