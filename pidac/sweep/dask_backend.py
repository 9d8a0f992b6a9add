"""The Dask backend: an existing scheduler (``--scheduler tcp://HOST:PORT``) or a LocalCluster
of N worker processes on 127.0.0.1 (``--local-cluster N``).

- One task is a chunk of runs (``pidac.sweep.worker.run_chunk``), the same function as the
  local pool's, so both give the same rows. A task costs about 2 ms of Dask overhead and a
  15 s run about 30 ms, so tasks of up to 32 runs keep the overhead near 0.2 %.
- Every worker compiles (or loads from numba's cache) the loop once before its first task:
  a worker plugin runs one sample of the base scenario in ``setup`` (also on workers that join
  later) and asks its BLAS for one thread.
- The LocalCluster's nannies start their workers by fork where the platform has it (Dask's
  ``distributed.worker.multiprocessing-method``), as the local pool does: the workers inherit
  the loop this process has compiled, instead of each importing pidac and loading numba's
  cache again (seconds per worker on this machine, against a fraction of a second).
- The LocalCluster's workers end with this process, however it ends (``kill -9`` included):
  the warm-up plugin calls :func:`pidac._lifetime.die_with_parent` in each of them.
- The LocalCluster binds 127.0.0.1 only: scheduler, nannies and workers; no dashboard, and
  its HTTP endpoint on a free port, never 8787 (a scheduler takes 8787 unless told otherwise).
- An unreachable scheduler is a one-line :class:`SweepError` within ``timeout`` seconds (a
  refused connection at once), before anything is written. The workers of an existing
  cluster must run the same pidac version as this process.
"""
from __future__ import annotations

import logging
import multiprocessing as mp
import os
import socket

import dask
from distributed import Client, LocalCluster, WorkerPlugin, as_completed

from .._lifetime import forking_children
from .spec import SweepError
from .worker import run_chunk, warm_up

__all__ = ["DaskBackend"]


class _WarmUp(WorkerPlugin):
    """On each worker: end with this process if it started the cluster, one BLAS thread, then
    one sample of the base (compiles the loop once)."""

    idempotent = False

    def __init__(self, scenario, parent_pid: int | None = None):
        self.scenario, self.parent_pid = scenario, parent_pid

    def setup(self, worker):
        from ..sim.batch import limit_blas_threads
        if self.parent_pid is not None:
            import os

            from .._lifetime import die_with_parent
            if os.getpid() != self.parent_pid:       # a worker process, not this one
                die_with_parent(self.parent_pid)
        limit_blas_threads(1)
        warm_up(self.scenario)


def _version() -> str:
    import pidac
    return pidac.__version__


def _host_port(address: str) -> tuple[str, int] | None:
    """(host, port) of a ``tcp://HOST:PORT`` or ``HOST:PORT`` address; None for other protocols."""
    a = address.strip()
    if "://" in a:
        proto, a = a.split("://", 1)
        if proto != "tcp":
            return None
    host, sep, port = a.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise SweepError(f"--scheduler {address!r}: expected tcp://HOST:PORT")
    return host.strip("[]"), int(port)


class DaskBackend:
    """Runs a sweep's chunks on Dask: ``connect``, ``slots`` (worker threads), ``prepare`` (version
    check, warm-up), ``run`` (rows as tasks finish), ``close`` (client, then the LocalCluster)."""
    name = "dask"

    def __init__(self, scheduler: str | None = None, local_cluster: int | None = None,
                 timeout: float = 10.0):
        if (scheduler is None) == (local_cluster is None):
            raise SweepError("give either a scheduler address or a LocalCluster size")
        self.address, self.n_local, self.timeout = scheduler, local_cluster, float(timeout)
        self.cluster: LocalCluster | None = None
        self.client: Client | None = None
        self._config = None

    def connect(self) -> DaskBackend:
        """Start the LocalCluster or reach the scheduler; a one-line error if it cannot."""
        try:
            if self.n_local is not None:
                if "fork" in mp.get_all_start_methods():
                    self._config = dask.config.set({"distributed.worker.multiprocessing-method": "fork"})
                with forking_children():     # LocalCluster returns once its workers run
                    self.cluster = LocalCluster(
                        n_workers=self.n_local, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address=None, worker_dashboard_address=None,
                        scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
                        silence_logs=logging.ERROR)
                self.client = Client(self.cluster, timeout=f"{self.timeout}s")
            else:
                hp = _host_port(self.address)
                if hp is not None:
                    with socket.create_connection(hp, timeout=min(3.0, self.timeout)):
                        pass
                self.client = Client(self.address, timeout=f"{self.timeout}s")
        except SweepError:
            self.close()
            raise
        except (OSError, TimeoutError, ValueError) as e:
            self.close()
            where = f"--scheduler {self.address}" if self.n_local is None else "--local-cluster"
            raise SweepError(f"{where}: cannot connect: {str(e).splitlines()[0] or type(e).__name__}") from None
        if self.slots() == 0:
            self.close()
            raise SweepError(f"--scheduler {self.address}: the scheduler has no workers")
        return self

    def slots(self) -> int:
        """The number of worker threads in the cluster."""
        return sum(self.client.nthreads().values())

    def prepare(self, job) -> None:
        """Check the workers' pidac version; warm each worker up once."""
        from .. import __version__
        where = f"--scheduler {self.address}" if self.n_local is None else "--local-cluster"
        try:
            versions = self.client.run(_version)
        except Exception as e:  # noqa: BLE001 - e.g. pidac not importable on a worker
            raise SweepError(f"{where}: the workers cannot run pidac ({type(e).__name__}: "
                             f"{(str(e).splitlines() or [''])[0]})") from None
        bad = {w: v for w, v in versions.items() if v != __version__}
        if bad:
            w, v = next(iter(bad.items()))
            raise SweepError(f"{where}: worker {w} runs pidac {v}, this is {__version__}")
        try:
            parent = os.getpid() if self.cluster is not None else None   # a cluster started here
            self.client.register_plugin(_WarmUp(job.base, parent), name="pidac-sweep-warm-up")
        except Exception as e:  # noqa: BLE001 - the warm-up run failed on a worker
            raise SweepError(f"{where}: warming the workers up failed ({type(e).__name__}: "
                             f"{(str(e).splitlines() or [''])[0]})") from None

    def run(self, job, tasks: list[list]):
        """Yield each task's rows as it finishes (any order)."""
        futs = [self.client.submit(run_chunk, job, t, pure=False) for t in tasks]
        try:
            for f in as_completed(futs):
                yield f.result()
        finally:
            self.client.cancel(futs)

    def close(self) -> None:
        """Close the client and a LocalCluster started here, each within ``timeout`` s."""
        if self.client is not None:
            self.client.close(timeout=self.timeout)
            self.client = None
        if self.cluster is not None:
            self.cluster.close(timeout=self.timeout)
            self.cluster = None
        if self._config is not None:
            self._config.__exit__(None, None, None)       # Dask's configuration as it was
            self._config = None
