"""Where numba keeps compiled kernels.

Numba checks only the file that defines a cached function when deciding whether its cache is
still valid, so a kernel that inlines code from another module (the leg kernel inlines the
filter, the motion model and the follower) would keep running stale code after that other
module changed.  The cache folder is therefore keyed by a hash of every source file of the
package, subpackages included: any change to any module gives a fresh folder.  A
``NUMBA_CACHE_DIR`` set by the user wins.

Each version of the package (each edit, for a developer) so leaves a folder behind (10 to 25 MB
of compiled kernels).  A process marks its own folder as used when it starts, and removes the
package's other folders that no process has used for :data:`STALE_DAYS` days.

The folder is the package's alone: numba picks a function's cache folder when the function is
decorated, from ``numba.config.CACHE_DIR``, so the package's kernels are decorated with
:func:`njit`, which sets it only while it decorates.  Setting it for the process would move every
other package's caches (a user's own kernels) into this folder, and into its pruning.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import time
from pathlib import Path

PACKAGE_ROOT = Path(__file__).parent
#: The package's cache folder (None: numba's own choice, e.g. the user's ``NUMBA_CACHE_DIR``).
FOLDER: str | None = None
#: A cache folder that no process has used for this many days is removed.
STALE_DAYS = 30


def source_files(root: Path = PACKAGE_ROOT) -> list[Path]:
    """Every ``.py`` file under ``root``, in a fixed order."""
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def source_hash(root: Path = PACKAGE_ROOT) -> str:
    """A hash of the relative paths and contents of :func:`source_files`."""
    h = hashlib.sha256()
    for p in source_files(root):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def configure() -> None:
    """Choose :data:`FOLDER` (marked as used now) and prune the package's stale folders."""
    global FOLDER
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = base / "slampilot" / f"numba-{source_hash()}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        os.utime(folder)  # used now: another version's process will not prune it
    except OSError:
        return  # not writable: numba falls back to its own locations
    FOLDER = str(folder)
    prune_stale(folder.parent, keep=folder)


def njit(*args, **kwargs):
    """``numba.njit``, the function's cache (``cache=True``) in :data:`FOLDER`.

    Used as ``@njit(cache=True, ...)``; ``numba.config.CACHE_DIR`` is the package's only while
    the function is decorated, and the caller's again after."""
    import numba

    decorator = numba.njit(*args, **kwargs)
    if not callable(decorator) or not kwargs.get("cache") or FOLDER is None:
        return decorator
    if isinstance(decorator, numba.core.registry.CPUDispatcher):
        raise TypeError("slampilot's njit takes its options first: @njit(cache=True, ...)")

    def decorate(func):
        before = numba.config.CACHE_DIR
        numba.config.CACHE_DIR = FOLDER
        try:
            return decorator(func)
        finally:
            numba.config.CACHE_DIR = before

    return decorate


def prune_stale(root: Path, keep: Path, max_age_days: float = STALE_DAYS,
                now: float | None = None) -> list[Path]:
    """Remove the ``numba-*`` folders under ``root`` other than ``keep`` that were last used
    (their modification time, which :func:`configure` sets) more than ``max_age_days`` ago;
    returns those removed.  Whatever cannot be read or removed is left as it is: pruning never
    stops a command."""
    now = time.time() if now is None else now
    removed = []
    try:
        folders = [d for d in root.glob("numba-*") if d.is_dir() and d != keep]
    except OSError:
        return removed
    for d in folders:
        try:
            if now - d.stat().st_mtime <= max_age_days * 86400:
                continue
            shutil.rmtree(d)
        except OSError:
            continue
        removed.append(d)
    return removed
