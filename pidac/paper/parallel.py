"""The independent parts of ``pidac reproduce`` spread over the cores.

Each part is a module-level function with its arguments (a section of the report, one MuJoCo
run, a study); :func:`run_parts` runs them in the process pool that :func:`pidac.simulate_many`
uses (fork where the platform has it, so the workers inherit the kernels the parent compiled;
one BLAS thread per worker; the workers end with the parent however it ends) and returns each
part's result under its key. Parts are submitted longest first, so the pool's cores stay busy
until the end, and a line ``[  t s] done <label> (d s)`` is printed as each finishes.

Each part is deterministic given its arguments, so the report is the same whichever worker ran
which part, and the same as a serial run (``workers=1``: in this process, in order).
"""
from __future__ import annotations

import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, NamedTuple

__all__ = ["Part", "run_parts"]


class Part(NamedTuple):
    """One independent piece of work: ``fn(*args, **kwargs)``, reported as ``label``."""
    key: object          # hashable: a name, or a tuple
    label: str
    fn: Callable
    args: tuple = ()
    kwargs: dict = {}


def _timed(fn, args, kwargs):
    t0 = time.perf_counter()
    return fn(*args, **kwargs), time.perf_counter() - t0


def run_parts(parts: list[Part], *, progress, workers: int | None = None) -> dict:
    """Run ``parts`` (longest first, as given) over ``workers`` processes (default: the cores
    available); returns ``{key: result}``. ``progress(text)`` prints a progress line."""
    from ..sim.batch import _worker_init, blas_threads_limited, default_workers, launching_workers
    workers = min(default_workers() if workers is None else int(workers), len(parts))
    out = {}
    if workers <= 1:
        with blas_threads_limited(1):
            for p in parts:
                out[p.key], dt = _timed(p.fn, p.args, p.kwargs)
                progress(f"done {p.label} ({dt:.1f} s)")
        return out
    method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    with launching_workers(), ProcessPoolExecutor(
            max_workers=workers, mp_context=mp.get_context(method),
            initializer=_worker_init, initargs=(os.getpid(),)) as ex:
        futs = {ex.submit(_timed, p.fn, p.args, p.kwargs): p for p in parts}
        try:
            for f in as_completed(futs):
                p = futs[f]
                out[p.key], dt = f.result()
                progress(f"done {p.label} ({dt:.1f} s)")
        except BaseException:
            for f in futs:
                f.cancel()
            raise
    return out
