"""Nanoseconds of the scalar operations a leg-kernel step is made of, compiled by numba.

    python benchmarks/micro_ops.py [--json OUT]

One thread, best of 3. Each loop carries a dependency through its result, as the kernel does,
so the figures are latencies rather than throughputs:

* ``wrap``: ``geometry.wrap`` (``(a + pi) % 2 pi - pi``: an fmod call), against the same with
  the fmod skipped for angles already in [-pi, pi) (``wrap_branch``, not bitwise the same);
* ``atan2``, ``sin + cos``, ``sqrt``;
* the engine's update loop (``costmodel.engine_update_loop``: the gain, then the engine's own
  pass on the upper triangle) and the same update on whole contiguous rows
  (``costmodel.full_rows_update_loop``), microseconds per update at n = 13 (the mean
  active dimension of an update at the default config) and n = 33 (all 15 landmarks).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from numba import njit

from slampilot.costmodel import engine_update_loop, full_rows_update_loop
from slampilot.models.geometry import wrap


@njit(cache=True)
def _wrap_branch(a):
    if a >= np.pi or a < -np.pi:
        a = (a + np.pi) % (2.0 * np.pi) - np.pi
        if a >= np.pi:
            a -= 2.0 * np.pi
    return a


@njit(cache=True)
def _loop(kind, x, reps):
    s = 0.0
    for _ in range(reps):
        for i in range(x.shape[0]):
            v = x[i] + s * 1e-30
            if kind == 0:
                s += wrap(v)
            elif kind == 1:
                s += _wrap_branch(v)
            elif kind == 2:
                s += np.arctan2(v, 1.3)
            elif kind == 3:
                s += np.sin(v) + np.cos(v)
            elif kind == 4:
                s += np.sqrt(v * v + 1.0)
            else:
                s += v
    return s


def best(fn, repeats=3) -> float:
    b = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        b = min(b, time.perf_counter() - t0)
    return b


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", default=None, metavar="OUT")
    args = p.parse_args(argv)
    x = np.random.default_rng(0).uniform(-3.0, 3.0, 1000)
    reps = 2000
    out = {"ns_per_call": {}, "us_per_update": {}}
    names = ["wrap", "wrap_branch", "atan2", "sin + cos", "sqrt", "empty loop"]
    for kind, name in enumerate(names):
        _loop(kind, x, 1)
        out["ns_per_call"][name] = best(lambda k=kind: _loop(k, x, reps)) / (reps * x.size) * 1e9
    rng = np.random.default_rng(1)
    for n in (13, 33):
        A = rng.standard_normal((n, n))
        P = A @ A.T
        mu = np.zeros(n)
        work = 1e-4 * rng.standard_normal((7, n))
        ph0, ph1 = work[0].copy(), work[1].copy()
        r = int(5e7 / (n * n))
        engine_update_loop(P, mu, work, 1.0, 0.1, 1.0, 0.1, 0.1, 1, False)
        full_rows_update_loop(P, mu, ph0, ph1, 1.0, 0.1, 1.0, 0.1, 0.1, 1)
        out["us_per_update"][f"engine loop n={n}"] = best(
            lambda P=P, mu=mu, work=work, r=r: engine_update_loop(P, mu, work, 1.0, 0.1, 1.0, 0.1,
                                                                  0.1, r, False)
        ) / r * 1e6
        out["us_per_update"][f"full rows n={n}"] = best(
            lambda P=P, mu=mu, ph0=ph0, ph1=ph1, r=r: full_rows_update_loop(
                P, mu, ph0, ph1, 1.0, 0.1, 1.0, 0.1, 0.1, r)
        ) / r * 1e6
    for k, v in out["ns_per_call"].items():
        print(f"{k:<14} {v:7.1f} ns")
    for k, v in out["us_per_update"].items():
        print(f"{k:<18} {v:7.3f} us per update")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
