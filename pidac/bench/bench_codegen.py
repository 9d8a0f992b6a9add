"""Generated model code on the Panda (issue 22): generation, kernels, the compiled sample, runs.

Measured in one run, side by side where compared (interleaved repetitions, medians):

- ``symbolic_s``, ``generate_s``, ``compile_s``: building the CasADi model functions, writing
  their C and compiling it with gcc -O2 (a fresh cache folder), ``c_kbytes`` its size;
- ``Y_us``, ``M_us``, ``g_us``, ``fd_us``: one call of the generated regressor, M(q; σ) (with
  the known armature), g(q; σ) and the plant's ABA from a numba loop; ``pin_regressor_us``:
  Pinocchio's ``computeJointTorqueRegressor`` from Python (the machine-independent unit);
- ``rls_62x7_us``: one RLS update, p = 62 parameters, m = 7 outputs, in a numba loop (the wide
  loop order, :func:`pidac.blocks.rls.rls_update`), and ``rls_wide_vs_core_rel`` its largest
  relative difference to the core order over the same updates;
- ``sample_loop_us``: one PID-DAC+SI sample (``panda-pidac-si``) inside a numba loop (what the
  compiled loop runs); ``step_compiled_us`` / ``step_python_us``: one ``Controller.step`` from
  Python on the compiled sample / on the Python composition, and ``step_over_pin_regressor``;
- ``run_native_s``, ``run_mujoco_s``: ``pidac.simulate("panda-pidac-si")`` over 15 s (0.1 ms
  RK4 sub-steps) in the compiled loop and on the MuJoCo plant (compiled sample, Python loop),
  ``ratio_mujoco_over_native``; ``run_python_s`` the Python path (``compiled=False``) over
  ``python_t_end_s``;
- ``sweep_*``: ``runs`` Panda runs of 15 s through :func:`pidac.sim.batch.simulate_many` on the
  cores available, compiled and (``sweep_python_runs`` of them) on the Python path: wall time
  and runs per second.

``quick``: short runs, few repetitions, a 4-run sweep (indicative only). The default sweep is
100 runs (about 17 s on 2 cores), ``large`` the issue's 1,000 (about 3 min).
Run standalone: ``python -m pidac.bench.bench_codegen [--quick] [--json FILE]``.
"""
from __future__ import annotations

import math
import os
import tempfile
import time

import numpy as np

from pidac.bench._common import interleaved, ratio, standalone

SCENARIO = "panda-pidac-si"


def _kernels():
    from pidac._jit import njit
    from pidac.codegen.ccall import call3
    from pidac.control.model_step import model_step

    @njit
    def calls(addr, a, b, c, out, reps):
        r = 0
        for _ in range(reps):
            r += call3(addr, a, b, c, out)
        return r

    @njit
    def samples(P, S, fa, cb, qs, ts, ref, tau):
        f = 0
        for k in range(qs.shape[0]):
            f |= model_step(P, S, fa, cb, qs[k], ts[k], ref, tau)
        return f
    return calls, samples


def _generation(model) -> dict:
    from pidac.codegen import build
    from pidac.codegen.functions import model_functions
    t0 = time.perf_counter()
    f = model_functions(model)
    t1 = time.perf_counter()
    files = build.generate_c(f, "bench_panda")
    t2 = time.perf_counter()
    old = os.environ.get("PIDAC_CACHE_DIR")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["PIDAC_CACHE_DIR"] = tmp
        try:
            t3 = time.perf_counter()
            build.compile_and_load(f, "bench_panda")
            t4 = time.perf_counter()
        finally:
            if old is None:
                os.environ.pop("PIDAC_CACHE_DIR", None)
            else:
                os.environ["PIDAC_CACHE_DIR"] = old
    return {"symbolic_s": t1 - t0, "generate_s": t2 - t1, "compile_s": t4 - t3,
            "c_kbytes": sum(len(v) for v in files.values()) / 1e3}


def _rls(reps: int, quick: bool) -> dict:
    from pidac._jit import njit
    from pidac.blocks.rls import _rls_core, rls_update, workspace_rows
    p, m, n = 62, 7, 200 if quick else 1000
    rng = np.random.default_rng(3)
    Lams = rng.standard_normal((n, m, p))
    taus = rng.standard_normal((n, m))

    @njit
    def loop(sig, P, W, Lams, taus, core):
        e = 0.0
        for k in range(Lams.shape[0]):
            if core:
                e += _rls_core(1.0, math.inf, sig, P, Lams[k], taus[k], W, Lams.shape[1], Lams.shape[2])
            else:
                e += rls_update(1.0, math.inf, sig, P, Lams[k], taus[k], W)
        return e

    W = np.zeros((workspace_rows(p, m), m))
    res = {}
    for core in (False, True):
        s, P = np.zeros(p), 100.0 * np.eye(p)
        loop(s, P, W, Lams, taus, core)
        res[core] = s.copy()
    rel = float(np.max(np.abs(res[False] - res[True])) / np.max(np.abs(res[True])))
    r = interleaved({"wide": (lambda: loop(np.zeros(p), 100.0 * np.eye(p), W, Lams, taus, False), n)}, reps)
    return {"rls_62x7_us": r["wide"]["median"] * 1e6, "rls_wide_vs_core_rel": rel}


def _steps(reps: int, quick: bool) -> dict:
    import pidac
    import pinocchio as pin
    sc = pidac.load_scenario(SCENARIO)
    cc = pidac.Controller.from_scenario(sc)
    cp = pidac.Controller.from_scenario(sc, compiled=False)
    assert cc.compiled and not cp.compiled
    n, dt = cc.n, cc.dt
    N = 200 if quick else 1000
    rng = np.random.default_rng(0)
    ts = np.arange(N + 200) * dt
    qs = np.array([cc.reference(t)[0] for t in ts]) + 1e-3 * rng.standard_normal((N + 200, n))
    out = np.zeros(n)
    for k in range(200):              # past the identifier's warm-up
        cc.step(qs[k], ts[k], out)
        cp.step(qs[k], ts[k], out)
    state = [a.copy() for a in cc.state]
    calls, samples = _kernels()
    ref, tau = np.zeros((3, n)), np.zeros(n)
    lib = cc._lib
    model = cc.model
    pm = model.pinocchio_model()
    d = pm.createData()
    q0, v0, a0 = qs[0], np.ones(n) * 0.1, np.ones(n) * 0.2
    sig = model.params()
    Y = np.zeros(n * lib.p)
    Mb = np.zeros(n * n)
    from pidac.codegen.library import plant_library_for
    fd = plant_library_for(model)
    x, mp = np.r_[q0, v0], np.array([model.payload_mass])
    K = 2000
    k_py = [200]

    def python_steps(ctl, count):
        def run():
            for _ in range(count):
                k = 200 + (k_py[0] % N)
                ctl.step(qs[k], ts[k], out)
                k_py[0] += 1
        return run

    def loop_samples():
        for a, b in zip(cc.state, state):
            a[...] = b
        samples(cc.params, cc.state, cc._fa, cc._cb, qs[200:], ts[200:], ref, tau)

    cands = {
        "Y": (lambda: calls(lib.addresses["Y"], q0, v0, a0, Y, K), K),
        "M": (lambda: calls(lib.addresses["M"], q0, sig, q0, Mb, K), K),
        "g": (lambda: calls(lib.addresses["g"], q0, sig, q0, out, K), K),
        "fd": (lambda: calls(fd.addresses["fd"], x, a0, mp, out, K), K),
        "pin_regressor": (lambda: [pin.computeJointTorqueRegressor(pm, d, q0, v0, a0) for _ in range(200)], 200),
        "sample_loop": (loop_samples, N),
        "step_compiled": (python_steps(cc, 200), 200),
        "step_python": (python_steps(cp, 20), 20),
    }
    r = interleaved(cands, reps)
    o = {f"{k}_us": v["median"] * 1e6 for k, v in r.items()}
    o["step_over_pin_regressor"] = ratio(o["step_compiled_us"], o["pin_regressor_us"])
    o["step_python_over_pin_regressor"] = ratio(o["step_python_us"], o["pin_regressor_us"])
    return o


def _runs(quick: bool) -> dict:
    import pidac
    t_end = 1.0 if quick else 15.0
    for plant in ("native", "mujoco"):
        pidac.simulate(SCENARIO, t_end=0.1, plant=plant)          # warm-up: model code, kernels
    pidac.simulate(SCENARIO, t_end=0.02, compiled=False)
    o = {"t_end_s": t_end}
    for plant in ("native", "mujoco"):
        t0 = time.perf_counter()
        r = pidac.simulate(SCENARIO, t_end=t_end, plant=plant)
        o[f"run_{plant}_s"], o[f"run_{plant}_diverged"] = time.perf_counter() - t0, bool(r.diverged)
    o["ratio_mujoco_over_native"] = ratio(o["run_mujoco_s"], o["run_native_s"])
    py_t = 0.5 if quick else 1.5
    t0 = time.perf_counter()
    pidac.simulate(SCENARIO, t_end=py_t, compiled=False)
    o["run_python_s"], o["python_t_end_s"] = time.perf_counter() - t0, py_t
    return o


def _sweep(runs: int, python_runs: int, t_end: float) -> dict:
    import pidac
    from pidac.sim.batch import simulate_many
    base = pidac.load_scenario(SCENARIO)
    scs = [base.with_(simulation={"seed": i, "initial_perturbation": 1e-3}) for i in range(runs)]
    t0 = time.perf_counter()
    res = simulate_many(scs, t_end=t_end, progress=False)
    wall = time.perf_counter() - t0
    o = {"sweep_runs": runs, "sweep_t_end_s": t_end, "sweep_wall_s": wall, "sweep_runs_per_s": runs / wall,
         "sweep_diverged": int(sum(bool(r.get("diverged")) for r in res))}
    if python_runs:
        t0 = time.perf_counter()
        simulate_many(scs[:python_runs], t_end=t_end, compiled=False, progress=False)
        w = time.perf_counter() - t0
        o.update(sweep_python_runs=python_runs, sweep_python_wall_s=w, sweep_python_runs_per_s=python_runs / w)
    return o


def measure(quick: bool = False, large: bool = False, sweep_runs: int | None = None) -> dict:
    """The figures of the module docstring (``quick``: indicative only)."""
    from pidac.models.robots import robot
    reps = 5 if quick else 21
    out = _generation(robot("panda"))
    out.update(_rls(reps, quick))
    out.update(_steps(reps, quick))
    out.update(_runs(quick))
    n = sweep_runs if sweep_runs is not None else (4 if quick else (1000 if large else 100))
    out.update(_sweep(n, 2 if quick else max(2, n // 50), 1.0 if quick else 15.0))
    out["targets"] = {"sample_loop_us": 10.0, "step_compiled_us": 15.0, "step_over_pin_regressor": 5.0,
                      "Y_us": 2.0, "M_us": 1.0, "rls_62x7_us": 5.0, "run_native_s": 1.2,
                      "ratio_mujoco_over_native": 1.8}
    full = not quick
    t = out["targets"]
    out["met"] = {k: bool(full and (out[k] >= v if k.startswith("ratio_mujoco") else out[k] <= v))
                  for k, v in t.items()}
    return out


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
