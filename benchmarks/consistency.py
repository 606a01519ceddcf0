"""Filter consistency on the legs the engine runs: NEES at the end of a leg and over time.

    python benchmarks/consistency.py                 # writes docs/consistency.md and its figure
    python benchmarks/consistency.py --trials 100    # a quicker look (not for the doc)

For each filter variant (``filter.kind`` ekf / inekf, with and without
``filter.sense_at_start``), each regime (SPEC defaults, turning noisy, translation noisy) and
each controller (hand, the straightest spline, a wide spline), the same seeded one-leg trials
are driven through the compiled engine with the true start drawn from the filter's prior.
Reported per cell: mean end-of-leg pose NEES (3 dof; the 95% band of the mean of N consistent
trials is chi2(3N) / N), its median, the map NEES per dof over seen landmarks, the true squared
pose error and the trace the filter believes.  Then the default filter over several legs of the
same trials (``--legs``, ``--leg-trials``): medians, tail shares and the trials that kept a
landmark in range against the others.  Then NIS of the MRCLAM replay per filter kind, when
``../shared/data/mrclam`` is beside the repository.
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
from slampilot.models.sensor import RangeBearingSensor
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


LEG_SEEDS = (20261216, 99, 7)


def driven_legs(cfg: Config, action: int, seed: int, trials: int, legs: int):
    """Drive ``legs`` legs of the same seeded trials with ``action``; after each, yield the
    recorded outcome, the state, the scenarios and each trial's steps out of sight so far (no
    landmark in range of the true pose, ``cfg``'s sensor range with no blind zone)."""
    sim = LegSimulator(cfg)
    s = cfg.sensor  # the in-sight test counts range and view, not the blind zone
    sensor = RangeBearingSensor(s.max_range, s.fov_deg, s.range_std, s.bearing_std)
    sc = Scenarios.sample(cfg, seed, trials, legs)
    state = BatchState.fresh(cfg, sc)
    dark = np.zeros(trials, dtype=np.int64)
    for leg in range(legs):
        out = sim.run(state, sc, leg, np.full(trials, action), record=True)
        dark += out.steps_out_of_sight(sc.landmarks, sensor)
        yield out, state, sc, dark


def by_leg(trials: int, legs: int) -> dict:
    """The default filter after each of ``legs`` legs of the same trials (hand, straight
    spline; seeds ``LEG_SEEDS``): the statistics of all trials, and of the trials that kept a
    landmark in range at every step so far against those that did not."""
    cfg = Config()
    q95, q99 = chi2.ppf([0.95, 0.99], 3)
    out = {}
    for name, action in list(controllers(cfg).items())[:2]:
        out[name] = {}
        for seed in LEG_SEEDS:
            rows = []
            for o, state, sc, dark in driven_legs(cfg, action, seed, trials, legs):
                m = state.metrics(sc, cfg.world.size)
                e, lit = m["pose_nees"], dark == 0
                top = np.sort(e)[::-1][:max(trials // 100, 1)]
                rows.append({
                    "failed": int(o.failed.sum()), "mean": float(e.mean()),
                    "median": float(np.median(e)), "above_q95": float((e > q95).mean()),
                    "above_q99": float((e > q99).mean()),
                    "map_median": float(np.nanmedian(m["map_nees"])),
                    "map_mean": float(np.nanmean(m["map_nees"])),
                    "top_1pc_share": float(top.sum() / e.sum()),
                    "in_sight": float(lit.mean()),
                    "in_sight_mean": float(e[lit].mean()),
                    "in_sight_above_q95": float((e[lit] > q95).mean()),
                    "out_of_sight_mean": float(e[~lit].mean()) if (~lit).any() else None,
                    "out_of_sight_above_q95":
                        float((e[~lit] > q95).mean()) if (~lit).any() else None})
            out[name][str(seed)] = rows
    return out


CLOSE_SEEDS = (99, 6, 3)


def close_passes(trials: int, legs: int) -> dict:
    """What moves the in-sight trials' mean: hand legs on ``CLOSE_SEEDS``, the sensor as it is
    and with ``sensor.min_range = 1`` (no landmark measured nearer than 1 m).  Per run: the
    in-sight trials' mean and median NEES, the largest in-sight NEES and how near its path came
    to a landmark, and the mean without the five largest."""
    out = {}
    for min_range in (0.0, 1.0):
        cfg = Config().replace(sensor={"min_range": min_range})
        for seed in CLOSE_SEEDS:
            nearest = np.full(trials, np.inf)
            for o, state, sc, dark in driven_legs(cfg, -1, seed, trials, legs):
                for lo in range(0, trials, 200):
                    p = o.true_path[lo:lo + 200, 1:, None, :2]
                    d = np.sqrt(((p - sc.landmarks[lo:lo + 200, None]) ** 2).sum(-1))
                    valid = (np.arange(d.shape[1]) < o.steps[lo:lo + 200, None])[..., None]
                    nearest[lo:lo + 200] = np.minimum(
                        nearest[lo:lo + 200], np.where(valid, d, np.inf).min(axis=(1, 2)))
            e = state.metrics(sc, cfg.world.size)["pose_nees"]
            lit = dark == 0
            worst = int(np.argmax(np.where(lit, e, -np.inf)))
            out[f"{min_range:g}/{seed}"] = {
                "min_range": min_range, "seed": seed, "in_sight_mean": float(e[lit].mean()),
                "in_sight_median": float(np.median(e[lit])), "worst": float(e[worst]),
                "worst_nearest_m": float(nearest[worst]),
                "in_sight_mean_without_top5": float(np.sort(e[lit])[:-5].mean())}
    return out


def band(trials: int, dof: int = 3) -> tuple[float, float]:
    return (chi2.ppf(0.025, dof * trials) / trials, chi2.ppf(0.975, dof * trials) / trials)


def figure(results: dict, trials: int, path: Path) -> None:
    from slampilot.drawing import new_figure, save_figure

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


def legs_section(legs: dict, close: dict) -> list[str]:
    ctrls = {k: v for k, v in legs.items() if k != "trials"}
    n_legs = len(next(iter(next(iter(ctrls.values())).values())))
    lines = ["## Over several legs", "",
             f"The tables above are one leg of a fresh filter. Later legs start from filters "
             f"that carry a map: the default filter after legs 1 to {n_legs} of the same "
             f"{legs['trials']} trials (seeds {', '.join(map(str, LEG_SEEDS))}; "
             f"`python benchmarks/consistency.py`, the same run). Per leg: mean and median "
             "pose NEES (chi-square(3): 3 and 2.37), the share past the chi-square(3) 95% and "
             "99% points (5% and 1%), the share of the NEES sum in the top 1% of trials, the "
             "map NEES median (per dof; about 0.93-1 for a consistent filter at these map "
             "sizes), and the trials that kept a landmark in range at every step so far "
             "('in sight', their mean NEES and tail share) against the others.", "",
             "| controller | seed | leg | mean | median | > 95% pt | > 99% pt | top 1% of sum "
             "| map median | in sight | in sight: mean, > 95% pt | out of sight: mean, > 95% pt |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name, seeds in ctrls.items():
        for seed, rows in seeds.items():
            for leg, r in enumerate(rows, start=1):
                oos = ("-" if r["out_of_sight_mean"] is None else
                       f"{r['out_of_sight_mean']:.2f}, {r['out_of_sight_above_q95']:.1%}")
                lines.append(
                    f"| {name} | {seed} | {leg} | {r['mean']:.2f} | {r['median']:.2f} | "
                    f"{r['above_q95']:.1%} | {r['above_q99']:.1%} | {r['top_1pc_share']:.0%} | "
                    f"{r['map_median']:.2f} | {r['in_sight']:.0%} | {r['in_sight_mean']:.2f}, "
                    f"{r['in_sight_above_q95']:.1%} | {oos} |")
    rows = [r for seeds in ctrls.values() for rs in seeds.values() for r in rs]
    last = [rs[-1] for seeds in ctrls.values() for rs in seeds.values()]
    lines += [
        "",
        f"- **The bulk holds, the mean does not.** Over every leg, controller and seed the "
        f"median stays at {min(r['median'] for r in rows):.2f}-"
        f"{max(r['median'] for r in rows):.2f}, the share past the 95% point at "
        f"{min(r['above_q95'] for r in rows):.1%}-{max(r['above_q95'] for r in rows):.1%} "
        f"and past the 99% point at {min(r['above_q99'] for r in rows):.1%}-"
        f"{max(r['above_q99'] for r in rows):.1%}, and the map median at "
        f"{min(r['map_median'] for r in rows):.2f}-{max(r['map_median'] for r in rows):.2f}; "
        f"the mean over all trials reaches {min(r['mean'] for r in last):.2f}-"
        f"{max(r['mean'] for r in last):.2f} after leg {n_legs}, with "
        f"{min(r['top_1pc_share'] for r in last):.0%}-{max(r['top_1pc_share'] for r in last):.0%}"
        f" of the NEES sum in the top 1% of trials.",
        f"- **Where the tail lives.** After leg {n_legs}, the trials that kept a landmark in "
        f"range at every step ({min(r['in_sight'] for r in last):.0%}-"
        f"{max(r['in_sight'] for r in last):.0%} of them) are "
        f"{min(r['in_sight_above_q95'] for r in last):.1%}-"
        f"{max(r['in_sight_above_q95'] for r in last):.1%} past the 95% point; the others, which "
        f"dead-reckoned for a step or more, {min(r['out_of_sight_above_q95'] for r in last):.1%}-"
        f"{max(r['out_of_sight_above_q95'] for r in last):.1%}: a heading dead-reckoned out of "
        "range of every landmark is a banana no Gaussian holds, the limitation the turn-noisy "
        "regime shows in one leg.",
        f"- **What moves the in-sight mean.** Single trials still do. Hand legs on seeds "
        f"{', '.join(map(str, CLOSE_SEEDS))} (the same run): the in-sight mean is "
        + ", ".join(f"{close[f'0/{sd}']['in_sight_mean']:.2f}" for sd in CLOSE_SEEDS)
        + " (without the five largest "
        + ", ".join(f"{close[f'0/{sd}']['in_sight_mean_without_top5']:.2f}" for sd in CLOSE_SEEDS)
        + "), and the largest in-sight NEES of each ("
        + ", ".join(f"{close[f'0/{sd}']['worst']:.0f}" for sd in CLOSE_SEEDS)
        + ") is a trial whose path came within "
        + ", ".join(f"{close[f'0/{sd}']['worst_nearest_m']:.2f}" for sd in CLOSE_SEEDS)
        + " m of a landmark, where the range's linearisation fails; with `sensor.min_range = 1` "
        "the in-sight mean is "
        + ", ".join(f"{close[f'1/{sd}']['in_sight_mean']:.2f}" for sd in CLOSE_SEEDS)
        + " and the largest "
        + ", ".join(f"{close[f'1/{sd}']['worst']:.0f}" for sd in CLOSE_SEEDS)
        + ". So `tests/sim/test_consistency.py` checks medians and tail shares on legs 1-4, "
        "not means.",
        "- **Power.** On the one-leg trials a filter that assumes the sensor's std 30% too small "
        "or too large moves the map NEES median to about 1.4 or 0.66 "
        "(`test_the_checks_catch_a_sensor_std_30_percent_off`); a motion std 30% off moves the "
        "end-of-leg pose NEES little (the re-sightings hold the pose) and is caught by the NIS "
        "of the Monte-Carlo runs of `tests/models/test_ekf.py` instead, for both filter kinds.",
        ""]
    return lines


def report(results: dict, nis: dict | None, trials: int, seed: int, seconds: float,
           legs: dict | None = None, close: dict | None = None) -> str:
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
    if legs is not None:
        lines += legs_section(legs, close)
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
    p.add_argument("--legs", type=int, default=4, help="legs of the several-leg study")
    p.add_argument("--leg-trials", type=int, default=1500,
                   help="trials per controller and seed of the several-leg study")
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
    legs = {"trials": args.leg_trials, **by_leg(args.leg_trials, args.legs)}
    close = close_passes(args.leg_trials, args.legs)
    data = ROOT.parent / "shared" / "data" / "mrclam" / "MRCLAM_Dataset1"
    nis = replay_nis(data) if data.is_dir() else None
    seconds = time.perf_counter() - t0
    out = Path(args.out)
    figure(results, args.trials, out.parent / "images" / "consistency_nees.png")
    out.write_text(report(results, nis, args.trials, args.seed, seconds, legs, close))
    Path(args.json).write_text(json.dumps({"trials": args.trials, "seed": args.seed,
                                           "results": results, "by_leg": legs,
                                           "close_passes": close,
                                           "replay_nis": nis}, indent=1))
    sys.stdout.write(out.read_text())
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
