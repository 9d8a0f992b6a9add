"""Studies at scale: ``pidac sweep`` over grids, random draws and model errors, into Parquet.

A sweep file (TOML, :mod:`pidac.sweep.spec`) names a base scenario, grid axes (values of any
scenario key by its dotted path, :mod:`pidac.sweep.paths`), random axes (a distribution and a
count), a ``perturb`` axis (every plant parameter by ±p %, :mod:`pidac.sweep.perturb`), seeds
and the metrics to keep. It expands into runs (:mod:`pidac.sweep.points`) that run on the
local process pool (:mod:`pidac.sweep.pool`) or on Dask (:mod:`pidac.sweep.dask_backend`), in
chunks, each chunk's rows written as it finishes into ``DIR/results.parquet``
(:mod:`pidac.sweep.store`), resumable; figures from the Parquet (:mod:`pidac.sweep.plots`).

Python API::

    from pidac.sweep import load_sweep, run_sweep, read_results
    sw = load_sweep("stability-map")            # a built-in, or a path to a sweep file
    run_sweep(sw, "out/map", workers=2)         # or scheduler="tcp://...", local_cluster=2
    table, meta = read_results("out/map")       # a pyarrow.Table, one row per run
"""
import importlib

_WHERE = {"load_sweep": "spec", "parse_sweep": "spec", "builtin_sweeps": "spec", "Sweep": "spec",
          "SweepFile": "spec", "SweepError": "spec", "run_sweep": "run", "read_results": "store",
          "expand": "points", "Plan": "points", "Run": "points", "plant_parameters": "perturb"}

__all__ = list(_WHERE)


def __getattr__(name):
    # lazy: `pidac --help` and `pidac run` do not import pyarrow or pydantic models for sweeps
    if name in _WHERE:
        return getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
