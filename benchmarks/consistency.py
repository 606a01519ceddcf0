"""Filter consistency on the legs the engine runs: NEES at the end of a leg and over time.

    python benchmarks/consistency.py                 # writes docs/consistency.md and its figure
    python benchmarks/consistency.py --trials 100    # a quicker look (not for the doc)

For each filter variant (``filter.kind`` ekf / inekf, with and without
``filter.sense_at_start``), each regime (SPEC defaults, turning noisy, translation noisy) and
each controller (hand, the straightest spline, a wide spline), the same seeded one-leg trials
are driven through the compiled engine with the true start drawn from the filter's prior.
Reported per cell: mean end-of-leg pose NEES (3 dof; the 95% band of the mean of N consistent
trials is chi2(3N) / N), its median, the map NEES per dof over seen landmarks, the true squared
pose error and the trace the filter believes.  Then NIS of the MRCLAM replay per filter kind,
when ``../shared/data/mrclam`` is beside the repository.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from slampilot.config import Config
from slampilot.models.metrics import pose_nees
from slampilot.sim import BatchState, LegSimulator, Scenarios

ROOT = Path(__file__).resolve().parents[1]
REGIMES = {"default": {}, "turn-noisy": {"rot": 0.4, "trans": 0.01},
           "trans-noisy": {"rot": 0.02, "trans": 0.5}}
VARIANTS = {"ekf": ("ekf", False), "ekf + first look": ("ekf", True),
            "inekf": ("inekf", False), "inekf + first look": ("inekf", True)}


def controllers(cfg: Config) -> dict[str, int]:
    """hand (-1), the straightest spline (smallest tangents, no heading offset) and a wide one
    (largest tangents, +90 degrees)."""
    p = LegSimulator(cfg).action_params
    a = cfg.actions
    straight = int(np.nonzero((p[:, 0] == min(a.start_tangent)) & (p[:, 1] == 0.0)
                              & (p[:, 2] == min(a.arrival_tangent)))[0][0])
    wide = int(np.nonzero((p[:, 0] == max(a.start_tangent)) & np.isclose(p[:, 1], np.pi / 2)
                          & (p[:, 2] == max(a.arrival_tangent)))[0][0])
    return {"hand": -1, "straight spline": straight, "wide spline": wide}


def nees_over_time(out, steps: int) -> np.ndarray:
    """Mean pose NEES at steps 0 .. steps-1 over the legs still driving at that step."""
    T, E, C = out.true_path, out.est_path, out.pose_covs
    means = np.full(steps, np.nan)
    for k in range(steps):
        alive = out.steps >= k
        if alive.sum() < 10:
            break
        means[k] = float(pose_nees(T[alive, k], E[alive, k], C[alive, k]).mean())
    return means


def cell(cfg: Config, trials: int, seed: int, action: int, steps_plotted: int) -> dict:
    sim = LegSimulator(cfg)
    sc = Scenarios.sample(cfg, seed, trials, 1)
    state = BatchState.fresh(cfg, sc)
    out = sim.run(state, sc, 0, np.full(trials, action), record=True)
    m = state.metrics(sc, cfg.world.size)
    pn, mn = m["pose_nees"], m["map_nees"]
    return {"pose_nees_mean": float(pn.mean()), "pose_nees_median": float(np.median(pn)),
            "pose_nees_p99": float(np.quantile(pn, 0.99)),
            "map_nees_mean": float(np.nanmean(mn)), "pose_error_sq": float(m["pose_error_sq"].mean()),
            "pose_trace": float(m["pose_uncertainty"].mean()), "failed": int(out.failed.sum()),
            "mean_steps": float(out.steps.mean()),
            "nees_over_time": nees_over_time(out, steps_plotted).tolist()}


def replay_nis(data: Path) -> dict:
    from slampilot.realdata.replay import replay_mrclam

    out = {}
    for kind in ("ekf", "inekf"):
        rows = {}
        for robot in range(1, 6):
            r = replay_mrclam(data, robot, kind=kind)
            rows[str(robot)] = {"mean_nis": r.mean_nis, "updates": r.updates,
                                "median_error_m": r.median_error_m,
                                "landmarks_mapped": r.landmarks_mapped}
        out[kind] = rows
    return out


def band(trials: int, dof: int = 3) -> tuple[float, float]:
    return (chi2.ppf(0.025, dof * trials) / trials, chi2.ppf(0.975, dof * trials) / trials)


def figure(results: dict, trials: int, path: Path) -> None:
    from slampilot.plots import new_figure, save_figure

    fig, axes = new_figure((12.0, 7.5))
    fig.clf()
    regimes = list(REGIMES)
    names = list(next(iter(results.values()))["default"])
    axs = fig.subplots(len(regimes), len(names), sharex=True)
    lo, hi = band(trials)
    for i, reg in enumerate(regimes):
        for j, ctrl in enumerate(names):
            ax = axs[i, j]
            for var, res in results.items():
                y = np.array(res[reg][ctrl]["nees_over_time"], dtype=float)
                ax.plot(np.arange(len(y)), y, label=var, lw=1.2)
            ax.axhspan(lo, hi, color="0.85", zorder=0)
            ax.axhline(3.0, color="0.5", lw=0.6)
            ax.set_yscale("log")
            ax.set_ylim(1.0, 200.0)
            if i == 0:
                ax.set_title(ctrl, fontsize=9)
            if j == 0:
                ax.set_ylabel(f"{reg}\nmean pose NEES", fontsize=8)
            if i == len(regimes) - 1:
                ax.set_xlabel("time step (0.2 s)", fontsize=8)
    axs[0, 0].legend(fontsize=7, loc="upper right")
    fig.suptitle(f"Pose NEES over a leg, mean of {trials} trials (grey: 95% band of a consistent "
                 f"filter's mean, chi2(3N)/N)", fontsize=10)
    save_figure(fig, path)


def report(results: dict, nis: dict | None, trials: int, seed: int, seconds: float) -> str:
    lo, hi = band(trials)
    lines = ["# Filter consistency", "",
             f"Made by `python benchmarks/consistency.py` ({trials} one-leg trials per cell, seed "
             f"{seed}, true start drawn from the filter's prior, {seconds:.0f} s). A consistent "
             f"filter's end-of-leg pose NEES averages 3; the 95% band of the mean of {trials} "
             f"trials is [{lo:.2f}, {hi:.2f}]. Map NEES is per degree of freedom over the seen "
             "landmarks (consistent: 1). `pose err^2` is the true squared pose error, `trace` the "
             "filter's belief of it.", ""]
    names = list(next(iter(results.values()))["default"])
    for reg, over in REGIMES.items():
        label = ", ".join(f"noise.{k}={v}" for k, v in over.items()) or "SPEC defaults"
        lines += [f"## {reg} ({label})", "",
                  "| variant | " + " | ".join(names) + " |",
                  "| --- | " + " | ".join("---" for _ in names) + " |"]
        for var, res in results.items():
            cells = []
            for c in names:
                d = res[reg][c]
                cells.append(f"NEES {d['pose_nees_mean']:.2f} (median {d['pose_nees_median']:.2f}), "
                             f"map {d['map_nees_mean']:.2f}; err^2 {d['pose_error_sq']:.4f} / "
                             f"trace {d['pose_trace']:.4f}")
            lines.append(f"| {var} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["![Pose NEES over time](images/consistency_nees.png)", ""]
    d = results["inekf + first look"]["default"]
    e = results["ekf"]["default"]["hand"]
    t = results["inekf + first look"]["turn-noisy"]["hand"]
    lines += [
        "## What the numbers say", "",
        f"- **The textbook EKF is overconfident where the engine drives.** At SPEC defaults its "
        f"end-of-leg pose NEES is {e['pose_nees_mean']:.2f} for the hand controller, whose "
        f"true squared pose error ({e['pose_error_sq']:.3f}) is "
        f"{e['pose_error_sq'] / e['pose_trace']:.1f} times the trace it believes "
        f"({e['pose_trace']:.3f}).",
        "- **Why.** The motion model moves, then turns, so a point turn's prediction is exact; "
        "the damage is done before the first landmark: a fresh filter used to take its first "
        "measurement only after the first command, a full-rate turn whose heading noise "
        "(0.2 x 0.4 rad per step) every landmark then inherits as a shared rotation of the map. "
        "A Gaussian in these coordinates can hold that rotation only as its tangent, so the map "
        "is stretched where it should be turned, while ranges pin its shape to 1-2 cm.",
        "- **The fix, measured.** A first look from the start pose before moving "
        "(`filter.sense_at_start`) removes the un-anchored turn; the right-invariant update "
        "(`filter.kind = \"inekf\"`) moves every position with the heading correction and "
        "re-anchors the covariance, removing the update's own inconsistency (the textbook "
        "update's spurious information along the unobservable rotation). Together, at SPEC "
        f"defaults: hand {d['hand']['pose_nees_mean']:.2f}, straight spline "
        f"{d['straight spline']['pose_nees_mean']:.2f}, wide spline "
        f"{d['wide spline']['pose_nees_mean']:.2f} (map NEES "
        f"{d['hand']['map_nees_mean']:.2f}, {d['straight spline']['map_nees_mean']:.2f}, "
        f"{d['wide spline']['map_nees_mean']:.2f}): within 1.5x the dof, and the trace now "
        "bounds the true error instead of understating it. Both are the defaults.",
        "- **What is left.** The turn-noisy regime is not consistent with any kind (hand "
        f"{t['pose_nees_mean']:.1f}, median {t['pose_nees_median']:.2f}): the mean is carried "
        "by the trials with no landmark in range at the start, whose heading after a turn of "
        "up to pi at 0.4 rad/rad of noise is a banana no Gaussian holds; trials that see a "
        "landmark from the start are consistent. Candidates measured and rejected on the same "
        "trials (`benchmarks/consistency_candidates/`, run against 0.1.0): an iterated update (worse: hand 17), "
        "sub-stepping the prediction (no change for point turns: their prediction is exact), "
        "first-estimates Jacobians (rare divergent trials, mean 38), inflating the turning "
        "noise (worse); a sigma-point prediction of the pose helped the un-anchored turn-noisy "
        "trials (hand 45 to 19) but not the defaults, and is not built.",
        "- **Cost.** `slampilot bench` times the default filter against the textbook one on the "
        "same legs (the `filters` line); see `docs/benchmarks.md`.",
        "- **Reward.** Training can use the filter's trace (the paper; `mdp.reward = "
        "\"trace\"`, the default) or the true squared pose error the simulator knows "
        "(`mdp.reward = \"true_error\"`, which no overconfident filter can game). With the "
        "consistent filter the trace is the better teacher: one-step policies (m1 = 400) "
        "judged on the same 180 trials by `bash benchmarks/reward_choice.sh` end with a true "
        "squared pose error of 0.104 (trace-trained) against 0.150 (true-error-trained; hand "
        "0.291), and beat hand on it in 61% against 58% of trials: a single roll-out's true "
        "error is a noisy label, the trace its expectation under a filter that is now honest.",
        ""]
    if nis is not None:
        lines += ["## MRCLAM replay: normalised innovation squared", "",
                  "Mean NIS of the accepted re-sightings (2 dof; a consistent filter averages 2) "
                  "and the map's median error, per robot, with the replay's default noise "
                  "(`slampilot replay mrclam ... --robot N`).", "",
                  "| kind | " + " | ".join(f"robot {r}" for r in range(1, 6)) + " |",
                  "| --- |" + " --- |" * 5]
        for kind, rows in nis.items():
            lines.append(f"| {kind} | " + " | ".join(
                f"NIS {rows[str(r)]['mean_nis']:.2f}, {rows[str(r)]['median_error_m']:.3f} m, "
                f"{rows[str(r)]['landmarks_mapped']}/15" for r in range(1, 6)) + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="Filter consistency study.")
    p.add_argument("--trials", type=int, default=400)
    p.add_argument("--seed", type=int, default=4242)
    p.add_argument("--steps", type=int, default=80, help="steps of NEES over time plotted")
    p.add_argument("--out", default=str(ROOT / "docs" / "consistency.md"))
    p.add_argument("--json", default=str(ROOT / "benchmarks" / "results" / "consistency.json"))
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    base = Config()
    results = {}
    for var, (kind, look) in VARIANTS.items():
        results[var] = {}
        for reg, over in REGIMES.items():
            cfg = base.replace(filter={"kind": kind, "sense_at_start": look}, noise=over)
            results[var][reg] = {name: cell(cfg, args.trials, args.seed, a, args.steps)
                                 for name, a in controllers(cfg).items()}
            sys.stderr.write(f"{var:20s} {reg:12s} " + "  ".join(
                f"{n}: {d['pose_nees_mean']:.2f}" for n, d in results[var][reg].items()) + "\n")
    data = ROOT.parent / "shared" / "data" / "mrclam" / "MRCLAM_Dataset1"
    nis = replay_nis(data) if data.is_dir() else None
    seconds = time.perf_counter() - t0
    out = Path(args.out)
    figure(results, args.trials, out.parent / "images" / "consistency_nees.png")
    out.write_text(report(results, nis, args.trials, args.seed, seconds))
    Path(args.json).write_text(json.dumps({"trials": args.trials, "seed": args.seed,
                                           "results": results, "replay_nis": nis}, indent=1))
    sys.stdout.write(out.read_text())
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
