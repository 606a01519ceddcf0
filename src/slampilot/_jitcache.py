"""Where numba keeps compiled kernels.

Numba checks only the file that defines a cached function when deciding whether its cache is
still valid, so a kernel that inlines code from another module (the leg kernel inlines the
filter, the motion model and the controllers) would keep running stale code after that other
module changed.  The cache folder is therefore keyed by a hash of all of this package's sources:
any change to any module gives a fresh folder.  A ``NUMBA_CACHE_DIR`` set by the user wins.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def source_hash() -> str:
    h = hashlib.sha256()
    for p in sorted(Path(__file__).parent.glob("*.py")):
        h.update(p.name.encode())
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
