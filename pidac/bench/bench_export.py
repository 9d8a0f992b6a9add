"""The exported C step (``pidac export c``): its time per call, state and code size.

For the paper arm's PID-DAC+SI (``fig8-pidac-si-vertical``) and the Panda's
(``panda-pidac-si``): the scenario exported as double C, built with the Makefile's flags
(``-O3 -ffp-contract=off``), and timed by the driver program (:mod:`pidac.export.drive`) over
the angles of a closed-loop run: 10⁵ calls of ``PREFIX_step`` (reference inside), in batches of
100, median batch time per call. In the same run, ``Controller.step(q, t, out=buf)`` from
Python over the same angles past the identifier's warm-up (samples 200 on; interleaved
repetitions), the same through cffi, and the ratio of Python to the C alone. State size is
``PREFIX_state_size()``; code size is ``size`` of the objects (text + data + bss).

Run standalone: ``python -m pidac.bench.bench_export [--quick] [--json FILE]``.
"""
from __future__ import annotations

import importlib.util
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from pidac.bench._common import interleaved, ratio, standalone

SCENARIOS = {"paper": "fig8-pidac-si-vertical", "panda": "panda-pidac-si"}
TARGET_US = {"paper": 0.3, "panda": 10.0}


def _code_size(folder: Path, meta: dict, cc: str) -> int:
    """Bytes of text + data + bss of the library's objects (``size``)."""
    total = 0
    for src in meta.get("sources", [f"{meta['name']}.c"]):
        obj = folder / (Path(src).stem + ".o")
        subprocess.run([cc, "-std=c99", "-O3", "-ffp-contract=off", "-I", str(folder), "-c", str(folder / src),
                        "-o", str(obj)], check=True, capture_output=True)
        out = subprocess.run(["size", str(obj)], capture_output=True, text=True, check=True).stdout
        total += int(out.splitlines()[1].split()[3])
    return total


def _one(key: str, quick: bool, tmp: Path) -> dict:
    import pidac
    from pidac.export import export_c, load
    from pidac.export.drive import bench, build_driver
    from pidac.export.loader import _meta, find_compiler
    name = SCENARIOS[key]
    res = pidac.simulate(name, t_end=3.0 if quick else None)
    t, q = res.t, np.ascontiguousarray(res.theta)
    d = tmp / key
    export_c(name, out=d)
    exe = build_driver(d, tmp / f"{key}-drive")
    calls = 10_000 if quick else 100_000
    c_time = bench(exe, t, q, calls)
    c = load(d)
    # the Python figure over samples k0..k0+m (past the identifier's warm-up, so it updates),
    # each controller first brought there outside the timing
    k0, m = 200, (100 if key == "panda" else 500)
    reps = 5 if quick else (9 if key == "panda" else 21)
    rows = [(np.ascontiguousarray(q[k]), float(t[k])) for k in range(k0 + m)]
    buf = np.zeros(q.shape[1])

    def ready(ctl):
        for qk, tk in rows[:k0]:
            ctl.step(qk, tk, buf)
        return ctl
    pool = [ready(pidac.Controller.from_scenario(name)) for _ in range(reps + 1)]
    cpool = [ready(load(d)) for _ in range(reps + 1)]

    def py_steps():
        step = pool.pop().step
        for qk, tk in rows[k0:]:
            step(qk, tk, buf)

    def cffi_steps():
        step = cpool.pop().step
        for qk, tk in rows[k0:]:
            step(qk, tk, buf)
    r = interleaved({"python": (py_steps, m), "cffi": (cffi_steps, m)}, reps)
    c_us = c_time["median"] * 1e6
    py_us = r["python"]["median"] * 1e6
    return {"scenario": name, "c_step_us": c_us, "c_step_p10_p90_us": [c_time["p10"] * 1e6, c_time["p90"] * 1e6],
            "c_calls": calls, "python_step_us": py_us, "cffi_step_us": r["cffi"]["median"] * 1e6,
            "ratio_python_over_c": ratio(py_us, c_us), "target_us": TARGET_US[key],
            "state_bytes": c.state_size, "code_bytes": _code_size(d, _meta(d), find_compiler())}


def measure(quick: bool = False) -> dict:
    """Run this benchmark (shorter with ``quick``); figures in µs and bytes. The Panda needs the
    urdf and codegen extras (else only the paper arm)."""
    from pidac.export.loader import find_compiler
    if find_compiler() is None:
        return {"skipped": "no C compiler"}
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        out["paper"] = _one("paper", quick, Path(tmp))
        if importlib.util.find_spec("pinocchio") and importlib.util.find_spec("casadi"):
            out["panda"] = _one("panda", quick, Path(tmp))
    return out


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
