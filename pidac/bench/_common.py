"""Shared helpers of the benchmark scripts: side-by-side timing on a shared, noisy machine.

Every comparison in these scripts is measured *interleaved*: one repetition times each
candidate in turn, and the repetitions are repeated, so a burst of load from another process
hits every candidate alike. Figures are medians over the repetitions (p10 and p90 beside
them), after a warm-up call of each candidate (compilation or loading from numba's cache is
never part of a figure, except in bench_compile.py, whose subject it is).
"""
from __future__ import annotations

import json
import math
import os
import platform
import sys
import time

import numpy as np

PAPER = {                        # the paper's figures (Section 5, claims 5-6)
    "rls_update_us": 76.0,       # one online RLS update
    "offline_ls_500_us": 1200.0,  # offline least squares over 500 samples
    "sample_period_us": 2000.0,  # T = 2 ms
}


def interleaved(cands: dict, reps: int, clock=time.perf_counter) -> dict:
    """Time each candidate ``(fn, calls)`` once per repetition, interleaved; ``fn()`` makes
    ``calls`` calls of the operation itself (a plain ``for`` loop, ~20 ns of harness per call).

    Returns {name: {"median", "p10", "p90", "min"}} in seconds per operation. ``clock``: wall time
    (default) or, e.g., ``time.thread_time`` (CPU time of this thread only).
    """
    for f, _ in cands.values():    # warm-up
        f()
    per = {k: [] for k in cands}
    for _ in range(reps):
        for k, (f, calls) in cands.items():
            t0 = clock()
            f()
            per[k].append((clock() - t0) / calls)
    return {k: stats(v) for k, v in per.items()}


def stats(v) -> dict:
    a = np.asarray(v, dtype=float)
    return {"median": float(np.median(a)), "p10": float(np.percentile(a, 10)),
            "p90": float(np.percentile(a, 90)), "min": float(a.min()), "n": int(a.size)}


def ratio(a: float, b: float) -> float:
    return float(a / b) if b > 0 else math.nan


def machine() -> dict:
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count()
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = math.nan
    import numba
    return {"python": sys.version.split()[0], "numba": numba.__version__, "numpy": np.__version__,
            "platform": platform.platform(), "cores": cores, "load_1min": load}


def dump(obj) -> str:
    return json.dumps(obj, indent=2, default=float)


def standalone(measure, doc: str, argv=None) -> dict:
    """The shared command line of every benchmark script: ``[--quick] [--json FILE]``."""
    import argparse
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    r = measure(a.quick)
    r["machine"] = machine()
    print(dump(r))
    if a.json:
        with open(a.json, "w") as f:
            f.write(dump(r))
    return r
