"""No allocation per sample inside the compiled loop: counted, not guessed.

Two independent counts, each for a short run (100 samples) and a long one (7,500 samples, the
paper's 15 s) of ``fig8-pidac-si-vertical`` through the compiled loop
(:func:`pidac.sim.loop.run_native` on preallocated logs):

- numba's own allocator (NRT): allocations made by compiled code, read from
  ``numba.core.runtime.rtsys.get_allocation_stats()`` (needs ``NUMBA_NRT_STATS=1`` at start-up,
  so this is measured in a child process);
- ``tracemalloc``: Python-level allocations (NumPy reports its buffers to it) during the call,
  as the peak above the level before the call.

A call makes a fixed number of NRT allocations (a record per array argument coming from Python,
and the loop's four small scratch arrays), whatever its length; a per-sample allocation would
show as a long-minus-short difference of 7,400 (or a multiple). The figure is the difference.

Run standalone: ``python -m pidac.bench.bench_alloc [--json FILE]``.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

from pidac._lifetime import child_env
from pidac.bench._common import standalone

SCENARIO = "fig8-pidac-si-vertical"


def _counts(ns=(100, 7500)) -> dict:
    """In this process (NUMBA_NRT_STATS=1 must be set): NRT and tracemalloc counts per n."""
    import tracemalloc

    import numpy as np  # noqa: F401  (left as written: imported before the counts start)
    from numba.core.runtime import rtsys

    import gc

    from pidac._jit import compiled_entry
    from pidac.sim.loop import run_compiled
    from pidac.sim.scenario import load_scenario
    from pidac.sim.setup import setup_run
    from pidac.sim.simulate import Execution
    sc = load_scenario(SCENARIO)
    out = {}
    for warm in (True, False):
        for n in ns:
            run = setup_run(sc.with_(simulation={"t_end": n * sc.simulation.dt}))
            args = Execution(run, stride=1, log_sigma=True).compiled_args(n)
            # the compiled function itself: the dispatcher's type resolution of the argument
            # tuples allocates Python objects of varying size, which is not the loop's doing
            fn = compiled_entry(run_compiled, args)
            if warm:
                fn(*args)
                continue
            gc.collect()
            gc.disable()
            a0 = rtsys.get_allocation_stats()
            tracemalloc.start()
            base = tracemalloc.get_traced_memory()[0]
            done, div = fn(*args)
            peak = tracemalloc.get_traced_memory()[1] - base
            tracemalloc.stop()
            gc.enable()
            a1 = rtsys.get_allocation_stats()
            out[n] = {"samples": int(done), "nrt_alloc": a1.alloc - a0.alloc,
                      "nrt_free": a1.free - a0.free, "tracemalloc_peak_bytes": int(peak)}
    return out


def counts_in_child(ns=(100, 7500)) -> dict:
    """:func:`_counts` in a child process started with ``NUMBA_NRT_STATS=1``; {n: counts}."""
    env = child_env(dict(os.environ, NUMBA_NRT_STATS="1"))
    code = ("import json; from pidac.bench import bench_alloc as b; "
            "print(json.dumps(b._counts(%r)))" % (tuple(ns),))
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       check=True)
    return {int(k): v for k, v in json.loads(p.stdout.strip().splitlines()[-1]).items()}


def measure(quick: bool = False) -> dict:
    """Run this benchmark (shorter with ``quick``) and return its figures as a JSON-friendly dict; the keys
    name their units (``_s``, ``_us``)."""
    c = counts_in_child()
    short, long_ = c[min(c)], c[max(c)]
    return {
        "short": short, "long": long_,
        "nrt_alloc_per_call_short": short["nrt_alloc"], "nrt_alloc_per_call_long": long_["nrt_alloc"],
        "nrt_alloc_long_minus_short": long_["nrt_alloc"] - short["nrt_alloc"],
        "nrt_unfreed_long": long_["nrt_alloc"] - long_["nrt_free"],
        "tracemalloc_peak_long_minus_short_bytes":
            long_["tracemalloc_peak_bytes"] - short["tracemalloc_peak_bytes"],
        "extra_samples": long_["samples"] - short["samples"],
    }


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
