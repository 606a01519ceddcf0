"""``slampilot reproduce``: the paper's experiments rerun and written up as a report."""

from __future__ import annotations

import sys

from .common import TqdmProgress, add_config_args, config_from_args, world_inputs


def run(args) -> int:
    from ..errors import WorkerLostError
    from ..fileio import check_outputs
    from ..reproduce import reproduce

    cfg = config_from_args(args)
    # The report, results, figures and policies all go into --out: no input may be in it, the
    # world files the config names included.
    check_outputs({}, {"the config": args.config, **world_inputs(cfg)}, folders={"out": args.out})
    bars = TqdmProgress(enabled=not args.quiet, leave=False)
    try:
        name = None
        if args.config is not None or args.overrides:
            name = (f"`{args.config}`" if args.config is not None else "the built-in defaults")
            name += "".join(f" `--set {o}`" for o in args.overrides)
        res = reproduce(args.scale, args.out, workers=args.workers, callback=bars, config=cfg,
                        config_name=name)
    except WorkerLostError as exc:
        raise WorkerLostError(f"{exc}; finished policies and chunks are kept: the same command "
                              f"again goes on from them") from None
    finally:
        bars.close()
    held = sum(c["holds"] for c in res["claims"])
    lines = [f"wrote {args.out}/report.md and {args.out}/results.json "
             f"({res['wall_s']:.0f} s, {held} of {len(res['claims'])} claims hold)", ""]
    for c in res["claims"]:
        lines.append(f"[{'holds' if c['holds'] else 'FAILS'}] {c['figure']}: {c['measured']}")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


def add_parser(sub) -> None:
    p = sub.add_parser("reproduce", help="rerun the paper's experiments and write a report")
    p.add_argument("--scale", default="quick", choices=["quick", "paper"],
                   help="quick (default, minutes) or paper (m1 = 1000, 300 trials)")
    p.add_argument("--out", default="reproduce-out", metavar="DIR",
                   help="output folder (default: reproduce-out)")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes for training (default: all cores)")
    add_config_args(p)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=run)


