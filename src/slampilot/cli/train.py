"""``slampilot train`` (PSDP, or a deep-RL baseline through :mod:`.train_network`) and
``slampilot policy info``."""

from __future__ import annotations

import sys
import time

from ..errors import SlampilotError, WorkerLostError
from .common import (Parser, TqdmProgress, add_config_args, check_outputs, config_from_args,
                     world_inputs)


def run_train(args) -> int:
    from ..learning.checkpoint import CheckpointExistsError
    from ..learning.training import log_path, train

    cfg = config_from_args(args)
    if args.algo != "psdp" or args.continuous:
        from .train_network import train_network_command
        return train_network_command(args, cfg, TqdmProgress(enabled=not args.quiet))
    for flag, value in (("--legs", args.legs), ("--envs", args.envs)):
        if value is not None:
            raise SlampilotError(f"{flag} is deep RL's (--algo ppo, dqn or sac); PSDP's budget "
                                 f"is psdp.m1 and the action set")
    t0 = time.perf_counter()
    bars = TqdmProgress(enabled=not args.quiet)
    try:
        policy = train(cfg, args.out, workers=args.workers, scheduler=args.scheduler,
                       resume=args.resume, callback=bars,
                       inputs={"the config": args.config, **world_inputs(cfg)})
    except CheckpointExistsError as exc:
        raise SlampilotError(f"{exc}; to resume, rerun with --resume") from None
    except WorkerLostError as exc:
        raise WorkerLostError(f"{exc}; finished chunks are kept: rerun with --resume to "
                              f"continue") from None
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


def run_policy_info(args) -> int:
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


def run_policy_export(args) -> int:
    from pathlib import Path

    from ..fileio import atomic_write_text
    from ..learning import load_policy
    from ..learning.export_c import policy_header

    if Path(args.out).suffix.lower() != ".h":
        raise SlampilotError(f"--c: {args.out}: expected a .h file")
    check_outputs({"c_header": args.out}, {"the policy": args.file})
    policy = load_policy(args.file)
    text = policy_header(policy, source=Path(args.file).name)
    atomic_write_text(args.out, text)
    sys.stdout.write(f"wrote {args.out}: {policy.horizon}-step policy, {policy.n_actions} "
                     f"actions, {len(text) / 1e6:.1f} MB of C\n")
    return 0


def add_parsers(sub) -> None:
    p = sub.add_parser("train", help="learn a policy with PSDP (or a deep-RL baseline)")
    add_config_args(p, positional=True)
    p.add_argument("--out", required=True, metavar="FILE", help="policy file to write")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: all cores; 1: in this process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on an existing Dask cluster, e.g. tcp://127.0.0.1:8786")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    from .train_network import add_network_arguments
    add_network_arguments(p)
    p.set_defaults(func=run_train)

    p_pol = sub.add_parser("policy", help="inspect policy files, export them to C")
    pol_sub = p_pol.add_subparsers(dest="policy_command", metavar="ACTION", parser_class=Parser)
    p_pol.set_defaults(_actions=pol_sub, _parser=p_pol)
    p_info = pol_sub.add_parser("info", help="what a policy file holds")
    p_info.add_argument("file")
    p_info.add_argument("--json", action="store_true", help="machine-readable output")
    p_info.add_argument("--brief", action="store_true", help="leave out the config")
    p_info.set_defaults(func=run_policy_info)
    p_exp = pol_sub.add_parser(
        "export", help="write a PSDP policy as one C header (decisions, splines, the leg's "
                       "controller, the filter)",
        description="Write a self-contained C99 header with every step's SVM, the action set, "
                    "the controller's gains and sp_features, sp_step_for_remaining, sp_decide, "
                    "sp_spline, sp_leg_start, sp_leg_command and the EKF-SLAM filter "
                    "(sp_ekf_init, sp_ekf_predict, sp_ekf_observe), so a robot can decide, "
                    "drive its legs and map without Python (build it with "
                    "-O3 -ffp-contract=off to decide exactly as slampilot does).")
    p_exp.add_argument("file", help="policy file from slampilot train")
    p_exp.add_argument("--c", dest="out", required=True, metavar="OUT.h",
                       help="the C header to write")
    p_exp.set_defaults(func=run_policy_export)


