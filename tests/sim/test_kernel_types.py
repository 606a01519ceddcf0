"""The leg kernel is compiled once: every way of calling the simulator hands it arguments of one
numba type.  numba compiles a specialisation per argument type (a read-only array is a type of
its own), and each costs seconds of a cold start (``benchmarks/cold_start.py``)."""

from __future__ import annotations

import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from slampilot import BatchState, Config, LegSimulator, Scenarios
from slampilot.sim import simulator

CFG = Config()


def frozen(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only (contiguous still: a copy would not be needed to make it so)."""
    a.setflags(write=False)
    return a


@pytest.fixture
def kernel_calls(monkeypatch):
    """The numba types of the arguments of every kernel call, the kernel itself not run."""
    calls = []
    monkeypatch.setattr(simulator, "run_legs_kernel",
                        lambda *args: calls.append(tuple(numba.typeof(a) for a in args)))
    return calls


def test_every_way_of_calling_run_gives_the_kernel_one_type(kernel_calls):
    sc = Scenarios.sample(CFG, 0, 4, 3)
    sim = LegSimulator(CFG)
    read_only = np.broadcast_to(np.arange(4), (4,))
    assert not read_only.flags.writeable
    calls = [
        dict(leg=0, actions=np.arange(4)),
        dict(leg=np.array([0, 1, 2, 0]), actions=[1, 2, 3, -1]),
        dict(leg=np.broadcast_to(np.array([0, 1, 2, 0]), (4,)), actions=read_only),
        dict(leg=np.broadcast_to(np.int64(1), (4,)), actions=-1),
        dict(leg=2, actions=np.full(4, 5, dtype=np.int32), record=True),
        dict(leg=0, actions=np.arange(4), waypoints=np.broadcast_to([3.0, 4.0], (4, 2))),
        dict(leg=0, actions=np.arange(4), waypoints=frozen(np.full((4, 2), 5.0))),
        dict(leg=1, actions=None, spline_params=np.tile([1.0, 0.0, 1.0], (4, 1))),
        dict(leg=0, actions=np.arange(4), step_limit=5),
        dict(leg=0, actions=np.arange(4), step_limit=read_only + 5),
    ]
    for kw in calls:
        leg = kw.pop("leg")
        actions = kw.pop("actions")
        sim.run(BatchState.fresh(CFG, sc), sc, leg, actions, **kw)
    # Among obstacles: a world's discs as drawn, and frozen (as an exploration's world keeps
    # them), with corridors checked.
    cfg = CFG.replace(obstacles={"count": 3, "corridor_penalty": 1.0})
    among = Scenarios.sample(cfg, 0, 4, 3)
    for discs in (among.obstacles.copy(), frozen(among.obstacles.copy())):
        among.obstacles = discs
        LegSimulator(cfg).run(BatchState.fresh(cfg, among), among, 0, np.arange(4))
        calls.append(discs)
    assert len(kernel_calls) == len(calls)
    assert len(set(kernel_calls)) == 1, "the kernel would compile a specialisation per type"


COMPILES = r"""
import numpy as np
from numba.core import event
from slampilot import BatchState, Config, LegSimulator, Scenarios

compiled = []
class Compiles(event.Listener):
    def on_start(self, ev):
        pass

    def on_end(self, ev):
        compiled.append((ev.data["dispatcher"].py_func.__name__, str(ev.data["args"][0])))

event.register("numba:compile", Compiles())
cfg = Config()
sc = Scenarios.sample(cfg, 1, 2, 1)
LegSimulator(cfg).run(BatchState.fresh(cfg, sc), sc, 0, np.arange(2))
print(sorted(set(first for name, first in compiled if name == "run_one_leg")))
"""


@pytest.mark.slow
def test_the_leg_function_is_compiled_once_from_an_empty_cache(tmp_path):
    """numba types the parallel loop twice (its index an int64, then a uint64 in the parallel
    body it builds): the kernel casts the index so that both ask for one ``run_one_leg``, which
    an empty cache then compiles once (two specialisations took 64 s of a 72 s first leg)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    r = subprocess.run([sys.executable, "-c", COMPILES], env=env, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[-2] == "['uint64']", r.stdout
