"""numba's thread count, read without moving torch's.

numba's OpenMP threading layer and torch share one OpenMP runtime. The call that starts numba's
thread pool (the first ``numba.get_num_threads()`` or parallel kernel of a process) sets that
runtime's thread count to numba's, which torch then reports and runs on: a caller's
``torch.set_num_threads(1)`` became 2 on two cores at the first leg the engine drove. Every
place that reads numba's count goes through :func:`numba_threads`, which puts torch's back; the
engine's parallel kernel runs only after it (``LegSimulator.advance``).
"""

from __future__ import annotations

import sys

import numba


def numba_threads() -> int:
    """``numba.get_num_threads()``, with torch's thread count (where torch is imported) as it
    was before the call."""
    torch = sys.modules.get("torch")
    if torch is None:  # torch applies its own count when it first runs
        return numba.get_num_threads()
    before = torch.get_num_threads()
    n = numba.get_num_threads()
    if torch.get_num_threads() != before:
        torch.set_num_threads(before)
    return n
