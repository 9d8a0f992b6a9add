"""The exported C step (``pidac export c``): its time per call, state and code size.

For the paper arm's PID-DAC+SI (``fig8-pidac-si-vertical``) and the Panda's
(``panda-pidac-si``): the scenario exported as double C, built with the Makefile's flags
(``-O3 -ffp-contract=off``), and timed by the driver program (:mod:`pidac.export.drive`) over
the angles of a closed-loop run (samples 200-1200, every one with an identifier update): 10⁵
calls of ``PREFIX_step`` (reference inside), in batches of 100, median batch time per call, in this thread's CPU time (on the shared machine, the time a
process waits descheduled is not the step's). In the same run, ``Controller.step(q, t, out=buf)`` from
Python over the same angles past the identifier's warm-up (samples 200 on; interleaved
repetitions, CPU time as well), the same through cffi, and the ratio of Python to the C alone. State size is
``PREFIX_state_size()``; code size is ``size`` of the objects (text + data + bss).

Run standalone: ``python -m pidac.bench.bench_export [--quick] [--json FILE]``.
"""
from __future__ import annotations

import importlib.util
import subprocess
import time
import tempfile
from pathlib import Path

import numpy as np

from pidac.bench._common import interleaved, ratio, standalone

SCENARIOS = {"paper": "fig8-pidac-si-vertical", "panda": "panda-pidac-si"}
#: the samples timed: K0..K1 of a closed-loop run, what the controller sees in its first 2.4 s
#: (replayed open loop over the whole run, the Panda's identifier departs from its closed-loop
#: run after about 3 s, σ̂ grows 300-fold, and steps then took 10x longer: measured p90 316 µs
#: against p10 20 µs)
K0, K1 = 200, 1200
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
    res = pidac.simulate(name, t_end=K1 * 2e-3)
    t, q = res.t[:K1], np.ascontiguousarray(res.theta[:K1])
    d = tmp / key
    export_c(name, out=d)
    exe = build_driver(d, tmp / f"{key}-drive")
    calls = 10_000 if quick else 100_000
    # both figures past the identifier's warm-up (0.3 s), so every step updates it: the C over
    # samples K0..K1 (cycled), Python over K0..K0+m, each first brought to K0 outside the timing
    k0, m = K0, (100 if key == "panda" else 500)
    c_time = bench(exe, t, q, calls, k0)
    c = load(d)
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
    r = interleaved({"python": (py_steps, m), "cffi": (cffi_steps, m)}, reps, clock=time.thread_time)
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
