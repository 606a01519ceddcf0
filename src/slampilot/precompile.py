"""``slampilot compile``: every compiled kernel of the package built (or loaded) now.

numba compiles a kernel the first time it is called with a new type of arguments, and keeps it in
the package's cache folder (:mod:`slampilot._jitcache`) for later processes.  The first command
on a fresh machine, in a new container image or after an upgrade pays for all of it (about a
minute for the leg kernel alone on a 2-core machine), and so does each worker process that starts
before the cache is filled.  :func:`precompile` runs a tiny workload through each public path
that calls a kernel, so that each is compiled with exactly the arguments the real callers pass
(the wrappers hand every kernel contiguous writable arrays and every argument explicitly, so one
signature serves them all), and says how long each took.

The workloads fall into :data:`GROUPS` that share no kernel, so that with ``workers`` > 1 each
group compiles in a worker process of its own, beside the others (the leg kernel's group is the
longest: about 60 s of the 77 to 90 s that all take one after another, from an empty cache on a
2-core machine).

The kernels of ``slampilot bench``'s cost-model probe (:mod:`slampilot.costmodel`) are left to
``bench``: nothing else calls them, and they compile in about two seconds.
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from .config import Config
from .progress import ProgressCallback, report

#: Modules whose kernels :func:`precompile` leaves out (see the module text).
LEFT_OUT = ("slampilot.costmodel",)


def _legs_and_policy() -> None:
    """A tiny PSDP run (the leg kernel, the SVM's fit and prediction, features, splines), then
    one decision of its policy at one state and in a batch, and a leg driven by it."""
    from .learning.psdp import train_in_process
    from .sim import BatchState, LegSimulator, Scenarios

    cfg = Config().replace(psdp={"m1": 4, "chunk": 2, "horizon": 2},
                           actions={"start_tangent": [1.0], "arrival_tangent": [1.0]})
    policy = train_in_process(cfg, threads=1)
    sc = Scenarios.sample(cfg, 0, 2, 2)
    state = BatchState.fresh(cfg, sc)
    policy.act(state.mu[0, :3], sc.waypoints[0, :2])
    actions = policy.act_batch(state.mu[:, :3], sc.waypoints[:, :2])
    LegSimulator(cfg).run(state, sc, 0, actions, record=True)


def _exploration() -> None:
    """A short exploration among obstacles with each planner (the coverage grid, the obstacle
    tests, the leg kernel with corridors and events), then the obstacle tests of the figures
    (line of sight) and of a policy's screening (clearance along candidate paths)."""
    from .controllers import from_spec
    from .exploration import explore, planner_from_name
    from .models.obstacles import polylines_clearance, segments_blocked

    cfg = Config().replace(obstacles={"count": 4, "occlusion": True}, explore={"max_legs": 2})
    for name in ("frontier", "infogain"):
        explore(cfg, planner_from_name(name, cfg), from_spec("hand", cfg), 10.0, 0)
    discs = np.array([[1.0, 1.0, 0.5]])
    segments_blocked(discs, [[0.0, 0.0]], [[2.0, 2.0]])
    polylines_clearance(discs, np.zeros((1, 2, 2)), [2])


def _filter() -> None:
    """The stand-alone filter: one prediction, one sighting, one update."""
    from .models.ekf import EKFSLAM
    from .models.motion import OdometryModel
    from .models.sensor import RangeBearingSensor

    cfg = Config()
    ekf = EKFSLAM(2, OdometryModel.from_config(cfg.noise),
                  RangeBearingSensor.from_config(cfg.sensor))
    ekf.predict([0.1, 0.0])
    ekf.observe(0, [2.0, 0.1])
    ekf.observe(0, [2.0, 0.1])


def _real_data() -> None:
    """A short simulated log replayed, and its innovations with a latency (the noise fit)."""
    from .realdata.noisefit import SPEC_DEFAULTS, innovations
    from .realdata.replay import replay_log
    from .realdata.simulated import simulate_log

    log = simulate_log(np.random.default_rng(0), seconds=60.0, n_landmarks=6)
    replay_log(log)
    innovations(log, SPEC_DEFAULTS, 0.2, latency=0.1)


def _counter_noise() -> None:
    """Evaluation trials under counter noise (``noise.streams = "counter"``): their keys, their
    worlds, a leg driven from the keys, and their noise as tables (what the NumPy and torch
    backends read)."""
    from .sim import BatchState, LegSimulator, Scenarios
    from .sim.counter_noise import trial_keys

    cfg = Config().replace(noise={"streams": "counter"})
    sc = Scenarios.from_keys(cfg, trial_keys(0, cfg.world.landmarks, np.arange(2)), 1)
    LegSimulator(cfg).run(BatchState.fresh(cfg, sc), sc, 0, -1)
    sc.as_tables(cfg)


#: (name, workload) in the order :func:`precompile` runs them.
WORKLOADS: tuple[tuple[str, Callable[[], None]], ...] = (
    ("legs and policy", _legs_and_policy),
    ("exploration", _exploration),
    ("filter", _filter),
    ("real data", _real_data),
    ("counter noise", _counter_noise),
)


#: The workloads in groups that compile no kernel in common (``tests/test_precompile.py`` runs
#: each group alone and checks that no kernel is built by two): with several workers the groups
#: run at once, in processes of their own, without compiling a kernel twice. The counter-noise
#: trials drive a leg, so they follow the leg kernel's workload.
GROUPS: tuple[tuple[str, ...], ...] = (
    ("legs and policy", "exploration", "counter noise"),
    ("filter", "real data"),
)


def cache_folder() -> str | None:
    """The folder the package's kernels are cached in (None: numba's own choice, e.g. a
    ``NUMBA_CACHE_DIR`` the user set)."""
    from ._jitcache import FOLDER  # read now: the package sets it when it is imported

    return FOLDER


def package_kernels() -> list:
    """Every compiled kernel of the package that :func:`precompile` is for: the numba
    dispatchers defined in its modules (imported here) that are not inlined, less those of
    :data:`LEFT_OUT`."""
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import slampilot

    found = {}
    for info in pkgutil.walk_packages(slampilot.__path__, "slampilot."):
        if info.name.startswith(("slampilot.cli", "slampilot.envs")) or \
                info.name.endswith("__main__"):
            continue  # no kernels, and the command line and gymnasium load more than needed
        try:
            module = importlib.import_module(info.name)
        except ImportError:  # an optional extra (torch) that is not installed
            continue
        for value in vars(module).values():
            # An inline one is compiled into its callers, never on its own.
            if (isinstance(value, CPUDispatcher) and value.py_func.__module__ == info.name
                    and info.name not in LEFT_OUT
                    and value.targetoptions.get("inline") != "always"):
                found[(info.name, value.py_func.__name__)] = value
    return [found[k] for k in sorted(found)]


def run_workloads(names) -> list[dict]:
    """Run the workloads ``names`` (of :data:`WORKLOADS`) in this process, in that order, and
    time each: its row of :func:`precompile`'s result."""
    from numba.core import event

    work = dict(WORKLOADS)
    rows = []
    for name in names:
        t0 = time.perf_counter()
        with event.install_recorder("numba:compile") as recorder:
            work[name]()
        compiled = {f"{d.py_func.__module__}.{d.py_func.__name__}"
                    for _, ev in recorder.buffer if ev.is_end
                    for d in [ev.data["dispatcher"]]
                    if d.py_func.__module__.startswith("slampilot.")}
        rows.append({"name": name, "seconds": time.perf_counter() - t0,
                     "compiled": sorted(compiled)})
    return rows


def precompile(callback: ProgressCallback | None = None, workers: int = 1) -> list[dict]:
    """Compile (or load from the cache) every kernel of the package; see the module text.

    Parameters
    ----------
    callback : ProgressCallback, optional
        Told after each workload (with several workers, as each group ends).
    workers : int
        Processes to compile in: 1 runs every workload here, one after another; more run the
        :data:`GROUPS` at once in that many fresh processes (at most one per group), leaving
        this process's own kernels unloaded.

    Returns
    -------
    list of dict
        Per workload, in the order of :data:`WORKLOADS`: ``name``, ``seconds`` and
        ``compiled``, the names of the kernels it compiled, the ones the leg kernel calls among
        them (those loaded from the cache are not counted, nor are inlined ones).

    Raises
    ------
    ArgumentError
        ``workers`` not a whole number from 1 to the local limit (``train``'s rule).
    """
    from .learning.executors import LocalProcesses, check_workers

    check_workers(workers)
    total = len(WORKLOADS)
    if workers == 1:
        rows = []
        for name, _ in WORKLOADS:
            rows += run_workloads([name])
            report(callback, "compile", len(rows), total, unit="workload", note=name)
        return rows
    by_name = {}
    # The training's worker processes: spawned fresh (no kernel of this process travels with
    # them), ending with this process however it ends, stopped on Ctrl-C.
    executor = LocalProcesses(min(workers, len(GROUPS)))
    try:
        for rows in executor.map(_group_task, [(group,) for group in GROUPS]):
            for row in rows:
                by_name[row["name"]] = row
                report(callback, "compile", len(by_name), total, unit="workload",
                       note=row["name"])
    finally:
        executor.close()
    return [by_name[name] for name, _ in WORKLOADS]


def _group_task(names, threads) -> list[dict]:
    """:func:`run_workloads` as a task of :mod:`slampilot.learning.executors` (which hands every
    task a thread count; the workloads choose their own)."""
    return run_workloads(names)
