"""Counter-based trials: each random number a trial needs, computed from its key and address.

With ``noise.streams = "tables"`` (the default) every trial carries pre-drawn standard-normal
tables, ``legs x M x (N + 1) x 2`` of them (:class:`~slampilot.sim.scenarios.Scenarios`),
although a leg reads only the rows of the steps it drives and, at each of those, the entries
of the landmarks in view.  Drawing those tables costs more than driving the legs
(``docs/benchmarks.md``, the environment's speed).

With ``noise.streams = "counter"`` a trial carries one 64-bit key instead, and the kernel
computes the pair of standard normals of (leg ``l``, step ``k``, slot ``s``) from the key and
that address alone: slot 0 is the motion noise of the step, slot ``j + 1`` the range and
bearing noise of landmark ``j``.  The value at an address does not depend on which other
addresses were read, so legs that drive different paths on the same trial still share their
noise (common random numbers), exactly as with tables.

The trial's world (landmarks, start pose, waypoints, true start) comes from the same key, at
addresses of a leg no trial drives (:data:`WORLD_LEG`), in one compiled call for a whole batch
(:func:`fill_worlds`): a counter trial costs microseconds to make, where a tables trial's draws
take longer than its legs take to drive.  Its distribution is the tables layout's
(:mod:`slampilot.models.world`), its numbers are others: a counter trial is another trial.
Evaluation trial ``i`` over ``n`` landmarks with seed ``seed`` has the key
:func:`trial_keys` gives (the environments' episodes use the same keys).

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

from .._jitcache import njit
from ..models.geometry import wrap
from ..models.world import MAX_TRIES

STEP_BITS = 20
"""Bits of a step's index in an address: a leg of at most ``2**20 - 1`` steps."""

SLOT_BITS = 16
"""Bits of a slot's index: at most ``2**16 - 2`` landmarks."""

LOOK_STEP = (1 << STEP_BITS) - 1
"""The step index of the look a fresh robot takes before it moves.  No leg of the action set
reaches it; a longer one (spline parameters of its own) reads the noise of its steps again
from step 0 past it, as a table is read again past its length."""

MAX_LANDMARKS = (1 << SLOT_BITS) - 2
"""Worlds of more landmarks than this cannot use counter noise."""

WORLD_LEG = (1 << 27) - 1
"""The leg index of a trial's world draws (no trial has this many legs)."""

_SLOT_LANDMARKS, _SLOT_START, _SLOT_TRUE_START, _SLOT_WAYPOINTS = 0, 1, 2, 16

MAX_WAYPOINTS = (1 << SLOT_BITS) - _SLOT_WAYPOINTS
"""Trials of more waypoints than this cannot use counter noise."""

_TRIAL_TAG = np.uint64(0xE7A1)  # trial_seed's tag: evaluation trials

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
def _address(leg, step, slot):
    return ((np.uint64(leg) << np.uint64(STEP_BITS + SLOT_BITS))
            | (np.uint64(step) << np.uint64(SLOT_BITS)) | np.uint64(slot))


@njit(cache=True, inline="always")
def uniform_pair(key, leg, step, slot):
    """Two uniforms in [0, 1) (53-bit) at address (``leg``, ``step``, ``slot``) of ``key``'s
    stream (the same two outputs :func:`normal_pair` transforms)."""
    i = _address(leg, step, slot) << np.uint64(1)
    h1 = splitmix64(key, i)
    h2 = splitmix64(key, i | np.uint64(1))
    return (np.float64(h1 >> np.uint64(11)) * _INV_2_53,
            np.float64(h2 >> np.uint64(11)) * _INV_2_53)


@njit(cache=True, inline="always")
def normal_pair(key, leg, step, slot):
    """The two standard normals at address (``leg``, ``step``, ``slot``) of ``key``'s stream.

    ``key`` is a uint64; ``leg``, ``step`` and ``slot`` are integers >= 0 below
    ``2**27``, ``2**STEP_BITS`` and ``2**SLOT_BITS``.  Returns ``(z0, z1)``, float64.
    """
    u0, u2 = uniform_pair(key, leg, step, slot)
    # u1 in (0, 1], so the log is finite; the sum is exact (u0 is a multiple of 2**-53).
    u1 = u0 + _INV_2_53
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


@njit(cache=True)
def _trial_keys(seeds, counts, trials, out):
    for b in range(seeds.shape[0]):
        h = splitmix64(np.uint64(seeds[b]), _TRIAL_TAG)
        h = splitmix64(h, np.uint64(counts[b]))
        out[b] = splitmix64(h, np.uint64(trials[b]))


def trial_keys(seeds, counts, trials) -> np.ndarray:
    """The keys of evaluation trials ``trials[b]`` over ``counts[b]`` landmarks with seeds
    ``seeds[b]`` (each broadcast against the others; integers >= 0): what
    :func:`slampilot.sim.scenarios.trial_seed` is to the tables layout.

    Returns
    -------
    (B,) uint64
    """
    s, c, t = np.broadcast_arrays(np.asarray(seeds), np.asarray(counts), np.asarray(trials))
    out = np.empty(s.size, dtype=np.uint64)
    _trial_keys(np.ascontiguousarray(s.ravel(), dtype=np.uint64),
                np.ascontiguousarray(c.ravel(), dtype=np.uint64),
                np.ascontiguousarray(t.ravel(), dtype=np.uint64), out)
    return out


@njit(cache=True)
def _fill_worlds(keys, rows, size, min_leg, max_leg, pose_std, landmarks, start, waypoints,
                 start_true):
    for r in range(rows.shape[0]):
        s = rows[r]
        key = keys[r]
        for j in range(landmarks.shape[1]):
            u0, u1 = uniform_pair(key, WORLD_LEG, j, _SLOT_LANDMARKS)
            landmarks[s, j, 0] = size * u0
            landmarks[s, j, 1] = size * u1
        u0, u1 = uniform_pair(key, WORLD_LEG, 0, _SLOT_START)
        u2, _ = uniform_pair(key, WORLD_LEG, 1, _SLOT_START)
        start[s, 0] = size * u0
        start[s, 1] = size * u1
        start[s, 2] = -np.pi + _TWO_PI * u2
        px = start[s, 0]
        py = start[s, 1]
        for w in range(waypoints.shape[1]):
            placed = False
            qx = px
            qy = py
            for attempt in range(MAX_TRIES):
                u0, u1 = uniform_pair(key, WORLD_LEG, attempt, _SLOT_WAYPOINTS + w)
                d = min_leg + (max_leg - min_leg) * u0
                a = -np.pi + _TWO_PI * u1
                qx = px + d * np.cos(a)
                qy = py + d * np.sin(a)
                if 0.0 <= qx <= size and 0.0 <= qy <= size:
                    placed = True
                    break
            if not placed:
                return s
            waypoints[s, w, 0] = qx
            waypoints[s, w, 1] = qy
            px = qx
            py = qy
        z0, z1 = normal_pair(key, WORLD_LEG, 0, _SLOT_TRUE_START)
        z2, _ = normal_pair(key, WORLD_LEG, 1, _SLOT_TRUE_START)
        start_true[s, 0] = start[s, 0] + pose_std[0] * z0
        start_true[s, 1] = start[s, 1] + pose_std[1] * z1
        start_true[s, 2] = wrap(start[s, 2] + pose_std[2] * z2)
    return -1


def fill_worlds(keys, rows, size: float, min_leg: float, max_leg: float, pose_std,
                landmarks, start, waypoints, start_true) -> int:
    """Fill rows ``rows`` of the world arrays from the trials' keys, in place.

    Landmarks uniform over the ``size`` square; a start pose uniform over it with a uniform
    heading; each waypoint ``U[min_leg, max_leg]`` from the one before in a uniform direction,
    drawn again until inside the world; the true start from N(start, diag(pose_std^2)).

    Parameters
    ----------
    keys : (R,) uint64
    rows : (R,) int64
    landmarks : (S, N, 2); start, start_true : (S, 3); waypoints : (S, K, 2)

    Returns
    -------
    int
        -1, or the first row whose waypoint could not be placed in
        :data:`slampilot.models.world.MAX_TRIES` draws.
    """
    return int(_fill_worlds(np.ascontiguousarray(keys, dtype=np.uint64),
                            np.ascontiguousarray(rows, dtype=np.int64), float(size),
                            float(min_leg), float(max_leg),
                            np.ascontiguousarray(pose_std, dtype=np.float64), landmarks, start,
                            waypoints, start_true))
