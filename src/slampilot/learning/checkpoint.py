"""The checkpoint folder of a training run: finished chunks and steps, each an ``.npz`` file.

``OUT.ckpt/`` beside the policy file holds ``meta.json`` (the config), one
``step{t}_chunk{c}.npz`` per finished chunk and one ``step{t}.npz`` per learned step (the
classifier's :meth:`~slampilot.learning.svm.OneStepClassifier.to_arrays` and its labels), each
written atomically and read with ``allow_pickle=False``, and checked against the config when
read back (a tampered file is a one-line error naming it).  While a run uses the folder it holds
an OS lock on ``OUT.lock`` beside it, so a second run on the same ``OUT`` is refused instead of
racing the first.
"""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path

import numpy as np

from ..config import Config, config_from_dict
from ..errors import SlampilotError
from ..fileio import ExclusiveLock, atomic_write_bytes, atomic_write_json
from .psdp import ChunkResult, rollin_legs
from .svm import OneStepClassifier

CHECKPOINT_FORMAT = "slampilot-checkpoint"


class CheckpointExistsError(SlampilotError):
    """The checkpoint folder holds an interrupted run and resuming was not asked for."""


def checkpoint_dir(out: str | Path) -> Path:
    """The checkpoint folder of the policy file ``out``: ``OUT.ckpt``."""
    out = Path(out)
    return out.with_name(out.name + ".ckpt")


def lock_path(out: str | Path) -> Path:
    """The lock file of the policy file ``out``'s run: ``OUT.lock`` (present while a run holds
    it)."""
    out = Path(out)
    return out.with_name(out.name + ".lock")


def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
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


class Checkpoint:
    """The checkpoint folder of one training run (a :class:`~slampilot.learning.psdp.StepStore`).

    Parameters
    ----------
    out : path
        The policy file being trained.
    cfg : Config
    resume : bool
        Reuse an existing folder (made with the same config); without it an existing folder is
        refused with :class:`CheckpointExistsError`.

    Raises
    ------
    LockHeldError
        Another run holds the folder; :meth:`close` releases this one's lock.
    """

    def __init__(self, out: str | Path, cfg: Config, resume: bool):
        self.dir = checkpoint_dir(out)
        self.cfg = cfg
        self.created = False  # made by this run (not resumed)
        # Held until close(): a second run on the same OUT is refused, not raced.
        self.lock = ExclusiveLock(lock_path(out), f"the checkpoint folder {self.dir}").acquire()
        try:
            self._open(resume)
        except BaseException:
            self.lock.release()
            raise

    def _open(self, resume: bool) -> None:
        cfg = self.cfg
        meta_path = self.dir / "meta.json"
        if self.dir.exists():
            if not resume:
                raise CheckpointExistsError(f"{self.dir} holds an interrupted run: resume it, "
                                            f"or remove the folder to start over")
            try:
                meta = json.loads(meta_path.read_text())
                saved = config_from_dict(meta["config"])
            except (OSError, ValueError, KeyError, TypeError, SlampilotError) as exc:
                raise SlampilotError(f"{meta_path}: not a usable checkpoint ({exc})") from None
            except RecursionError:
                raise SlampilotError(f"{meta_path}: not a usable checkpoint (nested too "
                                     f"deeply)") from None
            if meta.get("format") != CHECKPOINT_FORMAT:
                raise SlampilotError(f"{meta_path}: not a slampilot checkpoint")
            if saved != cfg:
                raise SlampilotError(f"{self.dir} was made with a different config; use the same "
                                     f"config and overrides, or remove the folder")
        else:
            self.dir.mkdir(parents=True)
            self.created = True
            try:
                atomic_write_json(meta_path, {"format": CHECKPOINT_FORMAT,
                                              "config": cfg.to_dict()})
            except BaseException:
                self.remove()  # a folder without meta.json could never be resumed
                raise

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
        problem = self._chunk_problem(t, c, a)
        if problem:
            raise SlampilotError(f"checkpoint {p}: not a usable chunk ({problem}); delete that "
                                 f"file to recompute the chunk, or remove {self.dir} and start "
                                 f"over")
        return ChunkResult(c, a["features"], a["labels"], a["values"], int(a["legs"]))

    def _chunk_problem(self, t: int, c: int, a: dict[str, np.ndarray]) -> str | None:
        """What is wrong with the arrays of chunk ``c`` of step ``t`` (None: nothing)."""
        cfg = self.cfg
        p = cfg.psdp
        n = min(p.chunk, p.m1 - c * p.chunk)
        A, F = cfg.n_actions, 3 * cfg.lookahead
        legs = n * (p.m2 * A * (p.horizon - t + 1) + rollin_legs(cfg, t))
        missing = [k for k in ("features", "labels", "values", "legs") if k not in a]
        if missing:
            return f"missing array(s) {', '.join(missing)}"
        f, lab, val, lg = a["features"], a["labels"], a["values"], a["legs"]
        for name, arr, shape, kinds in (("features", f, (n, F), "f"), ("labels", lab, (n,), "iu"),
                                        ("values", val, (n, A), "f"), ("legs", lg, (), "iu")):
            if arr.shape != shape or arr.dtype.kind not in kinds:
                return (f"{name} has shape {arr.shape} and dtype {arr.dtype}, expected shape "
                        f"{shape}")
        if not (np.isfinite(f).all() and np.isfinite(val).all()):
            return "non-finite features or values"
        if lab.size and (lab.min() < 0 or lab.max() >= A):
            return f"labels outside 0..{A - 1}"
        if int(lg) != legs:
            return f"legs is {int(lg)}, expected {legs}"
        return None

    def save_step(self, t: int, clf: OneStepClassifier, labels: np.ndarray) -> None:
        atomic_write_bytes(self.step_path(t), _npz_bytes({**clf.to_arrays(), "labels": labels}))

    def load_step(self, t: int) -> tuple[OneStepClassifier, np.ndarray] | None:
        p = self.step_path(t)
        if not p.exists():
            return None
        a = _load_npz(p)
        try:
            clf = OneStepClassifier.from_arrays(a)
            labels = a["labels"]
            if labels.ndim != 1 or labels.dtype.kind not in "iu":
                raise ValueError(f"labels have shape {labels.shape} and dtype {labels.dtype}")
            if clf.n_features != 3 * self.cfg.lookahead:
                raise ValueError(f"{clf.n_features} features, expected {3 * self.cfg.lookahead}")
            if not all(np.isfinite(v).all() for v in clf.to_arrays().values()
                       if np.asarray(v).dtype.kind == "f"):
                raise ValueError("non-finite numbers")
        except (KeyError, ValueError, TypeError) as exc:
            raise SlampilotError(f"checkpoint {p}: not a usable step ({exc}); delete it to "
                                 f"recompute the step") from None
        return clf, labels

    def remove(self) -> None:
        shutil.rmtree(self.dir, ignore_errors=True)

    def close(self) -> None:
        """Release the run's lock."""
        self.lock.release()

    def holds_work(self) -> bool:
        """Whether any chunk or step has been checkpointed."""
        try:
            return any(p.suffix == ".npz" for p in self.dir.iterdir())
        except OSError:
            return True  # when in doubt, keep it
