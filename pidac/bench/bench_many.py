"""Many runs: :func:`pidac.simulate_many` in a process pool, and how its time grows.

Paper-length runs of ``fig8-pidac-si-vertical`` (PID-DAC+SI, 15 s, 7,500 samples), each with
its own seed and a 1e-6 rad seeded start perturbation (so no two runs are alike), on all the
cores (2 here):

- ``n_scaling``: wall time for N = 100, 300, 1000 runs (target: 1,000 in at most 60 s);
- ``horizon_scaling``: 40 runs (100 with ``large``) at t_end = 3.75, 7.5, 15, 30 s;
- ``serial``: the first N with ``workers=1`` (in this process, BLAS limited to one thread as
  in the workers), for the pool's speed-up.

- ``hardware_scaling``: the machine's own parallel scaling, with no pool at all: K runs in one
  child process alone, then in two child processes at once; (2K / wall of two) / (K / wall of
  one). On this 2-vCPU machine it is well below 2 (the vCPUs share a physical core or are
  contended), which bounds what any pool can gain.

Times include starting the pool and the one warm-up sample in the parent (compiled code is
loaded from numba's cache, never compiled here: run ``pidac run`` once first).

Run standalone: ``python -m pidac.bench.bench_many [--quick] [--json FILE]``.
"""
from __future__ import annotations

import sys
import time

from pidac._lifetime import child_env
from pidac.bench._common import standalone

SCENARIO = "fig8-pidac-si-vertical"


def _scenarios(n: int):
    from pidac.sim.scenario import load_scenario
    sc = load_scenario(SCENARIO)
    return [sc.with_(simulation={"seed": i, "initial_perturbation": 1e-6}) for i in range(n)]


def _timed(scs, **kw):
    from pidac.sim.batch import simulate_many
    t0 = time.perf_counter()
    out = simulate_many(scs, progress=kw.pop("progress", False), **kw)
    wall = time.perf_counter() - t0
    return wall, out


_CHILD = """
import sys, time, pidac
from pidac.sim.batch import blas_threads_limited
from pidac.sim.scenario import load_scenario
sc = load_scenario(%r).with_(simulation={"t_end": %r})
pidac.simulate(sc)
with blas_threads_limited(1):
    t0 = time.perf_counter()
    for _ in range(%d):
        pidac.simulate(sc)
    print(time.perf_counter() - t0)
"""


def hardware_scaling(k: int, t_end: float) -> dict:
    """Wall of k runs in one child alone, and in each of two children at once."""
    import subprocess
    code = _CHILD % (SCENARIO, t_end, k)

    def start():
        return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                                env=child_env())
    one = float(start().communicate()[0])
    a, b = start(), start()
    two = [float(a.communicate()[0]), float(b.communicate()[0])]
    return {"runs_per_process": k, "t_end_s": t_end, "one_alone_s": one, "two_at_once_s": two,
            "throughput_scaling": (2 * k / max(two)) / (k / one)}


def measure(quick: bool = False, progress: bool = False, large: bool = False) -> dict:
    """Run this benchmark (shorter with ``quick``) and return its figures as a JSON-friendly dict; the keys
    name their units (``_s``, ``_us``)."""
    from pidac.sim.batch import default_workers
    workers = default_workers()
    if quick:
        ns, horizons, n_h, t_end = (4, 8), (0.5, 1.0), 4, 1.0
    else:
        ns, horizons, t_end = (100, 300, 1000), (3.75, 7.5, 15.0, 30.0), None
        n_h = 100 if large else 40
    out = {"scenario": SCENARIO, "workers": workers, "n_scaling": [], "horizon_scaling": []}
    for n in ns:
        wall, res = _timed(_scenarios(n), workers=workers, t_end=t_end, progress=progress)
        out["n_scaling"].append({"n": n, "t_end_s": t_end or 15.0, "wall_s": wall,
                                 "ms_per_run": wall / n * 1e3, "runs_per_s": n / wall,
                                 "diverged": sum(r["diverged"] for r in res)})
    for h in horizons:
        wall, _ = _timed(_scenarios(n_h), workers=workers, t_end=h)
        out["horizon_scaling"].append({"n": n_h, "t_end_s": h, "wall_s": wall,
                                       "ms_per_run": wall / n_h * 1e3,
                                       "ms_per_simulated_s": wall / n_h / h * 1e3})
    n_s = ns[0]
    wall, _ = _timed(_scenarios(n_s), workers=1, t_end=t_end)
    out["serial"] = {"n": n_s, "wall_s": wall, "ms_per_run": wall / n_s * 1e3}
    pool = out["n_scaling"][0]
    out["pool_speedup"] = wall / pool["wall_s"]
    out["hardware_scaling"] = hardware_scaling(5 if quick else (40 if large else 20), t_end or 15.0)
    big = out["n_scaling"][-1]
    out["largest"] = {"n": big["n"], "wall_s": big["wall_s"]}
    return out


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick, progress=True), __doc__, argv)


if __name__ == "__main__":
    main()
