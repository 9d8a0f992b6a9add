"""The local process pool backend (the default): chunks of runs, rows back as chunks finish.

It is :func:`pidac.simulate_many`'s pool (``pidac.sim.batch``) with its helpers reused: the
start method (fork where the platform has it), one BLAS thread per worker, chunking and the
tqdm progress bar. What differs is that rows come back chunk by chunk, as they finish, so the
caller can write them at once, and that a run's failure is its row, not the pool's.

Workers ignore SIGINT (Ctrl-C reaches the whole process group; the parent alone decides what
to keep), and each worker ends with its parent, however the parent ends (a ``kill -9`` of the
parent leaves no worker behind: :func:`pidac._lifetime.die_with_parent`).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
from concurrent.futures import ProcessPoolExecutor, as_completed

from .worker import run_chunk

__all__ = ["PoolBackend", "chunks", "progress_bar"]


def _batch():
    """``pidac.sim.batch``, whose private helpers (``_chunks``, ``_Bar``, ``_worker_init``,
    ``_BLAS_ENV``) this module reuses; used only through the functions below."""
    from ..sim import batch
    return batch


def chunks(items: list, workers: int, chunksize: int | None) -> list[list]:
    """``items`` cut into tasks: ``chunksize`` each, or by default about 8 tasks per worker
    and at most 32 runs per task (``batch._chunks``)."""
    return [items[a:b] for a, b in _batch()._chunks(len(items), workers, chunksize)]


def progress_bar(total: int, enabled: bool):
    """tqdm on stderr with runs/s and the ETA (``batch._Bar``); ``update(k)``, ``close()``."""
    return _batch()._Bar(total, enabled, "pidac sweep")


def _worker_init(parent_pid: int) -> None:
    """Pool worker start: ends with the parent, one BLAS thread, Ctrl-C left to the parent."""
    _batch()._worker_init(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class PoolBackend:
    """``workers`` processes on this machine (default: the cores available); 1 runs in this
    process. The caller has already run :func:`pidac.sweep.worker.warm_up` here, so forked
    workers inherit the compiled loop and spawned ones load it from numba's cache."""

    name = "pool"

    def __init__(self, workers: int | None = None, start_method: str | None = None):
        self.workers = int(workers) if workers is not None else _batch().default_workers()
        self.start_method = start_method or ("fork" if "fork" in mp.get_all_start_methods() else "spawn")

    def connect(self) -> PoolBackend:
        """Nothing to connect: the pool starts with the sweep; returns itself."""
        return self

    def slots(self) -> int:
        """The number of worker processes."""
        return self.workers

    def prepare(self, job) -> None:
        """Nothing to do: the parent's warm-up is the workers' (fork) or fills the cache (spawn)."""

    def run(self, job, tasks: list[list]):
        """Yield each task's rows as it finishes (any order)."""
        if not tasks:
            return
        if self.workers == 1:
            with _batch().blas_threads_limited(1):
                for t in tasks:
                    yield run_chunk(job, t)
            return
        ex = ProcessPoolExecutor(max_workers=min(self.workers, len(tasks)),
                                 mp_context=mp.get_context(self.start_method),
                                 initializer=_worker_init, initargs=(os.getpid(),))
        futs = []
        try:
            with _batch().launching_workers():      # workers start on submit
                futs = [ex.submit(run_chunk, job, t) for t in tasks]
            for f in as_completed(futs):
                yield f.result()
        finally:
            for f in futs:
                f.cancel()
            ex.shutdown(wait=True, cancel_futures=True)   # running chunks end within one chunk

    def close(self) -> None:
        """Nothing to close: the pool ends with each sweep."""
        pass
