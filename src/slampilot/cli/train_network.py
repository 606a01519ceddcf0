"""``slampilot train --algo ppo|dqn|sac``: the deep-RL baselines' part of the train command."""

from __future__ import annotations

import sys

from ..errors import SlampilotError
from .common import world_inputs


def add_network_arguments(p) -> None:
    """The train command's deep-RL flags (building the parser imports nothing heavy)."""
    p.add_argument("--algo", default="psdp", choices=["psdp", "ppo", "dqn", "sac"],
                   help="learner: psdp (default, the paper's), or a deep-RL baseline of "
                        "Stable-Baselines3 (the extra rl): ppo, dqn (discrete), sac "
                        "(continuous)")
    p.add_argument("--continuous", action="store_true",
                   help="ppo and sac: choose the spline's parameters (m0, delta, m1) in a box "
                        "rather than one of the action set's splines")
    p.add_argument("--legs", type=int, default=None,
                   help="deep RL: the budget in legs simulated (default: the legs PSDP "
                        "simulates for the config, m1 x actions x m2 x T(T+1)/2)")
    p.add_argument("--envs", type=int, default=None,
                   help="deep RL: sub-environments stepped together (default 64)")


def train_network_command(args, cfg, bars) -> int:
    """Train a deep-RL baseline and write its policy file."""
    import dataclasses
    import time

    from ..learning.deep_rl import DeepRLSettings, check_algo, require_rl, train_network_file
    from ..learning.training import log_path

    check_algo(args.algo, args.continuous)
    if args.resume or args.workers is not None or args.scheduler is not None:
        raise SlampilotError("--resume, --workers and --scheduler are PSDP's; deep RL runs "
                             "in this process")
    if args.legs is not None and args.legs < 1:
        raise SlampilotError(f"--legs must be >= 1, got {args.legs}")
    settings = DeepRLSettings()
    if args.envs is not None:
        if args.envs < 1:
            raise SlampilotError(f"--envs must be >= 1, got {args.envs}")
        settings = dataclasses.replace(settings, envs=args.envs)
    require_rl()
    t0 = time.perf_counter()
    try:
        res = train_network_file(cfg, args.out, args.algo, args.continuous, args.legs, settings,
                                 callback=bars,
                                 inputs={"the config": args.config, **world_inputs(cfg)})
    except KeyboardInterrupt:
        bars.close()
        sys.stderr.write("slampilot: interrupted; no policy written\n")
        return 130
    finally:
        bars.close()
    kind = "continuous" if args.continuous else "discrete"
    sys.stdout.write(f"wrote {args.out}: {args.algo} ({kind}) network policy, {res.legs} legs "
                     f"in {time.perf_counter() - t0:.1f} s (log: {log_path(args.out)})\n")
    return 0
