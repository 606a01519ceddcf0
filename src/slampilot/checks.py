"""Small type checks shared by the library's validators (no slampilot imports: every layer may
use them)."""

from __future__ import annotations

import numpy as np


def is_integer(value) -> bool:
    """Whether ``value`` is a Python or NumPy integer, and not a bool (``True`` is an ``int`` to
    Python, but never a count, an index or a seed to us)."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, np.integer))
