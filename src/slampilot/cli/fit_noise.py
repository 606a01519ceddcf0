"""``slampilot fit-noise mrclam|log DIR --robot N --out FILE.toml``: a robot's noise from its log.

The log is the MRCLAM data set's (``mrclam``) or a robot's own in plain text (``log``, the
format of :mod:`slampilot.realdata.textlog`).  Fits one robot (``--robot``) or several
(``--robots``, the ``--robot`` one among them) with
:func:`slampilot.realdata.noisefit.fit_noise` (several in worker processes with ``--workers``:
:func:`~slampilot.realdata.noisefit.fit_noise_robots`), writes the ``--robot`` fit as a fragment
that ``train``, ``evaluate``, ``drive`` and ``replay`` take with ``--config``, and prints the
estimates side by side.
"""

from __future__ import annotations

import datetime
import os
import sys
from pathlib import Path

from ..errors import ArgumentError, SlampilotError
from .common import TqdmProgress, add_dataset_command, data_folder_files, positive_float

FLAGS = {"step": "--step", "fit_fraction": "--fit-fraction", "segments": "--segments",
         "bootstrap": "--bootstrap", "cross_terms": "--cross-terms", "latency": "--latency",
         "interval": "--interval"}
"""Library parameters of this command -> their flags (merged into the CLI's table)."""

INTERVALS = ("log-normal", "percentile", "sandwich", "hessian")
"""``--interval``'s choices, :data:`slampilot.realdata.noisefit.INTERVALS` (spelled out so that
building the parser does not import SciPy's optimiser; a test keeps them equal)."""


def _parse_robots(text: str) -> list[int]:
    try:
        robots = [int(p) for p in text.split(",")]
    except ValueError:
        raise SlampilotError(f"--robots: expected comma-separated robot numbers, got "
                             f"{text!r}") from None
    if len(set(robots)) != len(robots):
        raise SlampilotError(f"--robots: robots must be distinct, got {text!r}")
    return robots


def _parse_latency(text: str):
    """``--latency``: auto, fit, none, or a number of seconds (its range is the library's
    check, which names the flag)."""
    import argparse

    if text in ("auto", "fit", "none"):
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected auto, fit, none or seconds, got "
                                         f"{text!r}") from None


def add_parser(sub) -> None:
    """Register ``fit-noise`` on the subparsers ``sub``."""
    from ..realdata.datasets import FORMATS

    fit_sub = add_dataset_command(sub, "fit-noise",
                                  "fit a robot's motion and sensor noise to its log")
    for fmt in FORMATS.values():
        _add_format_parser(fit_sub, fmt)


def _add_format_parser(fit_sub, fmt) -> None:
    """``fit-noise FORMAT``: the same options for every log format."""
    p = fit_sub.add_parser(
        fmt.name, help=f"{fmt.help}: fit one robot's noise (or several robots')",
        description="Maximise the innovation log-likelihood of the replay's EKF-SLAM over the "
                    "motion-noise coefficients and the range and bearing std, with intervals "
                    "from a bootstrap over log segments or from the likelihood's curvature; "
                    "judge the fit on the held-out rest of the "
                    "log; write the fit as a config fragment.")
    p.add_argument("dir", metavar="DIR", help=fmt.dir_help)
    p.add_argument("--robot", "-r", type=int, required=True,
                   help=f"robot whose fit is written to --out ({fmt.robot_help})")
    p.add_argument("--robots", default=None, metavar="N,N,...",
                   help="also fit these robots and report them side by side (default: --robot)")
    p.add_argument("--out", required=True, metavar="FILE.toml", help="config fragment to write")
    p.add_argument("--json", default=None, metavar="OUT", help="write every fit as JSON")
    p.add_argument("--plot", default=None, metavar="PNG",
                   help="write the estimates and held-out NIS of every robot fitted")
    p.add_argument("--step", type=positive_float, default=0.2,
                   help="seconds per step of the motion coefficients, the simulator's robot.dt "
                        "(default 0.2)")
    p.add_argument("--fit-fraction", type=float, default=0.7,
                   help="fit on this first fraction of the log, judge on the rest (default 0.7)")
    p.add_argument("--segments", type=int, default=100,
                   help="log segments of equal duration: the sandwich's blocks of scores, the "
                        "bootstrap's resampling units (default 100)")
    p.add_argument("--bootstrap", type=int, default=None,
                   help="bootstrap replicates (default 30 with a bootstrap --interval, else 0; "
                        "0: none)")
    p.add_argument("--interval", choices=list(INTERVALS), default=None,
                   help="the 95%% intervals: from bootstrap replicates, their standard "
                        "deviation in logarithms (log-normal, default) or their percentiles "
                        "(percentile, which needs about 100 replicates); or, without refits, "
                        "from the log-likelihood's curvature, robust to a log that is not the "
                        "model's (sandwich) or assuming it is (hessian); docs/noise-fit-check.md")
    p.add_argument("--cross-terms", choices=["auto", "fit", "none"], default="auto",
                   help="four-coefficient form: keep the cross terms when identified (auto, "
                        "default), always (fit), or fit two coefficients only (none)")
    p.add_argument("--latency", type=_parse_latency, default="auto",
                   metavar="auto|fit|none|SECONDS",
                   help="the sensor's latency, the delay between a reading and its time stamp: "
                        "fitted and kept when identified (auto, default), always fitted (fit), "
                        "0 (none), or held at SECONDS; written as sensor.latency")
    p.add_argument("--filter-kind", choices=["inekf", "ekf"], default="inekf",
                   help="EKF update (filter.kind; default inekf)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes: the robots' fits and their bootstrap refits run "
                        "up to this many at once (default: all cores; 1: one after another "
                        "here); the fits are the same either way, but for the count of "
                        "evaluations")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def report_text(fits) -> str:
    """The side-by-side table the command prints."""
    from ..realdata.noisefit import PARAMS, SPEC_DEFAULTS

    def cell(fit, n):
        v = fit.values[n]
        iv = fit.intervals.get(n)
        return f"{v:.4g}" + (f" [{iv[0]:.3g}, {iv[1]:.3g}]" if iv is not None else "")

    W = 32  # a column: an estimate and its interval, or a latency with its interval and LR
    head = f"{'':<16}" + "".join(f"{'robot ' + str(f.robot):>{W}}" for f in fits) + \
        f"{'SPEC default':>14}"
    kind = fits[0].interval
    bootstrapped = kind in ("log-normal", "percentile")
    what = ("no intervals (--bootstrap 0)" if bootstrapped and fits[0].bootstrap == 0 else
            f"[95% {kind} interval]")
    lines = [f"noise per {fits[0].step_s:g} s step, fitted on the first "
             f"{fits[0].fit_fraction:.0%} of each log; estimate {what}", "",
             head, "-" * len(head)]
    for n in PARAMS:
        lines.append(f"{n:<16}" + "".join(f"{cell(f, n):>{W}}" for f in fits) +
                     f"{SPEC_DEFAULTS[n]:>14g}")

    def row(name, fn):
        lines.append(f"{name:<16}" + "".join(f"{fn(f):>{W}}" for f in fits))

    row("cross terms", lambda f: (",".join(t.split("_")[0] + "<-" + t.split("_")[-1]
                                           for t in f.cross_terms["terms"])
                                  if f.cross_terms["identified"] else
                                  "not identified") +
        ("" if f.cross_terms["lr"] is None else f" (LR {f.cross_terms['lr']:.0f})"))
    def latency(f):
        t = f.latency_test
        iv = f.latency_interval
        text = f"{f.latency:.3f}" + (f" [{iv[0]:.3f}, {iv[1]:.3f}]" if iv is not None else "")
        if t.get("lr") is not None:
            text += f" (LR {t['lr']:.0f})" if t["identified"] else " (not identified)"
        return text

    row("latency (s)", latency)
    row("log L gained", lambda f: f"{f.loglik_gain:.1f} ({f.updates} upd.)")
    row("held-out NIS", lambda f: "-" if not f.heldout.get("updates") else
        f"{f.heldout['mean_nis']:.3f} ({f.heldout['updates']} upd.)")
    row("  95% band", lambda f: "-" if not f.heldout.get("updates") else
        f"[{f.heldout['band'][0]:.3f}, {f.heldout['band'][1]:.3f}] " +
        ("in" if f.heldout["inside"] else "OUT"))
    row("  with SPEC", lambda f: "-" if not f.heldout.get("updates") else
        f"{f.heldout['mean_nis_spec']:.3f}")
    row("max range (m)", lambda f: f"{f.geometry['max_range']:.2f}")
    row("min range (m)", lambda f: f"{f.geometry['min_range']:.2f}")
    row("fov (deg)", lambda f: f"{f.geometry['fov_deg']:.1f}")
    row("fit time (s)", lambda f: f"{f.runtime_s:.1f}")
    return "\n".join(lines) + "\n"


def run(args) -> int:
    import numpy as np

    from ..config import config_from_toml
    from ..errors import ConfigError
    from ..fileio import atomic_write_json, atomic_write_text, check_outputs
    from ..learning.executors import check_workers, make_executor
    from ..realdata.datasets import FORMATS, load
    from ..realdata.fragment import config_fragment
    from ..realdata.log import check_folder
    from ..realdata.noisefit import fit_noise, fit_noise_robots, replicates_for
    from ..sim.scenarios import check_seed

    fmt = args.fit_noise_command

    robots = [args.robot] if args.robots is None else _parse_robots(args.robots)
    if min(robots) < 1:
        raise SlampilotError(f"--robot/--robots: robot numbers start at 1, got {min(robots)}")
    if args.robot not in robots:
        raise SlampilotError(f"--robots: must include --robot {args.robot}, got {args.robots!r}")
    inputs = {}
    for r in robots:
        inputs.update({f"{k} of robot {r}": p
                       for k, p in FORMATS[fmt].input_files(args.dir, r).items()})
    inputs.update(data_folder_files(args.dir))  # after the robots' own, which keep their names
    if Path(args.out).suffix.lower() != ".toml":
        raise SlampilotError(f"--out: {args.out}: the config fragment must be a .toml file")
    check_outputs({"out": args.out, "json": args.json, "plot": args.plot}, inputs)
    if args.plot:
        from ..drawing import figure_format
        figure_format(args.plot)  # an unusable suffix fails before the work, not after
    folder = check_folder(args.dir)
    asked = (os.cpu_count() or 1) if args.workers is None else args.workers
    check_workers(asked)  # the training's rule: from 1 to a few per core
    check_seed(args.seed)  # the library's rule: an integer in the config's range
    if args.interval in ("log-normal", "percentile") and args.bootstrap == 0:
        raise ArgumentError("bootstrap", f"0 replicates give no {args.interval} interval; "
                                         f"give replicates, or --interval sandwich|hessian "
                                         f"(no refits)")
    args.interval = args.interval or "log-normal"
    bars = TqdmProgress(enabled=not args.quiet, leave=False)
    # Robot r's bootstrap draws from child r - 1 of the seed, whichever robots are fitted beside
    # it and in whatever order (the children that spawn() gives a list 1, 2, ..., in order).
    seeds = [np.random.SeedSequence(args.seed, spawn_key=(r - 1,)) for r in robots]
    options = {"step": args.step, "fit_fraction": args.fit_fraction, "segments": args.segments,
               "bootstrap": args.bootstrap, "cross_terms": args.cross_terms,
               "kind": args.filter_kind, "latency": args.latency, "interval": args.interval}
    replicates = replicates_for(args.bootstrap, args.interval)
    # Each robot's fit before its bootstrap, then every replicate's refit: the tasks there are.
    workers = min(asked, max(len(robots), len(robots) * replicates))
    try:
        if workers == 1:
            fits = [fit_noise(load(fmt, folder, r), rng=np.random.default_rng(ss),
                              callback=bars, **options) for r, ss in zip(robots, seeds)]
        else:
            # The same fits as one after another here: each robot's bootstrap draws from its
            # own seed, and its refits start from its estimate whichever worker makes them.
            ex = make_executor(workers)
            try:
                logs = [load(fmt, folder, r) for r in robots]
                rngs = [np.random.default_rng(ss) for ss in seeds]
                if len(robots) == 1:  # its fit here, its refits in the workers
                    fits = [fit_noise(logs[0], rng=rngs[0], callback=bars, executor=ex,
                                      **options)]
                else:
                    fits = fit_noise_robots(logs, rngs, executor=ex, callback=bars, **options)
            finally:
                ex.close()
    finally:
        bars.close()
    main_fit = fits[robots.index(args.robot)]
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    text = config_fragment(main_fit, folder.resolve().name, date)
    try:  # before it replaces --out: a fragment that does not load never takes a good one's place
        config_from_toml(text)
    except ConfigError as exc:
        raise SlampilotError(f"--out: {args.out}: not written: the fit of robot {args.robot} "
                             f"does not make a valid config ({exc})") from None
    atomic_write_text(args.out, text)
    if args.plot:
        from ..plots import plot_noise_fits
        plot_noise_fits(fits, args.plot)
    if args.json:
        atomic_write_json(args.json, {"dataset": folder.resolve().name, "date": date,
                                "written": str(args.out), "robot": args.robot,
                                "fits": [f.summary() for f in fits]})
    sys.stdout.write(report_text(fits))
    sys.stdout.write(f"\nwrote {args.out} (robot {args.robot})\n")
    return 0
