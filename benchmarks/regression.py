"""Interleaved legs/s of 0.1.0's engine against the current engine, textbook and default filter.

``python benchmarks/regression.py --old SRC_OF_0.1.0 [--rounds 9] [--legs 2000]
[--engines old,ekf,default] [--json OUT]``

Each engine lives in its own worker process (0.1.0 and the current package share the name
``slampilot``), started once: it draws its legs once (``slampilot.bench.random_legs`` with seed
0, in batches of 1,000 like ``bench_legs``; 0.1.0 draws its own legs the same way), warms the
kernel up, then answers requests.  The driver asks the workers in turn, round after round
(order reversed every other round), to drive all their legs once from fresh filters (only
``LegSimulator.run`` is timed, as in ``bench_legs``), so the engines see the same load on a
shared machine.  Only one worker runs at a time; each uses all numba threads.

Reported: best and median legs/s (wall clock) and steps/s per engine, legs per CPU-second
of the worker process (less sensitive to other jobs on the cores; with ``--threads 1`` it is
the one thread's time), and per round the ratio of each engine to the first (median and
min-max over the rounds).

An engine is ``NAME`` or ``NAME=KIND@SRC``: ``KIND`` is ``old`` (0.1.0's defaults, textbook
filter, no first look), ``ekf`` (current, ``filter.kind = "ekf"``, ``sense_at_start = false``,
the same filter as 0.1.0, and the robot's true start set to the filter's start as in 0.1.0,
so that it drives the very legs 0.1.0 drives: the ``results`` digest of the final states and
step counts then matches) or ``default`` (current defaults: inekf with the first look); ``SRC``
a source tree to import it from (default: 0.1.0's for ``old``, the installed package
otherwise), so that two versions of the current engine can be compared side by side.  Worker
processes importing from another tree keep their numba cache and bytecode out of it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

WORKER = r"""
import hashlib, json, sys, time
kind, legs = sys.argv[1], int(sys.argv[2])
import numpy as np
from slampilot.bench import random_legs
from slampilot.config import Config, load_config
if kind == "old":
    from slampilot.rollout import BatchState, LegSimulator, Scenarios
    cfg = load_config()
else:
    from slampilot.sim import BatchState, LegSimulator, Scenarios
    cfg = Config() if kind == "default" else Config().replace(
        filter={"kind": "ekf", "sense_at_start": False})
sim = LegSimulator(cfg)
rngs, actions = random_legs(cfg, legs, 0, sim.n_actions)
chunks = [(Scenarios.from_generators(cfg, rngs[lo:lo + 1000], 1), actions[lo:lo + 1000])
          for lo in range(0, legs, 1000)]
if kind == "ekf":  # the very legs 0.1.0 drives: the robot starts where its filter thinks
    import dataclasses
    chunks = [(dataclasses.replace(sc, start_true=sc.start.copy()), a) for sc, a in chunks]
sc, a = chunks[0]
sim.run(BatchState.fresh(cfg, sc), sc, 0, a)  # warm-up: compile or load from the cache
print("ready", flush=True)
for line in sys.stdin:
    secs, cpu, steps = 0.0, 0.0, 0
    digest = hashlib.sha256()
    for sc, a in chunks:
        st = BatchState.fresh(cfg, sc)
        t0 = time.perf_counter()
        c0 = time.process_time()
        out = sim.run(st, sc, 0, a)
        cpu += time.process_time() - c0
        secs += time.perf_counter() - t0
        steps += int(np.sum(out.steps))
        digest.update(st.mu.tobytes()); digest.update(st.P.tobytes())
        digest.update(np.asarray(out.steps).tobytes())
    print(json.dumps({"lps": legs / secs, "sps": steps / secs, "steps": steps / legs,
                      "cpu": legs / cpu,
                      "digest": digest.hexdigest()[:16]}), flush=True)
"""


def start(name, kind, src, old_src, legs, cache, threads):
    env = dict(os.environ)
    if threads:
        env["NUMBA_NUM_THREADS"] = str(threads)
    src = src or (old_src if kind == "old" else None)
    if src:
        env["PYTHONPATH"] = src
        env["PYTHONDONTWRITEBYTECODE"] = "1"
        env["NUMBA_CACHE_DIR"] = os.path.join(cache, name)
    p = subprocess.Popen([sys.executable, "-c", WORKER, kind, str(legs)], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True, env=env)
    assert p.stdout.readline().strip() == "ready", name
    return p


def parse(spec):
    name, _, rest = spec.partition("=")
    kind, _, src = (rest or name).partition("@")
    return name, kind, src or None


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", help="src folder of slampilot 0.1.0")
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--legs", type=int, default=2000)
    ap.add_argument("--engines", default="old,ekf,default")
    ap.add_argument("--threads", type=int, help="numba threads per worker (default: all)")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    specs = [parse(s) for s in a.engines.split(",")]
    names = [s[0] for s in specs]
    with tempfile.TemporaryDirectory() as cache:
        procs = {n: start(n, k, s, a.old, a.legs, cache, a.threads) for n, k, s in specs}
        res = {n: [] for n in names}
        for r in range(a.rounds):
            for n in (names if r % 2 == 0 else names[::-1]):
                procs[n].stdin.write("go\n")
                procs[n].stdin.flush()
                res[n].append(json.loads(procs[n].stdout.readline()))
        for p in procs.values():
            p.stdin.close()
            p.wait()
    med = lambda v: sorted(v)[len(v) // 2]
    base = names[0]
    print(f"{a.rounds} interleaved rounds of {a.legs} legs; load average "
          f"{os.getloadavg()[0]:.1f}")
    for n in names:
        l = [x["lps"] for x in res[n]]
        s = [x["sps"] for x in res[n]]
        line = (f"{n:10s} legs/s best {max(l):8.0f} median {med(l):8.0f}   steps/s best "
                f"{max(s):9.0f}   steps/leg {res[n][0]['steps']:.2f}")
        if n != base:
            rl = [x["lps"] / y["lps"] for x, y in zip(res[n], res[base])]
            line += (f"   / {base}: median {med(rl):.3f} [{min(rl):.3f}, {max(rl):.3f}],"
                     f" best/best {max(l) / max(x['lps'] for x in res[base]):.3f}")
        print(line + f"   results {res[n][0]['digest']}")
        c = [x["cpu"] for x in res[n]]
        line = f"{'':10s} legs per CPU-s best {max(c):8.0f} median {med(c):8.0f}"
        if n != base:
            rc = [x["cpu"] / y["cpu"] for x, y in zip(res[n], res[base])]
            line += (f"   / {base}: median {med(rc):.3f} [{min(rc):.3f}, {max(rc):.3f}],"
                     f" best/best {max(c) / max(x['cpu'] for x in res[base]):.3f}")
        print(line)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)


if __name__ == "__main__":
    from _script import run_script

    run_script(main)
