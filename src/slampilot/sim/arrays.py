"""The arrays a batch of legs is simulated on, grouped in named tuples.

Every leg-simulator backend (the compiled kernel, the torch backend) reads and writes the same
groups; numba passes a named tuple of arrays to compiled code as it is.  Shapes: ``B`` legs,
``N`` landmarks, ``D = 3 + 2 N``, ``M`` steps of noise, ``S`` worlds, ``S2 x L`` noise streams.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import SlampilotError


class FilterArrays(NamedTuple):
    """Robots and their filters (see :class:`~slampilot.sim.state.BatchState`), updated in
    place."""

    true_pose: np.ndarray  #: (B, 3)
    mu: np.ndarray  #: (B, D)
    P: np.ndarray  #: (B, D, D)
    slot_of: np.ndarray  #: (B, N) int64
    lm_of_slot: np.ndarray  #: (B, N) int64
    n_seen: np.ndarray  #: (B,) int64
    sensed: np.ndarray  #: (B,) bool, the filter has taken measurements


NO_KEYS = np.zeros(0, dtype=np.uint64)
"""The noise keys of legs that read tables (``noise.streams = "tables"``)."""


class LegArrays(NamedTuple):
    """What each leg drives in: its world, target, action and noise."""

    landmarks: np.ndarray  #: (S, N, 2) true landmark sets
    lm_index: np.ndarray  #: (B,) int64, which set each leg lives in
    waypoints: np.ndarray  #: (B, 2)
    actions: np.ndarray  #: (B,) int64; -1 is the hand controller
    eps_motion: np.ndarray  #: (S2, L, M, 2) standard-normal motion draws
    eps_meas: np.ndarray  #: (S2, L, M, N, 2) standard-normal measurement draws
    noise_index: np.ndarray  #: (B,) int64, first index into the streams
    leg_index: np.ndarray  #: (B,) int64, second index into the streams
    #: (S2,) uint64 counter-noise keys, indexed like the tables' first axis (then the tables
    #: are not read); empty (the default): the tables are the noise
    noise_keys: np.ndarray = NO_KEYS


class LegResultArrays(NamedTuple):
    """Per-leg results, written by the kernel."""

    steps: np.ndarray  #: (B,) int64
    failed: np.ndarray  #: (B,) bool, the leg hit its step cap
    distance: np.ndarray  #: (B,) distance actually driven, m


class LegEvents(NamedTuple):
    """The obstacles legs drive among, and what happened to each leg there (the compiled
    kernel's; paper sec. IV-D).  Build it with :meth:`empty`."""

    obstacles: np.ndarray  #: (S, K, 3) discs (x, y, r) per world, read; K = 0: none
    corridor_exit: np.ndarray  #: (B,) bool, the estimated path left the leg's corridor
    collided: np.ndarray  #: (B,) bool, the true path ran into an obstacle (the leg failed)
    #: (B,) largest distance from the corridor's centre line, m (0: unchecked)
    deviation: np.ndarray
    #: (B,) int64, read: leg b stops after ``step_limit[b]`` steps if it has not ended before
    #: (an exploration that cuts a leg short); (0,): no limit
    step_limit: np.ndarray

    @classmethod
    def empty(cls, legs: int, obstacles: np.ndarray | None = None,
              step_limit: np.ndarray | None = None) -> "LegEvents":
        """Zeroed events for ``legs`` legs among ``obstacles`` (default: none), with no step
        limit unless ``step_limit`` ((legs,) int, each >= 0) is given."""
        # Writable (copied only if it is not): numba types a read-only array apart, and a
        # world's frozen obstacles would compile the kernel a second time (a minute, cold).
        obs = np.zeros((1, 0, 3)) if obstacles is None else np.require(
            obstacles, np.float64, "CW")
        limit = (np.zeros(0, dtype=np.int64) if step_limit is None
                 else np.require(np.reshape(step_limit, legs), np.int64, "CW"))
        return cls(obs, np.zeros(legs, dtype=np.bool_), np.zeros(legs, dtype=np.bool_),
                   np.zeros(legs), limit)


class Recording(NamedTuple):
    """Per-step recordings: (B, M + 1, ...) when recording, else (1, 1, ...) placeholders."""

    true_path: np.ndarray  #: (B, M + 1, 3)
    est_path: np.ndarray  #: (B, M + 1, 3)
    pose_covs: np.ndarray  #: (B, M + 1, 3, 3)

    @classmethod
    def empty(cls, legs: int, steps: int, record: bool) -> "Recording":
        """Zeroed recordings for ``legs`` legs of up to ``steps`` steps, or the placeholders."""
        nrec = steps + 1 if record else 1
        rb = legs if record else 1
        return cls(np.zeros((rb, nrec, 3)), np.zeros((rb, nrec, 3)), np.zeros((rb, nrec, 3, 3)))


def contiguous_int(a, n: int, what: str = "indices") -> np.ndarray:
    """``a`` broadcast to ``(n,)`` as a contiguous, writable int64 array.

    Writable although the kernel only reads it: numba types a read-only array (what
    ``np.broadcast_to`` returns, copied or not) apart from a writable one, so an array given
    as such and a scalar broadcast would each compile a specialisation of the kernel of their
    own (6 to 7 s each from an empty cache).

    Raises
    ------
    SlampilotError
        ``a`` (named ``what``) holds a value that is not a whole number (1.5 would be
        truncated to 1, NaN to an arbitrary index), or does not broadcast to ``(n,)``.
    """
    arr = np.asarray(a)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.integer)
                                   or np.issubdtype(arr.dtype, np.bool_)):
        try:
            whole = np.issubdtype(arr.dtype, np.floating) and bool(
                np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)))
        except TypeError:
            whole = False
        if not whole:
            raise SlampilotError(f"{what}: expected whole numbers, got {a!r}"[:200])
    try:
        out = np.broadcast_to(arr.astype(np.int64, copy=False), (n,))
    except ValueError:
        raise SlampilotError(f"{what}: expected one value or {n}, got shape {arr.shape}") from None
    return np.require(out, requirements="CW")


def check_rows(idx, n: int, what: str) -> np.ndarray:
    """The row indices ``idx`` of an ``n``-row batch as an array (K,), refused unless they are
    integers in ``0 .. n - 1`` (a negative one would count from the end).  No rows (an empty
    list, which NumPy makes a float array) is an empty int64 array.

    Raises
    ------
    SlampilotError
        Naming ``what`` (the call).
    """
    idx = np.asarray(idx)
    if idx.size == 0:
        return np.zeros(0, dtype=np.int64)
    if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer) or idx.min() < 0 \
            or idx.max() >= n:
        raise SlampilotError(f"{what}: indices must be integers in 0..{n - 1}, one per row")
    return idx
