"""``run_sweep``: a sweep from its file to ``DIR/results.parquet`` and the figures.

Order of work, so that bad input stops before anything is written:

1. read and validate the sweep file against its base scenario (:func:`load_sweep`);
2. expand it into runs (:func:`pidac.sweep.points.expand`);
3. check the output folder: writable, and if it holds results, of this same sweep and pidac
   version; those runs are done;
4. run one sample of the base here (compiles or loads the loop; gives summary.json's fields,
   against which ``metrics`` is checked);
5. reach the backend (pool, or Dask: a LocalCluster or a scheduler) and warm its workers up;
6. only then create the folder and run the missing runs, writing each chunk as it finishes.
"""
from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from .points import Plan, expand
from .spec import Sweep, SweepError, load_sweep
from .store import RESULTS, Store
from .worker import TAIL, Job, warm_up

__all__ = ["make_backend", "run_sweep", "sweep_meta"]


def _kept_metrics(sw: Sweep) -> list[str]:
    return [m for m in sw.spec.metrics if m not in TAIL]


def sweep_meta(sw: Sweep, plan: Plan) -> dict[str, str]:
    """The Parquet schema metadata of a sweep (see :mod:`pidac.sweep.store`)."""
    from .. import __version__
    spec = sw.spec.model_dump(mode="json", by_alias=True)
    base = sw.base.model_dump(mode="json")
    ident = {k: v for k, v in spec.items() if k not in ("name", "description")}
    sweep_id = hashlib.sha256(json.dumps({"spec": ident, "base": base, "layout": plan.layout},
                                         sort_keys=True).encode()).hexdigest()
    info = {"name": sw.name, "source": sw.source, "description": sw.spec.description, "spec": spec,
            "layout": plan.layout, "stems": plan.stems, "metrics": _kept_metrics(sw),
            "grid_keys": [a.key for a in sw.spec.grid], "grid_labels": [a.texts() for a in sw.spec.grid],
            "mc_keys": [a.key for a in sw.spec.random] + [k for k, _ in sw.perturbed],
            "n_runs": sw.n_runs}
    return {"pidac.version": __version__, "pidac.sweep_id": sweep_id, "pidac.sweep": json.dumps(info),
            "pidac.sweep_toml": sw.text, "pidac.base_scenario": json.dumps(base)}


def make_backend(workers: int | None = None, scheduler: str | None = None,
                 local_cluster: int | None = None):
    """The local pool (default), or Dask on a scheduler's address or on a LocalCluster of N."""
    if scheduler is not None or local_cluster is not None:
        if workers is not None:
            raise SweepError("--workers is for the local pool; a Dask cluster has its own workers")
        try:
            from .dask_backend import DaskBackend
        except ImportError as e:
            raise SweepError(f"Dask is not installed ({e}); pip install 'pidac[sweep]'") from None
        return DaskBackend(scheduler=scheduler, local_cluster=local_cluster)
    from .pool import PoolBackend
    if workers is not None and workers < 1:
        raise SweepError(f"--workers must be >= 1, got {workers}")
    return PoolBackend(workers)


def _check_metrics(sw: Sweep, fields: dict) -> None:
    """Every kept metric is a field of summary.json (``fields``: a one-sample summary)."""
    for m in sw.spec.metrics:
        if m not in fields:
            raise SweepError(f"{sw.source}: metrics: {m!r} is not a field of summary.json "
                             f"({', '.join(k for k in fields if k != 'config')})")


def run_sweep(sweep: Sweep | str | Path, out: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, local_cluster: int | None = None,
              chunk: int | None = None, progress: bool = True, figures: bool = True,
              log=None) -> dict:
    """Run the missing runs of ``sweep`` into ``out``; returns what was done.

    ``workers``: processes of the local pool; ``scheduler`` / ``local_cluster``: run on Dask
    instead; ``chunk``: runs per task (default about 8 tasks per worker, at most 32).
    ``log(text)`` receives one line on interruption. Returns a dict with ``total``,
    ``done_before``, ``ran``, ``ok``, ``diverged``, ``errors``, ``wall_s``, ``out``, ``figures``.
    """
    from ..sim.output import check_writable
    t0 = time.perf_counter()
    sw = sweep if isinstance(sweep, Sweep) else load_sweep(sweep)
    if chunk is not None and chunk < 1:
        raise SweepError(f"--chunk must be >= 1, got {chunk}")
    plan = expand(sw)
    out = check_writable(out)
    store = Store(out, sweep_meta(sw, plan))
    done = store.existing()
    _check_metrics(sw, warm_up(sw.base))
    todo = [r for r in plan.runs if r.run not in done]
    counts = {"ok": 0, "diverged": 0, "error": 0}
    backend = make_backend(workers, scheduler, local_cluster)
    try:
        if todo:
            backend.connect()
        job = Job(base=sw.base, metrics=tuple(_kept_metrics(sw)))
        if todo:
            backend.prepare(job)
        store.open()
        try:
            if todo:
                _execute(backend, job, todo, chunk, store, counts, progress, log, len(plan.runs))
        finally:
            store.close()
    finally:
        backend.close()
    figs = []
    if figures:
        from .plots import plot_dir
        figs = plot_dir(out)
    return {"name": sw.name, "total": len(plan.runs), "done_before": len(done), "ran": len(todo),
            **{k if k != "error" else "errors": v for k, v in counts.items()},
            "wall_s": time.perf_counter() - t0, "out": str(out), "results": str(out / RESULTS),
            "figures": figs}


def _execute(backend, job, todo, chunk, store, counts, progress, log, total) -> None:
    """Run ``todo`` on ``backend`` in chunks, each chunk's rows written as it finishes."""
    from .pool import chunks, progress_bar
    tasks = chunks(todo, backend.slots(), chunk)
    bar = progress_bar(len(todo), progress)
    n = total - len(todo)
    try:
        for rows in backend.run(job, tasks):
            store.append(rows)
            for r in rows:
                counts[r["status"]] += 1
            n += len(rows)
            bar.update(len(rows))
    except KeyboardInterrupt:
        if log is not None:
            log(f"interrupted: {n} of {total} runs are in {store.out / RESULTS}; "
                "the same command again runs the rest")
        raise
    except SweepError:
        raise
    except Exception as e:  # noqa: BLE001 - a worker died, the cluster went away: keep the rows, say so
        msg = (str(e).strip().splitlines() or [""])[0]
        raise SweepError(f"the sweep stopped ({type(e).__name__}: {msg}); {n} of {total} runs are in "
                         f"{store.out / RESULTS}; rerun to resume") from None
    finally:
        bar.close()
