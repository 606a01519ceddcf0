"""Count the arithmetic the filter's kernels do, by running them as Python on a counting number.

    python tests/_flop_counter.py      # prints one JSON object; run by tests/test_bench.py

numba is told not to compile (``NUMBA_DISABLE_JIT``, set before it is imported, which is why this
runs in a process of its own), so ``ekf_predict_upper`` and ``ekf_observe_upper`` run line by
line on object arrays of :class:`Counted`: every ``+ - * /`` and ``sqrt`` on one adds a flop, as
``slampilot.costmodel`` counts them (negation, ``abs`` and comparisons are free; ``sin``,
``cos``, ``atan2`` and ``%`` are special functions, not flops).  The counts are of the source as
written: a difference the source computes twice counts twice, where the cost model counts what
the compiler is left with.
"""

from __future__ import annotations

import json
import math
import os

os.environ["NUMBA_DISABLE_JIT"] = "1"

import numpy as np  # noqa: E402

FLOPS = [0]


class Counted:
    """A float whose arithmetic is counted in ``FLOPS``."""

    __slots__ = ("v",)

    def __init__(self, v):
        self.v = float(v.v if isinstance(v, Counted) else v)

    def _op(self, other, f):
        FLOPS[0] += 1
        return Counted(f(self.v, other.v if isinstance(other, Counted) else float(other)))

    def __add__(self, o):
        return self._op(o, lambda a, b: a + b)

    def __radd__(self, o):
        return self._op(o, lambda a, b: b + a)

    def __sub__(self, o):
        return self._op(o, lambda a, b: a - b)

    def __rsub__(self, o):
        return self._op(o, lambda a, b: b - a)

    def __mul__(self, o):
        return self._op(o, lambda a, b: a * b)

    def __rmul__(self, o):
        return self._op(o, lambda a, b: b * a)

    def __truediv__(self, o):
        return self._op(o, lambda a, b: a / b)

    def __rtruediv__(self, o):
        return self._op(o, lambda a, b: b / a)

    def __mod__(self, o):  # geometry.wrap's fmod: a special function
        return Counted(self.v % (o.v if isinstance(o, Counted) else o))

    def __neg__(self):
        return Counted(-self.v)

    def __abs__(self):
        return Counted(abs(self.v))

    def _cmp(self, o):
        return o.v if isinstance(o, Counted) else float(o)

    def __lt__(self, o):
        return self.v < self._cmp(o)

    def __le__(self, o):
        return self.v <= self._cmp(o)

    def __gt__(self, o):
        return self.v > self._cmp(o)

    def __ge__(self, o):
        return self.v >= self._cmp(o)

    def __eq__(self, o):
        return self.v == self._cmp(o)

    def __ne__(self, o):
        return self.v != self._cmp(o)

    def __float__(self):
        return self.v

    def cos(self):
        return Counted(math.cos(self.v))

    def sin(self):
        return Counted(math.sin(self.v))

    def sqrt(self):
        FLOPS[0] += 1
        return Counted(math.sqrt(self.v))


_arctan2 = np.arctan2


def _counted_arctan2(a, b):
    # NumPy's object loop does not look arctan2 up as a method: a special function, no flop.
    if isinstance(a, Counted) or isinstance(b, Counted):
        return Counted(math.atan2(float(a), float(b)))
    return _arctan2(a, b)


np.arctan2 = _counted_arctan2

from slampilot.models import ekf  # noqa: E402
from slampilot.models.motion import OdometryModel  # noqa: E402


def counted(a) -> np.ndarray:
    return np.vectorize(Counted, otypes=[object])(a)


def filter_state(rng, N: int, n_seen: int):
    """A filter of N landmark slots with the first ``n_seen`` landmarks mapped."""
    D, n = 3 + 2 * N, 3 + 2 * n_seen
    mu = np.zeros(D)
    mu[:3] = [0.3, -0.2, 0.4]
    mu[3:n] = rng.uniform(-6, 6, n - 3)
    A = rng.standard_normal((n, n))
    P = np.zeros((D, D))
    P[:n, :n] = 0.01 * (A @ A.T / n + 0.1 * np.eye(n))
    slot = np.full(N, -1, np.int64)
    lm = np.full(N, -1, np.int64)
    slot[:n_seen] = np.arange(n_seen)
    lm[:n_seen] = np.arange(n_seen)
    return counted(mu), counted(P), slot, lm, np.array([n_seen], np.int64)


def main() -> None:
    rng = np.random.default_rng(0)
    coef = counted(OdometryModel(trans=0.08, rot=0.15, trans_from_rot=0.03,
                                 rot_from_trans=0.02).as_array())
    N, rows = 8, []
    for n_seen in (1, 3, 6):
        n = 3 + 2 * n_seen
        mu, P, slot, lm, ns = filter_state(rng, N, n_seen)
        FLOPS[0] = 0
        ekf.ekf_predict_upper(mu, P, n, Counted(0.3), Counted(0.1), coef, Counted(1.0))
        row = {"n": n, "predict": FLOPS[0]}
        FLOPS[0] = 0  # landmark 7 is unseen: an initialisation at n
        ekf.ekf_observe_upper(mu, P, slot, lm, ns, 7, Counted(4.0), Counted(0.3), Counted(0.01),
                              Counted(4e-4), Counted(np.inf), np.empty((7, 3 + 2 * N), object))
        row["init"] = FLOPS[0]
        for kind, invariant in (("update", False), ("update_invariant", True)):
            mu, P, slot, lm, ns = filter_state(rng, N, n_seen)
            d = mu[3:5] - mu[:2]  # landmark 0 seen again, near where the filter has it
            r = Counted(math.hypot(float(d[0]), float(d[1])) + 0.05)
            b = Counted(math.atan2(float(d[1]), float(d[0])) - 0.4 + 0.01)
            FLOPS[0] = 0
            nis = ekf.ekf_observe_upper(mu, P, slot, lm, ns, 0, r, b, Counted(0.01),
                                        Counted(4e-4), Counted(np.inf),
                                        np.empty((7, 3 + 2 * N), object), invariant)
            assert float(nis) >= 0  # the update ran (not gated)
            row[kind] = FLOPS[0]
        rows.append(row)
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
