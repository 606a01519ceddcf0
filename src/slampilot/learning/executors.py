"""Where PSDP's chunks run: in this process, on local worker processes, or on a Dask cluster.

An executor's ``map(fn, args_list)`` yields ``fn(*args, threads)`` for every argument tuple, in
any order (each result says which chunk it is).  Chunks are pure functions of their arguments,
so every executor gives the same policy.

Local worker processes never outlive the process that started them, however it ends (SIGKILL
and the OOM killer included): on Linux each worker asks the kernel for SIGKILL when its parent
dies (``prctl(PR_SET_PDEATHSIG)``); elsewhere, and for a pool started from a thread other than
the main one, a watchdog thread in the worker waits on the pipe from its parent and checks
``os.getppid()`` every half second.  Workers ignore Ctrl-C (SIGINT
goes to the whole foreground process group): the parent alone handles it and stops them.  A
Dask cluster is the user's and keeps its own lifecycle.
"""

from __future__ import annotations

import contextlib
import numbers
import os
import signal
import sys
import threading
from concurrent.futures.process import BrokenProcessPool

from ..errors import ArgumentError, SlampilotError, WorkerLostError

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_WATCH_INTERVAL = 0.5  # seconds between the fallback watchdog's checks


def _init_worker(parent_pid: int, death_signal: bool = True) -> None:
    """Set up a worker process: ignore Ctrl-C, end with the parent ``parent_pid``, run one numba
    thread.  ``death_signal``: use Linux's parent-death signal, which follows the *thread* that
    started the worker, so only when that thread lives as long as its process (the main one)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):  # blocked by the parent while it spawned us
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    _end_with_parent(parent_pid, death_signal)

    import numba

    numba.set_num_threads(1)


def _end_with_parent(parent_pid: int, death_signal: bool) -> str:
    """Make this process end when ``parent_pid`` (its parent) ends; returns how: ``"prctl"`` or
    ``"watchdog"``.  Ends this process at once when the parent is already gone."""
    armed = death_signal and sys.platform.startswith("linux") and _set_parent_death_signal()
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)
    if armed:
        return "prctl"
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="slampilot-watchdog",
                     daemon=True).start()
    return "watchdog"


def _set_parent_death_signal() -> bool:
    """``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the kernel kills this process when its parent
    (thread) ends.  False where that is unavailable."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError, ValueError):
        return False


def _watch_parent(parent_pid: int) -> None:
    """Watchdog thread: end this process when the parent ends.  A spawned worker holds the read
    end of a pipe whose write end only its parent holds (the sentinel of
    ``multiprocessing.parent_process()``; on Windows a handle on the parent), which becomes
    ready when the parent dies; ``os.getppid()`` changing (re-parenting) is the second sign."""
    import multiprocessing as mp
    import time
    from multiprocessing.connection import wait

    parent = mp.parent_process()
    sentinel = None if parent is None else parent.sentinel
    while True:
        if sentinel is not None:
            try:
                if wait([sentinel], timeout=_WATCH_INTERVAL):
                    break
            except OSError:
                sentinel = None
        else:
            time.sleep(_WATCH_INTERVAL)
        if os.getppid() != parent_pid:
            break
    os._exit(1)


@contextlib.contextmanager
def _sigint_blocked():
    """Block SIGINT in this thread while workers are spawned: they inherit the mask, so a Ctrl-C
    before their initializer ignores it cannot raise in them (it stays pending here, or goes
    to another thread of this process, and is not lost)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _warm_worker(threads=None) -> None:
    """Import the training code and load the leg kernel (from numba's cache): a worker's start-up,
    done while the parent is still busy with its own."""
    import numpy as np

    from ..config import Config
    from ..sim import BatchState, LegSimulator, Scenarios
    from . import psdp  # noqa: F401

    cfg = Config()
    sc = Scenarios.sample(cfg, 0, 1, 1)
    LegSimulator(cfg, threads=threads).run(BatchState.fresh(cfg, sc), sc, 0, np.zeros(1, int))


class InProcess:
    """Runs chunks here, one after another, on ``threads`` numba threads (default: the
    process's current numba thread count, all cores unless the caller set fewer)."""

    name = "in-process"

    def __init__(self, threads: int | None = None):
        self.threads = threads

    def map(self, fn, args_list):
        for args in args_list:
            yield fn(*args, self.threads)

    def close(self):
        pass


def _worker_lost() -> WorkerLostError:
    """What a map raises for the pool's :class:`BrokenProcessPool` (a traceback otherwise)."""
    return WorkerLostError("a worker process ended abruptly (killed by a signal, perhaps for "
                           "want of memory, or crashed); the other workers were stopped")


class LocalProcesses:
    """Runs chunks on ``n`` local worker processes (spawned, one numba thread each); the pool
    starts on the first :meth:`map`.

    The workers end when this process ends, however it ends, and ignore Ctrl-C.  A :meth:`map`
    left before its last result (an interrupt, an error) stops the workers rather than letting
    them finish chunks whose results nobody takes; the next :meth:`map` starts a fresh pool.
    """

    def __init__(self, n: int):
        self.n = int(n)
        self.name = f"{self.n} local processes"
        self.pool = None
        self._mapping = 0  # maps started and not yet finished
        self._warming = False  # started, and no map yet: nothing of the caller's is running

    def _start(self):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        if self.pool is None:
            # Linux's parent-death signal fires when the thread that spawned a worker ends: use
            # it only from the main thread (which lasts as long as this process), a watchdog
            # thread in the worker otherwise.
            death_signal = threading.current_thread() is threading.main_thread()
            self.pool = ProcessPoolExecutor(max_workers=self.n,
                                            mp_context=mp.get_context("spawn"),
                                            initializer=_init_worker,
                                            initargs=(os.getpid(), death_signal))
        return self.pool

    def start(self) -> None:
        """Spawn the workers now and have them import and load the kernel, so that their
        start-up (about 2 s) overlaps whatever this process does before the first :meth:`map`."""
        pool = self._start()
        with _sigint_blocked():  # workers are spawned by submit
            for _ in range(self.n):
                pool.submit(_warm_worker, 1)
        self._warming = True

    def map(self, fn, args_list):
        from concurrent.futures import as_completed

        pool = self._start()
        self._warming = False
        self._mapping += 1
        finished = False
        try:
            try:
                with _sigint_blocked():  # workers are spawned by submit
                    futures = [pool.submit(fn, *args, 1) for args in args_list]
            except BrokenProcessPool:  # a worker died since the last map, or while warming
                raise _worker_lost() from None
            for f in as_completed(futures):
                try:
                    result = f.result()
                except BrokenProcessPool:
                    raise _worker_lost() from None
                yield result
            finished = True
        finally:
            if self.pool is pool:  # not stopped meanwhile (and no newer pool started)
                self._mapping -= 1
                if not finished:
                    self._stop()

    def _stop(self):
        """Stop the workers now (chunks in flight are lost) and shut the pool down."""
        pool, self.pool, self._mapping, self._warming = self.pool, None, 0, False
        if pool is None:
            return
        # Futures are not cancelled one by one: the pool's manager thread could then fail on
        # them (InvalidStateError) when it sees the stopped workers; shutdown cancels them.
        kill = getattr(pool, "terminate_workers", None)  # Python 3.14
        if kill is not None:
            kill()
        else:
            for p in list((pool._processes or {}).values()):
                p.terminate()
        pool.shutdown(wait=True, cancel_futures=True)

    def close(self):
        """Shut the pool down: wait for its workers to exit, or stop them when a :meth:`map` is
        still under way (its caller gave up on it, e.g. after an interrupt) or none has run
        since :meth:`start` (the run was refused before its work)."""
        if self._mapping or self._warming:
            self._stop()
        elif self.pool is not None:
            pool, self.pool = self.pool, None
            pool.shutdown(wait=True, cancel_futures=True)


class DaskCluster:
    """Runs chunks on an existing ``dask.distributed`` cluster (its lifecycle is the user's)."""

    def __init__(self, address: str, timeout: float = 10.0):
        try:
            from distributed import Client
        except ImportError:  # pragma: no cover - a declared dependency
            raise SlampilotError("a Dask scheduler needs dask.distributed "
                                 "(pip install distributed)") from None
        try:
            self.client = Client(address, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SlampilotError(f"cannot reach the Dask scheduler at {address}: "
                                 f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                                 ) from None
        self.name = f"Dask cluster at {address}"

    def map(self, fn, args_list):
        from distributed import KilledWorker, as_completed

        futures = [self.client.submit(fn, *args, 1, pure=False) for args in args_list]
        try:
            for f in as_completed(futures):
                try:
                    result = f.result()
                except KilledWorker:  # the scheduler gave up on a task that kills its workers
                    raise WorkerLostError(
                        "a task ended its Dask worker as often as the scheduler allows "
                        "(distributed.scheduler.allowed-failures): killed by a signal, perhaps "
                        "for want of memory, or crashed") from None
                yield result
        finally:
            self.client.cancel(futures)

    def close(self):
        self.client.close()


def make_executor(workers: int | None = None, scheduler: str | None = None):
    """The executor for ``workers`` local processes (default: all cores; 1: in this process)
    or, when ``scheduler`` is given, the Dask cluster at that address."""
    check_scheduler(scheduler)
    if scheduler:
        return DaskCluster(scheduler)
    n = (os.cpu_count() or 1) if workers is None else workers
    check_workers(n)
    return InProcess() if n == 1 else LocalProcesses(n)


def check_scheduler(scheduler) -> None:
    """Refuse a ``scheduler`` that is not None or an address (anything else went on to Dask's
    own ``TypeError``).

    Raises
    ------
    ArgumentError
        Naming ``scheduler``.
    """
    if scheduler is not None and not isinstance(scheduler, str):
        raise ArgumentError("scheduler", f"must be the scheduler's address "
                                         f"(tcp://HOST:PORT), got {scheduler!r}")


def max_local_workers() -> int:
    """The most local worker processes an executor starts: 4 per core (at least 8).  The work is
    compute-bound, so more processes than cores only cost memory (each holds the package and
    its compiled kernels)."""
    return max(8, 4 * (os.cpu_count() or 1))


def check_workers(n) -> None:
    """Refuse a local worker count below 1 or above :func:`max_local_workers`.

    Raises
    ------
    ArgumentError
        Naming ``workers`` (the command line shows ``--workers``).
    """
    if not isinstance(n, numbers.Integral) or isinstance(n, bool) or n < 1:
        raise ArgumentError("workers", f"must be >= 1, got {n!r}")
    if n > max_local_workers():
        raise ArgumentError("workers", f"at most {max_local_workers()} local worker processes "
                                       f"on this machine (4 per core), got {n}")
