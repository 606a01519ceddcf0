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

from slampilot.config import Config
from slampilot.controllers import HandController, OracleController, PolicyController
from slampilot.evaluation.comparison import compare
from slampilot.evaluation.statistics import fraction_better, mean_interval
from slampilot.learning import train_in_process
from slampilot.learning.deep_rl import DeepRLSettings, psdp_legs, train_network

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
DOC = ROOT / "docs" / "baselines.md"
FRACTIONS = (0.125, 0.25, 0.5, 1.0)
LEARNERS = [("ppo", False), ("dqn", False), ("ppo", True), ("sac", True)]
METRICS = ("pose_uncertainty", "pose_error_sq")


def label(algo: str, continuous: bool) -> str:
    return f"{algo}-{'continuous' if continuous else 'discrete'}" if algo == "ppo" else algo


def judge(cfg, controllers: dict, trials: int, T: int, single: bool) -> dict:
    """Every controller on the same held-out trials: per-trial metrics and decision times."""
    ctrls = [PolicyController(p, name=n) if not hasattr(p, "choose") else p
             for n, p in controllers.items()]
    comp = compare(ctrls, cfg, trials, T, list(cfg.eval.landmarks), cfg.seed, single=single)
    out = {}
    for c in ctrls:
        out[c.name] = {m: comp.metric(c.name, m).tolist() for m in METRICS}
        out[c.name]["failures"] = int(comp.metric(c.name, "failures").sum())
        if c.name in comp.single_decision_ms:
            out[c.name]["decision_ms"] = comp.single_decision_ms[c.name]
    return out


def run_horizon(T: int, scale: float, trials: int, say) -> dict:
    cfg = Config().with_overrides([f"psdp.horizon={T}"])
    m1_full = max(8, int(round(1000 * scale)))
    runs: dict = {"psdp": [], **{label(a, c): [] for a, c in LEARNERS}}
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
    budget = runs["psdp"][-1]["legs"]
    settings = DeepRLSettings(gradient_steps=8)
    for algo, cont in LEARNERS:
        name = label(algo, cont)
        t0 = time.perf_counter()
        tr = train_network(cfg, algo, cont, legs=budget, settings=settings,
                           snapshot_legs=[int(budget * f) for f in FRACTIONS[:-1]])
        wall = time.perf_counter() - t0
        say(f"T={T} {name}: {tr.legs} legs in {wall:.0f} s")
        for legs, pol in tr.snapshots + [(tr.legs, tr.policy)]:
            res = judge(cfg, {name: pol}, trials, T, single=False)[name]
            runs[name].append({"legs": int(legs), **summary(res)})
        runs[name][-1]["wall_s"] = wall
        finals[name], walls[name] = tr.policy, wall
    # The final policies side by side on the same trials, with hand and the oracle.
    finals_res = judge(cfg, {**finals, "hand": HandController(), "oracle": OracleController()},
                       trials, T, single=True)
    return {"horizon": T, "scale": scale, "budget_legs": budget, "trials": trials,
            "settings": {k: (list(v) if isinstance(v, tuple) else v)
                         for k, v in settings.__dict__.items()},
            "curves": runs, "wall_s": walls, "final": finals_res,
            "machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                        "load_after": os.getloadavg()[0]}}


def summary(res: dict) -> dict:
    out = {}
    for m in METRICS:
        mean, ci = mean_interval(res[m])
        out[m] = [mean, ci[0], ci[1]]
    out["failures"] = res["failures"]
    return out


# -- the document -------------------------------------------------------------------------------

def fmt_ci(v) -> str:
    return f"{v[0]:.4f} [{v[1]:.4f}, {v[2]:.4f}]"


def section(r: dict) -> list[str]:
    T, fin = r["horizon"], r["final"]
    names = list(r["curves"])
    lines = [f"## T = {T}: {r['budget_legs']:,} legs each", "",
             f"Held-out: {r['trials']} trials of `evaluate` at the config's seed over "
             f"{len(Config().eval.landmarks)} landmark counts, {T} leg(s) each; mean with its "
             f"Student-t 95 % interval; `beats PSDP`: the fraction of trials with the lower "
             f"value (Wilson 95 %).", "",
             "| learner | pose uncertainty | true pose error (m^2 + rad^2) | beats PSDP on "
             "uncertainty | beats PSDP on true error | failed legs | training wall, s | "
             "decision, ms |", "|---|---|---|---|---|---:|---:|---:|"]
    for n in names + ["hand", "oracle"]:
        s = summary(fin[n])
        b = [fraction_better(fin[n][m], fin["psdp"][m]) for m in METRICS]
        beat = ["-" if n == "psdp" else
                f"{x['value']:.2f} [{x['ci95'][0]:.2f}, {x['ci95'][1]:.2f}]" for x in b]
        wall = r["wall_s"].get(n)
        lines.append(f"| {n} | {fmt_ci(s['pose_uncertainty'])} | {fmt_ci(s['pose_error_sq'])} "
                     f"| {beat[0]} | {beat[1]} | {s['failures']} | "
                     f"{'-' if wall is None else f'{wall:.0f}'} | "
                     f"{fin[n].get('decision_ms', float('nan')):.3f} |")
    lines += ["", f"Learning curves (T = {T}): legs simulated against held-out mean pose "
                  f"uncertainty / true pose error (95 % intervals in the JSON).", "",
              "| learner | " + " | ".join(f"{int(f * r['budget_legs']):,} legs" for f in
                                           FRACTIONS) + " |",
              "|---|" + "---|" * len(FRACTIONS)]
    for n in names:
        cells = [f"{p['pose_uncertainty'][0]:.4f} / {p['pose_error_sq'][0]:.4f}"
                 for p in r["curves"][n]]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines + [""]


def write_doc(results: list[dict]) -> None:
    head = [
        "# Deep RL against PSDP at equal budgets",
        "",
        "Written by `python benchmarks/baselines.py` (see its docstring; `--report-only` "
        "rewrites this file from `benchmarks/results/baselines_T*.json`). Every learner is "
        "trained on the same machine, one after the other, for the same number of legs "
        "simulated (one environment step is one leg, PSDP's roll-outs are counted leg by leg), "
        "and judged on the same held-out trials. PSDP chooses among the 160 splines of the "
        "action set with one SVM per step; `ppo-discrete` and `dqn` choose among the same 160; "
        "`ppo-continuous` and `sac` choose the spline's parameters `(m0, delta, m1)` anywhere in "
        "the box around the grid; `oracle` is the one-step planning oracle over the grid (every "
        "spline tried in its own noiseless model), the best a one-step planner gets from the "
        "grid. Lower is better in every column but `beats PSDP`.",
        "",
    ]
    body = []
    for r in sorted(results, key=lambda r: r["horizon"]):
        body += section(r)
        body += [f"Settings: {json.dumps(r['settings'], sort_keys=True)}; scale {r['scale']}; "
                 f"machine: {r['machine']['cpus']} cores, load {r['machine']['load_after']:.1f} "
                 f"at the end.", ""]
    DOC.write_text("\n".join(head + body + verdict(results)) + "\n")


def verdict(results: list[dict]) -> list[str]:
    """The plain statement of who wins where, computed from the intervals."""
    lines = ["## Who wins where", ""]
    for r in sorted(results, key=lambda r: r["horizon"]):
        fin = r["final"]
        for m, what in zip(METRICS, ("pose uncertainty", "true pose error")):
            ranked = sorted(r["curves"], key=lambda n: summary(fin[n])[m][0])
            best = ranked[0]
            sb = summary(fin[best])[m]
            rivals = [n for n in ranked[1:] if summary(fin[n])[m][1] <= sb[2]]
            lines.append(f"- T = {r['horizon']}, {what}: lowest mean **{best}** "
                         f"({sb[0]:.4f}); "
                         + (f"its interval overlaps {', '.join(rivals)}." if rivals else
                            "no other learner's interval overlaps it."))
        cont = [n for n in ("ppo-continuous", "sac") if n in fin]
        grid = [n for n in ("psdp", "ppo-discrete", "dqn", "oracle") if n in fin]
        m = "pose_uncertainty"
        best_grid = min(grid, key=lambda n: summary(fin[n])[m][0])
        for n in cont:
            fb = fraction_better(fin[n][m], fin[best_grid][m])
            a, g = summary(fin[n])[m], summary(fin[best_grid])[m]
            lines.append(f"- T = {r['horizon']}, any spline against the grid: {n} "
                         f"{a[0]:.4f} against the best grid controller ({best_grid}) "
                         f"{g[0]:.4f}; lower on {fb['value']:.2f} "
                         f"[{fb['ci95'][0]:.2f}, {fb['ci95'][1]:.2f}] of the trials.")
    return lines + [""]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=int, action="append", default=None)
    ap.add_argument("--scale", type=float, default=1.0,
                    help="m1 of the largest PSDP run / 1000 (1.0: the paper's 160,000 legs "
                         "for T = 1)")
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--report-only", action="store_true")
    args = ap.parse_args(argv)

    def say(msg: str) -> None:
        sys.stderr.write(f"baselines: {time.strftime('%H:%M:%S')} {msg}\n")

    RESULTS.mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        for T in args.horizon or [1]:
            r = run_horizon(T, args.scale, args.trials, say)
            tmp = RESULTS / f"baselines_T{T}.json.tmp"
            tmp.write_text(json.dumps(r, indent=1))
            tmp.replace(RESULTS / f"baselines_T{T}.json")
            say(f"wrote {RESULTS / f'baselines_T{T}.json'}")
    found = [json.loads(p.read_text()) for p in sorted(RESULTS.glob("baselines_T*.json"))]
    write_doc(found)
    say(f"wrote {DOC}")


if __name__ == "__main__":
    main()
