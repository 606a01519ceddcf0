"""The ``train`` job: PSDP with checkpoints, progress, local worker processes or a Dask cluster.

A run killed at any moment (SIGKILL included) loses only the chunks in flight; resuming picks
up the finished ones from the checkpoint folder (:mod:`slampilot.learning.checkpoint`), and
since every chunk is a pure function of the config, the step and its index, the final policy is
byte-identical to an uninterrupted run.  The policy file appears atomically, only when training
is complete, and the checkpoint folder is removed then.

Wall-clock figures (seconds per step, legs per second) vary from run to run, so they are not in
the policy file (which must be byte-identical for the same seed and config); they go to the
training log ``OUT.log.json`` beside it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

from ..config import Config
from ..errors import ArgumentError
from ..fileio import (atomic_write_json, check_outputs, describe_os_error, loads_finite_json,
                      read_bounded)
from ..progress import ProgressCallback
from .checkpoint import Checkpoint, checkpoint_dir, lock_path
from .executors import check_scheduler, check_workers, make_executor
from .policy import Policy
from .psdp import ChunkResult, TrainingLog, run_psdp

__all__ = ["checkpoint_dir", "log_path", "outputs", "read_training_log", "train"]

MAX_LOG_BYTES = 1 << 20
"""The largest training log read (a log is a few hundred bytes)."""


def log_path(out: str | Path) -> Path:
    """The training log beside the policy file ``out``: ``OUT.log.json``."""
    out = Path(out)
    return out.with_name(out.name + ".log.json")


def read_training_log(path: str | Path) -> tuple[dict | None, str | None]:
    """The training log ``path`` (an object with a table of ``steps``) and None, or None and
    what is wrong with it: unreadable (a folder, a FIFO, larger than :data:`MAX_LOG_BYTES`),
    not JSON, or not shaped like a log.  Never raises: a log only reports what a run took."""
    try:
        log = loads_finite_json(read_bounded(path, MAX_LOG_BYTES).decode("utf-8"))
    except OSError as exc:
        return None, f"cannot read the training log ({describe_os_error(exc)})"
    except (UnicodeDecodeError, ValueError) as exc:
        return None, f"not a training log (not JSON: {str(exc).splitlines()[0]})"
    except RecursionError:
        return None, "not a training log (nested too deeply)"
    if not isinstance(log, dict) or not isinstance(log.get("steps"), dict):
        return None, "not a training log (no table of steps)"
    return log, None


def outputs(out: str | Path) -> tuple[list[Path], Path]:
    """The files a run writes for the policy file ``out`` (the policy, its log and its lock
    file) and the checkpoint folder it writes and removes: what an input must not be."""
    out = Path(out)
    return [out, log_path(out), lock_path(out)], checkpoint_dir(out)


def check_training_outputs(out: str | Path, inputs: dict | None = None) -> None:
    """Refuse an ``out`` that is a folder, lies under a file, or whose policy, log, lock or
    checkpoint folder is (or holds) one of ``inputs`` (description -> path, e.g. the config).

    Raises
    ------
    ArgumentError
        For the parameter ``out``.
    """
    if not isinstance(out, (str, os.PathLike)) or str(out) == "":
        raise ArgumentError("out", f"must be the path of the policy file, got {out!r}")
    if Path(out).name in ("", "..") or Path(out).is_dir():  # ".", "/", "a/..": folders
        raise ArgumentError("out", f"{out} is a folder")
    files, folder = outputs(out)
    out = Path(out)
    check_outputs({"out": files}, inputs or {}, folders={"out": folder})
    parent = out.absolute().parent
    if not parent.exists():
        raise ArgumentError("out", f"{out}: folder {out.parent} does not exist")
    if not parent.is_dir():
        raise ArgumentError("out", f"{out}: {out.parent} is not a folder")


class _Checkpointed(Checkpoint):
    """A checkpoint that also tells ``on_chunk`` about every chunk it keeps."""

    def __init__(self, out, cfg, resume, on_chunk):
        super().__init__(out, cfg, resume)
        self.on_chunk = on_chunk

    def save_chunk(self, t: int, r: ChunkResult) -> None:
        super().save_chunk(t, r)
        if self.on_chunk is not None:
            self.on_chunk(t, r.index)


def train(cfg: Config, out: str | Path, workers: int | None = None, scheduler: str | None = None,
          resume: bool = False, callback: ProgressCallback | None = None,
          on_chunk: Callable[[int, int], None] | None = None,
          inputs: dict | None = None) -> Policy:
    """Train a policy with PSDP and write it to ``out``.

    Parameters
    ----------
    cfg : Config
    out : path
        The policy file; written atomically when training is complete.
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in this process).
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://HOST:PORT``); overrides ``workers``.
    resume : bool
        Continue from the checkpoint beside ``out``.
    callback : callable, optional
        Receives a :class:`~slampilot.progress.Progress` per PSDP step as chunks finish.
    on_chunk : callable, optional
        Called as ``on_chunk(t, c)`` after each chunk is checkpointed (used by tests).
    inputs : dict, optional
        Files the run reads (description -> path, e.g. ``{"the config": path}``), which no
        output may overwrite.

    Raises
    ------
    ArgumentError
        ``out`` is a folder, its folder does not exist or is a file, one of its outputs is an
        input, or ``workers`` < 1.
    CheckpointExistsError
        An interrupted run's checkpoint is beside ``out`` and ``resume`` is False.
    LockHeldError
        Another run is training to the same ``out``.
    ConfigError
        A chunk would need more memory than the limit (:mod:`slampilot.sim.memory`), or the
        landmark file holds another number of landmarks than ``world.landmarks``.
    DataError
        The landmark or obstacle file cannot be read or is malformed.
    """
    from ..sim.scenarios import check_world_files
    from .psdp import check_chunk_memory

    check_training_outputs(out, inputs)
    out = Path(out)
    for name, f in (("callback", callback), ("on_chunk", on_chunk)):
        if f is not None and not callable(f):  # before the checkpoint is made, not at chunk 1
            raise ArgumentError(name, f"must be callable, got {f!r}")
    check_chunk_memory(cfg)
    check_world_files(cfg)
    check_scheduler(scheduler)  # these two before the checkpoint and its lock are made
    if scheduler is None and workers is not None:
        check_workers(workers)

    ckpt = _Checkpointed(out, cfg, resume, on_chunk)
    try:
        log = TrainingLog()
        executor = None
        try:
            executor = make_executor(workers, scheduler)
            if hasattr(executor, "start"):
                executor.start()  # local workers start up while this process imports
            # Imported now rather than inside the first SVM fit: CPython ends with SIGINT
            # (status -2, not the 130 of the command line's message) when a Ctrl-C lands in this
            # import (in a namedtuple's eval), even though it is caught.
            import sklearn.svm  # noqa: F401

            policy = run_psdp(cfg, executor, store=ckpt, callback=callback, log=log)
        except BaseException:
            # A run that fails before finishing any chunk (e.g. an unreachable scheduler)
            # leaves nothing to resume: remove its folder, so that a rerun is not refused.
            if ckpt.created and not ckpt.holds_work():
                ckpt.remove()
            raise
        finally:
            if executor is not None:
                executor.close()
        policy.save(out)
        atomic_write_json(log_path(out), log.to_dict())
        ckpt.remove()
    finally:
        ckpt.close()
    return policy
