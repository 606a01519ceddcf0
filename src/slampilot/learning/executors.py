"""Where PSDP's chunks run: in this process, on local worker processes, or on a Dask cluster.

An executor's ``map(fn, args_list)`` yields ``fn(*args, threads)`` for every argument tuple, in
any order (each result says which chunk it is).  Chunks are pure functions of their arguments,
so every executor gives the same policy.
"""

from __future__ import annotations

import os

from ..errors import ArgumentError, SlampilotError


def _init_worker() -> None:
    import numba

    numba.set_num_threads(1)


class InProcess:
    """Runs chunks here, one after another, on ``threads`` numba threads (default: all)."""

    name = "in-process"

    def __init__(self, threads: int | None = None):
        self.threads = threads

    def map(self, fn, args_list):
        for args in args_list:
            yield fn(*args, self.threads)

    def close(self):
        pass


class LocalProcesses:
    """Runs chunks on ``n`` local worker processes (spawned, one numba thread each); the pool
    starts on the first :meth:`map`."""

    def __init__(self, n: int):
        self.n = int(n)
        self.name = f"{self.n} local processes"
        self.pool = None

    def _start(self):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        if self.pool is None:
            self.pool = ProcessPoolExecutor(max_workers=self.n,
                                            mp_context=mp.get_context("spawn"),
                                            initializer=_init_worker)
        return self.pool

    def map(self, fn, args_list):
        from concurrent.futures import as_completed

        pool = self._start()
        futures = [pool.submit(fn, *args, 1) for args in args_list]
        try:
            for f in as_completed(futures):
                yield f.result()
        finally:
            for f in futures:
                f.cancel()

    def close(self):
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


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
        from distributed import as_completed

        futures = [self.client.submit(fn, *args, 1, pure=False) for args in args_list]
        try:
            for f in as_completed(futures):
                yield f.result()
        finally:
            self.client.cancel(futures)

    def close(self):
        self.client.close()


def make_executor(workers: int | None = None, scheduler: str | None = None):
    """The executor for ``workers`` local processes (default: all cores; 1: in this process)
    or, when ``scheduler`` is given, the Dask cluster at that address."""
    if scheduler:
        return DaskCluster(scheduler)
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 1:
        raise ArgumentError("workers", f"must be >= 1, got {n}")
    return InProcess() if n == 1 else LocalProcesses(n)
