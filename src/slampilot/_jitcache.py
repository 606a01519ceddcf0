"""Where numba keeps compiled kernels.

Numba checks only the file that defines a cached function when deciding whether its cache is
still valid, so a kernel that inlines code from another module (the leg kernel inlines the
filter, the motion model and the follower) would keep running stale code after that other
module changed.  The cache folder is therefore keyed by a hash of every source file of the
package, subpackages included: any change to any module gives a fresh folder.  A
``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

PACKAGE_ROOT = Path(__file__).parent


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
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    import numba

    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = base / "slampilot" / f"numba-{source_hash()}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # not writable: numba falls back to its own locations
    numba.config.CACHE_DIR = str(folder)
