"""The ``slampilot`` command line: parse arguments, call the library, print, map errors.

Nothing here computes: every command is a call into the library, its result rendered by
:mod:`slampilot.cli.render`, its progress drawn with tqdm from the library's callbacks, and
a library error that names a parameter shown with the flag that set it.  Each command is a
module of this package with ``add_parser(sub)`` and ``run(args)``; their shared helpers are
in :mod:`slampilot.cli.common`.  Building the parser imports nothing heavy: each ``run``
imports the library it calls.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading

from .. import __version__
from ..errors import ArgumentError, SlampilotError
from . import bench, compile, drive, evaluate, explore, fit_noise, replay, reproduce, train
from .common import Parser, add_config_args, config_from_args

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
         "pairs": "--pairs", "worlds": "--worlds", "c_header": "--c",
         "animate": "--animate", "envs": "--envs", "n_engine_legs": "--legs",
         "n_reference_legs": "--reference-legs", "scheduler": "--scheduler"}
FLAGS.update(fit_noise.FLAGS)


def _cmd_config_show(args) -> int:
    sys.stdout.write(config_from_args(args).to_toml())
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="slampilot",
                    description="Learn exploration trajectories that keep an EKF-SLAM map "
                                "accurate (Kollar & Roy, ICRA 2006).")
    parser.add_argument("--version", action="version", version=f"slampilot {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)

    p_config = sub.add_parser("config", help="inspect configurations")
    config_sub = p_config.add_subparsers(dest="config_command", metavar="ACTION",
                                         parser_class=Parser)
    p_config.set_defaults(_actions=config_sub, _parser=p_config)
    p_show = config_sub.add_parser("show", help="print the resolved config as TOML")
    add_config_args(p_show, positional=True)
    p_show.set_defaults(func=_cmd_config_show)

    replay.add_parser(sub)
    fit_noise.add_parser(sub)
    drive.add_parser(sub)
    train.add_parsers(sub)
    evaluate.add_parser(sub)
    reproduce.add_parser(sub)
    bench.add_parser(sub)
    compile.add_parser(sub)
    explore.add_parser(sub)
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
        # "slampilot config": that command's one-line usage error, not the top-level help.
        choices = ", ".join(args._actions.choices)
        sys.stderr.write(f"{sub.prog}: error: expected {args._actions.metavar}: {choices} "
                         f"(see {sub.prog} --help)\n")
        return 2
    with _sigterm_as_interrupt() as state:
        rc = _run(func, args)
        state["running"] = False
    # SIGTERM (a batch scheduler's pre-emption, ``kill``) ends a run as Ctrl-C does: workers
    # stopped, finished chunks kept, no file half-written; the status says which signal.
    return 128 + signal.SIGTERM if state["terminated"] and rc == 130 else rc


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """While a command runs: the first SIGTERM raises KeyboardInterrupt in the main thread, so
    that it ends the run as Ctrl-C does (later ones are ignored, so that they cannot cut the
    clean-up short; a scheduler's SIGKILL still ends it); yields ``state``, whose
    ``"terminated"`` is True once it did."""
    state = {"running": True, "terminated": False}
    if threading.current_thread() is not threading.main_thread():
        yield state  # signals reach the main thread only: leave them as they are
        return

    def on_sigterm(signum, frame):
        if state["running"] and not state["terminated"]:
            state["terminated"] = True
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        yield state
    finally:
        signal.signal(signal.SIGTERM, previous)


def _run(func, args) -> int:
    """A command's status, its library errors as one line each."""
    try:
        return int(func(args) or 0)
    except ArgumentError as exc:
        flag = FLAGS.get(exc.param, exc.param)
        sys.stderr.write(f"slampilot: error: {flag}: {exc.detail_with(FLAGS)}\n")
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
    except RecursionError:
        # The last resort for an input nested deeper than a parser's recursion (a JSON or
        # TOML file no check foresaw); the specific readers name their file.
        sys.stderr.write("slampilot: error: an input is nested too deeply to be read\n")
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())