"""The ``train`` job: PSDP with checkpoints, progress, local worker processes or a Dask cluster.

Checkpoints live in a folder beside the output, ``OUT.ckpt/``: ``meta.json`` (the config),
one ``step{t}_chunk{c}.npz`` per finished chunk and one ``step{t}.npz`` per learned step, each
written atomically.  A run killed at any moment (SIGKILL included) loses only the chunks in
flight; ``--resume`` picks up the finished ones, and since every chunk is a pure function of the
config, the step and its index, the final policy is byte-identical to an uninterrupted run.
The policy file appears atomically, only when training is complete, and the checkpoint folder is
removed then.

Wall-clock figures (seconds per step, legs per second) vary from run to run, so they are not in
the policy file (which must be byte-identical for the same seed and config); they go to the
training log ``OUT.log.json`` beside it.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path
from typing import Callable

import numpy as np

from .config import Config, config_from_dict
from .errors import SlampilotError
from .fileio import atomic_write_bytes, atomic_write_json
from .policy import OneStepClassifier, Policy
from .psdp import (ChunkResult, fit_step, legs_per_step, n_chunks, step_chunk,
                   step_training_figures, training_record)

CHECKPOINT_FORMAT = "slampilot-checkpoint"


def checkpoint_dir(out: str | Path) -> Path:
    out = Path(out)
    return out.with_name(out.name + ".ckpt")


def log_path(out: str | Path) -> Path:
    out = Path(out)
    return out.with_name(out.name + ".log.json")


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    import io

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def _load_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:  # a damaged checkpoint file: report it, do not crash
        raise SlampilotError(f"checkpoint {path}: unreadable ({exc}); remove the folder "
                             f"{path.parent} to start over") from None


def _classifier_arrays(clf: OneStepClassifier, labels: np.ndarray) -> dict[str, np.ndarray]:
    arr = dict(clf.arrays())
    arr["gamma"] = np.array(clf.gamma)
    arr["n_features"] = np.array(clf.n_features)
    arr["labels"] = labels
    return arr


def _classifier_from(arr: dict[str, np.ndarray]) -> tuple[OneStepClassifier, np.ndarray]:
    kw = {k: v for k, v in arr.items() if k not in ("gamma", "n_features", "labels")}
    clf = OneStepClassifier(**kw, gamma=float(arr["gamma"]), n_features=int(arr["n_features"]))
    return clf, arr["labels"]


class Checkpoint:
    """The checkpoint folder of one training run."""

    def __init__(self, out: str | Path, cfg: Config, resume: bool):
        self.dir = checkpoint_dir(out)
        self.cfg = cfg
        self.created = False  # made by this run (not resumed)
        meta_path = self.dir / "meta.json"
        if self.dir.exists():
            if not resume:
                raise SlampilotError(f"{self.dir} holds an interrupted run: add --resume to "
                                     f"continue it, or remove the folder to start over")
            try:
                meta = json.loads(meta_path.read_text())
                saved = config_from_dict(meta["config"])
            except (OSError, ValueError, KeyError, TypeError, SlampilotError) as exc:
                raise SlampilotError(f"{meta_path}: not a usable checkpoint ({exc})") from None
            if meta.get("format") != CHECKPOINT_FORMAT:
                raise SlampilotError(f"{meta_path}: not a slampilot checkpoint")
            if saved != cfg:
                raise SlampilotError(f"{self.dir} was made with a different config; use the same "
                                     f"config and --set values, or remove the folder")
        else:
            self.dir.mkdir(parents=True)
            self.created = True
            atomic_write_json(meta_path, {"format": CHECKPOINT_FORMAT, "config": cfg.to_dict()})

    def chunk_path(self, t: int, c: int) -> Path:
        return self.dir / f"step{t}_chunk{c}.npz"

    def step_path(self, t: int) -> Path:
        return self.dir / f"step{t}.npz"

    def save_chunk(self, t: int, r: ChunkResult) -> None:
        atomic_write_bytes(self.chunk_path(t, r.index), _npz_bytes(
            {"features": r.features, "labels": r.labels, "values": r.values,
             "legs": np.array(r.legs)}))

    def load_chunk(self, t: int, c: int) -> ChunkResult | None:
        p = self.chunk_path(t, c)
        if not p.exists():
            return None
        a = _load_npz(p)
        return ChunkResult(c, a["features"], a["labels"], a["values"], int(a["legs"]))

    def save_step(self, t: int, clf: OneStepClassifier, labels: np.ndarray) -> None:
        atomic_write_bytes(self.step_path(t), _npz_bytes(_classifier_arrays(clf, labels)))

    def load_step(self, t: int):
        p = self.step_path(t)
        return _classifier_from(_load_npz(p)) if p.exists() else None

    def remove(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)

    def holds_work(self) -> bool:
        """Whether any chunk or step has been checkpointed."""
        try:
            return any(p.suffix == ".npz" for p in self.dir.iterdir())
        except OSError:
            return True  # when in doubt, keep it


# -- executors -------------------------------------------------------------------------------------

def _init_worker() -> None:
    import numba

    numba.set_num_threads(1)


class InProcess:
    """Runs chunks here, one after another, on all of numba's threads."""

    name = "in-process"

    def map(self, fn, args_list):
        for args in args_list:
            yield fn(*args)

    def close(self):
        pass


class LocalProcesses:
    """Runs chunks on ``n`` local worker processes (spawned, one numba thread each)."""

    def __init__(self, n: int):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        self.name = f"{n} local processes"
        self.pool = ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"),
                                        initializer=_init_worker)

    def map(self, fn, args_list):
        from concurrent.futures import as_completed

        futures = [self.pool.submit(fn, *args, 1) for args in args_list]
        try:
            for f in as_completed(futures):
                yield f.result()
        finally:
            for f in futures:
                f.cancel()

    def close(self):
        self.pool.shutdown(wait=True, cancel_futures=True)


class DaskCluster:
    """Runs chunks on an existing ``dask.distributed`` cluster."""

    def __init__(self, address: str, timeout: float = 10.0):
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - a declared dependency
            raise SlampilotError("--scheduler needs dask.distributed (pip install distributed)")
        try:
            self.client = Client(address, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SlampilotError(f"cannot reach the Dask scheduler at {address}: "
                                 f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                                 ) from None
        self.name = f"Dask cluster at {address}"

    def map(self, fn, args_list):
        from distributed import as_completed

        futures = [self.client.submit(fn, *args, 1, pure=False) for args in args_list]
        try:
            for f in as_completed(futures):
                yield f.result()
        finally:
            self.client.cancel(futures)

    def close(self):
        self.client.close()


def make_executor(workers: int | None, scheduler: str | None):
    if scheduler:
        return DaskCluster(scheduler)
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 1:
        raise SlampilotError(f"--workers must be >= 1, got {n}")
    return InProcess() if n == 1 else LocalProcesses(n)


# -- the job ----------------------------------------------------------------------------------------

def train(cfg: Config, out: str | Path, workers: int | None = None, scheduler: str | None = None,
          resume: bool = False, progress: bool = True,
          on_chunk: Callable[[int, int], None] | None = None) -> Policy:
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
    progress : bool
        Show a progress bar per PSDP step on stderr.
    on_chunk : callable, optional
        Called as ``on_chunk(t, c)`` after each chunk is checkpointed (used by tests).
    """
    from tqdm import tqdm

    out = Path(out)
    if out.is_dir():
        raise SlampilotError(f"--out {out}: is a folder")
    if not out.parent.exists():
        raise SlampilotError(f"--out {out}: folder {out.parent} does not exist")
    ckpt = Checkpoint(out, cfg, resume)
    T = cfg.psdp.horizon
    steps: list[OneStepClassifier | None] = [None] * T
    figures: dict[int, dict] = {}
    log = {"executor": None, "steps": {}}
    executor = None
    try:
        for t in range(T, 0, -1):
            done = ckpt.load_step(t)
            if done is not None:
                steps[t - 1], labels = done
                figures[t] = step_training_figures(labels, legs_per_step(cfg, t))
                continue
            later = list(steps[t:])
            results = {}
            for c in range(n_chunks(cfg)):
                r = ckpt.load_chunk(t, c)
                if r is not None:
                    results[c] = r
            todo = [c for c in range(n_chunks(cfg)) if c not in results]
            total = legs_per_step(cfg, t)
            bar = tqdm(total=total, unit="leg", unit_scale=True, disable=not progress,
                       desc=f"PSDP step {t}/{T} (pi_{t})", dynamic_ncols=True, leave=True)
            bar.update(sum(r.legs for r in results.values()))
            t0 = time.perf_counter()
            legs_run = 0
            if todo:
                if executor is None:
                    executor = make_executor(workers, scheduler)
                    log["executor"] = executor.name
                for r in executor.map(step_chunk, [(cfg, t, c, later) for c in todo]):
                    ckpt.save_chunk(t, r)
                    results[r.index] = r
                    legs_run += r.legs
                    bar.update(r.legs)
                    if on_chunk is not None:
                        on_chunk(t, r.index)
            bar.set_postfix_str("fitting SVM")
            t_fit = time.perf_counter()
            clf, labels = fit_step(cfg, list(results.values()))
            fit_s = time.perf_counter() - t_fit
            bar.set_postfix_str(f"{clf.n_classes} classes, {clf.n_support_vectors} SVs")
            bar.close()
            ckpt.save_step(t, clf, labels)
            steps[t - 1] = clf
            figures[t] = step_training_figures(labels, total)
            wall = time.perf_counter() - t0
            log["steps"][str(t)] = {"seconds": wall, "svm_seconds": fit_s, "legs_run": legs_run,
                                    "legs_per_second": legs_run / max(wall - fit_s, 1e-9)}
    except BaseException:
        # A run that fails before finishing any chunk (e.g. an unreachable scheduler) leaves
        # nothing to resume: remove its folder, so that a rerun is not refused for it.
        if ckpt.created and not ckpt.holds_work():
            ckpt.remove()
        raise
    finally:
        if executor is not None:
            executor.close()
    policy = Policy(cfg, steps, training=training_record(cfg, figures))
    policy.save(out)
    atomic_write_json(log_path(out), log)
    ckpt.remove()
    return policy
