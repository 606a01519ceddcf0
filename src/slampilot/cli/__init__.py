"""The ``slampilot`` command line: parse arguments, call the library, print, map errors.

Nothing here computes: every command is a call into the library, its result rendered by
:mod:`slampilot.cli.render`, its progress drawn with tqdm from the library's callbacks, and
a library error that names a parameter shown with the flag that set it.
"""

from __future__ import annotations

import argparse
import sys
import time

from .. import __version__
from ..config import load_config
from ..errors import ArgumentError, SlampilotError
from . import fit_noise

# Library parameter -> the flag that sets it, for every command.
FLAGS = {"out": "--out", "workers": "--workers", "scale": "--scale", "resume": "--resume",
         "trials": "--trials", "legs": "--legs", "landmark_counts": "--landmarks",
         "seed": "--seed", "start": "--start", "waypoints": "--waypoints",
         "controller": "--controller", "plot": "--plot", "plots": "--plots", "json": "--json",
         "policy": "--policy", "chained": "--chained", "config": "--config",
         "trans_noise": "--trans-noise", "rot_noise": "--rot-noise",
         "trans_from_rot": "--trans-from-rot", "rot_from_trans": "--rot-from-trans",
         "range_std": "--range-std", "bearing_std": "--bearing-std", "gate": "--gate",
         "floor_xy": "--floor-xy", "floor_rot": "--floor-rot",
         "reference_legs": "--reference-legs", "algo": "--algo", "budget_m": "--budget-m",
         "pairs": "--pairs", "worlds": "--worlds"}
FLAGS.update(fit_noise.FLAGS)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


class TqdmProgress:
    """A :data:`~slampilot.progress.ProgressCallback` that draws one tqdm bar per task on
    stderr (nothing when ``enabled`` is False)."""

    def __init__(self, enabled: bool = True, leave: bool = True):
        self.enabled = enabled
        self.leave = leave
        self.bars: dict = {}

    def __call__(self, p) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        bar = self.bars.get(p.task)
        if bar is None:
            bar = self.bars[p.task] = tqdm(total=p.total, desc=p.task, unit=p.unit,
                                           unit_scale=p.unit == "leg", dynamic_ncols=True,
                                           leave=self.leave)
        bar.update(p.done - bar.n)
        if p.note:
            bar.set_postfix_str(p.note)
        if p.finished:
            bar.close()
            del self.bars[p.task]

    def close(self) -> None:
        for bar in self.bars.values():
            bar.close()
        self.bars.clear()


def _add_config_args(p: argparse.ArgumentParser, positional: bool = False) -> None:
    if positional:
        p.add_argument("config", nargs="?", default=None, help="TOML config (default: built-in)")
    else:
        p.add_argument("--config", "-c", default=None, help="TOML config (default: built-in)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set noise.rot=0.4 (repeatable)")


def _config(args):
    return load_config(args.config, args.overrides)


def _policy_config(args, policy):
    """The config a policy command runs in: ``--config`` if given, else the policy's own, with
    the ``--set`` overrides either way."""
    return _config(args) if args.config is not None else policy.config.with_overrides(
        args.overrides)


def _write_json(path, obj) -> None:
    """Write a command's JSON output atomically; a failure (or a non-finite number in ``obj``)
    is a one-line error."""
    from ..fileio import atomic_write_json

    try:
        atomic_write_json(path, obj)
    except OSError as exc:
        raise SlampilotError(f"{path}: cannot write JSON ({exc.strerror or exc})") from None


def world_inputs(cfg) -> dict:
    """The files a config's worlds are read from (its landmark and obstacle files), as inputs
    that no output may overwrite."""
    return {"the landmark file": cfg.world.landmark_file or None,
            "the obstacle file": cfg.obstacles.file or None}


def _check_outputs(outputs: dict, inputs: dict) -> None:
    """Refuse outputs that are inputs (or each other) before the work: see
    :func:`slampilot.fileio.check_outputs`; a figure's suffix is checked too."""
    from ..fileio import check_outputs

    check_outputs(outputs, inputs)
    if outputs.get("plot"):
        from ..plots import figure_format
        figure_format(outputs["plot"])  # an unusable suffix fails before the work, not after


def _write_plot(path, plot) -> None:
    """Call ``plot()`` (which writes ``path``); an OS failure is a one-line error."""
    try:
        plot()
    except OSError as exc:
        raise SlampilotError(f"{path}: cannot write plot ({exc.strerror or exc})") from None


def _finite_float(allow_zero: bool):
    """An argparse type: a finite float > 0 (or >= 0 with ``allow_zero``)."""
    rule = "a non-negative" if allow_zero else "a positive"

    def parse(text: str) -> float:
        try:
            val = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        ok = (val >= 0 if allow_zero else val > 0) and val != float("inf")
        if not ok:
            raise argparse.ArgumentTypeError(f"must be {rule} finite number: {text!r}")
        return val

    return parse


_positive_float = _finite_float(allow_zero=False)
_nonnegative_float = _finite_float(allow_zero=True)


def _parse_floats(text: str, flag: str, n: int | None = None) -> list[float]:
    import math

    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise SlampilotError(f"{flag}: expected comma-separated numbers, got {text!r}") from None
    if n is not None and len(vals) != n:
        raise SlampilotError(f"{flag}: expected {n} numbers, got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise SlampilotError(f"{flag}: values must be finite, got {text!r}")
    return vals


def _parse_counts(text: str) -> list[int]:
    try:
        vals = [int(p.strip()) for p in text.split(",")]
    except ValueError:
        raise SlampilotError(f"--landmarks: expected comma-separated integers, got {text!r}") \
            from None
    if any(v < 0 or v > 500 for v in vals):
        raise SlampilotError(f"--landmarks: counts must be between 0 and 500, got {text!r}")
    if len(set(vals)) != len(vals):
        raise SlampilotError(f"--landmarks: counts must be distinct, got {text!r}")
    return vals


# -- config --------------------------------------------------------------------------------------

def _cmd_config_show(args) -> int:
    sys.stdout.write(_config(args).to_toml())
    return 0


# -- replay (real data) ----------------------------------------------------------------------------

def add_dataset_command(sub, name: str, help: str):
    """A command whose action is a data set (``replay mrclam``, ``fit-noise mrclam``): its
    subparsers, to which each data set is added."""
    cmd = sub.add_parser(name, help=help)
    datasets = cmd.add_subparsers(dest=f"{name.replace('-', '_')}_command", metavar="DATASET",
                                  parser_class=_Parser)
    cmd.set_defaults(_actions=datasets, _parser=cmd)
    return datasets


def _add_replay_parser(sub) -> None:
    # Defaults come from slampilot.replay, imported lazily there; repeated here as literals so
    # building the parser does not compile anything.
    replay_sub = add_dataset_command(sub, "replay", "run EKF-SLAM over a real robot log")
    p = replay_sub.add_parser(
        "mrclam", help="UTIAS MRCLAM data set: map one robot's log, judge it against ground truth",
        description="Replay RobotN_Odometry.dat and RobotN_Measurement.dat through EKF-SLAM, "
                    "align the map to Landmark_Groundtruth.dat (robust rigid fit) and report "
                    "per-landmark errors.")
    p.add_argument("dir", metavar="DIR",
                   help="data set folder, e.g. ../shared/data/mrclam/MRCLAM_Dataset1")
    p.add_argument("--robot", "-r", type=int, required=True, help="robot number, 1..5")
    p.add_argument("--json", metavar="OUT", default=None, help="write the report as JSON")
    p.add_argument("--plot", metavar="PNG", default=None, help="write a map figure")
    p.add_argument("--trans-noise", type=_nonnegative_float, default=None,
                   help="odometry translation std per metre of each log step (default 0.2)")
    p.add_argument("--rot-noise", type=_nonnegative_float, default=None,
                   help="odometry rotation std per radian of each log step (default 0.2)")
    p.add_argument("--trans-from-rot", type=_nonnegative_float, default=None,
                   help="cross term: translation std per radian turned (default 0)")
    p.add_argument("--rot-from-trans", type=_nonnegative_float, default=None,
                   help="cross term: rotation std per metre driven (default 0)")
    p.add_argument("--floor-xy", type=_nonnegative_float, default=0.0,
                   help="random-walk position noise, m per sqrt(s), so a robot standing still "
                        "still loses certainty (default 0: off)")
    p.add_argument("--floor-rot", type=_nonnegative_float, default=0.0,
                   help="random-walk heading noise, rad per sqrt(s) (default 0: off)")
    p.add_argument("--range-std", type=_positive_float, default=None,
                   help="range noise std, m (default 0.1)")
    p.add_argument("--bearing-std", type=_positive_float, default=None,
                   help="bearing noise std, rad (default 0.05)")
    p.add_argument("--filter-kind", choices=["inekf", "ekf"], default="inekf",
                   help="EKF update: right-invariant (default) or textbook (filter.kind)")
    p.add_argument("--latency", type=float, default=None,
                   help="seconds by which each sighting's recorded time lags the moment it was "
                        "taken (sensor.latency; default 0)")
    p.add_argument("--gate", type=_positive_float, default=None,
                   help="chi-square gate on the innovation of re-sightings, e.g. 13.8 "
                        "(default: none)")
    _add_config_args(p)
    p.set_defaults(func=_cmd_replay_mrclam)


# The replay's noise flags and their defaults (per log step); a --config replaces them all.
_REPLAY_NOISE = {"trans_noise": 0.2, "rot_noise": 0.2, "trans_from_rot": 0.0,
                 "rot_from_trans": 0.0, "range_std": 0.1, "bearing_std": 0.05}


def _replay_noise(args) -> dict:
    """The replay's noise: the flags (per log step), or a config's ``[noise]`` and ``[sensor]``
    stds per ``robot.dt`` step (e.g. a ``slampilot fit-noise`` fragment) and its filter kind."""
    given = [k for k in _REPLAY_NOISE if getattr(args, k) is not None]
    if args.config is None and not args.overrides:
        vals = {k: (_REPLAY_NOISE[k] if getattr(args, k) is None else getattr(args, k))
                for k in _REPLAY_NOISE}
        return {"motion": (vals["trans_noise"], vals["rot_noise"], vals["trans_from_rot"],
                           vals["rot_from_trans"]), "range_std": vals["range_std"],
                "bearing_std": vals["bearing_std"], "kind": args.filter_kind, "noise_step": 0.0,
                "latency": 0.0 if args.latency is None else args.latency}
    if args.latency is not None:
        given.append("latency")
    if given:
        raise ArgumentError(given[0], "cannot be combined with --config or --set: the config "
                                      "gives the noise")
    cfg = _config(args)
    n = cfg.noise
    return {"motion": (n.trans, n.rot, n.trans_from_rot, n.rot_from_trans),
            "range_std": cfg.sensor.range_std, "bearing_std": cfg.sensor.bearing_std,
            "kind": cfg.filter.kind, "noise_step": cfg.robot.dt, "latency": cfg.sensor.latency}


def _cmd_replay_mrclam(args) -> int:
    from ..models.motion import OdometryModel
    from ..realdata.replay import replay_mrclam
    from .render import replay_report

    from ..realdata.mrclam import input_files

    _check_outputs({"json": args.json, "plot": args.plot},
                   {**input_files(args.dir, args.robot), "the config": args.config})
    noise = _replay_noise(args)
    result = replay_mrclam(
        args.dir, args.robot, motion=OdometryModel(*noise["motion"]),
        range_std=noise["range_std"], bearing_std=noise["bearing_std"],
        gate=float("inf") if args.gate is None else args.gate,
        floor_xy=args.floor_xy, floor_rot=args.floor_rot, kind=noise["kind"],
        noise_step=noise["noise_step"], latency=noise["latency"])
    # Write the outputs before printing, so a failure to write is the only thing reported.
    if args.plot:
        from ..plots import plot_replay
        _write_plot(args.plot, lambda: plot_replay(result, args.plot))
    if args.json:
        _write_json(args.json, result.summary())
    sys.stdout.write(replay_report(result))
    return 0


# -- drive ---------------------------------------------------------------------------------------

def _cmd_drive(args) -> int:
    import numpy as np

    from ..controllers import drive, from_spec, make_trial
    from ..sim import LegSimulator
    from .render import drive_report

    policy_path = (args.controller.split(":", 1)[1] if args.controller.startswith("policy:")
                   else None)
    cfg = _config(args)
    if policy_path and args.config is None:
        from ..learning import load_policy
        cfg = _policy_config(args, load_policy(policy_path))
    # One check once the config names its world files; reading the inputs writes nothing.
    _check_outputs({"json": args.json, "plot": args.plot},
                   {"the config": args.config, "the policy": policy_path or None,
                    **world_inputs(cfg)})
    controller = from_spec(args.controller, cfg)
    legs = args.legs if args.legs is not None else max(cfg.lookahead, 1)
    if legs < 1:
        raise SlampilotError(f"--legs must be >= 1, got {legs}")
    seed = cfg.seed if args.seed is None else args.seed
    start = None if args.start is None else np.array(_parse_floats(args.start, "--start", 3))
    waypoints = None
    if args.waypoints is not None:
        waypoints = np.array([_parse_floats(p, "--waypoints", 2)
                              for p in args.waypoints.split(";") if p]).reshape(-1, 2)
    sc = make_trial(cfg, seed, legs, start, waypoints)
    res = drive(LegSimulator(cfg), controller, sc, legs, record=bool(args.plot))
    summary = {"controller": controller.name, "seed": seed, "legs": legs, **res.summary(0),
               "actions": res.actions[0].tolist()}
    if args.plot:
        from ..plots import plot_trial
        _write_plot(args.plot, lambda: plot_trial(cfg, sc, res, args.plot))
    if args.json:
        _write_json(args.json, summary)
    sys.stdout.write(drive_report(summary))
    return 0


def _add_drive_parser(sub) -> None:
    p = sub.add_parser("drive", help="drive one trial with a controller and print its metrics")
    _add_config_args(p)
    p.add_argument("--controller", default="hand",
                   help="hand | oracle[:map_trace] | action:K | policy:FILE (default: hand)")
    p.add_argument("--legs", type=int, default=None,
                   help="legs to drive (default: the config's lookahead)")
    p.add_argument("--seed", type=int, default=None, help="trial seed (default: config seed)")
    p.add_argument("--start", default=None, metavar="X,Y,THETA", help="start pose")
    p.add_argument("--waypoints", default=None, metavar="X,Y;X,Y;...", help="waypoints")
    p.add_argument("--plot", default=None, metavar="PNG", help="write a trajectory plot")
    p.add_argument("--json", default=None, metavar="OUT", help="write the metrics as JSON")
    p.set_defaults(func=_cmd_drive)


# -- evaluate ------------------------------------------------------------------------------------

def _cmd_evaluate(args) -> int:
    import dataclasses
    from pathlib import Path

    from ..evaluation import evaluate
    from ..learning import load_policy
    from .render import evaluation_report

    plot_paths = None
    if args.plots:
        from ..plots import evaluation_plot_paths

        if Path(args.plots).exists() and not Path(args.plots).is_dir():
            raise SlampilotError(f"--plots: {args.plots} exists and is not a folder")
        plot_paths = evaluation_plot_paths(args.plots)
    policy = load_policy(args.policy)
    chained = load_policy(args.chained) if args.chained else None
    cfg = _policy_config(args, policy)
    # One check once the config names its world files; reading the inputs writes nothing.
    _check_outputs({"json": args.json, "plots": plot_paths},
                   {"the policy": args.policy, "the chained policy": args.chained,
                    "the config": args.config, **world_inputs(cfg)})
    trials = cfg.eval.trials if args.trials is None else args.trials
    if trials < 1:
        raise SlampilotError(f"--trials must be >= 1, got {trials}")
    legs = (cfg.eval.legs or policy.horizon) if args.legs is None else args.legs
    if legs < 1:
        raise SlampilotError(f"--legs must be >= 1, got {legs}")
    if args.landmarks is not None:
        counts = _parse_counts(args.landmarks)
    elif cfg.world.landmark_file:  # one layout: its own count, whatever eval.landmarks says
        counts = [cfg.world.landmarks]
    else:
        counts = list(cfg.eval.landmarks)
    if trials < len(counts):
        raise SlampilotError(f"--trials {trials}: need at least one trial per landmark count "
                             f"({len(counts)} counts)")
    seed = cfg.seed if args.seed is None else args.seed
    if args.plots:
        from ..plots import figure_format
        figure_format("x.png")  # loads matplotlib before the long part
        try:
            Path(args.plots).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SlampilotError(f"{args.plots}: cannot create plot folder "
                                 f"({exc.strerror or exc})") from None
    bars = TqdmProgress(enabled=not args.quiet, leave=False)
    try:
        rep, comp = evaluate(policy, cfg, trials, legs, counts, seed, callback=bars,
                             chained_policy=chained, return_comparison=True)
    finally:
        bars.close()
    rep = dataclasses.replace(rep, policy=str(args.policy))
    if args.plots:
        from ..plots import write_evaluation_plots
        try:
            plots = write_evaluation_plots(rep, comp, cfg, policy, args.plots)
        except OSError as exc:
            raise SlampilotError(f"{args.plots}: cannot write plots ({exc.strerror or exc})") \
                from None
        rep = dataclasses.replace(rep, plots=tuple(plots))
    d = rep.to_dict()
    if args.json:
        _write_json(args.json, d)
    sys.stdout.write(evaluation_report(d))
    return 0


def _add_evaluate_parser(sub) -> None:
    p = sub.add_parser("evaluate", help="judge a policy against hand and a planning oracle",
                       description="Drive the learned policy, the hand controller, the planning "
                                   "oracle (and, for a multi-step policy, the chained one-step "
                                   "policy) on the same trials and compare them.")
    p.add_argument("policy", metavar="POLICY", help="policy file from slampilot train")
    _add_config_args(p)
    p.add_argument("--trials", type=int, default=None, help="trials (default: eval.trials)")
    p.add_argument("--legs", type=int, default=None,
                   help="legs per trial (default: eval.legs, 0 meaning the policy horizon)")
    p.add_argument("--landmarks", default=None, metavar="N,N,...",
                   help="landmark counts to split the trials over (default: eval.landmarks; "
                        "world.landmarks with world.landmark_file)")
    p.add_argument("--seed", type=int, default=None, help="trial seed (default: config seed)")
    p.add_argument("--chained", default=None, metavar="POLICY",
                   help="a separately trained one-step policy to chain on every leg (default: "
                        "pi_1 of POLICY, and only when POLICY has more than one step)")
    p.add_argument("--json", default=None, metavar="OUT", help="write the report as JSON")
    p.add_argument("--plots", default=None, metavar="DIR",
                   help="write metrics.png, fraction_better.png and trajectory.png into DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_evaluate)


# -- train and policy info ---------------------------------------------------------------------

def _cmd_train(args) -> int:
    from ..learning.checkpoint import CheckpointExistsError
    from ..learning.training import log_path, train

    cfg = _config(args)
    if args.algo != "psdp" or args.continuous:
        from .train_network import train_network_command
        return train_network_command(args, cfg, TqdmProgress(enabled=not args.quiet))
    t0 = time.perf_counter()
    bars = TqdmProgress(enabled=not args.quiet)
    try:
        policy = train(cfg, args.out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, callback=bars,
                       inputs={"the config": args.config, **world_inputs(cfg)})
    except CheckpointExistsError as exc:
        raise SlampilotError(f"{exc}; to resume, rerun with --resume") from None
    except KeyboardInterrupt:
        bars.close()
        sys.stderr.write("slampilot: interrupted; finished chunks are kept: rerun with --resume "
                         "to continue\n")
        return 130
    finally:
        bars.close()
    wall = time.perf_counter() - t0
    legs = policy.training.get("legs", 0)
    sys.stdout.write(f"wrote {args.out}: {policy.horizon}-step policy, "
                     f"{cfg.psdp.m1} start states x {cfg.n_actions} actions x m2={cfg.psdp.m2}, "
                     f"{legs} legs in {wall:.1f} s (log: {log_path(args.out)})\n")
    return 0


def _cmd_policy_info(args) -> int:
    import json
    import os

    from ..learning import load_policy
    from ..learning.training import log_path
    from .render import policy_info, training_log

    policy = load_policy(args.file)
    if args.json:
        sys.stdout.write(json.dumps(policy.info(), indent=2) + "\n")
        return 0
    sys.stdout.write(policy_info(policy, config=not args.brief))
    log = log_path(args.file)
    # A network policy's log is its own (wall time, legs/s), shown in its training figures.
    if os.path.lexists(log) and getattr(policy, "kind", "psdp") != "network":
        lines, problem = training_log(log)
        if problem:
            sys.stderr.write(f"slampilot: warning: {log}: {problem}; ignored\n")
        for line in lines:
            sys.stdout.write(line + "\n")
    return 0


def _add_train_parsers(sub) -> None:
    p = sub.add_parser("train", help="learn a policy with PSDP (or a deep-RL baseline)")
    p.add_argument("config", nargs="?", default=None, help="TOML config (default: built-in)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value (repeatable)")
    p.add_argument("--out", required=True, metavar="FILE", help="policy file to write")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: all cores; 1: in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    from .train_network import add_network_arguments
    add_network_arguments(p)
    p.set_defaults(func=_cmd_train)

    p_pol = sub.add_parser("policy", help="inspect policy files")
    pol_sub = p_pol.add_subparsers(dest="policy_command", metavar="ACTION", parser_class=_Parser)
    p_pol.set_defaults(_actions=pol_sub, _parser=p_pol)
    p_info = pol_sub.add_parser("info", help="what a policy file holds")
    p_info.add_argument("file")
    p_info.add_argument("--json", action="store_true", help="machine-readable output")
    p_info.add_argument("--brief", action="store_true", help="leave out the config")
    p_info.set_defaults(func=_cmd_policy_info)


# -- reproduce -------------------------------------------------------------------------------------

def _cmd_reproduce(args) -> int:
    from ..reproduce import reproduce

    bars = TqdmProgress(enabled=not args.quiet, leave=False)
    try:
        cfg = _config(args)
        name = None
        if args.config is not None or args.overrides:
            name = (f"`{args.config}`" if args.config is not None else "the built-in defaults")
            name += "".join(f" `--set {o}`" for o in args.overrides)
        res = reproduce(args.scale, args.out, workers=args.workers, callback=bars, config=cfg,
                        config_name=name)
    finally:
        bars.close()
    held = sum(c["holds"] for c in res["claims"])
    lines = [f"wrote {args.out}/report.md and {args.out}/results.json "
             f"({res['wall_s']:.0f} s, {held} of {len(res['claims'])} claims hold)", ""]
    for c in res["claims"]:
        lines.append(f"[{'holds' if c['holds'] else 'FAILS'}] {c['figure']}: {c['measured']}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def _add_reproduce_parser(sub) -> None:
    p = sub.add_parser("reproduce", help="rerun the paper's experiments and write a report")
    p.add_argument("--scale", default="quick", choices=["quick", "paper"],
                   help="quick (default, minutes) or paper (m1 = 1000, 300 trials)")
    p.add_argument("--out", default="reproduce-out", metavar="DIR",
                   help="output folder (default: reproduce-out)")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes for training (default: all cores)")
    _add_config_args(p)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_reproduce)


# -- bench ---------------------------------------------------------------------------------------

def _cmd_bench(args) -> int:
    from ..bench import run_bench
    from .render import bench_report

    if args.legs < 1 or args.reference_legs < 0:
        raise SlampilotError("--legs must be >= 1 and --reference-legs >= 0")
    _check_outputs({"json": args.json}, {"the policy": args.policy})
    policy = None
    if args.policy:
        from ..learning import load_policy
        policy = load_policy(args.policy)

    def say(msg: str) -> None:
        if not args.quiet:
            sys.stderr.write(f"bench: {msg}\n")

    res = run_bench(policy=policy, legs=args.legs, reference_legs=args.reference_legs,
                    quick=args.quick, progress=say)
    if args.policy:
        res["policy"]["file"] = str(args.policy)
    if args.json:
        _write_json(args.json, res)
    sys.stdout.write(bench_report(res))
    return 0


def _add_bench_parser(sub) -> None:
    p = sub.add_parser("bench", help="measure the engine, the decisions and the projected "
                                     "training time",
                       description="In one run: legs/s of the compiled engine and of the NumPy "
                                   "reference on the default config and their ratio; decisions "
                                   "per second of a four-step policy; the projected wall time "
                                   "of the paper's four-step training.  The full harness with "
                                   "the cost model is benchmarks/engine.py in the repository.")
    p.add_argument("--json", default=None, metavar="OUT", help="write the figures as JSON")
    p.add_argument("--policy", default=None, metavar="FILE",
                   help="time the decisions of this policy (default: train a representative "
                        "four-step one, the last PSDP step of the paper's config)")
    p.add_argument("--legs", type=int, default=4000, help="engine legs (default 4000)")
    p.add_argument("--reference-legs", type=int, default=100,
                   help="NumPy reference legs, the first of the engine's (default 100)")
    p.add_argument("--quick", action="store_true",
                   help="smaller samples: representative policy on m1 = 200 (about 15 s)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=_cmd_bench)


def _cmd_explore(args) -> int:
    from .explore import run_explore

    return run_explore(args, _config, _check_outputs, _write_json, _write_plot, TqdmProgress)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="slampilot",
                     description="Learn exploration trajectories that keep an EKF-SLAM map "
                                 "accurate (Kollar & Roy, ICRA 2006).")
    parser.add_argument("--version", action="version", version=f"slampilot {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p_config = sub.add_parser("config", help="inspect configurations")
    config_sub = p_config.add_subparsers(dest="config_command", metavar="ACTION",
                                         parser_class=_Parser)
    p_config.set_defaults(_actions=config_sub, _parser=p_config)
    p_show = config_sub.add_parser("show", help="print the resolved config as TOML")
    _add_config_args(p_show, positional=True)
    p_show.set_defaults(func=_cmd_config_show)

    # -- replay (real data) --
    _add_replay_parser(sub)
    fit_noise.add_parser(sub, _positive_float)
    # -- drive --
    _add_drive_parser(sub)
    _add_train_parsers(sub)
    _add_evaluate_parser(sub)
    _add_reproduce_parser(sub)
    _add_bench_parser(sub)
    from .explore import add_explore_parser
    add_explore_parser(sub, _add_config_args, _cmd_explore)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        sub = getattr(args, "_parser", None)
        if sub is None:
            parser.print_help()
            return 2
        # "slampilot config": that command's usage error, not the top-level help.
        choices = ", ".join(args._actions.choices)
        sub.print_usage(sys.stderr)
        sys.stderr.write(f"{sub.prog}: error: expected {args._actions.metavar}: {choices}\n")
        return 2
    try:
        return int(func(args) or 0)
    except ArgumentError as exc:
        flag = FLAGS.get(exc.param, exc.param)
        sys.stderr.write(f"slampilot: error: {flag}: {exc.detail}\n")
        return exc.exit_code
    except SlampilotError as exc:
        sys.stderr.write(f"slampilot: error: {exc}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("slampilot: interrupted\n")
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:
        # The last resort for an OS failure no check foresaw (a full disk, a vanished folder):
        # one line, the path and the reason; writes are atomic, so earlier files are intact.
        where = f"{exc.filename}: " if exc.filename else ""
        sys.stderr.write(f"slampilot: error: {where}{exc.strerror or exc}\n")
        return 1
    except MemoryError:
        sys.stderr.write("slampilot: error: out of memory; make the run smaller (see "
                         "SLAMPILOT_MEMORY_LIMIT)\n")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
