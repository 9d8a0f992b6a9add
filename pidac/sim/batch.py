"""Many closed-loop runs in a process pool: :func:`simulate_many`.

``simulate_many(scenarios, workers=2)`` runs each scenario through :func:`pidac.simulate` and
returns, in the order given, each run's ``SimResult.summary()`` (a JSON-friendly dict), and on
request its logged arrays. The compiled loop is the same code as in a single run, so a summary
from the pool equals the one of a serial ``simulate(sc).summary()`` bit for bit.

How the pool is set up, and why:

- Scenarios are resolved (built-in name or TOML path → validated :class:`Scenario`) in the
  calling process, so a bad scenario fails at once, before any worker starts, with the usual
  one-line :class:`ScenarioError`.
- The calling process compiles, or loads from numba's on-disk cache, the loop once (a
  one-sample warm-up run) before the pool starts. Workers then never compile: forked workers
  inherit the compiled code, spawned ones load it from the cache that the warm-up just wrote.
- Start method: ``"fork"`` where the platform has it (no interpreter start-up, nothing to
  import or load again, measured fastest here), else ``"spawn"``. Forking is safe here: the
  workers run only numba-compiled code and NumPy, no threads are started by pidac, and the
  BLAS thread pool is re-created by OpenBLAS's own fork handler.
- BLAS threads: a worker is one process per core, so BLAS is asked for one thread in each
  worker (``OPENBLAS_NUM_THREADS=1`` and friends for spawned workers, and the same limit at run
  time through OpenBLAS's ``set_num_threads`` where the library exposes it). Otherwise each
  worker's idle BLAS threads spin on the other workers' cores (each run packs its controller
  with a little SciPy, which wakes them). ``workers=1`` runs in the calling process with the
  same limit, restored afterwards.
- Work is sent in chunks of several scenarios (fewer round trips); the progress bar (tqdm, on
  stderr) advances per finished scenario chunk.
- Workers end with the calling process however it ends, ``kill -9`` included
  (:func:`pidac._lifetime.forking_children` arms them at the fork, and
  :func:`pidac._lifetime.die_with_parent` in the initializer, for spawned ones too).
"""
from __future__ import annotations

import contextlib
import ctypes
import math
import multiprocessing as mp
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np

from .._lifetime import forking_children

__all__ = ["simulate_many", "limit_blas_threads", "blas_threads_limited", "one_blas_thread_env", "launching_workers",
           "default_workers"]

_BLAS_ENV = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
_ARRAY_FIELDS = ("t", "theta", "theta_d", "tau", "flags", "sigma_hat")


def default_workers() -> int:
    """The cores this process may run on (``os.sched_getaffinity``), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _openblas_libs():
    """(set_num_threads, get_num_threads) of every OpenBLAS loaded in this process."""
    try:
        with open("/proc/self/maps") as f:
            paths = {line.split()[-1] for line in f if "openblas" in line.lower() and "/" in line}
    except OSError:
        return []
    out = []
    for p in sorted(paths):
        try:
            lib = ctypes.CDLL(p)
        except OSError:
            continue
        for pre in ("scipy_", ""):
            for suf in ("64_", ""):
                st = getattr(lib, f"{pre}openblas_set_num_threads{suf}", None)
                gt = getattr(lib, f"{pre}openblas_get_num_threads{suf}", None)
                if st is not None and gt is not None:
                    st.argtypes, st.restype = [ctypes.c_int], None
                    gt.argtypes, gt.restype = [], ctypes.c_int
                    out.append((st, gt))
                    break
            else:
                continue
            break
    return out


def limit_blas_threads(n: int = 1) -> int:
    """Ask every OpenBLAS loaded in this process (NumPy's, SciPy's) for ``n`` threads.

    Returns how many libraries were set (0 where none exposes ``*openblas_set_num_threads*``).
    """
    libs = _openblas_libs()
    for st, _ in libs:
        st(int(n))
    return len(libs)


@contextlib.contextmanager
def blas_threads_limited(n: int = 1):
    """Within the block every loaded OpenBLAS uses ``n`` threads; the previous counts come back after."""
    libs = _openblas_libs()
    before = [gt() for _, gt in libs]
    for st, _ in libs:
        st(int(n))
    try:
        yield
    finally:
        for (st, _), k in zip(libs, before):
            st(int(k))


@contextlib.contextmanager
def one_blas_thread_env():
    """OPENBLAS/OMP/MKL_NUM_THREADS=1 in the environment within the block, for worker processes
    started in it (spawn reads the environment); the previous values come back after."""
    saved = {k: os.environ.get(k) for k in _BLAS_ENV}
    os.environ.update({k: "1" for k in _BLAS_ENV})
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def launching_workers():
    """Around the start of a pool's worker processes (a ProcessPoolExecutor starts them at its
    first ``submit``): one BLAS thread in each (:func:`one_blas_thread_env`, for spawned ones)
    and each forked one armed to end with this process
    (:func:`pidac._lifetime.forking_children`)."""
    with one_blas_thread_env(), forking_children():
        yield


def _resolve(scenarios):
    from ..sim.scenario import Scenario, load_scenario
    out = []
    for s in scenarios:
        if isinstance(s, Scenario):
            out.append(s)
        elif isinstance(s, (str, Path)):
            out.append(load_scenario(str(s)))
        else:
            raise TypeError(f"simulate_many: expected a Scenario, a built-in name or a TOML path, got {type(s).__name__}")
    return out


def _one(sc, t_end, arrays, compiled=None):
    from ..sim.simulate import simulate
    res = simulate(sc, t_end=t_end, compiled=compiled)
    out = res.summary()
    if arrays:
        out["arrays"] = {k: (None if getattr(res, k) is None else np.array(getattr(res, k)))
                         for k in _ARRAY_FIELDS}
    return out


def _run_chunk(start, scs, t_end, arrays, compiled=None):
    """Worker task: a chunk of consecutive scenarios; returns (start, [results])."""
    return start, [_one(sc, t_end, arrays, compiled) for sc in scs]


def _worker_init(parent_pid=None):
    """Pool worker start: end with the parent (``pidac._lifetime``), one BLAS thread."""
    from .._lifetime import die_with_parent
    die_with_parent(parent_pid)
    limit_blas_threads(1)


def _warm_up(sc):
    """Compile or load the compiled loop once, in this process (one sample)."""
    from ..sim.simulate import simulate
    simulate(sc, t_end=sc.simulation.dt)


def _chunks(n, workers, chunksize):
    if chunksize is None:
        # about 8 chunks per worker: balanced load, few round trips
        chunksize = max(1, min(32, math.ceil(n / (8 * workers))))
    return [(i, min(n, i + chunksize)) for i in range(0, n, chunksize)]


class _Bar:
    def __init__(self, total, enabled, desc):
        self.bar = None
        if enabled:
            try:
                from tqdm.auto import tqdm
                self.bar = tqdm(total=total, desc=desc, unit="run", file=sys.stderr,
                                smoothing=0.1, dynamic_ncols=True)
            except ImportError:  # pragma: no cover - tqdm is a dependency
                self.bar = None

    def update(self, k):
        if self.bar is not None:
            self.bar.update(k)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def simulate_many(scenarios, *, workers: int | None = None, t_end: float | None = None,
                  progress: bool = True, arrays: bool = False, chunksize: int | None = None,
                  start_method: str | None = None, compiled: bool | None = None) -> list[dict]:
    """Run N scenarios, in a process pool of ``workers`` processes; results in input order.

    Parameters
    ----------
    scenarios : iterable of :class:`Scenario`, built-in names or TOML paths
        (e.g. ``[sc.with_(simulation={"seed": s}) for s in range(100)]``).
    workers : processes (default: the cores available); 1 runs serially in this process.
    t_end : override every scenario's duration [s] (as ``simulate(t_end=...)``).
    progress : show a tqdm progress bar on stderr.
    arrays : also return each run's logged arrays under ``result["arrays"]``
        (``t, theta, theta_d, tau, flags, sigma_hat``); off by default to keep results light.
    chunksize : scenarios per task (default: about 8 tasks per worker, at most 32 per task).
    start_method : ``"fork"`` (default where available) | ``"spawn"`` | ``"forkserver"``.
    compiled : the controller's path, as ``simulate(compiled=...)`` (default: compiled where it exists).

    Returns a list of ``SimResult.summary()`` dicts, the i-th for the i-th scenario.
    """
    scs = _resolve(scenarios)
    n = len(scs)
    if n == 0:
        return []
    if t_end is not None and not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        from ..sim.scenario import ScenarioError
        raise ScenarioError(f"t_end must be a finite number > 0, got {t_end!r}")
    if workers is None:
        workers = default_workers()
    workers = int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    workers = min(workers, n)
    if start_method is None:
        start_method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
    bar = _Bar(n, progress, "pidac runs")
    try:
        if workers == 1:
            out = []
            with blas_threads_limited(1):
                for sc in scs:
                    out.append(_one(sc, t_end, arrays, compiled))
                    bar.update(1)
            return out
        _warm_up(scs[0])
        results: list = [None] * n
        with launching_workers():
            ctx = mp.get_context(start_method)
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                                     initializer=_worker_init, initargs=(os.getpid(),)) as ex:
                futs = [ex.submit(_run_chunk, a, scs[a:b], t_end, arrays, compiled)
                        for a, b in _chunks(n, workers, chunksize)]
                try:
                    for f in as_completed(futs):
                        start, res = f.result()
                        results[start:start + len(res)] = res
                        bar.update(len(res))
                except BaseException:
                    for f in futs:
                        f.cancel()
                    raise
        return results
    finally:
        bar.close()


def timed_many(scenarios, **kw) -> tuple[list[dict], float]:
    """:func:`simulate_many` and its wall time [s] (for the benchmarks)."""
    t0 = time.perf_counter()
    out = simulate_many(scenarios, **kw)
    return out, time.perf_counter() - t0
