"""The checkpoint folder of a training run: finished chunks and steps, each an ``.npz`` file.

``OUT.ckpt/`` beside the policy file holds ``meta.json`` (the config), one
``step{t}_chunk{c}.npz`` per finished chunk and one ``step{t}.npz`` per learned step (the
classifier's :meth:`~slampilot.learning.svm.OneStepClassifier.to_arrays` and its labels), each
written atomically and read with ``allow_pickle=False``, and checked against the config when
read back (a tampered file is a one-line error naming it).  Every file carries the run's digest
(:func:`run_digest`: the config and what its landmark and obstacle files hold), so a file of
another run, or a run whose world files changed under the same names, is refused rather than
mixed in.  Files are read within a size bound derived from the config, as uncompressed
archives whose members are no larger than the file, so a crafted one cannot take more memory
than its own size.  While a run uses the folder it holds an OS lock on ``OUT.lock`` beside it,
so a second run on the same ``OUT`` is refused instead of racing the first.
"""

from __future__ import annotations

import hashlib
import io
import json
import shutil
import zipfile
from pathlib import Path

import numpy as np

from ..config import Config, config_from_dict
from ..errors import SlampilotError
from ..fileio import (ExclusiveLock, atomic_write_bytes, atomic_write_json, describe_os_error,
                      npy_array, read_bounded, stored_zip_problem)
from ..sim.scenarios import world_files_digest
from .psdp import ChunkResult, rollin_legs
from .svm import OneStepClassifier

CHECKPOINT_FORMAT = "slampilot-checkpoint"
_MAX_META_BYTES = 1 << 20
_SLACK_BYTES = 1 << 16  # the archive's and the arrays' headers


def run_digest(cfg: Config) -> str:
    """SHA-256 (hex) of a run: its config and what its landmark and obstacle files hold."""
    h = hashlib.sha256(json.dumps(cfg.to_dict(), sort_keys=True).encode())
    h.update(world_files_digest(cfg).encode())
    return h.hexdigest()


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
    np.savez(buf, **arrays)  # uncompressed members, as _load_npz requires
    return buf.getvalue()


def _load_npz(path: Path, limit: int) -> dict[str, np.ndarray]:
    """The arrays of the checkpoint file ``path``, which may be at most ``limit`` bytes."""
    def unusable(why: str) -> SlampilotError:
        return SlampilotError(f"checkpoint {path}: unreadable ({why}); remove the folder "
                              f"{path.parent} to start over")

    try:
        data = read_bounded(path, limit)
    except OSError as exc:  # a folder, a FIFO, too large, unreadable
        raise unusable(describe_os_error(exc)) from None
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            infos = zf.infolist()
            why = stored_zip_problem(infos, len(data))
            if why:
                raise unusable(why)
            out = {}
            for info in infos:
                if not info.filename.endswith(".npy"):
                    raise unusable(f"member {info.filename}: not an array")
                # Each member's header checked against its size before np.load allocates
                # what the header claims.
                out[info.filename[:-4]] = npy_array(zf.read(info.filename))
            return out
    except SlampilotError:
        raise
    except Exception as exc:  # a damaged checkpoint file: report it, do not crash
        raise unusable(str(exc)) from None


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
        self.digest = run_digest(cfg)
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
                raw = read_bounded(meta_path, _MAX_META_BYTES)
                try:
                    text = raw.decode("utf-8")  # json.loads(bytes) would guess UTF-16 or -32
                except UnicodeDecodeError as exc:
                    raise ValueError(f"not UTF-8 text ({exc.reason} at byte {exc.start})") \
                        from None
                meta = json.loads(text)
                if not (isinstance(meta, dict) and isinstance(meta.get("config"), dict)):
                    raise ValueError("not an object with a config")
                saved = config_from_dict(meta["config"])
            except OSError as exc:
                raise SlampilotError(f"{meta_path}: not a usable checkpoint "
                                     f"({describe_os_error(exc)})") from None
            except (ValueError, KeyError, TypeError, SlampilotError) as exc:
                raise SlampilotError(f"{meta_path}: not a usable checkpoint ({exc})") from None
            except RecursionError:
                raise SlampilotError(f"{meta_path}: not a usable checkpoint (nested too "
                                     f"deeply)") from None
            if meta.get("format") != CHECKPOINT_FORMAT:
                raise SlampilotError(f"{meta_path}: not a slampilot checkpoint")
            if saved != cfg:
                raise SlampilotError(f"{self.dir} was made with a different config; use the same "
                                     f"config and overrides, or remove the folder")
            if meta.get("run") != self.digest:
                raise SlampilotError(f"{self.dir} was made with other contents of the config's "
                                     f"landmark or obstacle file (or by an older slampilot); "
                                     f"restore them, or remove the folder")
        else:
            self.dir.mkdir(parents=True)
            self.created = True
            try:
                atomic_write_json(meta_path, {"format": CHECKPOINT_FORMAT,
                                              "config": cfg.to_dict(), "run": self.digest})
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
             "legs": np.array(r.legs), "run": np.array(self.digest)}))

    def load_chunk(self, t: int, c: int) -> ChunkResult | None:
        p = self.chunk_path(t, c)
        if not p.exists():
            return None
        cfg = self.cfg
        n, A, F = cfg.psdp.chunk, cfg.n_actions, 3 * cfg.lookahead
        a = _load_npz(p, 8 * n * (F + A + 1) + _SLACK_BYTES)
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
        missing = [k for k in ("features", "labels", "values", "legs", "run") if k not in a]
        if missing:
            return f"missing array(s) {', '.join(missing)}"
        if a["run"].shape != () or str(a["run"]) != self.digest:
            return "made by another run (another config or world files)"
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
        atomic_write_bytes(self.step_path(t), _npz_bytes({**clf.to_arrays(), "labels": labels,
                                                          "run": np.array(self.digest)}))

    def load_step(self, t: int) -> tuple[OneStepClassifier, np.ndarray] | None:
        p = self.step_path(t)
        if not p.exists():
            return None
        cfg = self.cfg
        m1, A, F = cfg.psdp.m1, cfg.n_actions, 3 * cfg.lookahead
        # support vectors and labels at most m1, classes at most A
        a = _load_npz(p, 8 * (m1 * (F + A + 1) + A * A + 4 * A) + _SLACK_BYTES)
        try:
            run = a.get("run")
            if run is None or run.shape != () or str(run) != self.digest:
                raise ValueError("made by another run (another config or world files)")
            clf = OneStepClassifier.from_arrays(a)
            labels = a["labels"]
            if labels.ndim != 1 or labels.dtype.kind not in "iu":
                raise ValueError(f"labels have shape {labels.shape} and dtype {labels.dtype}")
            if clf.n_features != F:
                raise ValueError(f"{clf.n_features} features, expected {F}")
            if clf.gamma != cfg.svm.gamma:
                raise ValueError(f"gamma {clf.gamma:g}, the config's is {cfg.svm.gamma:g}")
            if clf.classes.size and (clf.classes.min() < 0 or clf.classes.max() >= A):
                raise ValueError(f"classes outside 0..{A - 1}")
            if labels.size and (labels.min() < 0 or labels.max() >= A):
                raise ValueError(f"labels outside 0..{A - 1}")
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
