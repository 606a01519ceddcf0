"""``slampilot replay mrclam|log DIR --robot N``: EKF-SLAM over a real robot's log, its map judged
against the ground truth (the MRCLAM data set's, or a robot's own text log with its
``landmarks.txt``: :mod:`slampilot.realdata.textlog`)."""

from __future__ import annotations

import sys

from ..errors import ArgumentError
from .common import (add_config_args, add_dataset_command, check_outputs, config_from_args,
                     data_folder_files, nonnegative_float, positive_float, write_json,
                     write_plot)


def add_parser(sub) -> None:
    from ..realdata.datasets import FORMATS

    replay_sub = add_dataset_command(sub, "replay", "run EKF-SLAM over a real robot log")
    for fmt in FORMATS.values():
        _add_format_parser(replay_sub, fmt)


def _add_format_parser(replay_sub, fmt) -> None:
    """``replay FORMAT``: the same options for every log format.  The noise flags' defaults are
    those of :mod:`slampilot.realdata.replay`, repeated here as literals so that building the
    parser compiles nothing."""
    p = replay_sub.add_parser(
        fmt.name, help=f"{fmt.help}: map one robot's log, judge it against the ground truth",
        description="Replay one robot's odometry and landmark sightings through EKF-SLAM, "
                    "align the map to the landmarks' ground truth (robust rigid fit) and "
                    "report per-landmark errors.")
    p.add_argument("dir", metavar="DIR", help=fmt.dir_help)
    p.add_argument("--robot", "-r", type=int, required=True, help=fmt.robot_help)
    p.add_argument("--json", metavar="OUT", default=None, help="write the report as JSON")
    p.add_argument("--plot", metavar="PNG", default=None, help="write a map figure")
    p.add_argument("--trans-noise", type=nonnegative_float, default=None,
                   help="odometry translation std per metre of each log step (default 0.2)")
    p.add_argument("--rot-noise", type=nonnegative_float, default=None,
                   help="odometry rotation std per radian of each log step (default 0.2)")
    p.add_argument("--trans-from-rot", type=nonnegative_float, default=None,
                   help="cross term: translation std per radian turned (default 0)")
    p.add_argument("--rot-from-trans", type=nonnegative_float, default=None,
                   help="cross term: rotation std per metre driven (default 0)")
    p.add_argument("--floor-xy", type=nonnegative_float, default=0.0,
                   help="random-walk position noise, m per sqrt(s), so a robot standing still "
                        "still loses certainty (default 0: off)")
    p.add_argument("--floor-rot", type=nonnegative_float, default=0.0,
                   help="random-walk heading noise, rad per sqrt(s) (default 0: off)")
    p.add_argument("--range-std", type=positive_float, default=None,
                   help="range noise std, m (default 0.1)")
    p.add_argument("--bearing-std", type=positive_float, default=None,
                   help="bearing noise std, rad (default 0.05)")
    p.add_argument("--filter-kind", choices=["inekf", "ekf"], default="inekf",
                   help="EKF update: right-invariant (default) or textbook (filter.kind)")
    p.add_argument("--latency", type=float, default=None,
                   help="seconds by which each sighting's recorded time lags the moment it was "
                        "taken (sensor.latency; default 0)")
    p.add_argument("--gate", type=positive_float, default=None,
                   help="chi-square gate on the innovation of re-sightings, e.g. 13.8 "
                        "(default: none)")
    add_config_args(p)
    p.set_defaults(func=run)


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
    cfg = config_from_args(args)
    n = cfg.noise
    return {"motion": (n.trans, n.rot, n.trans_from_rot, n.rot_from_trans),
            "range_std": cfg.sensor.range_std, "bearing_std": cfg.sensor.bearing_std,
            "kind": cfg.filter.kind, "noise_step": cfg.robot.dt, "latency": cfg.sensor.latency}


def run(args) -> int:
    from ..models.motion import OdometryModel
    from ..realdata.datasets import FORMATS
    from ..realdata.replay import replay_log
    from .render import replay_report

    fmt = FORMATS[args.replay_command]
    check_outputs({"json": args.json, "plot": args.plot},
                  {**fmt.input_files(args.dir, args.robot), "the config": args.config,
                   **data_folder_files(args.dir)})  # the robot's own files named first
    noise = _replay_noise(args)
    result = replay_log(
        fmt.load(args.dir, args.robot), motion=OdometryModel(*noise["motion"]),
        range_std=noise["range_std"], bearing_std=noise["bearing_std"],
        gate=float("inf") if args.gate is None else args.gate,
        floor_xy=args.floor_xy, floor_rot=args.floor_rot, kind=noise["kind"],
        noise_step=noise["noise_step"], latency=noise["latency"])
    # Write the outputs before printing, so a failure to write is the only thing reported; the
    # results first, so a figure that fails to save does not take them along.
    if args.json:
        write_json(args.json, result.summary())
    if args.plot:
        from ..plots import plot_replay
        write_plot(args.plot, lambda: plot_replay(result, args.plot))
    sys.stdout.write(replay_report(result))
    return 0


