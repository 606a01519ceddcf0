"""Memory estimates, checked before the large arrays of a run are allocated.

The noise streams of a trial (:class:`~slampilot.sim.scenarios.Scenarios`) take
``legs x M x (N + 1) x 2`` doubles, with ``M`` (:func:`~slampilot.sim.params.max_steps`) the step
cap of the longest leg; the filters of a batch (:class:`~slampilot.sim.state.BatchState`) take
``(3 + 2N)^2`` doubles each.  A config with a tiny ``robot.dt`` or many landmarks could ask for
more memory than the machine has; :func:`check` refuses such a run with a one-line
:class:`~slampilot.errors.ConfigError` that names the keys to change, before anything is
allocated.

The limit is :data:`DEFAULT_LIMIT`, or the environment variable ``SLAMPILOT_MEMORY_LIMIT``
(bytes, or with a suffix ``K``, ``M``, ``G``, ``T``: ``SLAMPILOT_MEMORY_LIMIT=8G``).
"""

from __future__ import annotations

import os
import re

from ..errors import ConfigError

DEFAULT_LIMIT = 2 << 30
"""Bytes the large arrays of a run (one set of trials with its filters, one training chunk) may
take unless ``SLAMPILOT_MEMORY_LIMIT`` says otherwise; the paper's largest evaluation needs
about 250 MB."""

ENV = "SLAMPILOT_MEMORY_LIMIT"

_SUFFIX = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}

#: The keys that set the length of the noise streams and the size of the filters.
STEP_KEYS = "robot.dt, robot.speed, mdp.max_leg, controller.step_factor, controller.step_margin"


def limit() -> int:
    """The memory limit in bytes (:data:`DEFAULT_LIMIT` or ``SLAMPILOT_MEMORY_LIMIT``).

    Raises
    ------
    ConfigError
        ``SLAMPILOT_MEMORY_LIMIT`` is not a positive size.
    """
    text = os.environ.get(ENV, "").strip()
    if not text:
        return DEFAULT_LIMIT
    m = re.fullmatch(r"([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(?:i?[bB])?", text)
    value = float(m.group(1)) * _SUFFIX[m.group(2).upper()] if m else 0.0
    if not value >= 1:
        raise ConfigError(f"{ENV}={text!r}: expected a size in bytes, e.g. 4G or 500M")
    return int(min(value, 2.0**62))


def human(nbytes: float) -> str:
    """``nbytes`` as ``12.3 GiB``."""
    for unit, size in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if nbytes >= size:
            if nbytes >= 1024 * (1 << 40):
                return f"{nbytes / (1 << 40):.3g} TiB"
            return f"{nbytes / size:.1f} {unit}"
    return f"{int(nbytes)} B"


def noise_bytes(count: int, legs: int, steps: int, landmarks: int) -> int:
    """Bytes of the noise streams of ``count`` trials: motion ``(legs, M, 2)`` and measurements
    ``(legs, M, N, 2)`` doubles each."""
    return 16 * int(count) * int(legs) * int(steps) * (int(landmarks) + 1)


def filter_bytes(pairs: int, landmarks: int) -> int:
    """Bytes of ``pairs`` filters over ``landmarks`` landmarks (mean and covariance)."""
    D = 3 + 2 * int(landmarks)
    return 8 * int(pairs) * (D * D + D + 2 * int(landmarks) + 8)


def recording_bytes(legs: int, steps: int) -> int:
    """Bytes of the per-step recordings of ``legs`` legs (true and estimated paths, pose
    covariances)."""
    return 8 * int(legs) * (int(steps) + 1) * 15


def check(nbytes: int, what: str, keys: str) -> None:
    """Refuse an allocation of ``nbytes`` above :func:`limit`.

    Parameters
    ----------
    nbytes : int
    what : str
        What would be allocated, e.g. ``"noise streams of 1 trial x 1 leg x 79187117 steps"``.
    keys : str
        The config keys (or flags) that set its size.

    Raises
    ------
    ConfigError
        One line: what, how much, the limit and the keys.
    """
    lim = limit()
    if nbytes > lim:
        raise ConfigError(f"config: {what} would need {human(nbytes)}, more than the memory "
                          f"limit of {human(lim)} ({ENV}); reduce it with {keys}")
