"""``pidac sweep`` at scale: the local pool against a Dask LocalCluster, and how wall time grows with N.

The sweep: paper-length runs of ``fig8-pidac-si-vertical`` (PID-DAC+SI, 15 s, 7,500 samples,
a 1e-6 rad seeded start perturbation so no two runs are alike) over a grid of 10 Kd values
(1.0 ... 1.45, all stable) × N/10 seeds, written to Parquet in a temporary folder, no figures.
Every wall time is end to end, as ``pidac sweep`` spends it: reading and expanding the file,
the warm-up sample, starting the pool or the cluster, the runs, the Parquet writes.

- ``n_scaling``: the pool (all cores, 2 here) for N = 500, 1000, 2000; a straight-line fit
  wall = a + b·N gives the fixed cost a and the cost per run b (target: linear in N);
- ``sweep_vs_simulate_many``: the same 1,000 scenarios through :func:`pidac.simulate_many`,
  for what the sweep's machinery (point building, rows, Parquet) adds per run;
- ``dask``: the 2,000-run sweep on a LocalCluster of 2 workers on 127.0.0.1 against the pool's
  (targets: identical rows, order and ``wall_s`` aside; wall within 1.3x of the pool's);
- ``scale``: 10,000 runs on the pool (target: at most 4 min on this 2-core machine).

The machine's 1-minute load is recorded before and after each figure: other processes on a
shared machine slow every figure, the ratios much less.

Run standalone: ``python -m pidac.bench.bench_sweep [--quick] [--json FILE]``.
"""
from __future__ import annotations

import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from pidac.bench._common import standalone

SCENARIO = "fig8-pidac-si-vertical"
KD = [1.0, 1.05, 1.1, 1.15, 1.2, 1.25, 1.3, 1.35, 1.4, 1.45]


def _load() -> float:
    try:
        return os.getloadavg()[0]
    except OSError:
        return math.nan


def _sweep_file(folder: Path, n: int, t_end: float) -> Path:
    p = folder / f"bench-{n}.toml"
    p.write_text(f'base = "{SCENARIO}"\nseeds = {max(1, n // len(KD))}\nmetrics = ["rms_error", "max_error"]\n'
                 f"[set.simulation]\nt_end = {t_end}\ninitial_perturbation = 1e-6\n"
                 f'[[grid]]\nkey = "controller.kd"\nvalues = {KD}\n')
    return p


def _timed_sweep(folder: Path, n: int, t_end: float, tag: str, **kw) -> dict:
    """One sweep of ``n`` runs end to end (``run_sweep``, no figures): wall, per run, load."""
    from pidac.sweep import run_sweep
    f = _sweep_file(folder, n, t_end)
    load0 = _load()
    t0 = time.perf_counter()
    r = run_sweep(f, folder / f"out-{tag}-{n}", progress=False, figures=False, **kw)
    wall = time.perf_counter() - t0
    return {"n": r["total"], "t_end_s": t_end, "wall_s": wall, "ms_per_run": wall / r["total"] * 1e3,
            "runs_per_s": r["total"] / wall, "diverged": r["diverged"], "errors": r["errors"],
            "load_before": load0, "load_after": _load(), "out": r["out"]}


def _rows(out: str) -> list[tuple]:
    """The rows of a sweep folder, without wall_s, NaN spelled out, sorted by run."""
    from pidac.sweep import read_results
    t = read_results(out)[0].drop_columns(["wall_s"])
    fix = (lambda v: "nan" if isinstance(v, float) and math.isnan(v) else v)
    return sorted(tuple(fix(v) for v in r.values()) for r in t.to_pylist())


def _fit(points: list[dict]) -> dict:
    """Least squares wall = a + b·N over the points; per-run cost and residual."""
    n = np.array([p["n"] for p in points], float)
    w = np.array([p["wall_s"] for p in points], float)
    b, a = np.polyfit(n, w, 1)
    pred = a + b * n
    return {"fixed_s": float(a), "ms_per_run": float(b * 1e3),
            "max_rel_residual": float(np.max(np.abs(w - pred) / w)),
            "per_run_ratio_largest_over_smallest": float(points[-1]["ms_per_run"] / points[0]["ms_per_run"])}


def _simulate_many(n: int, t_end: float) -> dict:
    """The sweep's scenarios built directly and run by :func:`pidac.simulate_many`."""
    from pidac.sim.batch import simulate_many
    from pidac.sim.scenario import load_scenario
    base = load_scenario(SCENARIO)
    scs = [base.with_(controller={"kd": [k, k]}, simulation={"t_end": t_end, "initial_perturbation": 1e-6,
                                                             "seed": s})
           for k in KD for s in range(max(1, n // len(KD)))]
    t0 = time.perf_counter()
    simulate_many(scs, progress=False)
    wall = time.perf_counter() - t0
    return {"n": len(scs), "wall_s": wall, "ms_per_run": wall / len(scs) * 1e3}


def measure(quick: bool = False, large: bool = False) -> dict:
    """All the figures of the module's doc (``quick``: 0.5 s runs, N of 20 and 40, no scale
    run; default: N of 250, 500 and 1,000, no scale run; ``large``: N up to 2,000 and the
    10,000-run scale run)."""
    from pidac.sim.batch import default_workers
    if quick:
        ns, n_dask, n_many, n_scale, t_end = (20, 40), 40, 20, None, 0.5
    elif large:
        ns, n_dask, n_many, n_scale, t_end = (500, 1000, 2000), 2000, 1000, 10_000, 15.0
    else:
        ns, n_dask, n_many, n_scale, t_end = (250, 500, 1000), 500, 500, None, 15.0
    from pidac.sim.scenario import load_scenario
    from pidac.sweep.worker import warm_up
    warm_up(load_scenario(SCENARIO))      # compile or load the loop once, outside every figure
    out = {"scenario": SCENARIO, "workers": default_workers(), "t_end_s": t_end, "load_start": _load()}
    with tempfile.TemporaryDirectory(prefix="pidac-bench-sweep-") as d:
        d = Path(d)
        out["n_scaling"] = [_timed_sweep(d, n, t_end, "pool") for n in ns]
        out["linear_fit"] = _fit(out["n_scaling"])
        many = _simulate_many(n_many, t_end)
        same_n = next(p for p in out["n_scaling"] if p["n"] == many["n"])
        out["sweep_vs_simulate_many"] = {"n": many["n"], "simulate_many_wall_s": many["wall_s"],
                                         "sweep_wall_s": same_n["wall_s"],
                                         "ratio_sweep_over_simulate_many": same_n["wall_s"] / many["wall_s"]}
        pool = next(p for p in out["n_scaling"] if p["n"] == n_dask)
        dask = _timed_sweep(d, n_dask, t_end, "dask", local_cluster=2)
        out["dask"] = {"n": n_dask, "pool_wall_s": pool["wall_s"], "dask_wall_s": dask["wall_s"],
                       "ratio_dask_over_pool": dask["wall_s"] / pool["wall_s"],
                       "identical_rows": _rows(pool["out"]) == _rows(dask["out"]),
                       "load_before": dask["load_before"], "load_after": dask["load_after"]}
        if n_scale:
            s = _timed_sweep(d, n_scale, t_end, "scale")
            s.pop("out")
            out["scale"] = {**s, "target_s": 240.0, "met": s["wall_s"] <= 240.0,
                            "per_run_ratio_over_pool": s["ms_per_run"] / pool["ms_per_run"]}
    for p in out["n_scaling"]:
        p.pop("out")
    out["load_end"] = _load()
    return out


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(measure, __doc__, argv)


if __name__ == "__main__":
    main()
