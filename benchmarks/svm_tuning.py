"""Does choosing the one-step SVM's C and gamma by cross-validation lift figure 3(b)?

``python benchmarks/svm_tuning.py [--json OUT] [--folds K]``

The one-step policy's SVM uses SPEC's C = 5 and gamma = 0.2.  This script takes the 1000 PSDP
start states of ``slampilot train`` at the defaults (``step_chunk``: the values of every action
at each state, and its labels), and for each (C, gamma) of a grid scores
:class:`slampilot.learning.estimator.FrozenSVC` by K-fold cross-validation (scikit-learn's
``KFold``) on two measures: the accuracy of its labels, and the regret of the actions it
chooses on the held-out states (their best value minus the chosen action's, from the roll-outs:
what the policy loses on states it was not fitted on).  Each (C, gamma) is then fitted on all
1000 states and judged on figure 3's 300 one-leg trials (hand and every spline driven on each
trial's own noise; the chosen spline's outcome is looked up), on the pose and map traces and on
the true pose error.  So the table shows whether what cross-validation can see (regret on
training-distribution states) predicts what the figure measures.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from sklearn.model_selection import KFold

from fig3b_map_features import SEED, outcomes
from slampilot.config import Config
from slampilot.evaluation.comparison import evaluation_scenarios
from slampilot.fileio import atomic_write_json
from slampilot.learning.estimator import FrozenSVC
from slampilot.learning.psdp import labels_and_weights, n_chunks, step_chunk
from slampilot.models.features import features
from slampilot.reproduce import SCALES
from slampilot.sim import LegSimulator

C_GRID = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)
GAMMA_GRID = (0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)


def cross_validate(cfg, X, V, C, gamma, folds, seed):
    """Mean held-out label accuracy and regret of FrozenSVC(C, gamma) over ``folds`` folds;
    each fold's labels come from its training states' values alone."""
    acc, regret = [], []
    for tr, te in KFold(folds, shuffle=True, random_state=seed).split(X):
        y, w = labels_and_weights(cfg, X[tr], V[tr])
        est = FrozenSVC(C=C, gamma=gamma).fit(X[tr], y, sample_weight=w)
        a = est.predict(X[te])
        acc.append(float((a == np.argmax(V[te], axis=1)).mean()))
        regret.append(float((V[te].max(axis=1) - V[te, a]).mean()))
    return float(np.mean(acc)), float(np.mean(regret))


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--folds", type=int, default=5, help="cross-validation folds (default 5)")
    ap.add_argument("--json", default=None, metavar="OUT")
    args = ap.parse_args(argv)
    if args.folds < 2:
        ap.error(f"--folds must be >= 2, got {args.folds}")
    t0 = time.perf_counter()
    cfg = Config()
    rs = [step_chunk(cfg, 1, c, []) for c in range(n_chunks(cfg))]
    X = np.concatenate([r.features for r in rs])
    V = np.concatenate([r.values for r in rs])
    sim = LegSimulator(cfg)
    sets = evaluation_scenarios(cfg, SCALES["paper"].trials, 1, list(cfg.eval.landmarks), SEED)
    ev = outcomes(sim, sets)
    Xe = np.concatenate([features(s.start, s.waypoints[:, 0:1]) for s in sets])
    rows = np.arange(len(Xe))
    y_all, w_all = labels_and_weights(cfg, X, V)

    def judge(C, gamma):
        a = FrozenSVC(C=C, gamma=gamma).fit(X, y_all, sample_weight=w_all).predict(Xe)
        better = {k: float((ev[k][rows, 1 + a] < ev[k][:, 0]).mean())
                  for k in ("pose_uncertainty", "map_uncertainty", "pose_error_sq")}
        return {"pose": better["pose_uncertainty"], "map": better["map_uncertainty"],
                "true_error": better["pose_error_sq"],
                "pose_nees": float(np.nanmean(ev["pose_nees"][rows, 1 + a])),
                "distinct_actions": int(len(np.unique(a)))}

    grid = []
    for C in C_GRID:
        for gamma in GAMMA_GRID:
            acc, reg = cross_validate(cfg, X, V, C, gamma, args.folds, cfg.seed)
            grid.append({"C": C, "gamma": gamma, "cv_accuracy": acc, "cv_regret": reg,
                         **judge(C, gamma)})
    default = next(g for g in grid if g["C"] == cfg.svm.C and g["gamma"] == cfg.svm.gamma)
    best_cv = min(grid, key=lambda g: g["cv_regret"])
    best_fig = max(grid, key=lambda g: min(g["pose"], g["map"]))
    corr = float(np.corrcoef([g["cv_regret"] for g in grid],
                             [g["pose"] + g["map"] for g in grid])[0, 1])
    out = {"start_states": int(len(X)), "trials": int(len(Xe)), "folds": args.folds,
           "labels": cfg.psdp.labels, "grid": grid, "default": default, "best_by_cv": best_cv,
           "best_on_figure": best_fig,
           "corr_cv_regret_vs_pose_plus_map": corr,
           "hand_pose_nees": float(np.nanmean(ev["pose_nees"][:, 0])),
           "wall_s": time.perf_counter() - t0}
    print(f"one-step SVM, {len(X)} start states ({cfg.psdp.labels} labels), "
          f"{args.folds}-fold CV; figure 3(b) on {len(Xe)} trials")
    print(f"{'C':>6} {'gamma':>6} {'CV acc':>7} {'CV regret':>10} {'pose':>6} {'map':>6} "
          f"{'true err':>8} {'NEES':>5} {'splines':>7}")
    for g in grid:
        mark = " <- default" if g is default else (" <- best CV" if g is best_cv else "")
        print(f"{g['C']:6g} {g['gamma']:6g} {g['cv_accuracy']:7.3f} {g['cv_regret']:10.4f} "
              f"{100 * g['pose']:5.1f}% {100 * g['map']:5.1f}% {100 * g['true_error']:7.1f}% "
              f"{g['pose_nees']:5.2f} {g['distinct_actions']:7d}{mark}")
    for name, g in (("default", default), ("best by CV regret", best_cv),
                    ("best on the figure (hindsight)", best_fig)):
        print(f"{name}: C = {g['C']:g}, gamma = {g['gamma']:g}: pose {100 * g['pose']:.1f}%, "
              f"map {100 * g['map']:.1f}%, true error {100 * g['true_error']:.1f}%")
    print(f"correlation of CV regret with pose + map fraction over the grid: {corr:.2f}; "
          f"{out['wall_s']:.0f} s")
    if args.json:
        atomic_write_json(args.json, out)
    return out


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
