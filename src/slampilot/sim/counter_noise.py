"""Counter-based noise: each standard normal a leg needs, computed when the leg needs it.

With ``noise.streams = "tables"`` (the default) every trial carries pre-drawn standard-normal
tables, ``legs x M x (N + 1) x 2`` of them (:class:`~slampilot.sim.scenarios.Scenarios`),
although a leg reads only the rows of the steps it drives and, at each of those, the entries
of the landmarks in view: about one in twenty.  Drawing those tables costs more than driving
the legs (``docs/benchmarks.md``, the environment's speed).

With ``noise.streams = "counter"`` a trial carries one 64-bit key instead, and the kernel
computes the pair of standard normals of (leg ``l``, step ``k``, slot ``s``) from the key and
that address alone: slot 0 is the motion noise of the step, slot ``j + 1`` the range and
bearing noise of landmark ``j``.  The value at an address does not depend on which other
addresses were read, so legs that drive different paths on the same trial still share their
noise (common random numbers), exactly as with tables.

The generator is SplitMix64 (Steele, Lea & Flood, OOPSLA 2014; the seeding generator of
``java.util.SplittableRandom`` and of xoshiro): the 64-bit output number ``i`` of the stream
seeded with the key is a bijective mix of ``key + (i + 1) * golden``, so it can be computed for
any ``i`` directly.  Two outputs make two uniforms, and the Box-Muller transform makes them
two independent standard normals.  The tests check the normals' moments, their distribution
(Kolmogorov-Smirnov), their independence across slots, steps, legs and keys, and the
filter's NEES against Monte-Carlo on them.

:func:`tables` computes the same numbers as tables of the default layout, for the backends
that read tables (the NumPy reference, torch) and for the tests that compare the two layouts.
"""

from __future__ import annotations

import numpy as np
from numba import njit

STEP_BITS = 20
"""Bits of a step's index in an address: a leg of at most ``2**20 - 1`` steps."""

SLOT_BITS = 16
"""Bits of a slot's index: at most ``2**16 - 2`` landmarks."""

LOOK_STEP = (1 << STEP_BITS) - 1
"""The step index of the look a fresh robot takes before it moves (no leg reaches it)."""

MAX_STEPS = LOOK_STEP
"""Legs of more steps than this cannot use counter noise (their addresses would collide)."""

MAX_LANDMARKS = (1 << SLOT_BITS) - 2
"""Worlds of more landmarks than this cannot use counter noise."""

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_TWO_PI = 2.0 * np.pi
_INV_2_53 = 1.0 / 9007199254740992.0


def draw_key(rng: np.random.Generator) -> np.uint64:
    """A trial's key: one uniformly random 64-bit integer from ``rng``."""
    return rng.integers(0, 1 << 64, dtype=np.uint64, endpoint=False)


@njit(cache=True, inline="always")
def splitmix64(key, i):
    """Output ``i`` (uint64) of the SplitMix64 stream seeded with ``key`` (uint64)."""
    z = key + (i + np.uint64(1)) * _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def normal_pair(key, leg, step, slot):
    """The two standard normals at address (``leg``, ``step``, ``slot``) of ``key``'s stream.

    ``key`` is a uint64; ``leg``, ``step`` and ``slot`` are integers >= 0 below
    ``2**27``, ``2**STEP_BITS`` and ``2**SLOT_BITS``.  Returns ``(z0, z1)``, float64.
    """
    address = ((np.uint64(leg) << np.uint64(STEP_BITS + SLOT_BITS))
               | (np.uint64(step) << np.uint64(SLOT_BITS)) | np.uint64(slot))
    i = address << np.uint64(1)
    h1 = splitmix64(key, i)
    h2 = splitmix64(key, i | np.uint64(1))
    # u1 in (0, 1] (the log is finite), u2 in [0, 1): 53-bit uniforms.
    u1 = (np.float64(h1 >> np.uint64(11)) + 1.0) * _INV_2_53
    u2 = np.float64(h2 >> np.uint64(11)) * _INV_2_53
    r = np.sqrt(-2.0 * np.log(u1))
    a = _TWO_PI * u2
    return r * np.cos(a), r * np.sin(a)


@njit(cache=True)
def _fill_tables(keys, legs, M, N, eps_motion, eps_meas):
    for s in range(keys.shape[0]):
        key = keys[s]
        for leg in range(legs):
            for k in range(M):
                step = LOOK_STEP if k == M - 1 else k
                z0, z1 = normal_pair(key, leg, k, 0)
                eps_motion[s, leg, k, 0] = z0
                eps_motion[s, leg, k, 1] = z1
                for j in range(N):
                    z0, z1 = normal_pair(key, leg, step, j + 1)
                    eps_meas[s, leg, k, j, 0] = z0
                    eps_meas[s, leg, k, j, 1] = z1


def tables(keys, legs: int, M: int, N: int) -> tuple[np.ndarray, np.ndarray]:
    """The counter streams of trials ``keys`` as the default layout's tables.

    Row ``k < M - 1`` holds step ``k``'s normals; the measurement row ``M - 1`` holds the look
    before the first move (which the tables layout keeps in its last row, no step reaching it).

    Parameters
    ----------
    keys : (S,) uint64
    legs, M, N : int
        Legs per trial, steps per leg, landmarks.

    Returns
    -------
    eps_motion : (S, legs, M, 2) float64
    eps_meas : (S, legs, M, N, 2) float64
    """
    keys = np.ascontiguousarray(keys, dtype=np.uint64)
    S = keys.shape[0]
    eps_motion = np.empty((S, int(legs), int(M), 2))
    eps_meas = np.empty((S, int(legs), int(M), int(N), 2))
    _fill_tables(keys, int(legs), int(M), int(N), eps_motion, eps_meas)
    return eps_motion, eps_meas
