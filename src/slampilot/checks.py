"""Small type checks shared by the library's validators (importing only the errors: every layer
may use them)."""

from __future__ import annotations

import numpy as np

from .errors import ArgumentError


def is_integer(value) -> bool:
    """Whether ``value`` is a Python or NumPy integer, and not a bool (``True`` is an ``int`` to
    Python, but never a count, an index or a seed to us)."""
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, np.integer))


def check_count(name: str, value, low: int = 1) -> int:
    """``value`` as an int, refused unless a whole number >= ``low`` (a negative count gave
    negative rates, 0 a division by zero, 2.5 a traceback or a truncation).

    Raises
    ------
    ArgumentError
        For the parameter ``name``.
    """
    if not is_integer(value) or value < low:
        raise ArgumentError(name, f"must be a whole number >= {low}, got {value!r}")
    return int(value)
