"""The ``slampilot`` command line."""

from __future__ import annotations

import argparse
import sys

from . import __version__
from .config import load_config
from .errors import SlampilotError


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _add_config_args(p: argparse.ArgumentParser, positional: bool = False) -> None:
    if positional:
        p.add_argument("config", nargs="?", default=None, help="TOML config (default: built-in)")
    else:
        p.add_argument("--config", "-c", default=None, help="TOML config (default: built-in)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set noise.rot=0.4 (repeatable)")


def _config(args):
    return load_config(args.config, args.overrides)


def _write_json(path, obj) -> None:
    """Write a command's JSON output atomically; a failure is a one-line error."""
    from .fileio import atomic_write_json

    try:
        atomic_write_json(path, obj)
    except OSError as exc:
        raise SlampilotError(f"{path}: cannot write JSON ({exc.strerror or exc})") from None


# -- config --------------------------------------------------------------------------------------

def _cmd_config_show(args) -> int:
    sys.stdout.write(_config(args).to_toml())
    return 0


# -- replay (real data) ----------------------------------------------------------------------------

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


def _add_replay_parser(sub) -> None:
    # Defaults come from slampilot.replay, imported lazily there; repeated here as literals so
    # building the parser does not compile anything.
    p_replay = sub.add_parser("replay", help="run EKF-SLAM over a real robot log")
    replay_sub = p_replay.add_subparsers(dest="replay_command", metavar="DATASET",
                                         parser_class=_Parser)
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
    p.add_argument("--trans-noise", type=_nonnegative_float, default=0.2,
                   help="odometry translation std per metre of each log step (default 0.2)")
    p.add_argument("--rot-noise", type=_nonnegative_float, default=0.2,
                   help="odometry rotation std per radian of each log step (default 0.2)")
    p.add_argument("--trans-from-rot", type=_nonnegative_float, default=0.0,
                   help="cross term: translation std per radian turned (default 0)")
    p.add_argument("--rot-from-trans", type=_nonnegative_float, default=0.0,
                   help="cross term: rotation std per metre driven (default 0)")
    p.add_argument("--floor-xy", type=_nonnegative_float, default=0.0,
                   help="random-walk position noise, m per sqrt(s), so a robot standing still "
                        "still loses certainty (default 0: off)")
    p.add_argument("--floor-rot", type=_nonnegative_float, default=0.0,
                   help="random-walk heading noise, rad per sqrt(s) (default 0: off)")
    p.add_argument("--range-std", type=_positive_float, default=0.1,
                   help="range noise std, m (default 0.1)")
    p.add_argument("--bearing-std", type=_positive_float, default=0.05,
                   help="bearing noise std, rad (default 0.05)")
    p.add_argument("--gate", type=_positive_float, default=None,
                   help="chi-square gate on the innovation of re-sightings, e.g. 13.8 "
                        "(default: none)")
    p.set_defaults(func=_cmd_replay_mrclam)


def _cmd_replay_mrclam(args) -> int:
    from .motion import OdometryModel
    from .replay import replay_mrclam

    if args.plot:
        from .plots import figure_format
        figure_format(args.plot)  # an unusable suffix fails before the replay, not after
    result = replay_mrclam(
        args.dir, args.robot,
        motion=OdometryModel(args.trans_noise, args.rot_noise, args.trans_from_rot,
                             args.rot_from_trans),
        range_std=args.range_std, bearing_std=args.bearing_std,
        gate=float("inf") if args.gate is None else args.gate,
        floor_xy=args.floor_xy, floor_rot=args.floor_rot)
    outliers = set(result.outliers)
    errors = {d["subject"]: d["error_m"] for d in result.per_landmark}
    out = [f"MRCLAM replay, robot {result.robot}", "subject  error_m  flag"]
    for subj in result.subjects.tolist():
        if subj in errors:
            flag = "OUTLIER" if subj in outliers else ""
            out.append(f"{subj:7d}  {errors[subj]:7.3f}  {flag}".rstrip())
        else:
            out.append(f"{subj:7d}  {'-':>7}  not mapped")
    out += [f"landmarks mapped: {result.landmarks_mapped}",
            f"median error:     {result.median_error_m:.3f} m",
            f"RMSE:             {result.rmse_m:.3f} m "
            f"(without outliers {result.rmse_inliers_m:.3f} m)",
            f"outliers:         {', '.join(map(str, result.outliers)) or 'none'}",
            f"runtime:          {result.runtime_s:.3f} s "
            f"(filter only; {result.updates} updates, {result.gated} gated)"]
    # Write the outputs before printing, so a failure to write is the only thing reported.
    if args.plot:
        from .plots import plot_replay
        try:
            plot_replay(result, args.plot)
        except OSError as exc:
            raise SlampilotError(f"{args.plot}: cannot write plot ({exc.strerror or exc})") \
                from None
    if args.json:
        _write_json(args.json, result.summary())
    sys.stdout.write("\n".join(out) + "\n")
    return 0


# -- drive ---------------------------------------------------------------------------------------

def _parse_floats(text: str, what: str, n: int | None = None) -> list[float]:
    import math

    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise SlampilotError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if n is not None and len(vals) != n:
        raise SlampilotError(f"{what}: expected {n} numbers, got {len(vals)}")
    if not all(math.isfinite(v) for v in vals):
        raise SlampilotError(f"{what}: values must be finite, got {text!r}")
    return vals


def make_trial(cfg, seed: int, legs: int, start: str | None = None,
               waypoints: str | None = None):
    """One trial: landmarks and noise from ``seed``; start and waypoints sampled or given.

    ``start`` is ``"x,y,theta"``; ``waypoints`` is ``"x,y;x,y;..."`` (at least ``legs``).
    """
    import numpy as np

    from .rollout import Scenarios
    from .world import inside

    extra = max(cfg.lookahead - 1, 0)
    sc = Scenarios.sample(cfg, seed, 1, legs, extra_waypoints=extra)
    if start is not None:
        s = np.array(_parse_floats(start, "--start", 3))
        if not inside(s[:2], cfg.world.size):
            raise SlampilotError(f"--start {start}: outside the {cfg.world.size:g} m world")
        sc.start[0] = s
    if waypoints is not None:
        pts = np.array([_parse_floats(p, "--waypoints", 2) for p in waypoints.split(";") if p])
        if len(pts) < legs:
            raise SlampilotError(f"--waypoints: {legs} legs need {legs} waypoints, got {len(pts)}")
        bad = ~inside(pts, cfg.world.size)
        if bad.any():
            p = pts[bad][0]
            raise SlampilotError(f"--waypoints: waypoint ({p[0]:g}, {p[1]:g}) is outside the "
                                 f"{cfg.world.size:g} m world")
        # Pad the lookahead with the sampled ones beyond what was given.
        if len(pts) < sc.waypoints.shape[1]:
            pts = np.concatenate([pts, sc.waypoints[0, len(pts):]])
        sc.waypoints = pts[None, : sc.waypoints.shape[1]].copy()
    chain = np.concatenate([sc.start[:, :2], sc.waypoints[0, :legs]])
    gaps = np.hypot(*np.diff(chain, axis=0).T)
    if np.any(gaps <= cfg.controller.arrival_radius):
        i = int(np.argmax(gaps <= cfg.controller.arrival_radius))
        raise SlampilotError(f"zero-length leg: leg {i + 1} is {gaps[i]:.3g} m long, within the "
                             f"arrival radius {cfg.controller.arrival_radius:g} m")
    return sc


def parse_controller(spec: str, cfg):
    """A controller from ``hand``, ``oracle``, ``action:K`` or ``policy:FILE``."""
    from .rollout import FixedAction, HandController
    from .splines import ActionSet

    if spec == "hand":
        return HandController()
    if spec.startswith("action:"):
        try:
            k = int(spec.split(":", 1)[1])
        except ValueError:
            raise SlampilotError(f"--controller {spec}: expected action:K with an integer K") \
                from None
        ActionSet.from_config(cfg.actions).check_index(k)
        return FixedAction(k)
    if spec == "oracle":
        from .evaluation import OracleController
        return OracleController()
    if spec.startswith("policy:"):
        from .policy import Policy
        from .psdp import PolicyController
        return PolicyController(Policy.load(spec.split(":", 1)[1]))
    raise SlampilotError(f"--controller {spec!r}: expected hand, oracle, action:K or policy:FILE")


def _cmd_drive(args) -> int:
    from .rollout import LegSimulator, drive

    cfg = _config(args)
    controller = parse_controller(args.controller, cfg)
    if getattr(controller, "policy", None) is not None and args.config is None:
        cfg = controller.policy.config.replace(**_overrides(args))
    legs = args.legs if args.legs is not None else max(cfg.lookahead, 1)
    if legs < 1:
        raise SlampilotError(f"--legs must be >= 1, got {legs}")
    seed = cfg.seed if args.seed is None else args.seed
    sc = make_trial(cfg, seed, legs, args.start, args.waypoints)
    sim = LegSimulator(cfg)
    res = drive(sim, controller, sc, legs, record=bool(args.plot))
    summary = {"controller": controller.name, "seed": seed, "legs": legs, **res.summary(0),
               "actions": res.actions[0].tolist()}
    if args.plot:
        from .plots import plot_trial
        plot_trial(cfg, sc, res, args.plot)
    if args.json:
        _write_json(args.json, summary)
    lines = [f"controller        {controller.name}   (seed {seed}, {legs} legs)",
             f"pose_uncertainty  {summary['pose_uncertainty']:.5f}  (trace of pose covariance)",
             f"map_uncertainty   {summary['map_uncertainty']:.4f}",
             f"map_sse           {summary['map_sse']:.4f} m^2",
             f"path_length_m     {summary['path_length_m']:.2f}",
             f"steps             {summary['steps']}",
             f"failures          {summary['failures']}",
             f"actions           {' '.join(map(str, summary['actions']))}"]
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def _add_drive_parser(sub) -> None:
    p = sub.add_parser("drive", help="drive one trial with a controller and print its metrics")
    _add_config_args(p)
    p.add_argument("--controller", default="hand",
                   help="hand | oracle | action:K | policy:FILE (default: hand)")
    p.add_argument("--legs", type=int, default=None,
                   help="legs to drive (default: the config's lookahead)")
    p.add_argument("--seed", type=int, default=None, help="trial seed (default: config seed)")
    p.add_argument("--start", default=None, metavar="X,Y,THETA", help="start pose")
    p.add_argument("--waypoints", default=None, metavar="X,Y;X,Y;...", help="waypoints")
    p.add_argument("--plot", default=None, metavar="PNG", help="write a trajectory plot")
    p.add_argument("--json", default=None, metavar="OUT", help="write the metrics as JSON")
    p.set_defaults(func=_cmd_drive)


# -- evaluate ------------------------------------------------------------------------------------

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


def _overrides(args) -> dict[str, str]:
    out = {}
    for o in args.overrides:
        if "=" not in o:
            raise SlampilotError(f"--set {o}: expected KEY=VALUE")
        k, v = o.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _format_report(rep: dict) -> str:
    from .evaluation import METRICS

    def num(x, w=9):
        return f"{'-':>{w}}" if x is None else f"{x:{w}.4g}"

    def ci(c):
        return f"[{'-':>7}, {'-':>7}]" if c[0] is None else f"[{c[0]:7.4g}, {c[1]:7.4g}]"

    lines = [f"{rep['trials']} trials of {rep['legs']} legs, landmarks "
             f"{','.join(map(str, rep['landmark_counts']))}, seed {rep['seed']}; "
             f"mean [95% t-interval]", ""]
    head = f"{'controller':<10}" + "".join(f" {m:>27}" for m in METRICS) + \
        f" {'failures':>8} {'ms/decision':>11}"
    lines += [head, "-" * len(head)]
    for name, c in rep["controllers"].items():
        row = f"{name:<10}" + "".join(f" {num(c[m]['mean'])} {ci(c[m]['ci95'])}" for m in METRICS)
        lines.append(row + f" {c['failures']:8d} {num(c['decision_ms'], 11)}")
    if "fraction_better" in rep:
        lines += ["", "fraction of trials in which learned beats hand [Wilson 95%]:",
                  f"{'landmarks':<10}" + "".join(f" {m:>27}" for m in METRICS)]

        def frow(label, fb):
            return f"{label:<10}" + "".join(
                f"    {fb[m]['value']:6.3f} [{fb[m]['ci95'][0]:.3f}, {fb[m]['ci95'][1]:.3f}]"
                for m in METRICS)

        for n, d in rep["by_landmarks"].items():
            lines.append(frow(f"{n} ({d['trials']})", d["fraction_better"]))
        lines.append(frow("all", rep["fraction_better"]))
        for other, fb in rep.get("learned_beats", {}).items():
            if other != "hand":
                lines.append(frow(f"vs {other}", fb))
    if "oracle_gain_fraction" in rep:
        gci = rep.get("oracle_gain_fraction_ci95") or [None, None]
        lines += ["", "learned's share of the oracle's gain over hand, (hand - learned) / "
                      f"(hand - oracle), mean pose uncertainty: "
                      f"{num(rep['oracle_gain_fraction'], 0)} {ci(gci)} (bootstrap); "
                      f"with medians: {num(rep.get('oracle_gain_fraction_median'), 0)}",
                  f"decision time oracle / learned: {num(rep['decision_speedup_vs_oracle'], 0)}x "
                  f"batched, {num(rep.get('decision_speedup_vs_oracle_single'), 0)}x one state "
                  f"at a time"]
    return "\n".join(lines) + "\n"


def _evaluation_plots(rep: dict, comp, cfg, policy, directory) -> list[str]:
    from pathlib import Path

    import numpy as np

    from .plots import plot_evaluation_metrics, plot_fraction_better, plot_trial_comparison
    from .psdp import PolicyController
    from .rollout import HandController, LegSimulator, drive

    d = Path(directory)
    written = [d / "metrics.png"]
    plot_evaluation_metrics(rep, written[-1])
    if "fraction_better" in rep:
        written.append(d / "fraction_better.png")
        plot_fraction_better(rep, written[-1])
    # One trajectory comparison: trial 0 of the landmark count nearest the config's.
    counts = np.array(comp.landmark_counts)
    i = int(np.argmin(np.abs(counts - cfg.world.landmarks)))
    sc = comp.scenarios[i].subset([0])
    sim = LegSimulator(cfg)
    res = [drive(sim, c, sc, comp.legs, record=True)
           for c in (PolicyController(policy, name="learned"), HandController())]
    written.append(d / "trajectory.png")
    import logging
    mpl_log = logging.getLogger("matplotlib.axes._base")  # the zoom's aspect notice
    level = mpl_log.level
    mpl_log.setLevel(logging.ERROR)
    try:
        plot_trial_comparison(cfg, sc, res, written[-1],
                              title=f"learned vs hand: {counts[i]} landmarks, trial 0 "
                                    f"(pose unc. {res[0].pose_uncertainty[0]:.4f} vs "
                                    f"{res[1].pose_uncertainty[0]:.4f})")
    finally:
        mpl_log.setLevel(level)
    return [str(p) for p in written]


def _cmd_evaluate(args) -> int:
    from pathlib import Path

    from .evaluation import evaluate
    from .policy import Policy

    policy = Policy.load(args.policy)
    chained = Policy.load(args.chained) if args.chained else None
    if args.config is None:
        cfg = policy.config.replace(**_overrides(args))
    else:
        cfg = _config(args)
    trials = cfg.eval.trials if args.trials is None else args.trials
    if trials < 1:
        raise SlampilotError(f"--trials must be >= 1, got {trials}")
    legs = (cfg.eval.legs or policy.horizon) if args.legs is None else args.legs
    if legs < 1:
        raise SlampilotError(f"--legs must be >= 1, got {legs}")
    counts = list(cfg.eval.landmarks) if args.landmarks is None else _parse_counts(args.landmarks)
    if trials < len(counts):
        raise SlampilotError(f"--trials {trials}: need at least one trial per landmark count "
                             f"({len(counts)} counts)")
    seed = cfg.seed if args.seed is None else args.seed
    if args.plots:
        from .plots import figure_format
        figure_format("x.png")  # loads matplotlib before the long part
        try:
            Path(args.plots).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SlampilotError(f"{args.plots}: cannot create plot folder "
                                 f"({exc.strerror or exc})") from None
    rep, comp = evaluate(policy, cfg, trials, legs, counts, seed, progress=not args.quiet,
                         chained_policy=chained, return_comparison=True)
    rep["policy"] = str(args.policy)
    if args.plots:
        try:
            rep["plots"] = _evaluation_plots(rep, comp, cfg, policy, args.plots)
        except OSError as exc:
            raise SlampilotError(f"{args.plots}: cannot write plots ({exc.strerror or exc})") \
                from None
    if args.json:
        _write_json(args.json, rep)
    sys.stdout.write(_format_report(rep))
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
                   help="landmark counts to split the trials over (default: eval.landmarks)")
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
    from .training import log_path, train

    cfg = _config(args)
    t0 = __import__("time").perf_counter()
    try:
        policy = train(cfg, args.out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, progress=not args.quiet)
    except KeyboardInterrupt:
        sys.stderr.write("slampilot: interrupted; finished chunks are kept: rerun with --resume "
                         "to continue\n")
        return 130
    wall = __import__("time").perf_counter() - t0
    legs = policy.training.get("legs", 0)
    sys.stdout.write(f"wrote {args.out}: {policy.horizon}-step policy, "
                     f"{cfg.psdp.m1} start states x {cfg.n_actions} actions x m2={cfg.psdp.m2}, "
                     f"{legs} legs in {wall:.1f} s (log: {log_path(args.out)})\n")
    return 0


def _cmd_policy_info(args) -> int:
    import json

    from .policy import Policy
    from .training import log_path

    policy = Policy.load(args.file)
    if args.json:
        sys.stdout.write(json.dumps(policy.info(), indent=2) + "\n")
        return 0
    sys.stdout.write(policy.format_info(config=not args.brief))
    log = log_path(args.file)
    if log.exists():
        try:
            steps = json.loads(log.read_text()).get("steps", {})
            for t in sorted(steps, key=int):
                s = steps[t]
                sys.stdout.write(f"training log: pi_{t}: {s['seconds']:.1f} s wall, "
                                 f"{s['legs_per_second']:.0f} legs/s, SVM {s['svm_seconds']:.2f} s\n")
        except (ValueError, KeyError, TypeError):
            pass
    return 0


def _add_train_parsers(sub) -> None:
    p = sub.add_parser("train", help="learn a policy with PSDP")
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
    p.set_defaults(func=_cmd_train)

    p_pol = sub.add_parser("policy", help="inspect policy files")
    pol_sub = p_pol.add_subparsers(dest="policy_command", metavar="ACTION", parser_class=_Parser)
    p_info = pol_sub.add_parser("info", help="what a policy file holds")
    p_info.add_argument("file")
    p_info.add_argument("--json", action="store_true", help="machine-readable output")
    p_info.add_argument("--brief", action="store_true", help="leave out the config")
    p_info.set_defaults(func=_cmd_policy_info)


# -- reproduce -------------------------------------------------------------------------------------

def _cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    res = reproduce(args.scale, args.out, workers=args.workers, progress=not args.quiet)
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
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_reproduce)


# -- bench ---------------------------------------------------------------------------------------

def _cmd_bench(args) -> int:
    from .bench import format_bench, run_bench

    if args.legs < 1 or args.reference_legs < 0:
        raise SlampilotError("--legs must be >= 1 and --reference-legs >= 0")
    policy = None
    if args.policy:
        from .policy import Policy
        policy = Policy.load(args.policy)

    def say(msg: str) -> None:
        if not args.quiet:
            sys.stderr.write(f"bench: {msg}\n")

    res = run_bench(policy=policy, legs=args.legs, reference_legs=args.reference_legs,
                    quick=args.quick, progress=say)
    if args.policy:
        res["policy"]["file"] = str(args.policy)
    if args.json:
        _write_json(args.json, res)
    sys.stdout.write(format_bench(res))
    return 0


def _add_bench_parser(sub) -> None:
    p = sub.add_parser("bench", help="measure the engine, the decisions and the projected "
                                     "training time",
                       description="In one run: legs/s of the compiled engine and of the NumPy "
                                   "reference on the default config and their ratio; decisions "
                                   "per second of a four-step policy; the projected wall time "
                                   "of the paper's four-step training; the cost model (flops "
                                   "per leg against the machine's rate).")
    p.add_argument("--json", default=None, metavar="OUT", help="write the figures as JSON")
    p.add_argument("--policy", default=None, metavar="FILE",
                   help="time the decisions of this policy (default: train a representative "
                        "four-step one, the last PSDP step of the paper's config)")
    p.add_argument("--legs", type=int, default=4000, help="engine legs (default 4000)")
    p.add_argument("--reference-legs", type=int, default=100,
                   help="NumPy reference legs, the first of the engine's (default 100)")
    p.add_argument("--quick", action="store_true",
                   help="smaller samples: representative policy on m1 = 200, 5-state chunks, "
                        "no concurrency check (about 20 s)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=_cmd_bench)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="slampilot",
                     description="Learn exploration trajectories that keep an EKF-SLAM map "
                                 "accurate (Kollar & Roy, ICRA 2006).")
    parser.add_argument("--version", action="version", version=f"slampilot {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p_config = sub.add_parser("config", help="inspect configurations")
    config_sub = p_config.add_subparsers(dest="config_command", metavar="ACTION",
                                         parser_class=_Parser)
    p_show = config_sub.add_parser("show", help="print the resolved config as TOML")
    _add_config_args(p_show, positional=True)
    p_show.set_defaults(func=_cmd_config_show)

    # -- replay (real data) --
    _add_replay_parser(sub)
    # -- drive --
    _add_drive_parser(sub)
    _add_train_parsers(sub)
    _add_evaluate_parser(sub)
    _add_reproduce_parser(sub)
    _add_bench_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2 if args.command is None else 2
    try:
        return int(func(args) or 0)
    except SlampilotError as exc:
        sys.stderr.write(f"slampilot: error: {exc}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("slampilot: interrupted\n")
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
