"""Does ``fit-noise`` find the noise that made a log, and do its checks hold where the model is
right?  Logs simulated with known noise, fitted as ``slampilot fit-noise`` fits a real one.

    python benchmarks/noise_fit_coverage.py [--logs 40] [--bootstrap 20] [--workers 2]
                                            [--interval sandwich] [--json OUT]
                                            [--latency SECONDS] [--jitter FRACTION]
                                            [--between-stamps]
    python benchmarks/noise_fit_coverage.py --analyse RUN.json


Each log (``slampilot.realdata.simulated.simulate_log``, 900 s, its own seed from
``--seed``) has motion and sensor noise drawn from exactly the model the fit assumes, with no
cross terms and, unless ``--latency``, no latency (``--jitter``: odometry stamps at
irregular periods, ``dt`` times ``1 +- jitter``, as a real robot's; ``--between-stamps``:
each batch of sightings taken at a random moment between two stamps, as a camera on its own
clock, not on a stamp).  It is fitted with the command's defaults (the first 70% of the log,
100 segments, cross terms and latency tested and kept only when identified) and judged:

* each estimate against the truth, and how often its 95% interval (``--interval``, default
  sandwich here; the command's default is the log-normal bootstrap) holds the truth;
* how often the cross terms and the latency are (wrongly) identified: the tests are at 95%, so
  about 5% of the logs (with ``--latency``, how often the latency is found, and its interval
  judged as the others');
* the held-out check of ``fit-noise``: how often the mean NIS of the last 30% lies in its 95%
  band (chi2(2n)/n), with the fitted noise and with the true noise.

The fractions come with Wilson 95% intervals.  From what each fit keeps in the JSON (its
curvature's covariance and information, its ``--bootstrap`` replicates) it then compares every
kind of interval ``fit-noise`` can report on the same logs: sandwich, hessian, and log-normal
and percentile from the first 20, 30 and all of the replicates; and it sets each kind's spread
beside the spread of the estimates over the logs (what an interval should find).
``--analyse RUN.json`` does only that, for a run recorded before.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np

PARAMS = ("trans", "rot", "range_std", "bearing_std")


def params_of(result: dict) -> tuple[str, ...]:
    """The parameters a run judges: the four, and the latency where its logs have one."""
    return PARAMS + (("latency",) if result.get("latency") else ())


def _held(interval, truth: float) -> bool:
    """Whether an interval holds the truth; a missing one (a parameter the fit did not keep
    or left at its bound) does not."""
    return interval is not None and interval[0] <= truth <= interval[1]


def fit_one(seed_seq: np.random.SeedSequence, bootstrap: int, segments: int,
            seconds: float, interval: str = "log-normal", latency: float = 0.0,
            jitter: float = 0.0, between_stamps: bool = False) -> dict:
    """Simulate one log from ``seed_seq`` and fit it; the record the report reads."""
    from slampilot.realdata.noisefit import PARAMS as FIT_PARAMS
    from slampilot.realdata.noisefit import fit_noise, heldout_check
    from slampilot.realdata.simulated import DEFAULT_NOISE, simulate_log

    log_rng, fit_rng = (np.random.default_rng(s) for s in seed_seq.spawn(2))
    log = simulate_log(log_rng, seconds=seconds, latency=latency, jitter=jitter,
                       between_stamps=between_stamps)
    fit = fit_noise(log, bootstrap=bootstrap, segments=segments, rng=fit_rng, interval=interval)
    covariance = None if fit.covariance is None else fit.covariance.tolist()
    information = None if fit.information is None else fit.information.tolist()
    true_check = heldout_check(log, DEFAULT_NOISE, fit.step_s, fit.fit_until, latency=latency)
    intervals = {k: fit.intervals.get(k) for k in PARAMS}
    intervals["latency"] = fit.latency_interval
    return {"values": {**{k: float(v) for k, v in fit.values.items()},
                       "latency": float(fit.latency)},
            "intervals": {k: None if v is None else [float(x) for x in v]
                          for k, v in intervals.items()},
            "cross_terms_identified": bool(fit.cross_terms["identified"]),
            "latency_identified": bool(fit.latency_test.get("identified")),
            "heldout_fitted": fit.heldout, "heldout_true": true_check,
            # The bootstrap's columns are the fit's parameters, then the latency.
            "replicates": {**{k: fit.replicates[:, FIT_PARAMS.index(k)].tolist()
                              for k in PARAMS}, "latency": fit.replicates[:, -1].tolist()},
            # The sandwich's covariance (whatever --interval) and the information of the free
            # parameters (``free``: logarithms of the coefficients, the latency).
            "free": list(fit.free), "covariance": covariance, "information": information,
            "runtime_s": fit.runtime_s}


def _curvature_sds(rec: dict) -> dict | None:
    """Per parameter, the sandwich's and the information's sd of its logarithm (None: the
    fit kept no curvature)."""
    if rec.get("covariance") is None or rec.get("information") is None:
        return None
    sand = np.sqrt(np.diag(np.array(rec["covariance"])))
    hess = np.sqrt(np.diag(np.linalg.inv(np.array(rec["information"]))))
    return {n: (float(a), float(b)) for n, a, b in zip(rec["free"], sand, hess)}


def compare_intervals(result: dict) -> dict:
    """Coverage of every interval kind on the same logs, from what each fit recorded: the
    sandwich and hessian intervals from its curvature, the log-normal and percentile ones from
    the first 20, 30 and all of its replicates; and each kind's median sd (in logarithms) over
    the estimates' sd across the logs; printed and returned."""
    from slampilot.realdata.noisefit import (LATENCY_BOUNDS, bootstrap_interval,
                                             curvature_interval)

    recs = result["records"]
    params = params_of(result)
    if not all("replicates" in r for r in recs):
        raise SystemExit("noise_fit_coverage: this run recorded no replicates (made before "
                         "they were kept); rerun it")
    n_reps = min(len(r["replicates"][PARAMS[0]]) for r in recs)
    sizes = sorted({b for b in (20, 30) if b < n_reps} | {n_reps}) if n_reps > 1 else []
    curv = [_curvature_sds(r) for r in recs]
    # A fit without a curvature (no interior maximum) gives no curvature interval: not held.
    has_curv = any(c is not None for c in curv)
    # The latency is judged in seconds, not on a logarithm (it may be 0 or negative).
    scale = {k: (lambda x: np.asarray(x, dtype=float)) if k == "latency" else np.log
             for k in params}
    bounds = {k: LATENCY_BOUNDS if k == "latency" else None for k in params}
    columns = (["sandwich", "hessian"] if has_curv else []) + \
        [f"{kind} B={b}" for b in sizes for kind in ("log-normal", "percentile")]
    out: dict = {"replicates": sizes, "columns": columns, "parameters": {}}
    print(f"\ninterval kinds on the same {len(recs)} logs: how often each holds the truth; "
          f"its median sd over the estimates' sd across the logs")
    print(f"{'parameter':<14}" + "".join(f"{c:>22}" for c in columns))
    totals = {c: 0 for c in columns}
    for k in params:
        truth = result["truth"][k]
        est = np.array([r["values"][k] for r in recs])
        sd_logs = float(scale[k](est).std(ddof=1))
        held = {c: 0 for c in columns}
        sds = {c: [] for c in columns}
        log_scale = k != "latency"
        for i, (e, r) in enumerate(zip(est, recs)):
            # A parameter left at its bound has no curvature interval, and a latency the fit
            # did not keep (not identified) no replicates either: neither is held.
            kept = k != "latency" or r["latency_identified"]
            if has_curv:
                for j, c in enumerate(("sandwich", "hessian")):
                    if curv[i] is None or k not in curv[i]:
                        continue
                    sd = curv[i][k][j]
                    held[c] += _held(curvature_interval(e, sd, log_scale, bounds[k]), truth)
                    sds[c].append(sd)
            if not kept and k == "latency":
                continue
            reps = np.array(r["replicates"][k][:n_reps])
            for b in sizes:
                for kind in ("log-normal", "percentile"):
                    iv = bootstrap_interval(e, reps[:b], kind, log_scale, bounds[k])
                    held[f"{kind} B={b}"] += _held(iv, truth)
                    sds[f"{kind} B={b}"].append(float(scale[k](reps[:b]).std(ddof=1)))
        row = {c: {"held": held[c], "sd_ratio": float(np.median(sds[c])) / sd_logs
                   if sds[c] else None} for c in columns}
        out["parameters"][k] = row
        for c in columns:
            totals[c] += held[c]
        cells = [f"{held[c]}/{len(recs)} ("
                 + ("-" if row[c]["sd_ratio"] is None else f"{row[c]['sd_ratio']:.2f}") + ")"
                 for c in columns]
        print(f"{k:<14}" + "".join(f"{c:>22}" for c in cells))
    out["totals"] = {c: {"held": totals[c], "of": len(recs) * len(params)} for c in columns}
    print(f"{'all':<14}" + "".join(f"{f'{totals[c]}/{len(recs) * len(params)}':>22}"
                                   for c in columns))
    # A log whose fit kept a cross term or a latency that is not there has another model's
    # estimates; the spread over the logs without them is the one an interval should match.
    with_latency = "latency" in params
    plain = [r for r in recs if not r["cross_terms_identified"]
             and r["latency_identified"] == with_latency]
    print(f"\nthe estimates' sd (in logarithms; the latency's in s) over all {len(recs)} logs / "
          f"over the {len(plain)} whose fit kept no cross term and "
          + ("kept the latency" if with_latency else "no latency")
          + (", and the information's median sd over the latter" if has_curv else ""))
    out["spread"] = {}
    for k in params:
        sd_all = float(scale[k]([r["values"][k] for r in recs]).std(ddof=1))
        sd_plain = float(scale[k]([r["values"][k] for r in plain]).std(ddof=1))
        row = {"all": sd_all, "plain": sd_plain}
        line = f"{k:<14}{sd_all:>10.4f} / {sd_plain:.4f}"
        hess_sds = [c[k][1] for c in map(_curvature_sds, plain) if c is not None and k in c]
        if has_curv and hess_sds:
            hess = float(np.median(hess_sds))
            row["hessian_plain"] = hess
            line += f"   information {hess:.4f} ({hess / sd_plain:.2f} of the spread)"
        out["spread"][k] = row
        print(line)
    return out


def wilson(k: int, n: int) -> tuple[float, float]:
    from slampilot.evaluation.statistics import wilson_interval

    return tuple(float(x) for x in wilson_interval(k, n))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--logs", type=int, default=40)
    p.add_argument("--bootstrap", type=int, default=20)
    p.add_argument("--segments", type=int, default=100)
    p.add_argument("--seconds", type=float, default=900.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--interval", choices=["sandwich", "hessian", "log-normal", "percentile"],
                   default="sandwich",
                   help="the fits' interval kind (fit-noise --interval; default sandwich)")
    p.add_argument("--latency", type=float, default=0.0, metavar="SECONDS",
                   help="each sighting stamped this late (default 0: none)")
    p.add_argument("--jitter", type=float, default=0.0, metavar="FRACTION",
                   help="odometry periods dt times 1 +- FRACTION (default 0: regular)")
    p.add_argument("--between-stamps", action="store_true",
                   help="sightings taken between odometry stamps, not on them")
    p.add_argument("--json", default=None, metavar="OUT")
    p.add_argument("--analyse", default=None, metavar="RUN.json",
                   help="compare the interval kinds on a recorded run's replicates, run nothing")
    args = p.parse_args(argv)
    if args.analyse:
        import json

        with open(args.analyse) as f:
            compare_intervals(json.load(f))
        return 0
    if args.logs < 1 or args.workers < 1 or args.bootstrap < 0:
        p.error("--logs and --workers must be >= 1, --bootstrap >= 0")
    if not 0.0 <= args.jitter < 1.0:
        p.error(f"--jitter must be in [0, 1), got {args.jitter}")
    if not 0.0 <= args.latency <= 0.5:
        p.error(f"--latency must be in [0, 0.5] s, got {args.latency}")
    from slampilot.fileio import check_outputs
    from slampilot.realdata.simulated import DEFAULT_NOISE

    check_outputs({"json": args.json})
    from compare_engines import finish

    seeds = np.random.SeedSequence(args.seed).spawn(args.logs)
    t0 = time.perf_counter()
    result = {"logs": args.logs, "bootstrap": args.bootstrap, "interval": args.interval,
              "segments": args.segments,
              "seconds": args.seconds, "seed": args.seed,
              "latency": args.latency, "jitter": args.jitter,
              "between_stamps": args.between_stamps,
              "truth": {**DEFAULT_NOISE, "latency": args.latency},
              "load_before": os.getloadavg()[0]}
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as ex:
        recs = list(ex.map(fit_one, seeds, [args.bootstrap] * args.logs,
                           [args.segments] * args.logs, [args.seconds] * args.logs,
                           [args.interval] * args.logs, [args.latency] * args.logs,
                           [args.jitter] * args.logs, [args.between_stamps] * args.logs))
    result["wall_s"] = time.perf_counter() - t0
    result["records"] = recs
    n = len(recs)
    summary = {}
    print(f"{n} simulated logs of {args.seconds:g} s, fitted with {args.bootstrap} bootstrap "
          f"replicates over {args.segments} segments, {args.interval} intervals; truth "
          f"{result['truth']}" + (f", jitter {args.jitter:g}" if args.jitter else "")
          + (", sightings between the stamps" if args.between_stamps else "") + "\n")
    print(f"{'parameter':<14}{'truth':>8}{'median est.':>13}{'est./truth 5-95%':>20}"
          f"{'interval holds truth':>28}{'median width / truth':>22}")
    for k in params_of(result):
        est = np.array([r["values"][k] for r in recs])
        iv = np.array([[np.nan, np.nan] if r["intervals"][k] is None else r["intervals"][k]
                       for r in recs])
        truth = result["truth"][k]
        held = sum(_held(r["intervals"][k], truth) for r in recs)
        lo, hi = wilson(held, n)
        ratio = est / truth
        summary[k] = {"median_estimate": float(np.median(est)),
                      "ratio_5_95": [float(np.percentile(ratio, 5)),
                                     float(np.percentile(ratio, 95))],
                      "covered": held, "coverage_wilson": [lo, hi],
                      # over the fits that gave an interval
                      "median_width_over_truth": float(np.nanmedian((iv[:, 1] - iv[:, 0])
                                                                    / truth))}
        spread = "{:.3f}-{:.3f}".format(*summary[k]["ratio_5_95"])
        holds = f"{held}/{n} [{lo:.2f}, {hi:.2f}]"
        print(f"{k:<14}{truth:>8g}{np.median(est):>13.4g}{spread:>20}{holds:>28}"
              f"{summary[k]['median_width_over_truth']:>22.3f}")
    print()
    latency_name = (f"latency identified (in every log: {args.latency:g} s)" if args.latency
                    else "latency identified (none in the logs)")
    for name, key in (("cross terms identified (none in the logs)", "cross_terms_identified"),
                      (latency_name, "latency_identified")):
        k = sum(r[key] for r in recs)
        lo, hi = wilson(k, n)
        summary[key] = {"count": k, "wilson": [lo, hi]}
        print(f"{name:<48}{k}/{n} [{lo:.2f}, {hi:.2f}]")
    for name, key in (("held-out mean NIS in its 95% band, fitted noise", "heldout_fitted"),
                      ("held-out mean NIS in its 95% band, true noise", "heldout_true")):
        k = sum(bool(r[key]["inside"]) for r in recs)
        means = np.array([r[key]["mean_nis"] for r in recs])
        lo, hi = wilson(k, n)
        summary[key] = {"inside": k, "wilson": [lo, hi],
                        "mean_nis_median": float(np.median(means)),
                        "mean_nis_5_95": [float(np.percentile(means, 5)),
                                          float(np.percentile(means, 95))]}
        print(f"{name:<48}{k}/{n} [{lo:.2f}, {hi:.2f}]; mean NIS median {np.median(means):.3f}, "
              f"5-95% {np.percentile(means, 5):.3f}-{np.percentile(means, 95):.3f}")
    result["summary"] = summary
    result["interval_kinds"] = compare_intervals(result)
    print(f"\n{result['wall_s']:.0f} s on {args.workers} worker processes")
    return finish(result, args.json)


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
