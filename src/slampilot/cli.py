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


# -- config --------------------------------------------------------------------------------------

def _cmd_config_show(args) -> int:
    sys.stdout.write(_config(args).to_toml())
    return 0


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
    # -- drive --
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
