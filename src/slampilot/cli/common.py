"""The helpers every command shares: the parser that fails in one line, the progress bar,
the config flags, argument types, and the checks and atomic writes of a command's outputs."""

from __future__ import annotations

import argparse

from ..config import load_config
from ..errors import ArgumentError, SlampilotError

__all__ = ["Parser", "TqdmProgress", "add_config_args", "add_dataset_command", "check_outputs",
           "config_from_args", "finite_float", "nonnegative_float", "parse_counts",
           "parse_floats", "policy_config", "positive_float", "world_inputs", "write_json",
           "write_plot"]


class Parser(argparse.ArgumentParser):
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


def add_config_args(p: argparse.ArgumentParser, positional: bool = False,
                    default: str = "built-in") -> None:
    """``--config FILE`` and repeatable ``--set KEY=VALUE``; with ``positional``, the config may
    also be given without the flag (``slampilot train robot.toml``). ``default`` says in the
    help which config applies without one (a policy command's: the policy's own)."""
    if positional:
        p.add_argument("config", nargs="?", default=None,
                       help=f"TOML config (default: {default}); or --config")
        p.add_argument("--config", "-c", dest="config_flag", default=None, metavar="CONFIG",
                       help="the same config, as a flag")
    else:
        p.add_argument("--config", "-c", default=None, help=f"TOML config (default: {default})")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set noise.rot=0.4 (repeatable)")


def config_from_args(args):
    """The config of :func:`add_config_args`'s flags, validated.  A config given both ways
    (positional and ``--config``) is refused: which one was meant is not known."""
    flag = getattr(args, "config_flag", None)
    if flag is not None:
        if args.config is not None:
            raise ArgumentError("config", f"given twice ({args.config} and --config {flag}); "
                                "give it once")
        args.config = flag
    return load_config(args.config, args.overrides)


def policy_config(args, policy):
    """The config a policy command runs in: ``--config`` if given, else the policy's own, with
    the ``--set`` overrides either way."""
    return config_from_args(args) if args.config is not None else policy.config.with_overrides(
        args.overrides)


def write_json(path, obj) -> None:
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


def check_outputs(outputs: dict, inputs: dict) -> None:
    """Refuse outputs that are inputs (or each other) before the work: see
    :func:`slampilot.fileio.check_outputs`; a figure's and an animation's suffix are checked
    too (an unusable one fails before the work, not after it)."""
    from ..fileio import check_outputs

    check_outputs(outputs, inputs)
    if outputs.get("plot"):
        from ..drawing import figure_format
        figure_format(outputs["plot"])
    if outputs.get("animate"):
        from ..drawing import check_animation_path
        check_animation_path(outputs["animate"])


def data_folder_files(folder) -> dict:
    """Every file in a log's data folder (not only the robot's own: the other robots' logs are
    the data set too), as inputs no output may overwrite; nothing when it is not a folder (its
    loader says so)."""
    from pathlib import Path

    try:
        return {f"{p.name} in the data folder": p for p in Path(folder).iterdir() if p.is_file()}
    except OSError:
        return {}


def write_plot(path, plot) -> None:
    """Call ``plot()`` (which writes ``path``); an OS failure is a one-line error."""
    try:
        plot()
    except OSError as exc:
        raise SlampilotError(f"{path}: cannot write plot ({exc.strerror or exc})") from None


def finite_float(allow_zero: bool):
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


positive_float = finite_float(allow_zero=False)
nonnegative_float = finite_float(allow_zero=True)


def parse_floats(text: str, flag: str, n: int | None = None) -> list[float]:
    """``flag``'s comma-separated finite numbers (exactly ``n`` of them when given)."""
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


def parse_counts(text: str) -> list[int]:
    """``--landmarks``: distinct landmark counts from 0 to 500."""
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


def add_dataset_command(sub, name: str, help: str):
    """A command whose action is a data set (``replay mrclam``, ``fit-noise mrclam``): its
    subparsers, to which each data set is added."""
    cmd = sub.add_parser(name, help=help)
    datasets = cmd.add_subparsers(dest=f"{name.replace('-', '_')}_command", metavar="DATASET",
                                  parser_class=Parser)
    cmd.set_defaults(_actions=datasets, _parser=cmd)
    return datasets

