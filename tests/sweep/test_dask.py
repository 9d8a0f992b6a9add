"""Dask: a LocalCluster on 127.0.0.1 only (no dashboard, nothing on 8787), started and shut down
here in bounded time; the same rows as the local pool; an existing scheduler by its address."""
from __future__ import annotations

import logging

import psutil
import pytest

from pidac.sweep import read_results, run_sweep
from pidac.sweep.dask_backend import DaskBackend
from pidac.sweep.worker import Job

from .conftest import rows_of


def _listening(procs) -> list:
    out = []
    for p in procs:
        try:
            out += [c.laddr for c in p.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]
        except psutil.NoSuchProcess:
            pass
    return out


def _get(url) -> int:
    import urllib.error
    import urllib.request
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code


def test_local_cluster_binds_localhost_only_and_shuts_down(small_sweep):
    from pidac.sweep import load_sweep
    from pidac.sweep.worker import warm_up
    sw = load_sweep(small_sweep)
    warm_up(sw.base)                  # as run_sweep does before it starts workers
    me = psutil.Process()
    before_children = {p.pid for p in me.children(recursive=True)}
    before = set(_listening([me]))
    b = DaskBackend(local_cluster=2, timeout=20).connect()
    try:
        assert b.slots() == 2
        kids = [p for p in me.children(recursive=True) if p.pid not in before_children]
        assert len(kids) >= 2
        new = [a for a in _listening([me, *kids]) if a not in before]
        assert new and all(a.ip == "127.0.0.1" for a in new), new
        assert all(a.port != 8787 for a in new)
        # the scheduler's HTTP endpoint (it always has one) serves no dashboard page
        port = b.client.scheduler_info()["services"]["dashboard"]
        assert port != 8787
        assert _get(f"http://127.0.0.1:{port}/health") == 200
        assert _get(f"http://127.0.0.1:{port}/status") == 404
        b.prepare(Job(sw.base, ("rms_error",)))     # every worker warmed up (plugin ran)
        assert all("pidac-sweep-warm-up" in w for w in b.client.run(
            lambda dask_worker: list(dask_worker.plugins)).values())
    finally:
        b.close()
    _, alive = psutil.wait_procs(kids, timeout=20)
    assert not alive
    assert b.client is None and b.cluster is None


@pytest.fixture(scope="module")
def pool_rows(tmp_path_factory):
    from .conftest import SMALL, write_sweep
    d = tmp_path_factory.mktemp("pool")
    f = write_sweep(d, SMALL)
    run_sweep(f, d / "out", workers=2, progress=False, figures=False)
    return f, rows_of(read_results(d / "out")[0])


def test_local_cluster_gives_the_pools_rows(pool_rows, tmp_path):
    f, want = pool_rows
    r = run_sweep(f, tmp_path / "dask", local_cluster=2, chunk=3, progress=False, figures=False)
    assert r["ran"] == len(want) == 12
    assert rows_of(read_results(tmp_path / "dask")[0]) == want


def test_existing_scheduler_by_address(pool_rows, tmp_path):
    from distributed import LocalCluster
    f, want = pool_rows
    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://", host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.ERROR,
                           scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"})
    try:
        r = run_sweep(f, tmp_path / "ext", scheduler=cluster.scheduler_address, progress=False, figures=False)
    finally:
        cluster.close(timeout=20)
    assert r["ran"] == 12
    assert rows_of(read_results(tmp_path / "ext")[0]) == want
