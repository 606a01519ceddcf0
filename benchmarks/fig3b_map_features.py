"""Would features of the first look's landmarks lift figure 3(b)?  An offline probe.

``python benchmarks/fig3b_map_features.py [--json OUT]``

The one-step policy sees SPEC's features of the waypoint only.  This probe adds features of
the landmarks that the first look sees from the trial's true start, placed in the leg's frame
(origin at the start estimate, x towards the waypoint, lengths over the leg's length): their
count, a 3 x 2 histogram along and across the leg (weights ``exp(-(v / 3 m)^2)`` of the lateral
offset ``v``), the signed lateral pull of those ahead and the smallest lateral offset.  It
refits the SVM (C and gamma of the defaults, argmax labels) on the same 1000 PSDP start states
as ``slampilot train`` (``step_chunk``, whose values and labels are the policy's own) and judges
each feature set on figure 3's 300 trials, where every spline and hand are driven on the
trial's own noise (``every_action``): a chosen spline's outcome is looked up, not simulated
again.

``--beat-labels K,W`` adds rows with labels aimed at the figure's own measure: hand and every
spline are driven from each training state too, and a state's label is the spline with the
highest ``W p_pose + (1 - W) p_map`` over its ``K`` nearest training states in the standardised
feature space (``p``: the share of them on which the spline beats hand).  ``--m1`` trains on
more start states.  The positions are the true ones, which the filter knows only up to its first
measurement, so this is an optimistic probe of such features; the decision is taken before
the first look in the engine, so a policy that used them would have to decide after it.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from sklearn.neighbors import NearestNeighbors

from slampilot.config import Config
from slampilot.evaluation.comparison import evaluation_scenarios
from slampilot.fileio import atomic_write_json
from slampilot.learning.psdp import n_chunks, sample_start_states, step_chunk
from slampilot.learning.svm import OneStepClassifier
from slampilot.models.features import features
from slampilot.evaluation.ceilings import every_action, first_look_sees
from slampilot.reproduce import SCALES
from slampilot.sim import LegSimulator

SEED = 20060515  # figure 3's trials in `slampilot reproduce`
KINDS = ("count", "count+bins", "count+side", "count+bins+side")


def map_features(cfg, sc, kind: str) -> np.ndarray:
    """(S, F) features of the first look's landmarks of each scenario of ``sc``."""
    out = []
    for i in range(len(sc.start)):
        st, lm, wp = sc.start[i], sc.landmarks[i], sc.waypoints[i, 0]
        d = lm[first_look_sees(cfg, sc.start_true[i], lm)] - st[:2]
        g = wp - st[:2]
        L = np.hypot(*g)
        ex = g / L
        ey = np.array([-ex[1], ex[0]])
        u, v = d @ ex / L, d @ ey
        f = [len(d) / 3.0] if "count" in kind else []
        if "bins" in kind:
            w = np.exp(-(v / 3.0) ** 2)
            for lo, hi in ((-np.inf, 0.25), (0.25, 0.6), (0.6, np.inf)):
                m = (u >= lo) & (u < hi)
                f += [float(np.sum(w[m] * (v[m] > 0))), float(np.sum(w[m] * (v[m] <= 0)))]
        if "side" in kind:
            m = (u > -0.2) & (u < 1.2)
            f += [float(np.sum(np.tanh(v[m] / 3.0) * np.exp(-np.abs(v[m]) / 5.0))),
                  float(np.min(np.abs(v[m])) / 5.0) if m.any() else 2.0]
        out.append(f)
    return np.array(out)


OUTCOMES = ("pose_uncertainty", "map_uncertainty", "pose_error_sq", "pose_nees")


def outcomes(sim, scenario_sets) -> dict[str, np.ndarray]:
    """Per metric of :data:`OUTCOMES`, (S, A + 1) (hand first): hand and every spline on each
    one-leg trial of ``scenario_sets``, on the trial's own noise."""
    out: dict[str, list] = {k: [] for k in OUTCOMES}
    for s in scenario_sets:
        for sub, st, _ in every_action(sim, s, chunk=50):
            m = st.metrics(sub, sim.cfg.world.size)
            for k in OUTCOMES:
                out[k].append(m[k].reshape(len(sub), sim.n_actions + 1))
    return {k: np.concatenate(v) for k, v in out.items()}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--m1", type=int, default=None,
                    help="start states to train on (default: the config's psdp.m1, 1000)")
    ap.add_argument("--beat-labels", default=None, metavar="K,W",
                    help="also fit on labels smoothed over K neighbours, weight W on pose")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    beat = None
    if args.beat_labels:
        try:
            k, w = args.beat_labels.split(",")
            beat = (int(k), float(w))
        except ValueError:
            ap.error(f"--beat-labels: expected K,W (e.g. 100,0.25), got {args.beat_labels!r}")
        if beat[0] < 1 or not 0.0 <= beat[1] <= 1.0:
            ap.error(f"--beat-labels: K must be >= 1 and W in [0, 1], got {args.beat_labels!r}")
    cfg = Config()
    if args.m1 is not None:
        if args.m1 < 10:
            ap.error(f"--m1 must be >= 10, got {args.m1}")
        cfg = cfg.replace(psdp={"m1": args.m1})
    sim = LegSimulator(cfg)
    X, V, starts = [], [], []
    for c in range(n_chunks(cfg)):
        r = step_chunk(cfg, 1, c, [])
        X.append(r.features)
        V.append(r.values)
        starts.append(sample_start_states(cfg, 1, c * cfg.psdp.chunk, len(r.features)))
    X, y = np.concatenate(X), np.argmax(np.concatenate(V), axis=1)
    sets = evaluation_scenarios(cfg, SCALES["paper"].trials, 1, list(cfg.eval.landmarks), SEED)
    ev = outcomes(sim, sets)
    pose, mapu = ev["pose_uncertainty"], ev["map_uncertainty"]
    Xe = np.concatenate([features(s.start, s.waypoints[:, 0:1]) for s in sets])
    rows = np.arange(len(Xe))

    def judge(Xt, Xeval, labels=None):
        labels = y if labels is None else labels
        a = OneStepClassifier.fit(Xt, labels, cfg.svm.C, cfg.svm.gamma).predict(Xeval)
        return {"pose": float((pose[rows, 1 + a] < pose[:, 0]).mean()),
                "map": float((mapu[rows, 1 + a] < mapu[:, 0]).mean()),
                # on the truth, beside the traces
                "true_error": float((ev["pose_error_sq"][rows, 1 + a]
                                     < ev["pose_error_sq"][:, 0]).mean()),
                "pose_nees": float(np.nanmean(ev["pose_nees"][rows, 1 + a])),
                "distinct_actions": int(len(np.unique(a))),
                "top_action_share": float(np.bincount(a).max() / len(a))}

    out = {"trials": int(len(Xe)), "start_states": int(len(X)), "beat_labels": beat,
           "hand_pose_nees": float(np.nanmean(ev["pose_nees"][:, 0])),
           "feature_sets": {"waypoint (SPEC)": judge(X, Xe)}}
    for kind in KINDS:
        Mt = np.concatenate([map_features(cfg, s, kind) for s in starts])
        Me = np.concatenate([map_features(cfg, s, kind) for s in sets])
        out["feature_sets"][f"waypoint + {kind}"] = judge(np.c_[X, Mt], np.c_[Xe, Me])
    if beat is not None:
        # hand and every spline from each training state, on the state's own noise (the
        # start states' first roll-out: what step_chunk drove with m2 = 1)
        tr = outcomes(sim, starts)
        tp, tm = tr["pose_uncertainty"], tr["map_uncertainty"]
        bp, bm = tp[:, 1:] < tp[:, :1], tm[:, 1:] < tm[:, :1]
        k, w = beat
        for kind in (None, "count", KINDS[-1]):  # None: the waypoint's features alone
            if kind is None:
                Xt, Xv = X, Xe
            else:
                Mt = np.concatenate([map_features(cfg, s, kind) for s in starts])
                Me = np.concatenate([map_features(cfg, s, kind) for s in sets])
                Xt, Xv = np.c_[X, Mt], np.c_[Xe, Me]
            _, near = NearestNeighbors(n_neighbors=min(k, len(Xt))).fit(
                Xt / Xt.std(axis=0)).kneighbors(Xt / Xt.std(axis=0))
            score = w * bp[near].mean(axis=1) + (1 - w) * bm[near].mean(axis=1)
            # ties: the lower mean trace over the neighbours
            labels = np.argmax(score - 1e-9 * tp[near, 1:].mean(axis=1), axis=1)
            name = "waypoint (SPEC)" if kind is None else f"waypoint + {kind}"
            out["feature_sets"][f"{name}, beat-hand labels k={k} w={w:g}"] = \
                judge(Xt, Xv, labels)
    print(f"figure 3(b) offline, {out['trials']} trials; learned better than hand on")
    for name, r in out["feature_sets"].items():
        print(f"  {name:32s} pose {100 * r['pose']:5.1f}%  map {100 * r['map']:5.1f}%  "
              f"true error {100 * r['true_error']:5.1f}%  NEES {r['pose_nees']:.2f} "
              f"({r['distinct_actions']} splines used, the top one in "
              f"{100 * r['top_action_share']:.0f}%)")
    print(f"  hand's mean pose NEES: {out['hand_pose_nees']:.2f}")
    if args.json:
        try:
            atomic_write_json(args.json, out)
        except OSError as e:
            sys.exit(f"error: cannot write {args.json}: {e.strerror or e}")
    return out


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
