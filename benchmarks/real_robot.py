"""A real robot's noise, then a policy trained for it: regenerates docs/real-robot.md.

    python benchmarks/real_robot.py            # the doc, its figures, benchmarks/results/real_robot.json
    python benchmarks/real_robot.py --quick    # smaller m1 and fewer trials (not for the doc)
    python benchmarks/real_robot.py --checks-only   # step 2 again from the saved fits (seconds)
    python benchmarks/real_robot.py --render-only   # the doc from the saved results

Needs ``../shared/data/mrclam/MRCLAM_Dataset1`` beside the repository.  Every step is a
``slampilot`` command (run in a subprocess, as a user would) except the map comparison and the
wrong-noise check, which call the library:

1. ``fit-noise`` on robots 1-5 (robot 1's fit written as a config fragment), per 0.2 s step;
2. per robot: held-out NIS with the fit and with badly wrong noise, the innovations' shape (by
   tenth of the log, by range, standing still against moving), and the replay's median
   landmark error with the fit, with SPEC's defaults and with the replay's own defaults;
3. the worked example: ``fit-noise`` robot 1 again per step of the example's ``robot.dt``,
   ``train`` a one-step policy in an MRCLAM-shaped world, ``evaluate`` it against hand, plots;
4. the room's own landmarks (``world.landmark_file``, written from the data set's landmark
   ground truth): the example's policy ``evaluate``d there, and one ``train``ed there.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from slampilot.config import load_config
from slampilot.controllers import from_spec
from slampilot.exploration import collision_legs, explore, planner_from_name
from slampilot.exploration.compare import world_seed
from slampilot.evaluation.statistics import wilson_interval
from slampilot.fileio import atomic_write_json, atomic_write_text
from slampilot.models.motion import OdometryModel
from slampilot.realdata.log import with_latency
from slampilot.realdata.mrclam import N_LANDMARKS, load_robot
from slampilot.realdata.noisefit import (SPEC_DEFAULTS, fit_noise, heldout_check, innovations,
                                         loglik_terms, nis_band)
from slampilot.realdata.replay import replay_log

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / ".." / "shared" / "data" / "mrclam" / "MRCLAM_Dataset1"
DATA_SHOWN = "../shared/data/mrclam/MRCLAM_Dataset1"
DOC = ROOT / "docs" / "real-robot.md"
IMAGES = ROOT / "docs" / "images"
RESULTS = ROOT / "benchmarks" / "results" / "real_robot.json"
#: The check of the fit on logs with known noise (``benchmarks/noise_fit_coverage.py``).
COVERAGE = ROOT / "benchmarks" / "results" / "noise_fit_coverage_curvature.json"
#: How the doc names each kind of interval (``fit-noise --interval``).
INTERVAL_TEXT = {
    "percentile": "percentile bootstrap of {bootstrap} replicates over {segments} segments of "
                  "the fitted part (segment weights resampled, refit from the estimate)",
    "log-normal": "log-normal bootstrap (the estimate times exp(+-1.96 s), s the replicates' "
                  "standard deviation in logarithms; the latency +-1.96 s) of {bootstrap} "
                  "replicates over {segments} segments of the fitted part (segment weights "
                  "resampled, refit from the estimate)",
    "hessian": "the estimate times exp(+-1.96 sd), sd from the inverse of the observed "
               "information (minus the Hessian of the log-likelihood in the logarithms of the "
               "coefficients; the latency +-1.96 sd)",
    "sandwich": "the estimate times exp(+-1.96 sd), sd from the sandwich covariance "
                "I^-1 J I^-1 of the log-likelihood's curvature: I the observed information "
                "(minus the Hessian, in the logarithms of the coefficients; the latency "
                "+-1.96 sd), J the Newey-West sum of the scores of {segments} segments of the "
                "fitted part, so that errors that drift or repeat along the log widen the "
                "interval"}
ROBOTS = (1, 2, 3, 4, 5)
#: The MRCLAM room, 15 m x 8 m (the data set's README); the simulated world is a square, so it
#: gets the room's area.
ARENA_M = (15.0, 8.0)
#: The worked example's control period: the fit is redone per step of it (--step).
EXAMPLE_DT = 0.5
#: Waypoint spacing that fits the small world (SPEC's 7-15 m is for a 35 m one).
EXAMPLE_LEGS_M = (3.0, 6.0)
#: The room's landmarks span 5.7 m x 11.1 m: the square world that holds them with a margin.
ARENA_WORLD_M = 12.0
#: The room explored: worlds, budget and the small obstacles sampled in each.
ARENA_WORLDS = 50
ARENA_BUDGET_M = 60.0
ARENA_OBSTACLES = ("obstacles.count=3", "obstacles.min_radius=0.3", "obstacles.max_radius=0.6",
                   "obstacles.occlusion=true")
#: Factors of the badly wrong noise (every fitted std multiplied by it).
WRONG = (0.2, 5.0)


def slampilot(*args, log=None) -> str:
    """Run one ``slampilot`` command; its output, or exit with its error."""
    cmd = [sys.executable, "-m", "slampilot", *map(str, args)]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                         env={"PYTHONPATH": str(ROOT / "src"), "PATH": "/usr/bin:/bin"})
    if res.returncode != 0:
        sys.exit(f"{' '.join(cmd[2:])}: failed\n{res.stderr}")
    if log is not None:
        log.append({"command": "slampilot " + " ".join(map(str, args)),
                    "wall_s": round(time.perf_counter() - t0, 1)})
    return res.stdout


def map_errors(fit: dict) -> dict:
    """Median per-landmark map error of the replay: with the fit, with SPEC's defaults (both per
    0.2 s step), and with the replay's own defaults (per log step)."""
    log = load_robot(DATA, fit["robot"])
    out = {}
    fv = fit["values"]
    lat = fit.get("latency_s", 0.0)
    # ... and the two halves swapped: which half of the fit moves the map?
    motion_fit_sensor_spec = {**fv, "range_std": SPEC_DEFAULTS["range_std"],
                              "bearing_std": SPEC_DEFAULTS["bearing_std"]}
    motion_spec_sensor_fit = {**SPEC_DEFAULTS, "range_std": fv["range_std"],
                              "bearing_std": fv["bearing_std"]}
    # The fit's latency goes with every replay that uses a fitted half; SPEC's defaults have
    # none (and once with it: does the latency alone move the map?).
    for name, v, step, latency in (
            ("fitted", fv, fit["step_s"], lat), ("spec", SPEC_DEFAULTS, 0.2, 0.0),
            ("replay_default", None, 0.0, 0.0), ("spec_with_latency", SPEC_DEFAULTS, 0.2, lat),
            ("motion_fitted_sensor_spec", motion_fit_sensor_spec, fit["step_s"], lat),
            ("motion_spec_sensor_fitted", motion_spec_sensor_fit, 0.2, lat)):
        kw = {} if v is None else {
            "motion": OdometryModel(v["trans"], v["rot"], v["trans_from_rot"],
                                    v["rot_from_trans"]),
            "range_std": v["range_std"], "bearing_std": v["bearing_std"], "noise_step": step,
            "latency": latency}
        r = replay_log(log, **kw)
        out[name] = {"median_error_m": r.median_error_m, "mean_nis": r.mean_nis,
                     "outliers": r.outliers}
    return out


#: Why the fitted motion noise maps worse: the map replayed with the fitted noise while one
#: thing changes: the measured ranges scaled (a camera whose ranges are off by a factor), the
#: odometry's forward and turn rates scaled (its own scale errors, ``OdometryModel``'s
#: biases), or the fitted motion noise scaled.
RANGE_SCALES = (0.96, 0.98, 1.0, 1.02, 1.04, 1.06)
ODOMETRY_BIASES = (-0.05, 0.05)
BEARING_OFFSETS = (-0.04, 0.04)  # rad, added to every measured bearing (a camera turned)
MOTION_SCALES = (0.1, 0.2, 0.5, 1.0, 2.0)


def map_sensitivity(fit: dict) -> dict:
    """Median map error and mean NIS of the replay with the fitted noise (per ``RANGE_SCALES``
    of the measured ranges, ``ODOMETRY_BIASES`` of each odometry rate, ``MOTION_SCALES`` of
    the motion noise), and the fitted part's innovation log-likelihood of the log's readings
    with the ranges read as scaled (relative to the log's own ranges; alone, and with the
    odometry's forward rate scaled with them): does the likelihood see a range scale the map
    asks for?"""
    log = load_robot(DATA, fit["robot"])
    v, step, lat = fit["values"], fit["step_s"], fit.get("latency_s", 0.0)

    def replay(k=1.0, trans_bias=0.0, rot_bias=0.0, scale=1.0, bearing=0.0):
        lg = replace(log, meas_range=log.meas_range * scale,
                     meas_bearing=log.meas_bearing + bearing) if scale != 1.0 or bearing else log
        om = OdometryModel(v["trans"] * k, v["rot"] * k, v["trans_from_rot"] * k,
                           v["rot_from_trans"] * k, trans_bias, rot_bias)
        r = replay_log(lg, om, v["range_std"], v["bearing_std"], noise_step=step, latency=lat)
        return {"median_error_m": r.median_error_m, "mean_nis": r.mean_nis}

    def loglik(scale, forward=1.0):
        odo = log.odometry.copy()
        odo[:, 1] *= forward
        lg = replace(log, meas_range=log.meas_range * scale, odometry=odo)
        rec = innovations(lg, v, step, fit["fit_until"], latency=lat)
        # The likelihood of the readings as recorded: the density of a reading scaled by
        # ``scale`` carries the change of variables, log(scale) per range in an update.
        return float(loglik_terms(rec).sum() + len(rec) * math.log(scale))

    ll = {sc: loglik(sc) for sc in RANGE_SCALES}
    # The ranges and the odometry's forward rate scaled together: the whole log at another
    # size, which the innovations can tell from the log's own only through the noise terms.
    both = {sc: loglik(sc, sc) for sc in RANGE_SCALES}
    return {
        "range_scale": [{"scale": sc, **replay(scale=sc), "loglik_fitted_part": ll[sc] - ll[1.0],
                         "loglik_with_odometry_scaled": both[sc] - both[1.0],
                         "small_motion_noise": replay(k=MOTION_SCALES[0], scale=sc)}
                        for sc in RANGE_SCALES],
        "odometry_bias": [{"trans_bias": b, **replay(trans_bias=b)} for b in ODOMETRY_BIASES]
        + [{"rot_bias": b, **replay(rot_bias=b)} for b in ODOMETRY_BIASES]
        + [{"bearing_offset": b, **replay(bearing=b)} for b in BEARING_OFFSETS],
        "motion_scale": [{"scale": k, **replay(k=k)} for k in MOTION_SCALES]}


def sens_section(a, fits: list, res: dict) -> None:
    """The doc's paragraph on what moves the fitted filter's map (:func:`map_sensitivity`)."""
    sens = {f["robot"]: res["per_robot"][f["robot"]]["sensitivity"] for f in fits}
    spec = {f["robot"]: res["per_robot"][f["robot"]]["map"]["spec"]["median_error_m"]
            for f in fits}
    a("What moves the fitted filter's map: the same replay with the fitted noise while the "
      "measured ranges are scaled by a factor (a camera whose ranges are off by a few percent), "
      "and the fitted part's innovation log-likelihood of the readings at each factor, "
      "relative to the log's own ranges (median per-landmark error, m; mean NIS; "
      "log-likelihood, explained below):")
    a("")
    a("| robot | " + " | ".join(f"ranges x {r['scale']:g}" for r in sens[fits[0]["robot"]]
                                ["range_scale"]) + " | SPEC's defaults |")
    a("| --- |" + " --- |" * (len(RANGE_SCALES) + 1))
    best = {}
    for f in fits:
        rows = sens[f["robot"]]["range_scale"]
        best[f["robot"]] = min(rows, key=lambda r: r["median_error_m"])
        a(f"| {f['robot']} | " + " | ".join(
            f"{r['median_error_m']:.3f} ({r['mean_nis']:.2f}; {r['loglik_fitted_part']:+.0f})"
            for r in rows) + f" | {spec[f['robot']]:.3f} |")
    a("")
    a("The odometry's own scale (its forward and turn rates x 0.95 and x 1.05, "
      "`OdometryModel`'s biases), a camera turned on the robot (every bearing "
      + " and ".join(f"{b:+g}" for b in BEARING_OFFSETS) + " rad) and the motion noise's size "
      "(x " + ", ".join(f"{k:g}" for k in MOTION_SCALES) + ") with the log's ranges:")
    a("")

    def head(r):
        if "trans_bias" in r:
            return f"forward x {1 + r['trans_bias']:g}"
        if "rot_bias" in r:
            return f"turn x {1 + r['rot_bias']:g}"
        return f"bearing {r['bearing_offset']:+g} rad"

    a("| robot | " + " | ".join(head(r) for r in sens[fits[0]["robot"]]["odometry_bias"])
      + " | " + " | ".join(f"motion noise x {r['scale']:g}"
                           for r in sens[fits[0]["robot"]]["motion_scale"]) + " |")
    a("| --- |" + " --- |" * (2 * len(ODOMETRY_BIASES) + len(BEARING_OFFSETS)
                              + len(MOTION_SCALES)))
    odo_change, bearing_change = [], []
    for f in fits:
        sv = sens[f["robot"]]
        base = next(r for r in sv["range_scale"] if r["scale"] == 1.0)["median_error_m"]
        for r in sv["odometry_bias"]:
            (bearing_change if "bearing_offset" in r else odo_change).append(
                abs(r["median_error_m"] - base))
        a(f"| {f['robot']} | " + " | ".join(
            f"{r['median_error_m']:.3f} ({r['mean_nis']:.2f})"
            for r in sv["odometry_bias"] + sv["motion_scale"]) + " |")
    a("")
    k0 = MOTION_SCALES[0]
    a(f"The same range factors with the motion noise x {k0:g} (median error, m):")
    a("")
    a("| robot | " + " | ".join(f"ranges x {sc:g}" for sc in RANGE_SCALES) + " |")
    a("| --- |" + " --- |" * len(RANGE_SCALES))
    spread_small, nearer = [], []
    for f in fits:
        rows = sens[f["robot"]]["range_scale"]
        errs = [r["small_motion_noise"]["median_error_m"] for r in rows]
        spread_small.append(max(errs) - min(errs))
        best_small = RANGE_SCALES[int(np.argmin(errs))]
        if abs(best_small - 1.0) < abs(best[f["robot"]]["scale"] - 1.0):
            nearer.append(f["robot"])
        a(f"| {f['robot']} | " + " | ".join(f"{e:.3f}" for e in errs) + " |")
    a("")
    rows_all = [r for f in fits for r in sens[f["robot"]]["range_scale"]]
    ll_span = max(abs(r["loglik_fitted_part"]) for r in rows_all)
    ll_joint = max(abs(r["loglik_with_odometry_scaled"] - r["loglik_fitted_part"])
                   for r in rows_all)
    gains = [f["loglik_gain"] for f in fits]
    moved = [f["robot"] for f in fits if best[f["robot"]]["scale"] != 1.0]
    kept = [f["robot"] for f in fits if best[f["robot"]]["scale"] == 1.0]
    beats = [f["robot"] for f in fits if best[f["robot"]]["median_error_m"] <= spec[f["robot"]]]
    small_rows = [sens[f["robot"]]["motion_scale"][0] for f in fits]
    falls = [f["robot"] for f, r in zip(fits, small_rows)
             if r["median_error_m"] < res["per_robot"][f["robot"]]["map"]["fitted"][
                 "median_error_m"]]

    worse_than_spec = [f["robot"] for f in fits
                       if res["per_robot"][f["robot"]]["map"]["fitted"]["median_error_m"]
                       > spec[f["robot"]]]

    def robots(rs):
        if not rs:
            return "no robot"
        if len(rs) == len(fits):
            return "every robot"
        return ("robots " if len(rs) > 1 else "robot ") + ", ".join(map(str, rs))

    def read(rs, how):
        return (f"on {robots(rs)} the fitted noise maps better with the ranges read {how} ("
                + "; ".join(f"robot {r}: x {best[r]['scale']:g}, "
                            f"{best[r]['median_error_m']:.3f} m against "
                            f"{res['per_robot'][r]['map']['fitted']['median_error_m']:.3f}"
                            for r in rs) + ")")

    larger = [r for r in moved if best[r]["scale"] > 1.0]
    smaller = [r for r in moved if best[r]["scale"] < 1.0]
    said = [read(larger, "larger")] if larger else []
    said += [read(smaller, "smaller")] if smaller else []
    said += [f"on {robots(kept)} at the log's own ranges"] if kept else []
    a(", ".join(said)[0].upper() + ", ".join(said)[1:]
      + f"; at its best factor it maps as well as SPEC's defaults or better on {len(beats)} "
      f"of the {len(fits)} robots. 5% on the odometry's forward or turn rate moves the fitted "
      f"noise's map by at most {max(odo_change):.3f} m: at that motion noise the map's "
      "geometry comes from the measurements, and its size from the measured ranges; a turned "
      f"camera ({max(abs(b) for b in BEARING_OFFSETS):g} rad) moves it by at most "
      f"{max(bearing_change):.3f} m. "
      "With the "
      f"motion noise x {k0:g} the range factors still move the map error by up to "
      f"{max(spread_small):.3f} m on a robot, its best factor is nearer 1 on "
      f"{robots(nearer)}, and at the log's own ranges it maps better than the fitted noise on "
      f"{robots(falls)}, with a mean NIS of "
      f"{min(r['mean_nis'] for r in small_rows):.1f} to "
      f"{max(r['mean_nis'] for r in small_rows):.1f}, as if the odometry's geometry, which a "
      "small motion noise weighs more, held the map part of the way against the ranges' "
      "scale. " + gap_sentence(worse_than_spec, best, spec, res)
      + " The innovation likelihood cannot find that scale: the log-likelihood of the readings "
      "as recorded (with the change of variables, log of the factor per range read) moves by "
      f"at most {ll_span:.0f} over these factors, against the {min(gains):.0f} to "
      f"{max(gains):.0f} the fit gains over SPEC's defaults, and by at most {ll_joint:.0f} "
      "more with the odometry's forward rate scaled with the ranges: a reading scaled by a "
      "factor has its error scaled by it, which the innovations cannot tell from the log's "
      "own. Setting the scale takes a known length, such as the landmarks' ground truth, "
      "which a fit from the robot's own logs does not have.")
    a("")


def gap_sentence(worse: list, best: dict, spec: dict, res: dict) -> str:
    """How much of each robot's gap to SPEC's map (``worse``: the robots whose fitted map is
    the worse) the best range factor closes: all of it, part of it, or none."""
    whole = [r for r in worse if best[r]["median_error_m"] <= spec[r]]
    part = [r for r in worse if r not in whole and best[r]["scale"] != 1.0]
    none = [r for r in worse if best[r]["scale"] == 1.0]
    def named(rs):
        return ("robots " if len(rs) > 1 else "robot ") + ", ".join(map(str, rs))

    said = []
    if whole:
        said.append("on " + named(whole) + " the range scale accounts for "
                    "the whole gap to SPEC's map (the best factor maps as well or better)")
    if part:
        said.append("on " + named(part) + " for part of it ("
                    + "; ".join(f"{best[r]['median_error_m']:.3f} m at its best factor against "
                                f"{spec[r]:.3f}" for r in part) + ")")
    if none:
        said.append("on " + named(none) + " for none of it (a factor "
                    "of 1 maps best there, and the fitted map stays worse than SPEC's for a "
                    "reason these replays do not show)")
    if not said:
        return "The fitted noise maps no worse than SPEC's defaults on any robot."
    text = "Of the robots whose fitted noise maps worse than SPEC's defaults, " + "; ".join(said)
    return text + "."


#: The latencies (s) tried in each tenth of a log, the fitted noise held.
LATENCY_PROFILE = tuple(round(0.025 * i, 3) for i in range(25))


def standing_still(odo: np.ndarray, times: np.ndarray | None = None) -> np.ndarray:
    """Whether the robot stands still (|v| < :data:`STILL_V` and |w| < :data:`STILL_W`): per
    odometry row, or at each of ``times`` (by the row in force then)."""
    k = slice(None) if times is None else \
        np.clip(np.searchsorted(odo[:, 0], times, side="right") - 1, 0, len(odo) - 1)
    return (np.abs(odo[k, 1]) < STILL_V) & (np.abs(odo[k, 2]) < STILL_W)


def longest_standstill(log, fit: dict, rec: np.ndarray, rec_without: np.ndarray) -> dict:
    """The longest stretch of the held-out part in which the robot stands still (every
    odometry row below :data:`STILL_V` and :data:`STILL_W`): where in the log it lies, and per
    landmark sighted in it the accepted updates, the spread of the measured ranges and the
    median NIS with the fit; and the stretch's log-likelihood with the fit less that of the
    fit without a latency (``rec`` and ``rec_without``: their innovation records)."""
    odo = log.odometry
    still = standing_still(odo) & (odo[:, 0] >= fit["fit_until"])
    best, start = (0, 0), None
    for k, s in enumerate(np.append(still, False)):
        if s and start is None:
            start = k
        elif not s and start is not None:
            if k - start > best[1] - best[0]:
                best = (start, k)
            start = None
    if best[1] == best[0]:
        return {}
    # a row is in force until the next row's time stamp
    ta, tb = odo[best[0], 0], odo[min(best[1], len(odo) - 1), 0]
    shifted = with_latency(log, fit.get("latency_s", 0.0))
    inside = (rec[:, 0] >= ta) & (rec[:, 0] < tb)
    inside0 = (rec_without[:, 0] >= ta) & (rec_without[:, 0] < tb)
    m_in = (shifted.meas_time >= ta) & (shifted.meas_time < tb)
    per = []
    for j in np.unique(rec[inside, 3]).astype(int):
        sel = inside & (rec[:, 3] == j)
        per.append({"subject": int(log.landmark_subjects[j]), "updates": int(sel.sum()),
                    "range_sd_m": float(shifted.meas_range[m_in & (shifted.meas_landmark == j)]
                                        .std()),
                    "median_nis": float(np.median(rec[sel, 1]))})
    t0, t1 = odo[0, 0], odo[-1, 0]
    return {"from_fraction": float((ta - t0) / (t1 - t0)),
            "to_fraction": float((tb - t0) / (t1 - t0)), "seconds": float(tb - ta),
            "landmarks": per,
            "loglik_gain": float(loglik_terms(rec[inside]).sum()
                                 - loglik_terms(rec_without[inside0]).sum())}


def latency_check(fit: dict) -> dict:
    """What the sensor's latency changes: the robot fitted again without one, against the fit
    with it: the noise, the log-likelihood of the fitted part and of the held-out part (every
    update, those while moving, those while standing still), the held-out mean NIS and the
    map; and the best latency in each tenth of the log with the fitted noise held (a fixed
    delay, or a clock that drifts?)."""
    log = load_robot(DATA, fit["robot"])
    step, lat = fit["step_s"], fit.get("latency_s", 0.0)
    none = fit_noise(log, step=step, bootstrap=0, latency="none",
                     kind=fit["filter_kind"]).summary()
    odo = log.odometry

    def parts(rec):
        # held out as the fit cuts it: by the sightings' recorded stamps
        held = rec[:, 4] >= fit["fit_until"]
        still = standing_still(odo, rec[:, 0])
        ll = loglik_terms(rec)
        return {"held_out": float(ll[held].sum()),
                "held_out_moving": float(ll[held & ~still].sum()),
                "held_out_still": float(ll[held & still].sum()),
                "held_out_mean_nis": float(rec[held, 1].mean()),
                "held_out_moving_mean_nis": float(rec[held & ~still, 1].mean())}

    v = none["values"]
    rec_with = innovations(log, fit["values"], step, latency=lat)
    rec_without = innovations(log, v, step)
    r = replay_log(log, OdometryModel(v["trans"], v["rot"], v["trans_from_rot"],
                                      v["rot_from_trans"]), v["range_std"], v["bearing_std"],
                   noise_step=step)
    t0, t1 = odo[0, 0], odo[-1, 0]
    per_tenth = np.zeros((len(LATENCY_PROFILE), 10))
    for i, x in enumerate(LATENCY_PROFILE):
        rec = innovations(log, fit["values"], step, latency=x)
        tenth = np.clip(((rec[:, 4] - t0) / (t1 - t0) * 10).astype(int), 0, 9)
        per_tenth[i] = np.bincount(tenth, loglik_terms(rec), 10)
    return {"latency_s": lat, "interval": fit.get("latency_interval"),
            "test": fit.get("latency_test"),
            "best_by_tenth": [LATENCY_PROFILE[i] for i in per_tenth.argmax(axis=0)],
            "profile": {"latency_s": list(LATENCY_PROFILE),
                        "loglik": per_tenth.sum(axis=1).tolist()},
            "held_out_standstill": longest_standstill(log, fit, rec_with, rec_without),
            "with": parts(rec_with), "without": {
                "values": v, "loglik": none["loglik"], "heldout": none["heldout"],
                "median_error_m": r.median_error_m, "mean_nis": r.mean_nis,
                "cross_terms": none["cross_terms"]["terms"], **parts(rec_without)}}


def wrong_noise(fit: dict) -> dict:
    log = load_robot(DATA, fit["robot"])
    return {str(f): heldout_check(log, {k: x * f for k, x in fit["values"].items()},
                                  fit["step_s"], fit["fit_until"],
                                  latency=fit.get("latency_s", 0.0)) for f in WRONG}


RANGE_BINS_M = (0.0, 1.5, 2.5, 3.5, 5.0, float("inf"))


def innovation_shape(fit: dict) -> dict:
    """What the fitted filter's innovations look like over the whole log: the median NIS
    (chi-square(2): 1.386), the share above 13.8 (chi-square(2): 0.1%), the mean NIS per
    tenth of the log, and the mean NIS (with counts) per bin of measured range, in the fitted
    part and in the held-out part: could a range-dependent sensor noise, fitted on the first
    part, put the held-out mean in its band?"""
    log = load_robot(DATA, fit["robot"])
    rec = innovations(log, fit["values"], fit["step_s"], latency=fit.get("latency_s", 0.0))
    t0, t1 = log.odometry[0, 0], log.odometry[-1, 0]
    tenth = np.minimum(((rec[:, 0] - t0) / (t1 - t0) * 10).astype(int), 9)
    # each accepted update's measured range, by its (recorded stamp, landmark) in the log
    ranges = {(t, j): r for t, j, r in zip(log.meas_time.tolist(), log.meas_landmark.tolist(),
                                           log.meas_range.tolist())}
    r = np.array([ranges[(t, int(j))] for t, j in zip(rec[:, 4].tolist(), rec[:, 3].tolist())])
    held = rec[:, 4] >= fit["fit_until"]  # by the recorded stamps, as the fit cuts it
    by_range = {}
    for part, m in (("fitted", ~held), ("held_out", held)):
        rows = []
        for lo, hi in zip(RANGE_BINS_M[:-1], RANGE_BINS_M[1:]):
            s = m & (r >= lo) & (r < hi)
            rows.append({"range_m": [lo, hi if hi < float("inf") else None],
                         "updates": int(s.sum()),
                         "mean_nis": float(rec[s, 1].mean()) if s.any() else None})
        by_range[part] = rows
    return {"median_nis": float(np.median(rec[:, 1])),
            "share_above_13_8": float(np.mean(rec[:, 1] > 13.8)),
            "mean_nis_by_tenth": [float(rec[tenth == k, 1].mean()) for k in range(10)],
            "mean_nis_by_range": by_range, "by_motion": by_motion(log, rec, held)}


#: Odometry below both of these (|v| m/s, |w| rad/s) counts as standing still.
STILL_V, STILL_W = 0.01, 0.01


def by_motion(log, rec: np.ndarray, held: np.ndarray) -> dict:
    """The updates made while the robot stands still (the odometry row in force has |v| <
    :data:`STILL_V` and |w| < :data:`STILL_W`) against those made while it moves, in the
    fitted and the held-out part: count and mean NIS; and the held-out mean NIS of the moving
    updates alone with its 95% band.  Standing still, the robot sights the same landmarks from
    the same place again and again: the filter's model takes each sighting's error as new and
    independent, which a sighting repeated from one spot is not."""
    still = standing_still(log.odometry, rec[:, 0])
    out = {}
    for part, h in (("fitted", ~held), ("held_out", held)):
        out[part] = {name: {"updates": int(np.sum(h & m)),
                            "mean_nis": float(rec[h & m, 1].mean()) if np.any(h & m) else None}
                     for name, m in (("still", still), ("moving", ~still))}
    n = int(np.sum(held & ~still))
    out["held_out_moving_band"] = list(nis_band(n)) if n else None
    return out


def robot_speed() -> float:
    """Robot 1's forward speed while it drives: the time-weighted median of its odometry's
    ``v`` over the intervals with ``v > 0.01`` m/s."""
    odo = load_robot(DATA, 1).odometry
    dt = np.diff(odo[:, 0])
    v = odo[:-1, 1]
    moving = v > 0.01
    order = np.argsort(v[moving])
    cw = np.cumsum(dt[moving][order])
    return float(v[moving][order][np.searchsorted(cw, cw[-1] / 2)])


def per_robot_checks(fit: dict) -> dict:
    """Step 2 for one robot's fit."""
    return {"wrong": wrong_noise(fit), "map": map_errors(fit),
            "innovations": innovation_shape(fit), "sensitivity": map_sensitivity(fit),
            "latency": latency_check(fit)}


def fmt(x, digits=4):
    return "-" if x is None else f"{x:.{digits}g}"


def coverage_sentence() -> str:
    """What the held-out check gives on logs simulated with the model's own noise, from
    :data:`COVERAGE` when it has been run ("" otherwise)."""
    if not COVERAGE.exists():
        return ""
    c = json.loads(COVERAGE.read_text())
    fitted, true = c["summary"]["heldout_fitted"], c["summary"]["heldout_true"]
    return (f"On logs simulated with the model's own noise it is the right test: the held-out "
            f"mean NIS lies inside it in {fitted['inside']} of {c['logs']} logs with the fitted "
            f"noise and {true['inside']} of {c['logs']} with the true noise "
            f"(`python benchmarks/noise_fit_coverage.py`, `docs/noise-fit-check.md`). ")


def interval_sentence(fits) -> str:
    """What the fits' kind of interval is worth on logs simulated with known noise (from
    :data:`COVERAGE`, the column of that kind with the most replicates up to the fits'), and
    the sandwich against the information alone on these robots."""
    kind = fits[0].get("interval", "percentile")
    out = ""
    if COVERAGE.exists():
        run = json.loads(COVERAGE.read_text())
        cols = run["interval_kinds"]["totals"]
        col = kind
        if kind in ("log-normal", "percentile"):
            sizes = [b for b in run["interval_kinds"]["replicates"] if b <= fits[0]["bootstrap"]]
            col = f"{kind} B={max(sizes)}" if sizes else None
        if col in cols:
            made = (f"{col.split('B=')[1]} replicates over {run['segments']} segments"
                    if "B=" in col else f"{run['segments']} segments")
            out += (f"On {run['logs']} logs simulated with known noise, intervals of this kind "
                    f"({made}) held the truth in {cols[col]['held']} of {cols[col]['of']} "
                    f"cases (`python benchmarks/noise_fit_coverage.py`, "
                    f"`docs/noise-fit-check.md`). ")
    if all(f.get("information") and f.get("covariance") for f in fits):
        ratios = []
        for f in fits:
            hess = np.sqrt(np.diag(np.linalg.inv(np.array(f["information"]))))
            sand = np.sqrt(np.diag(np.array(f["covariance"])))
            ratios += list(sand / hess)
        out += (f"The curvature's intervals (`--interval sandwich`; its covariance is in each "
                f"fit's JSON as `covariance`) are {min(ratios):.1f} to {max(ratios):.1f} times as wide on "
                f"these logs as the information alone would make them (`--interval hessian`; "
                f"median {np.median(ratios):.1f}): the innovations are not the independent "
                f"Gaussian errors the filter assumes (below), which the sandwich's J sees and "
                f"the information alone does not. ")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--work", default=str(ROOT / "build" / "real_robot"),
                    help="folder for the fragments, policy and reports (default build/real_robot)")
    ap.add_argument("--render-only", action="store_true",
                    help="rewrite the doc from benchmarks/results/real_robot.json, running nothing")
    ap.add_argument("--collisions-only", action="store_true",
                    help="redo only the diagnosis of the room's collisions from the saved "
                         "results and the policies in --work, rewrite the doc")
    ap.add_argument("--checks-only", action="store_true",
                    help="redo only the per-robot checks (step 2) from the fits saved in "
                         "benchmarks/results/real_robot.json, keep the rest, rewrite the doc")
    ap.add_argument("--example-only", action="store_true",
                    help="rerun only the worked example (step 3), keeping the five robots' fits "
                         "and checks from benchmarks/results/real_robot.json")
    args = ap.parse_args()
    if args.render_only:
        write_doc(repo_relative(json.loads(RESULTS.read_text())))
        return 0
    if not (DATA / "Barcodes.dat").exists():
        sys.exit(f"MRCLAM data not found at {DATA_SHOWN}")
    if args.collisions_only:
        old = json.loads(RESULTS.read_text())
        work = Path(args.work)
        ex = old["arena"]["explore"]
        ex_res = json.loads((work / "arena_explore.json").read_text())
        if "explore_sets" not in ex:  # results from before the sets were stored
            cmd = next(c["command"] for c in old["arena"]["commands"]
                       if c["command"].startswith("slampilot explore "))
            words = cmd.split()
            ex["explore_sets"] = [x for i, w in enumerate(words) if w == "--set"
                                  for x in ("--set", words[i + 1])]
        cfg = room_explore_config(work / "robot1_noise_dt05.toml", ex["explore_sets"])
        ex["collision_legs"] = collision_diagnosis(
            cfg, ex_res, room_specs(work / "robot1.policy", work / "arena.policy"))
        old = repo_relative(old)
        atomic_write_json(RESULTS, old)
        write_doc(old)
        return 0
    if args.checks_only:
        if args.quick or args.example_only:
            sys.exit("--checks-only runs step 2 alone: leave out --quick and --example-only")
        old = json.loads(RESULTS.read_text())
        t0 = time.perf_counter()
        old["per_robot"] = {f["robot"]: per_robot_checks(f) for f in old["fits"]}
        sys.stderr.write(f"step 2 redone in {time.perf_counter() - t0:.0f} s\n")
        old = repo_relative(old)
        atomic_write_json(RESULTS, old)
        write_doc(old)
        return 0
    m1, trials = (150, 60) if args.quick else (1000, 200)
    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    commands: list = []
    t_start = time.perf_counter()

    if args.example_only:
        if args.quick:
            sys.exit("--example-only and --quick: choose one")
        old = json.loads(RESULTS.read_text())
        fits, fit_text = old["fits"], old["texts"]["fit"]
        per_robot = {int(k): v for k, v in old["per_robot"].items()}
        # the commands of steps 1-2 as they were run, with their times
        commands += [c for c in old["commands"] if " --robots " in c["command"]]
    else:
        # 1. The five robots' fits, robot 1's as the fragment.
        fits_json = work / "fits.json"
        fit_text = slampilot("fit-noise", "mrclam", DATA_SHOWN, "--robot", 1, "--robots",
                             ",".join(map(str, ROBOTS)), "--out", work / "robot1_noise.toml", "--json", fits_json,
                             "--plot", IMAGES / "real_robot_noise.png", "--quiet", log=commands)
        fits = json.loads(fits_json.read_text())["fits"]
        # 2. Held-out NIS with badly wrong noise, and the map errors.
        per_robot = {f["robot"]: per_robot_checks(f) for f in fits}

    # 3. The worked example.
    frag = work / "robot1_noise_dt05.toml"
    slampilot("fit-noise", "mrclam", DATA_SHOWN, "--robot", 1, "--step", EXAMPLE_DT,
              "--bootstrap", 0, "--out", frag, "--json", work / "fit_dt05.json", "--quiet",
              log=commands)
    speed = robot_speed()
    size = round(math.sqrt(ARENA_M[0] * ARENA_M[1]), 1)
    sets = [f"world.size={size}", f"world.landmarks={N_LANDMARKS}",
            f"robot.speed={speed:.4g}", f"mdp.min_leg={EXAMPLE_LEGS_M[0]:g}",
            f"mdp.max_leg={EXAMPLE_LEGS_M[1]:g}", f"psdp.m1={m1}", f"eval.landmarks=[{N_LANDMARKS}]"]
    set_args = [a for s in sets for a in ("--set", s)]
    policy = work / "robot1.policy"
    if policy.exists():
        policy.unlink()
    slampilot("train", frag, *set_args, "--out", policy, "--quiet", log=commands)
    eval_json = work / "eval.json"
    plots = IMAGES / "real_robot"
    eval_text = slampilot("evaluate", policy, "--trials", trials, "--landmarks", N_LANDMARKS,
                          "--json", eval_json, "--plots", plots, "--quiet", log=commands)
    ev = json.loads(eval_json.read_text())
    example_fit = json.loads((work / "fit_dt05.json").read_text())["fits"][0]
    frag_cfg = (work / "robot1_noise_dt05.toml").read_text()

    # 4. The room's own landmark layout.
    layout = work / "arena_landmarks.txt"
    arena = write_arena_layout(layout, ARENA_WORLD_M)
    arena_sets = [f"world.size={ARENA_WORLD_M:g}", f"world.landmark_file={layout}"]
    arena_args = [a for s in arena_sets for a in ("--set", s)]
    arena_commands: list = []
    arena_policy = work / "arena.policy"
    if arena_policy.exists():
        arena_policy.unlink()
    room_args = [a for s in sets if not s.startswith("world.size=") for a in ("--set", s)]
    slampilot("train", frag, *room_args, *arena_args, "--out", arena_policy, "--quiet",
              log=arena_commands)
    arena["sets"], arena["evaluations"] = arena_sets, {}
    for name, pol in (("random_worlds", policy), ("the_room", arena_policy)):
        js = work / f"arena_eval_{name}.json"
        slampilot("evaluate", pol, *arena_args, "--trials", trials, "--json", js, "--quiet",
                  log=arena_commands)
        e = json.loads(js.read_text())
        arena["evaluations"][name] = {k: e[k] for k in ("trials", "seed", "controllers",
                                                        "learned_beats",
                                                        "fraction_better_if_consistent")}
    # ... and explored: both policies and hand, frontier planner, the same worlds and noise, a
    # few small obstacles (tables, other robots) sampled in each.
    explore_json = work / "arena_explore.json"
    pairs = (f"frontier:hand,frontier:policy:{policy},frontier:policy:{arena_policy}")
    explore_sets = [*room_args, *arena_args,
                    *(a for s in ARENA_OBSTACLES for a in ("--set", s))]
    slampilot("explore", "--config", frag, *explore_sets, "--compare", "--worlds",
              ARENA_WORLDS if not args.quick else 10, "--pairs", pairs, "--budget-m",
              ARENA_BUDGET_M, "--json", explore_json, "--quiet", log=arena_commands)
    ex_res = json.loads(explore_json.read_text())
    arena["explore"] = {k: ex_res[k] for k in ("worlds", "budget_m", "seed", "pairs",
                                                "fraction_better",
                                                "fraction_better_if_consistent")}
    arena["explore"]["obstacles"] = list(ARENA_OBSTACLES)
    arena["explore"]["collision_worlds"] = collision_worlds(ex_res["per_world"])
    arena["explore"]["collision_legs"] = collision_diagnosis(
        room_explore_config(frag, explore_sets), ex_res, room_specs(policy, arena_policy))
    arena["explore"]["explore_sets"] = explore_sets
    arena["commands"] = arena_commands

    results = {"fits": fits, "per_robot": per_robot, "example": {
        "sets": sets, "speed": speed, "world_size": size, "dt": EXAMPLE_DT, "fit": example_fit,
        "evaluation": {k: ev[k] for k in ("trials", "legs", "seed", "landmark_counts",
                                           "controllers", "learned_beats",
                                           "fraction_better_if_consistent")}},
        "arena": arena, "commands": commands, "wall_s": round(time.perf_counter() - t_start, 1)
        # with --example-only: the earlier run's time less its own worked example
        + (old["wall_s"] - example_seconds(old) if args.example_only else 0.0),
        "quick": args.quick, "texts": {"fit": fit_text, "evaluate": eval_text,
                                        "fragment": frag_cfg}}
    results = repo_relative(results)
    if not args.quick:
        atomic_write_json(RESULTS, results)
        write_doc(results)
    else:
        print(fit_text)
        print(eval_text)
        print(json.dumps(per_robot, indent=1, default=str)[:4000])
    return 0


def collision_diagnosis(cfg, ex_res: dict, specs: dict) -> list[dict]:
    """Every collision of the room's explorations, its world explored again with the legs
    recorded (:func:`slampilot.exploration.collision_legs`): the estimate's position error at
    the colliding leg's start and end, and its largest one-step change."""
    out = []
    for pair, m in ex_res["per_world"].items():
        spec = specs[pair]
        for w in np.flatnonzero(m["collisions"]):
            run = explore(cfg, planner_from_name("frontier", cfg), from_spec(spec, cfg),
                          ex_res["budget_m"], world_seed(ex_res["seed"], int(w)), record=True)
            out += [{"pair": pair, "world": int(w), **c} for c in collision_legs(run)]
    return out


def room_specs(policy: Path, arena_policy: Path) -> dict:
    """The room's exploration pairs, by their names in the comparison, and their controllers."""
    return {"frontier+hand": "hand", "frontier+policy:robot1": f"policy:{policy}",
            "frontier+policy:arena": f"policy:{arena_policy}"}


def room_explore_config(frag: Path, explore_sets: list):
    """The config of the room's explorations, as the ``explore`` command builds it."""
    return load_config(frag, [explore_sets[i + 1] for i in range(0, len(explore_sets), 2)])


def collision_worlds(per_world: dict) -> dict:
    """Per pair: the worlds with a collision, and the median final true squared pose error in
    them and in the others (is a collision a localisation failure?)."""
    out = {}
    for pair, m in per_world.items():
        col, err = np.array(m["collisions"]), np.array(m["pose_error_sq"])
        hit = col > 0
        out[pair] = {"worlds": int(hit.sum()), "collisions": int(col.sum()),
                     "median_error_sq_with": float(np.median(err[hit])) if hit.any() else None,
                     "median_error_sq_without": float(np.median(err[~hit]))}
    return out


def write_arena_layout(path: Path, size: float) -> dict:
    """Write the MRCLAM room's 15 landmarks (the data set's ground truth, the same for every
    robot) as a landmark file, centred in a ``size`` m world; returns how."""
    xy = load_robot(DATA, 1).landmarks_true
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    shift = size / 2.0 - (lo + hi) / 2.0
    lines = [f"# The {len(xy)} landmarks of MRCLAM Dataset 1 (Landmark_Groundtruth.dat), x y "
             f"in metres,", f"# shifted by ({shift[0]:.4f}, {shift[1]:.4f}) m into a {size:g} m "
             "world (benchmarks/real_robot.py)."]
    lines += [f"{x:.6f} {y:.6f}" for x, y in xy + shift]
    atomic_write_text(path, "\n".join(lines) + "\n")
    return {"layout": str(path), "world_size": size, "span_m": (hi - lo).tolist(),
            "shift_m": shift.tolist()}


def example_seconds(results: dict) -> float:
    """Seconds of the worked example's commands (steps 3 and 4) in a run's results."""
    return float(sum(c["wall_s"] for c in results["commands"] if " --robots " not in c["command"])
                 + sum(c["wall_s"] for c in results.get("arena", {}).get("commands", [])))


def repo_relative(obj):
    """``obj`` with every path inside the repository written relative to it (the doc and the
    results name no path of the machine they were made on)."""
    if isinstance(obj, str):
        return obj.replace(str(ROOT) + "/", "")
    if isinstance(obj, dict):
        return {k: repo_relative(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [repo_relative(v) for v in obj]
    return obj


def write_doc(results: dict) -> None:
    t = results["texts"]
    atomic_write_text(DOC, render(results, t["fit"], t["evaluate"], t["fragment"]))
    print(f"wrote {DOC.relative_to(ROOT)} and {RESULTS.relative_to(ROOT)}; figures in "
          f"{IMAGES.relative_to(ROOT)}")


def render(res: dict, fit_text: str, eval_text: str, frag_cfg: str) -> str:
    # JSON keys are strings: per-robot tables are looked up by str(robot).
    res = dict(res, per_robot={int(k): v for k, v in res["per_robot"].items()})
    fits = res["fits"]
    ex = res["example"]
    ev = ex["evaluation"]
    beats = ev["learned_beats"]["hand"]
    ctl = ev["controllers"]
    L = []
    a = L.append
    a("# Your robot's noise, from its own logs, then a policy trained for it")
    a("")
    a("Made by `python benchmarks/real_robot.py` (figures in `benchmarks/results/real_robot.json`; "
      f"{res['wall_s']:.0f} s on a shared 2-core machine). Data: MRCLAM Dataset 1 "
      f"(`{DATA_SHOWN}`, not part of this repository), which has odometry, range-bearing "
      "sightings and the landmarks' ground truth, but not the robots' own paths.")
    a("")
    a("## 1. Fit the noise")
    a("")
    a("```")
    a(res["commands"][0]["command"].replace(str(ROOT) + "/", ""))
    a("```")
    a("")
    a("`slampilot fit-noise` replays the log through the project's EKF-SLAM (the replay's "
      "compiled loop, a few hundredths of a second per 25-minute log: docs/replay.md) and "
      "maximises the innovation "
      "log-likelihood of the re-sightings, sum of -(NIS + log det S + 2 log 2 pi)/2, over the "
      "logarithms of the four odometry coefficients and the range and bearing std with SciPy's "
      "L-BFGS-B, inside bounds. The coefficients are per 0.2 s step (`robot.dt`): each ~10 ms "
      "piece of the log gets the noise of its share of a 0.2 s step at the same speed, so the "
      "fit does not depend on how finely the log is cut and compares directly with SPEC's "
      "defaults. The fit uses the first 70% of each log; the last 30% is held out. Intervals: "
      f"95%, {INTERVAL_TEXT[fits[0].get('interval', 'percentile')].format(**fits[0])}. "
      "Cross terms: "
      "kept when the likelihood ratio "
      "against the two-coefficient fit exceeds the chi-square(2) 95% point and the term does "
      "not end at its lower bound. The sensor's latency (below) is fitted with them: each "
      "sighting is placed that many seconds before its time stamp.")
    a("")
    a("```")
    a(fit_text.rstrip())
    a("```")
    a("")
    a("![estimates](images/real_robot_noise.png)")
    a("")
    ident = [f["robot"] for f in fits if f["cross_terms"]["identified"]]
    lrs = [f["cross_terms"]["lr"] for f in fits if f["cross_terms"]["lr"] is not None]
    a(f"Cross terms identified on robots {', '.join(map(str, ident)) or 'none'} (likelihood "
      f"ratios {min(lrs):.0f}-{max(lrs):.0f} against the chi-square(2) 95% point "
      f"{fits[0]['cross_terms']['threshold']:.2f}). " + interval_sentence(fits)
      + "Per 0.2 s step at the robots' own speed the motion "
      "coefficients are several times SPEC's defaults (which are set for a robot at 1 m/s).")
    a("")
    if all("latency" in res["per_robot"][f["robot"]] for f in fits):
        render_latency(res, fits, a)
    a("### Held-out check")
    a("")
    a("| robot | held-out updates | mean NIS, fitted | 95% band | inside | mean NIS, SPEC defaults | "
      f"x{WRONG[0]:g} noise | x{WRONG[1]:g} noise | log L gained, fitted part | "
      "log L gained, held-out |")
    a("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for f in fits:
        ho = f["heldout"]
        w = res["per_robot"][f["robot"]]["wrong"]
        a(f"| {f['robot']} | {ho['updates']} | {ho['mean_nis']:.3f} | "
          f"[{ho['band'][0]:.3f}, {ho['band'][1]:.3f}] | {'yes' if ho['inside'] else 'no'} | "
          f"{ho['mean_nis_spec']:.3f} | {w[str(WRONG[0])]['mean_nis']:.3f} | "
          f"{w[str(WRONG[1])]['mean_nis']:.3f} | {f['loglik_gain']:.0f} | "
          f"{ho['loglik'] - ho['loglik_spec']:.0f} |")
    n_in = sum(f["heldout"]["inside"] for f in fits)
    a("")
    a("The band is that of the mean of n independent chi-square(2) values, chi2(2n)/n. "
      + coverage_sentence() +
      f"With the fitted noise the held-out mean NIS is inside it for {n_in} of the "
      f"{len(fits)} robots. Badly wrong noise is far outside on every robot, and every fit "
      "gains log-likelihood on the held-out part against SPEC's defaults. Where the fit "
      "misses the band, the innovations are not what a Gaussian filter assumes:")
    a("")
    a("| robot | median NIS (chi-square(2): 1.386) | share of NIS > 13.8 (chi-square(2): 0.1%) | "
      "mean NIS per tenth of the log |")
    a("| --- | --- | --- | --- |")
    for f in fits:
        sh = res["per_robot"][f["robot"]]["innovations"]
        a(f"| {f['robot']} | {sh['median_nis']:.2f} | {sh['share_above_13_8']:.1%} | "
          + " ".join(f"{x:.2f}" for x in sh["mean_nis_by_tenth"]) + " |")
    a("")
    a("Heavier tails than a Gaussian (a median well below 1.386 with a mean of 2 means many "
      "small innovations and a few large ones) and a level that drifts along the log: a mean "
      "over the last 30% then strays from 2 by far more than the band for independent "
      "Gaussian innovations allows, in either direction.")
    a("")
    if all("mean_nis_by_range" in res["per_robot"][f["robot"]]["innovations"] for f in fits):
        bins = RANGE_BINS_M
        labels = [f"{lo:g}-{hi:g} m" if hi < float("inf") else f">= {lo:g} m"
                  for lo, hi in zip(bins[:-1], bins[1:])]
        a("The NIS also grows with the measured range, which a range-dependent sensor noise "
          "could model. Mean NIS per range bin (updates in brackets), fitted part / held-out "
          "part, with the fitted constant noise:")
        a("")
        a("| robot | " + " | ".join(labels) + " |")
        a("| --- |" + " --- |" * len(labels))
        shifted = 0
        for f in fits:
            br = res["per_robot"][f["robot"]]["innovations"]["mean_nis_by_range"]
            cells, far = [], 0
            for fb, hb in zip(br["fitted"], br["held_out"]):
                cells.append(f"{fmt(fb['mean_nis'], 3)} ({fb['updates']}) / "
                             f"{fmt(hb['mean_nis'], 3)} ({hb['updates']})")
                if fb["mean_nis"] and hb["mean_nis"] and hb["updates"] >= 50 and \
                        abs(hb["mean_nis"] / fb["mean_nis"] - 1) > 0.25:
                    far += 1
            shifted += far >= 2
            a(f"| {f['robot']} | " + " | ".join(cells) + " |")
        a("")
        a(f"Within the same range bin the held-out mean differs from the fitted part's by more "
          f"than 25% in at least two bins (of at least 50 updates) for {shifted} of the "
          f"{len(fits)} robots. A range-dependent noise fitted on the first part would match "
          f"the fitted part's column of each bin, so it would not bring those robots' "
          f"held-out means into their bands: what moves is the level over time, not only "
          f"its dependence on range.")
        a("")
    if all("by_motion" in res["per_robot"][f["robot"]]["innovations"] for f in fits):
        render_by_motion(res, fits, a)
    a("### Map error")
    a("")
    a("Median per-landmark error of the replay's map after the robust rigid alignment "
      "(`slampilot replay mrclam DIR --robot N --config FRAGMENT`; the fragment's noise is per "
      "`robot.dt`):")
    a("")
    a("| robot | fitted noise (m) | SPEC defaults (m) | replay's own defaults (m) | mean NIS fitted / SPEC |")
    a("| --- | --- | --- | --- | --- |")
    worse = []
    for f in fits:
        m = res["per_robot"][f["robot"]]["map"]
        if m["fitted"]["median_error_m"] > m["spec"]["median_error_m"]:
            worse.append(f["robot"])
        a(f"| {f['robot']} | {m['fitted']['median_error_m']:.3f} | "
          f"{m['spec']['median_error_m']:.3f} | {m['replay_default']['median_error_m']:.3f} | "
          f"{m['fitted']['mean_nis']:.2f} / {m['spec']['mean_nis']:.2f} |")
    a("")
    if worse:
        a(f"With the fitted noise the map is worse than with SPEC's defaults on robot(s) "
          f"{', '.join(map(str, worse))}: the likelihood fit makes the filter's stated "
          "uncertainty honest (mean NIS near 2 instead of 4-8), which is not the same as the "
          "most accurate map, and the median of 13 aligned landmarks is a coarse figure.")
    else:
        a("The fitted noise's map is no worse than SPEC's defaults' on any robot.")
    a("")
    if all("motion_spec_sensor_fitted" in res["per_robot"][f["robot"]]["map"] for f in fits):
        a("Which half of the fit moves the map: the same replays with the motion noise of one "
          "and the sensor noise of the other (median per-landmark error, m; mean NIS):")
        a("")
        a("| robot | both fitted | motion fitted, sensor SPEC | motion SPEC, sensor fitted | "
          "both SPEC |")
        a("| --- | --- | --- | --- | --- |")
        best_mix, mix_nis = 0, []
        for f in fits:
            m = res["per_robot"][f["robot"]]["map"]
            cells = [m[k] for k in ("fitted", "motion_fitted_sensor_spec",
                                    "motion_spec_sensor_fitted", "spec")]
            best_mix += cells[2]["median_error_m"] < cells[3]["median_error_m"]
            mix_nis.append(cells[2]["mean_nis"])
            a(f"| {f['robot']} | " + " | ".join(f"{c['median_error_m']:.3f} ({c['mean_nis']:.2f})"
                                            for c in cells) + " |")
        a("")
        lo_nis, hi_nis = min(mix_nis), max(mix_nis)
        a(f"The fitted motion noise is what costs map accuracy: with SPEC's motion noise and the "
          f"fitted sensor noise the map beats SPEC's defaults on {best_mix} of the "
          f"{len(fits)} robots, but its mean NIS is {lo_nis:.1f} to {hi_nis:.1f}, while the "
          f"fitted motion noise with SPEC's sensor noise maps about as badly as the whole fit. "
          f"The likelihood fit raises the motion noise to several times SPEC's per step, where "
          f"the mean NIS comes near 2. So on these logs honest uncertainty "
          f"and the most accurate map ask for different motion noise.")
        a("")
    if all("sensitivity" in res["per_robot"][f["robot"]] for f in fits):
        sens_section(a, fits, res)
    a("## 2. Train a policy for the robot")
    a("")
    a("The simulated world is shaped like the MRCLAM room: a square of the room's area "
      f"({ARENA_M[0]:g} m x {ARENA_M[1]:g} m, so `world.size = {ex['world_size']:g}`), "
      f"{N_LANDMARKS} landmarks, and the camera's reach from the measurement log: `sensor.max_range` "
      "and `sensor.fov_deg` are the 99% quantiles of the measured ranges and of twice the "
      "|bearings|, and `sensor.min_range` (the camera reports no landmark nearer than about "
      "1 m) the 1% quantile of the ranges, written by `fit-noise` into the fragment. The "
      "simulated robot drives at "
      f"robot 1's speed ({ex['speed']:.3g} m/s, the median over its log while moving), so "
      "the fitted noise per step applies as fitted; at SPEC's 1 m/s the same per-step "
      "coefficients are 15 times the robot's noise per step and the filter overflows during "
      f"training. The control period is {ex['dt']:g} s (`robot.dt`; the fit is redone per "
      f"{ex['dt']:g} s step with `--step {ex['dt']:g}`, which scales the coefficients by "
      f"sqrt(0.2/{ex['dt']:g}) and nothing else), to keep legs at a few hundred steps; "
      f"legs are {EXAMPLE_LEGS_M[0]:g}-{EXAMPLE_LEGS_M[1]:g} m, which fit the small world. "
      "The turn-rate limit stays SPEC's 2 rad/s (the log's commanded turn rates, the "
      "odometry's angular velocities, reach 0.57 rad/s, which is what the robots' operators "
      "commanded rather than what a robot can do).")
    a("")
    a("```")
    for c in res["commands"][1:]:
        a(c["command"].replace(str(ROOT) + "/", "") + f"    # {c['wall_s']:.0f} s")
    a("```")
    a("")
    a("The fragment (`[robot] dt`, `[noise]`, `[sensor]`, `[provenance]`), which `train`, "
      "`evaluate`, `drive` and `replay` take as a config: keys it does not set keep their "
      "defaults, and the loader ignores `[provenance]`:")
    a("")
    a("```toml")
    a(frag_cfg.rstrip())
    a("```")
    a("")
    a("## 3. Learned against hand")
    a("")
    a(f"{ev['trials']} trials of one leg, {N_LANDMARKS} landmarks, seed {ev['seed']}:")
    a("")
    a("| metric | learned mean | hand mean | learned better in | Wilson 95% |")
    a("| --- | --- | --- | --- | --- |")
    for m in ("pose_uncertainty", "pose_error_sq", "map_uncertainty", "map_sse", "pose_nees"):
        b = beats[m]
        a(f"| {m} | {fmt(ctl['learned'][m]['mean'])} | {fmt(ctl['hand'][m]['mean'])} | "
          f"{b['value']:.1%} | [{b['ci95'][0]:.3f}, {b['ci95'][1]:.3f}] |")
    a("")
    pu, pe = beats["pose_uncertainty"]["value"], beats["pose_error_sq"]["value"]
    a(f"Must show: learned beats hand on pose uncertainty in >= 90% of trials: "
      f"{'holds' if pu >= 0.9 else 'does not hold'} ({pu:.1%}); on true pose error in >= 90%: "
      f"{'holds' if pe >= 0.9 else 'does not hold'} ({pe:.1%}).")
    a("")
    pred = (ev.get("fraction_better_if_consistent") or {}).get("pose_error_sq")
    a("The true squared pose error of one trial is one draw around what the filter believes, "
      "so a policy that halves the expected error still loses many single trials"
      + ("" if pred is None else
         f": if both filters were consistent, their final pose covariances predict learned "
         f"better on true pose error in {pred:.1%} of these trials (Monte Carlo over each "
         f"trial's two covariances, `fraction_better_if_consistent` in `slampilot evaluate "
         f"--json`), against {pe:.1%} measured. At {pe:.1%} the policy does what its "
         f"covariances allow; 90% would need hand's covariance about nine times learned's "
         f"in nearly every trial (for two exponential squared errors P(a < b) = "
         f"E b / (E a + E b))")
      + "; in "
      "the paper's own setting the learned policy beats hand on true pose error in 57% of "
      "trials (docs/ablation.md). Variants tried while choosing this world (not rerun by "
      "this script; add the `--set` to the `train` line above to rerun one): "
      "`robot.omega_max=0.408` (robot 1's 99th-percentile commanded turn rate) with "
      "`psdp.m1=200`: learned better on "
      "pose uncertainty in 42.5% of 200 trials, hand as good as the planning oracle: at that "
      "rate the hand controller's turn adds little more noise than a curve, and the curves "
      "are longer; `mdp.reward=true_error`: 78% on pose uncertainty, 62% on true pose error; "
      "legs of 4-8 m: 90.5% and 74%; `robot.speed=1` (SPEC's) with the 0.2 s fit: the filter "
      "overflows in training.")
    a("")
    a("![learned paths](images/real_robot/trajectory.png)")
    a("")
    a("![metrics](images/real_robot/metrics.png)")
    a("")
    a("Full evaluation output:")
    a("")
    a("```")
    a(eval_text.rstrip())
    a("```")
    if "arena" in res:
        render_arena(res["arena"], a)
    return "\n".join(L) + "\n"


def plot_latency(rows: list, path: Path) -> None:
    """The whole log's innovation log-likelihood against the latency, the fitted noise held
    (relative to its best), and the best latency of each tenth of the log."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(9.5, 3.4))
    for f, lc in rows:
        pr = lc["profile"]
        ll = np.array(pr["loglik"])
        line, = ax.plot(pr["latency_s"], ll - ll.max(), label=f"robot {f['robot']}")
        ax.axvline(lc["latency_s"], color=line.get_color(), lw=0.8, ls=":")
        bx.plot(np.arange(1, 11), lc["best_by_tenth"], "o-", color=line.get_color(), ms=3)
    ax.set_ylim(-1500, 50)
    ax.set_xlabel("latency (s)")
    ax.set_ylabel("log L - its best (whole log)")
    ax.set_title("fitted noise held; dotted: the fit's latency", fontsize=9)
    ax.legend(fontsize=7)
    bx.set_xlabel("tenth of the log")
    bx.set_ylabel("best latency (s)")
    bx.set_ylim(0, max(LATENCY_PROFILE))
    bx.set_title("best latency per tenth of each log", fontsize=9)
    for x in (ax, bx):
        x.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render_latency(res: dict, fits: list, a) -> None:
    """The camera's latency: the fit with it against the fit without it."""
    rows = [(f, res["per_robot"][f["robot"]]["latency"]) for f in fits]
    a("### The camera's latency")
    a("")
    a("A camera that stamps an image when its processing ends has seen the landmark from where "
      "the robot was a moment earlier; a sighting taken while turning at w rad/s then lands "
      "w times that delay off in bearing. `fit-noise` places every sighting `latency` seconds "
      "before its stamp (`--latency auto`, the default: searched over a grid from -0.5 to "
      "0.5 s, then fitted with the noise, kept when its likelihood ratio against none exceeds "
      "the chi-square(1) 95% point, 3.84; the cross terms are then chosen again with it) and "
      "writes it to the fragment as `sensor.latency`, which `slampilot replay` applies; the "
      "simulated sensor reads at once. Against the same robots fitted with `--latency none` "
      "(log-likelihood gained by the latency; the best latency of each tenth of the log with "
      "the fitted noise held, from 0 to 0.6 s):")
    a("")
    a("| robot | latency (s) [95%] | LR | best per tenth of the log (s) | log L gained: fitted "
      "part / held out / held out, moving / held out, still | rot, with / without | "
      "rot_from_trans, with / without | bearing_std, with / without | held-out mean NIS, "
      "with / without | map error (m), with / without | map error with SPEC's noise (m), "
      "with / without |")
    a("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for f, lc in rows:
        w, o = lc["with"], lc["without"]
        iv = lc["interval"]
        mp = res["per_robot"][f["robot"]]["map"]
        m = mp["fitted"]["median_error_m"]
        a(f"| {f['robot']} | {lc['latency_s']:.3f}"
          + (f" [{iv[0]:.3f}, {iv[1]:.3f}]" if iv else "") + f" | {lc['test']['lr']:.0f} | "
          + " ".join(f"{x:g}" for x in lc["best_by_tenth"]) + " | "
          f"{f['loglik'] - o['loglik']:.0f} / {w['held_out'] - o['held_out']:.0f} / "
          f"{w['held_out_moving'] - o['held_out_moving']:.0f} / "
          f"{w['held_out_still'] - o['held_out_still']:.0f} | "
          f"{f['values']['rot']:.3f} / {o['values']['rot']:.3f} | "
          f"{f['values']['rot_from_trans']:.3f} / {o['values']['rot_from_trans']:.3f} | "
          f"{f['values']['bearing_std']:.4f} / {o['values']['bearing_std']:.4f} | "
          f"{f['heldout']['mean_nis']:.3f} / {o['heldout']['mean_nis']:.3f} | "
          f"{m:.3f} / {o['median_error_m']:.3f} | "
          f"{mp['spec_with_latency']['median_error_m']:.3f} / "
          f"{mp['spec']['median_error_m']:.3f} |")
    a("")
    ident = [f["robot"] for f, lc in rows if lc["test"]["identified"]]
    lats = [lc["latency_s"] for f, lc in rows if lc["test"]["identified"]]
    tenths = [x for f, lc in rows for x in lc["best_by_tenth"]]
    inner = sorted(tenths)[len(tenths) // 10: len(tenths) - len(tenths) // 10]
    better_held = [f["robot"] for f, lc in rows
                   if lc["with"]["held_out"] > lc["without"]["held_out"]]
    better_moving = [f["robot"] for f, lc in rows
                     if lc["with"]["held_out_moving"] > lc["without"]["held_out_moving"]]
    worse_held = [f["robot"] for f, lc in rows if f["robot"] not in better_held]
    rot_ratio = [lc["without"]["values"]["rot"] / f["values"]["rot"] for f, lc in rows]
    rft_ratio = [lc["without"]["values"]["rot_from_trans"] / f["values"]["rot_from_trans"]
                 for f, lc in rows if f["values"]["rot_from_trans"] > 0]
    n_in = sum(f["heldout"]["inside"] for f in fits)
    n_in_without = sum(lc["without"]["heldout"]["inside"] for f, lc in rows)

    def robots(rs):
        return ("robot " if len(rs) == 1 else "robots ") + ", ".join(map(str, rs))

    text = (f"The latency is identified on {len(ident)} of the {len(fits)} robots"
            + (f", {min(lats):.3f} to {max(lats):.3f} s" if lats else "")
            + f"; 80% of the 50 tenths' best latencies lie in [{inner[0]:g}, {inner[-1]:g}] s, "
            "so it is a fixed delay of the camera's stamps, not a clock that drifts along the "
            "log. Without it the fit stands in for it with motion noise: the rotation noise "
            f"per radian turned is {min(rot_ratio):.2f} to {max(rot_ratio):.2f} times the "
            "value fitted with the latency"
            + (f", the rotation noise per metre driven {min(rft_ratio):.2f} to "
               f"{max(rft_ratio):.2f} times" if rft_ratio else "")
            + ". With the latency "
            f"the fit predicts the held-out part better on {robots(better_held)}, and its "
            f"updates made while moving on {robots(better_moving)}")
    if worse_held:
        text += (f"; on {robots(worse_held)} the held-out part as a whole predicts worse, "
                 "from the updates made while standing still (the last column of the "
                 "log-likelihood above), where repeated sightings from one spot are not the "
                 "independent errors the filter assumes (below)")
        for r in worse_held:
            lc_r = next(lc for f, lc in rows if f["robot"] == r)
            st = lc_r.get("held_out_standstill") or {}
            held_gain = lc_r["with"]["held_out"] - lc_r["without"]["held_out"]
            if st.get("landmarks"):
                lms = st["landmarks"]
                text += (f". Robot {r}'s longest held-out standstill ({st['seconds']:.0f} s, "
                         f"from {st['from_fraction']:.0%} to {st['to_fraction']:.0%} of its "
                         f"log) sights landmark{'s' if len(lms) > 1 else ''} "
                         + ", ".join(str(x["subject"]) for x in lms) + " from one spot ("
                         + ", ".join(str(x["updates"]) for x in lms) + " updates); "
                         "their ranges spread by "
                         f"{min(x['range_sd_m'] for x in lms):.3f}-"
                         f"{max(x['range_sd_m'] for x in lms):.3f} m, yet their median NIS "
                         f"is {min(x['median_nis'] for x in lms):.1f}-"
                         f"{max(x['median_nis'] for x in lms):.1f}: readings that agree with "
                         "each other and not with the map, an offset that repeating them "
                         "cannot average away. There the fit with the latency scores "
                         f"{st['loglik_gain']:+.0f} in log-likelihood against the fit without "
                         f"it (the whole held-out part: {held_gain:+.0f})")
    maps = [(res["per_robot"][f["robot"]]["map"], lc) for f, lc in rows]
    spec_better = [f["robot"] for (mp, lc), (f, _) in zip(maps, rows)
                   if mp["spec_with_latency"]["median_error_m"] < mp["spec"]["median_error_m"]]
    fit_better = [f["robot"] for (mp, lc), (f, _) in zip(maps, rows)
                  if mp["fitted"]["median_error_m"] < lc["without"]["median_error_m"] - 5e-4]
    text += (f". The map gains too: with SPEC's noise the latency lowers the median landmark "
             f"error on {robots(spec_better) if spec_better else 'no robot'}, with the fitted "
             f"noise on {robots(fit_better) if fit_better else 'no robot'} (by more than "
             f"0.0005 m; the others within it). Held-out mean NIS inside its band: {n_in} of "
             f"{len(fits)} robots with the latency, {n_in_without} without it.")
    a(text)
    a("")
    if all("profile" in lc for f, lc in rows):
        plot_latency(rows, IMAGES / "real_robot_latency.png")
        a("![the log-likelihood against the latency](images/real_robot_latency.png)")
        a("")


def render_by_motion(res: dict, fits: list, a) -> None:
    """The held-out NIS while standing still and while moving."""
    a(f"Where the level moves: the updates made while the robot stands still (odometry below "
      f"{STILL_V:g} m/s and {STILL_W:g} rad/s) against those made while it moves. Mean NIS "
      "(updates in brackets):")
    a("")
    a("| robot | fitted part, still | fitted part, moving | held out, still | held out, moving "
      "| held-out share still | 95% band of the moving held-out mean | inside |")
    a("| --- | --- | --- | --- | --- | --- | --- | --- |")
    still_heavy, inside_moving = [], 0
    fits_by = {f["robot"]: f for f in fits}
    for f in fits:
        bm = res["per_robot"][f["robot"]]["innovations"]["by_motion"]
        fi, ho, band = bm["fitted"], bm["held_out"], bm["held_out_moving_band"]
        n_held = ho["still"]["updates"] + ho["moving"]["updates"]
        share = ho["still"]["updates"] / n_held if n_held else 0.0
        inside = band is not None and ho["moving"]["mean_nis"] is not None and \
            band[0] <= ho["moving"]["mean_nis"] <= band[1]
        inside_moving += inside
        if share >= 0.2:
            still_heavy.append((f["robot"], share, ho["still"]["mean_nis"]))

        def cell(d):
            return ("-" if d["mean_nis"] is None else f"{d['mean_nis']:.2f}") + \
                f" ({d['updates']})"
        a(f"| {f['robot']} | {cell(fi['still'])} | {cell(fi['moving'])} | {cell(ho['still'])} | "
          f"{cell(ho['moving'])} | {share:.0%} | "
          + ("-" if band is None else f"[{band[0]:.3f}, {band[1]:.3f}]")
          + f" | {'yes' if inside else 'no'} |")
    a("")
    if still_heavy:
        who = ", ".join(str(r) for r, _, _ in still_heavy)
        shares = ", ".join(f"{s:.0%}" for _, s, _ in still_heavy)
        nis = ", ".join(f"{m:.2f}" for _, _, m in still_heavy)
        moved = ", ".join(
            f"{fits_by[r]['heldout']['mean_nis']:.2f} -> "
            f"{res['per_robot'][r]['innovations']['by_motion']['held_out']['moving']['mean_nis']:.2f}"
            for r, _, _ in still_heavy)
        a(f"Robots {who} stand still for much of the held-out part ({shares} of its updates), "
          "while their fitted parts are driven almost throughout. Standing still, a robot "
          "sights the same landmarks from the same place again and again, and the filter's "
          "model takes each sighting's error as new and independent of the last; the mean NIS "
          f"of those updates is far from 2, in both directions ({nis}). Without them the "
          f"held-out mean moves toward 2 on these robots ({moved}), but the moving updates' "
          f"mean is inside its band for {inside_moving} of the {len(fits)} robots even then: "
          "the moving level drifts too (robot 1's most), so the noise of these logs is not "
          "the stationary white noise the model assumes, whether the robot stands or drives.")
    else:
        a(f"No robot stands still for a fifth of its held-out part; the moving updates' mean "
          f"is inside its band for {inside_moving} of the {len(fits)} robots.")
    a("")


def render_arena(ar: dict, a) -> None:
    """Section 4: the room's own landmarks."""
    span = ar["span_m"]
    a("")
    a("## 4. In the room's own landmark layout")
    a("")
    a(f"The worlds above draw their 15 landmarks anew in each trial. The room's own landmarks "
      f"(the data set's ground truth, spanning {span[0]:.1f} m x {span[1]:.1f} m) go into a "
      f"landmark file, centred in a {ar['world_size']:g} m world (`world.landmark_file`, "
      f"format in `models/world.py`): every trial then has those landmarks, with its start, "
      f"waypoints and noise drawn as before. Both the policy of section 2 (trained on random "
      f"layouts) and one trained on the room's layout are judged there, on the same trials:")
    a("")
    a("```")
    for c in ar["commands"]:
        a(c["command"].replace(str(ROOT) + "/", "") + f"    # {c['wall_s']:.0f} s")
    a("```")
    a("")
    a("| policy | trials | pose uncertainty, learned / hand | true pose error^2, learned / hand "
      "| pose NEES, learned / hand | learned better on pose uncertainty | on true pose error "
      "| ... predicted by consistent filters | on map uncertainty |")
    a("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    names = {"random_worlds": "trained on random layouts (section 2)",
             "the_room": "trained on the room's layout"}
    for key, ev in ar["evaluations"].items():
        b, c = ev["learned_beats"]["hand"], ev["controllers"]
        pred = (ev.get("fraction_better_if_consistent") or {}).get("pose_error_sq")
        cell = lambda m: f"{b[m]['value']:.1%} [{b[m]['ci95'][0]:.3f}, {b[m]['ci95'][1]:.3f}]"
        a(f"| {names.get(key, key)} | {ev['trials']} | "
          f"{fmt(c['learned']['pose_uncertainty']['mean'])} / "
          f"{fmt(c['hand']['pose_uncertainty']['mean'])} | "
          f"{fmt(c['learned']['pose_error_sq']['mean'])} / "
          f"{fmt(c['hand']['pose_error_sq']['mean'])} | "
          f"{c['learned']['pose_nees']['mean']:.2f} / {c['hand']['pose_nees']['mean']:.2f} | "
          f"{cell('pose_uncertainty')} | "
          f"{cell('pose_error_sq')} | {'-' if pred is None else f'{pred:.1%}'} | "
          f"{cell('map_uncertainty')} |")
    a("")
    a("The policy's features are the waypoint's range and bearing from the estimate, not where "
      "the landmarks are, so a policy trained on the room's layout can learn only what that "
      "layout does on average; the two rows say how much that is worth here.")
    if "explore" in ar:
        render_arena_exploration(ar["explore"], a)


def _span(values) -> str:
    """``"a to b"`` of the values, or the one value."""
    lo, hi = min(values), max(values)
    return f"{lo:.2f}" if lo == hi else f"{lo:.2f} to {hi:.2f}"


def render_arena_exploration(ex: dict, a) -> None:
    """Section 4, continued: the room explored by the frontier planner."""
    a("")
    a(f"**Exploring the room.** The last command above explores the room in {ex['worlds']} "
      f"seeded worlds (the room's landmarks in each; its start, noise and "
      f"{'three small obstacles' if 'obstacles.count=3' in ex['obstacles'] else 'obstacles'} "
      f"drawn per world, the same for every pair) with the nearest-frontier planner, up to "
      f"{ex['budget_m']:g} m: hand and both policies drive the legs it plans, through the "
      f"camera's field of view (`docs/exploration.md`). Means over the worlds:")
    a("")
    a("| pair | coverage | map SSE (m^2) | true pose error^2 | pose trace | pose NEES | "
      "collisions | corridor exits | metres |")
    a("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, m in ex["pairs"].items():
        short = name.replace("frontier+policy:", "policy ").replace("frontier+", "")
        a(f"| {short} | {m['coverage']['mean']:.3f} | {fmt(m['map_sse']['mean'])} | "
          f"{fmt(m['pose_error_sq']['mean'])} (median {fmt(m['pose_error_sq']['median'])}) | "
          f"{fmt(m['pose_trace']['mean'])} | {m['pose_nees']['mean']:.2f} | "
          f"{m['collisions']['mean'] * ex['worlds']:.0f} | "
          f"{m['corridor_exits']['mean'] * ex['worlds']:.0f} | "
          f"{m['path_length_m']['mean']:.1f} |")
    a("")
    a("Fraction of the worlds in which hand ends with the lower value (Wilson 95%; ties, such "
      "as equal coverage, count for neither):")
    a("")
    a("| comparison | true pose error | ... predicted by consistent filters | map SSE | "
      "coverage |")
    a("| --- | --- | --- | --- | --- |")
    for pair, fb in ex["fraction_better"].items():
        if not pair.startswith("frontier+hand vs"):
            continue
        pred = ex["fraction_better_if_consistent"][pair]["pose_error_sq"]
        cell = lambda m: (f"{fb[m]['value']:.2f} [{fb[m]['ci95'][0]:.2f}, "
                          f"{fb[m]['ci95'][1]:.2f}]")
        other = pair.split(" vs ")[1].replace("frontier+policy:", "policy ")
        a(f"| hand vs {other} | {cell('pose_error_sq')} | {pred:.2f} | {cell('map_sse')} | "
          f"{cell('coverage')} |")
    a("")
    wins = []  # (policy, metric, share, lower bound) where the policy beats hand
    for pair, fb in ex["fraction_better"].items():
        if not pair.startswith("frontier+hand vs"):
            continue
        other = pair.split(" vs ")[1].replace("frontier+policy:", "policy ")
        for m, label in (("pose_error_sq", "true pose error"), ("map_sse", "map SSE")):
            v = fb[m]
            share = (v["n"] - v["wins"] - v["ties"]) / v["n"]
            lo = wilson_interval(v["n"] - v["wins"] - v["ties"], v["n"])[0]
            if share > 0.5:
                wins.append((other, label, share, lo))
    firm = [w for w in wins if w[3] > 0.5]
    if firm:
        a("A policy beats hand in most of the room's explorations, with the interval above "
          "one half, on " + "; ".join(f"{o}: {lbl}, {sh:.2f} of the worlds (lower bound "
                                      f"{lo:.2f})" for o, lbl, sh, lo in firm)
          + (". Where it leads elsewhere the interval reaches below one half ("
             + "; ".join(f"{o}: {lbl}, {sh:.2f}" for o, lbl, sh, lo in wins if lo <= 0.5)
             + ")" if any(lo <= 0.5 for *_, lo in wins) else "")
          + ". The means are carried by the few worlds whose filter diverged (the medians "
          "are far lower).")
    else:
        a("Neither policy beats hand in most of the room's explorations with an interval above "
          "one half: as in the paper's world (`docs/exploration.md`), one world's final error "
          "is one draw around a covariance that the controller changes little over a whole "
          "exploration, and the consistent-filter column says the traces allow no more. The "
          "means are carried by the few worlds whose filter diverged (the medians are far "
          "lower).")
    cw = ex.get("collision_worlds")
    legs = ex.get("collision_legs")
    if cw and legs is not None and legs:
        counts = ", ".join(str(v["collisions"]) for v in cw.values())
        far = [c for c in legs if c["error_start_m"] >= 0.9]
        jumps = [c for c in far if c["largest_step_change_m"] >= 1.0]
        near = [c for c in legs if c["error_start_m"] < 0.9]
        a("")
        near_at = (f" (at {_span([c['error_start_m'] for c in near])} m; "
                   f"{_span([c['error_end_m'] for c in near])} m at the collision)"
                   if near else "")
        if far:
            where = (f"{len(far)} of the {len(legs)} colliding legs start with the estimate "
                     + _span([c["error_start_m"] for c in far]) + " m from the truth"
                     + (f", and on {len(jumps)} of those a re-observation moves the estimate "
                        f"by {min(c['largest_step_change_m'] for c in jumps):.1f} to "
                        f"{max(c['largest_step_change_m'] for c in jumps):.1f} m in one step "
                        "during the leg" if jumps else "")
                     + f"; {len(near)} start within 0.9 m of it" + near_at)
        else:
            where = ("the colliding leg starts" if len(legs) == 1
                     else f"all {len(legs)} colliding legs start") + (
                " with the estimate within 0.9 m of the truth" + near_at)
        a(f"Where the collisions come from ({counts} for the pairs in the table's order), each "
          "colliding world explored again with its legs recorded: " + where
          + ". In the worlds where a pair collides its final true squared pose error has a "
          "median of "
          + ", ".join(f"{v['median_error_sq_with']:.2f}" for v in cw.values() if v["worlds"])
          + " m^2, against "
          + ", ".join(f"{v['median_error_sq_without']:.2f}" for v in cw.values() if v["worlds"])
          + " in its other worlds. These policies were trained without the corridor penalty "
          "or obstacles.")
    elif cw:
        hit = {k: v for k, v in cw.items() if v["worlds"]}
        if hit:
            w = [v["median_error_sq_with"] for v in hit.values()]
            wo = [v["median_error_sq_without"] for v in hit.values()]
            counts = ", ".join(str(v["worlds"]) for v in hit.values())
            a("")
            a("In the worlds where a pair collides "
              f"({counts} worlds for the pairs in the table's order), its final true squared "
              f"pose error has a median of "
              f"{min(w):.2f} to {max(w):.2f} m^2, against {min(wo):.2f} to {max(wo):.2f} in "
              "its other worlds. These policies were trained without the corridor "
              "penalty or obstacles.")


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
