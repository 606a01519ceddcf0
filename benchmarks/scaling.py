"""Scaling curves of the engine and of training, with fitted power-law exponents.

    python benchmarks/scaling.py                       # about 4 minutes on 2 cores
    python benchmarks/scaling.py --quick               # fewer legs, for a look

Writes docs/images/bench_scaling_landmarks.png, bench_scaling_leglength.png and
bench_scaling_training.png, and the numbers to benchmarks/scaling.json (``--json``):

* legs/s against the landmark count (5 .. 60) and against the leg length
  (``mdp.min_leg = mdp.max_leg``, 3 .. 20 m), on one numba thread, with the flops per leg of
  the cost model (``slampilot.costmodel.bench_cost_model``) on the same legs and the achieved
  GFLOP/s;
* training wall time against ``psdp.m1`` (horizon 1) and against the horizon (m1 = 50), on one
  numba thread, split into rollouts (``psdp.step_chunk``) and SVM fits (``psdp.fit_step``), the
  same work as ``psdp.train_in_process``.

Each curve gets the exponent ``b`` of the least-squares fit ``log y = a + b log x``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from slampilot.costmodel import bench_cost_model, machine_rates
from slampilot.config import load_config
from slampilot.learning.psdp import fit_step, n_chunks, step_chunk

ROOT = Path(__file__).resolve().parent.parent
LANDMARKS = (5, 10, 15, 20, 30, 40, 60)
LEG_LENGTHS = (3.0, 5.0, 8.0, 12.0, 16.0, 20.0)
M1S = (25, 50, 100, 200)
HORIZONS = (1, 2, 3)


def power_law(x, y) -> dict:
    """Least squares of log y on log x: ``y = c x^b``; returns b, c and r^2."""
    lx, ly = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    b, a = np.polyfit(lx, ly, 1)
    res = ly - (a + b * lx)
    ss = float(np.sum((ly - ly.mean()) ** 2))
    return {"exponent": float(b), "coefficient": float(np.exp(a)),
            "r2": 1.0 - float(np.sum(res**2)) / ss if ss > 0 else 1.0}


def legs_curve(base, key: str, values, legs_for, rates, repeats: int, say) -> dict:
    rows = []
    for v in values:
        over = {key: str(v)} if key != "leg" else {"mdp.min_leg": str(v), "mdp.max_leg": str(v)}
        cfg = base.with_overrides([f"{k}={v}" for k, v in over.items()])
        n = legs_for(v)
        t0 = time.perf_counter()
        c = bench_cost_model(cfg, n_legs=n, later_legs=0, rates=rates, threads=1,
                             repeats=repeats)
        rows.append({"x": v, "legs": n, "legs_per_second": c["engine_legs_per_second"],
                     "steps_per_leg": c["steps_per_leg"], "flops_per_leg": c["flops_per_leg"],
                     "updates_per_step": c["updates_per_step"],
                     "mean_n_at_update": c["mean_n_at_update"],
                     "achieved_gflops": c["achieved_gflops"],
                     "seen_mismatched": c["seen_check"]["mismatched"]})
        say(f"{key}={v}: {c['engine_legs_per_second']:.0f} legs/s, "
            f"{c['flops_per_leg']:.3g} flops/leg, {c['achieved_gflops']:.2f} GFLOP/s "
            f"({time.perf_counter() - t0:.1f} s)")
    x = [r["x"] for r in rows]
    lps = [r["legs_per_second"] for r in rows]
    return {"rows": rows,
            "fit_legs_per_second": power_law(x, lps),
            # The upper half alone: the asymptotic slope, once the per-step costs that do not
            # grow with x stop mattering.
            "fit_legs_per_second_upper": power_law(x[len(x) // 2:], lps[len(x) // 2:]),
            "fit_flops_per_leg": power_law(x, [r["flops_per_leg"] for r in rows]),
            "fit_seconds_per_step": power_law(
                x, [1.0 / (r["legs_per_second"] * r["steps_per_leg"]) for r in rows])}


def timed_training(cfg) -> dict:
    """``psdp.train_in_process`` on one numba thread, timed in parts."""
    T = cfg.psdp.horizon
    steps = [None] * T
    roll = fit = 0.0
    legs = 0
    t_all = time.perf_counter()
    for t in range(T, 0, -1):
        later = list(steps[t:])
        t0 = time.perf_counter()
        results = [step_chunk(cfg, t, c, later, 1) for c in range(n_chunks(cfg))]
        roll += time.perf_counter() - t0
        legs += sum(r.legs for r in results)
        t0 = time.perf_counter()
        steps[t - 1], _ = fit_step(cfg, results)
        fit += time.perf_counter() - t0
    return {"seconds": time.perf_counter() - t_all, "rollout_seconds": roll,
            "fit_seconds": fit, "legs": legs}


def best_training(cfg, repeats: int) -> dict:
    """:func:`timed_training`, best (least wall time) of ``repeats`` runs."""
    runs = [timed_training(cfg) for _ in range(max(1, repeats))]
    best = min(runs, key=lambda r: r["seconds"])
    return {**best, "all_seconds": [r["seconds"] for r in runs]}


def training_curves(base, m1s, horizons, m1_for_T: int, say, repeats: int = 1) -> dict:
    # Warm-up: kernels, scikit-learn's import and the SVM kernel are not in the first point.
    from slampilot.learning.svm import OneStepClassifier

    timed_training(base.replace(psdp={"horizon": 2, "m1": 2, "chunk": 2}))
    X = np.random.default_rng(0).standard_normal((20, 3))
    OneStepClassifier.fit(X, (X[:, 0] > 0).astype(np.int64), 1.0, 0.2).predict(X)
    by_m1 = []
    for m1 in m1s:
        r = best_training(base.replace(psdp={"horizon": 1, "m1": int(m1)}), repeats)
        by_m1.append({"x": m1, **r})
        say(f"T=1, m1={m1}: {r['seconds']:.2f} s (rollouts {r['rollout_seconds']:.2f}, "
            f"fit {r['fit_seconds']:.2f})")
    by_T = []
    for T in horizons:
        r = best_training(base.replace(psdp={"horizon": int(T), "m1": int(m1_for_T)}),
                          repeats)
        by_T.append({"x": T, **r})
        say(f"T={T}, m1={m1_for_T}: {r['seconds']:.2f} s (rollouts {r['rollout_seconds']:.2f}, "
            f"fit {r['fit_seconds']:.2f})")
    tri = [T * (T + 1) / 2 for T in horizons]
    return {
        "m1": {"horizon": 1, "rows": by_m1,
               "fit_seconds": power_law(m1s, [r["seconds"] for r in by_m1]),
               "fit_rollout_seconds": power_law(m1s, [r["rollout_seconds"] for r in by_m1]),
               "fit_fit_seconds": power_law(m1s, [r["fit_seconds"] for r in by_m1])},
        "horizon": {"m1": m1_for_T, "rows": by_T,
                    "fit_seconds": power_law(horizons, [r["seconds"] for r in by_T]),
                    "fit_rollout_seconds": power_law(horizons,
                                                     [r["rollout_seconds"] for r in by_T]),
                    "theory_exponent_T(T+1)/2": power_law(horizons, tri)["exponent"],
                    "fit_seconds_vs_T(T+1)/2": power_law(tri, [r["seconds"] for r in by_T])},
    }


def _ticks(ax, x) -> None:
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    ax.set_xticks(list(x))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())


def _fit_line(ax, x, fit, **kw):
    xs = np.geomspace(min(x), max(x), 50)
    ax.plot(xs, fit["coefficient"] * xs ** fit["exponent"], "--", lw=1, **kw)


def plot_legs(curve: dict, xlabel: str, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = curve["rows"]
    x = [r["x"] for r in rows]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    lps = [r["legs_per_second"] for r in rows]
    f = curve["fit_legs_per_second"]
    a1.loglog(x, lps, "o-", color="C0", label="legs/s (one thread)")
    _fit_line(a1, x, f, color="C0", label=f"fit: exponent {f['exponent']:.2f}")
    a1.set_xlabel(xlabel)
    _ticks(a1, x)
    a1.set_ylabel("legs per second")
    a1.grid(True, which="both", alpha=0.3)
    a1.legend()
    ff = curve["fit_flops_per_leg"]
    a2.loglog(x, [r["flops_per_leg"] for r in rows], "s-", color="C1",
              label=f"filter flops/leg (exponent {ff['exponent']:.2f})")
    a2.set_xlabel(xlabel)
    a2.set_ylabel("flops per leg")
    a2.grid(True, which="both", alpha=0.3)
    a3 = a2.twinx()
    a3.semilogx(x, [r["achieved_gflops"] for r in rows], "^-", color="C2",
                label="achieved GFLOP/s")
    a3.set_ylabel("achieved GFLOP/s (one thread)")
    a3.set_ylim(bottom=0)
    _ticks(a2, x)
    h1, l1 = a2.get_legend_handles_labels()
    h2, l2 = a3.get_legend_handles_labels()
    a2.legend(h1 + h2, l1 + l2, loc="upper left")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_training(curves: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, xlabel in ((axes[0], "m1", "m1 (start states), horizon 1"),
                            (axes[1], "horizon", f"horizon T, m1 = {curves['horizon']['m1']}")):
        c = curves[key]
        x = [r["x"] for r in c["rows"]]
        for field, fit_key, marker, col, name in (
                ("seconds", "fit_seconds", "o-", "C0", "total"),
                ("rollout_seconds", "fit_rollout_seconds", "s-", "C1", "rollouts")):
            y = [r[field] for r in c["rows"]]
            f = c[fit_key]
            ax.loglog(x, y, marker, color=col, label=f"{name} (exponent {f['exponent']:.2f})")
            _fit_line(ax, x, f, color=col)
        ax.loglog(x, [max(r["fit_seconds"], 1e-3) for r in c["rows"]], "^-", color="C2",
                  label="SVM fits")
        if key == "horizon":
            t = np.array(x, float)
            y0 = c["rows"][0]["seconds"]
            ax.loglog(t, y0 * t * (t + 1) / 2, ":", color="k", label="T(T+1)/2 theory")
        ax.set_xlabel(xlabel)
        _ticks(ax, x)
        ax.set_ylabel("wall seconds (one thread)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("PSDP training wall time (160 actions, 15 landmarks)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=str(ROOT / "benchmarks" / "scaling.json"), metavar="OUT")
    p.add_argument("--images", default=str(ROOT / "docs" / "images"), metavar="DIR")
    p.add_argument("--quick", action="store_true", help="fewer legs and smaller training runs")
    p.add_argument("--repeats", type=int, default=3,
                   help="timed runs per batch of legs and per training run, best kept "
                        "(default 3)")
    p.add_argument("--only", choices=["landmarks", "leglength", "training"], action="append",
                   help="run only these curves (repeatable)")
    args = p.parse_args(argv)
    only = set(args.only or ["landmarks", "leglength", "training"])

    def say(msg):
        sys.stderr.write(f"scaling: {msg}\n")

    base = load_config()
    scale = 0.25 if args.quick else 1.0
    out = {"command": "python benchmarks/scaling.py" + (" --quick" if args.quick else ""),
           "cpu_count": os.cpu_count(), "load_average_before": list(os.getloadavg())}
    t_all = time.perf_counter()
    rates = machine_rates(quick=True)
    out["machine"] = rates
    img = Path(args.images)
    img.mkdir(parents=True, exist_ok=True)
    if "landmarks" in only:
        out["landmarks"] = legs_curve(
            base, "world.landmarks", LANDMARKS,
            lambda n: int(scale * (3000 if n <= 20 else 1500 if n <= 40 else 1000)), rates,
            args.repeats, say)
        plot_legs(out["landmarks"], "landmarks in the 35 m world",
                  "Leg simulator against the landmark count (legs of 7 to 15 m)",
                  img / "bench_scaling_landmarks.png")
    if "leglength" in only:
        out["leg_length"] = legs_curve(
            base, "leg", LEG_LENGTHS, lambda L: int(scale * (3000 if L <= 12 else 1500)), rates,
            args.repeats, say)
        plot_legs(out["leg_length"], "leg length, m (mdp.min_leg = mdp.max_leg)",
                  "Leg simulator against the leg length (15 landmarks)",
                  img / "bench_scaling_leglength.png")
    if "training" in only:
        m1s = M1S[:3] if args.quick else M1S
        out["training"] = training_curves(base, m1s, HORIZONS, 25 if args.quick else 50, say,
                                          args.repeats)
        plot_training(out["training"], img / "bench_scaling_training.png")
    out["load_average_after"] = list(os.getloadavg())
    out["wall_seconds"] = time.perf_counter() - t_all
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    for key in ("landmarks", "leg_length"):
        if key in out:
            f = out[key]["fit_legs_per_second"]
            g = out[key]["fit_flops_per_leg"]
            u = out[key]["fit_legs_per_second_upper"]
            print(f"{key:<11} legs/s ~ x^{f['exponent']:.2f} (r2 {f['r2']:.3f}; upper half "
                  f"x^{u['exponent']:.2f}); flops/leg ~ x^{g['exponent']:.2f}")
    if "training" in out:
        tr = out["training"]
        print(f"training   wall ~ m1^{tr['m1']['fit_seconds']['exponent']:.2f} "
              f"(rollouts m1^{tr['m1']['fit_rollout_seconds']['exponent']:.2f}); "
              f"wall ~ T^{tr['horizon']['fit_seconds']['exponent']:.2f} (theory "
              f"T(T+1)/2 ~ T^{tr['horizon']['theory_exponent_T(T+1)/2']:.2f})")
    print(f"wrote {args.json} and the PNGs in {img} ({out['wall_seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
