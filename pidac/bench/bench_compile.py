"""``pidac run`` right after install (compilation included), then from numba's cache.

Runs ``python -m pidac run fig8-pidac-si-vertical --out DIR`` (figures included) in a child
process twice, with ``NUMBA_CACHE_DIR`` pointing to a new empty folder: the first run finds no
compiled code and compiles every kernel it uses, exactly as right after ``pip install``
(equivalent to deleting the package's ``__pycache__/*.nbi, *.nbc``, without touching them);
the second loads everything from that cache. Wall times of the whole command.

Run standalone: ``python -m pidac.bench.bench_compile [--json FILE]``.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

from pidac._lifetime import child_env
from pidac.bench._common import standalone

SCENARIO = "fig8-pidac-si-vertical"


def _run(cache: str, out: str, figures: bool) -> float:
    env = child_env(dict(os.environ, NUMBA_CACHE_DIR=cache))
    cmd = [sys.executable, "-m", "pidac", "run", SCENARIO, "--out", out]
    if not figures:
        cmd.append("--no-figures")
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, capture_output=True, text=True)
    return time.perf_counter() - t0


def measure(quick: bool = False) -> dict:
    """Run this benchmark (shorter with ``quick``) and return its figures as a JSON-friendly dict; the keys
    name their units (``_s``, ``_us``)."""
    with tempfile.TemporaryDirectory(prefix="pidac-bench-") as tmp:
        cache = os.path.join(tmp, "numba-cache")
        os.makedirs(cache)
        cold = _run(cache, os.path.join(tmp, "cold"), figures=True)
        warm = _run(cache, os.path.join(tmp, "warm"), figures=True)
        warm_nofig = _run(cache, os.path.join(tmp, "warm2"), figures=False)
        n_files = sum(len(f) for _, _, f in os.walk(cache))
    return {"scenario": SCENARIO, "first_run_s": cold, "cached_run_s": warm,
            "cached_run_no_figures_s": warm_nofig, "compile_s_estimate": cold - warm,
            "cache_files": n_files}


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
