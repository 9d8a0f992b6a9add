"""A 15 s paper scenario in the compiled closed loop, against stepping MuJoCo over the same arm.

``fig8-pidac-si-vertical``: 7,500 samples of T = 2 ms, 20 RK4 sub-steps of 0.1 ms each, the
whole PID-DAC+SI controller each sample. Side by side in one run:

- ``simulate``: :func:`pidac.sim.simulate` end to end (scenario to named result: packing, the
  compiled loop, the result object), wall time;
- ``simulate_blas1``: the same with OpenBLAS limited to one thread. ``simulate`` packs the
  controller each run, and that packing calls SciPy (``expm`` for the identification's
  state-variable filter, even when it is not used): OpenBLAS then spins its idle threads for a
  while on the other core, which, on a 2-core machine shared with other work, takes CPU from
  the loop itself. The two figures side by side show that cost;
- ``loop``: the compiled loop alone (:func:`pidac.sim.loop.run_native` on prepared arguments);
- ``mujoco_rk4`` / ``mujoco_euler``: :func:`pidac.plants.mujoco.mujoco_step_time`, a plain
  MuJoCo loop over the same arm (MJCF from Table 1, rotor inertia as armature), horizon and
  sub-step: ``mj_step(model, data, nstep=20)`` per sample with the torque set each sample,
  and no controller at all.

Also checks the premise of the friction kernel's shortcut (``pidac.models.paper_arm._TANH_ONE``): this
machine's ``tanh`` is exactly ±1.0 past the bound.

Run standalone: ``python -m pidac.bench.bench_loop [--quick] [--json FILE]``.
"""
from __future__ import annotations

import time


from pidac.bench._common import ratio, standalone, stats

SCENARIO = "fig8-pidac-si-vertical"


def tanh_bound_holds(n: int = 2_000_000) -> bool:
    """tanh(±z) == ±1.0 exactly for z on a dense grid of [bound, 60] and at the bound itself."""
    import math

    from pidac._jit import njit
    from pidac.models.paper_arm import _TANH_ONE

    @njit
    def check(lo, hi, n):
        ok = math.tanh(lo) == 1.0 and math.tanh(-lo) == -1.0
        for i in range(n):
            z = lo + (hi - lo) * i / n
            ok = ok and math.tanh(z) == 1.0 and math.tanh(-z) == -1.0
        return ok
    return bool(check(_TANH_ONE, 60.0, n))


def _prepared_loop(sc):
    """A callable running the compiled loop on a freshly set-up run (set-up outside the timing)."""
    from pidac.sim.setup import setup_run
    from pidac.sim.simulate import Execution
    s = sc.simulation

    def prepare():
        run = setup_run(sc)
        return Execution(run, stride=s.log_stride, log_sigma=sc.controller.identification.enabled), run.n_samples

    def run(prepared=None):
        ex, n = prepare() if prepared is None else prepared
        ex.advance(n)
        return ex.done, ex.diverged
    return run, prepare, int(round(s.t_end / s.dt))


def measure(quick: bool = False) -> dict:
    """Run this benchmark (shorter with ``quick``) and return its figures as a JSON-friendly dict; the keys
    name their units (``_s``, ``_us``)."""
    import pidac
    from pidac.plants.mujoco import mujoco_step_time
    from pidac.sim.scenario import load_scenario
    sc = load_scenario(SCENARIO)
    t_end = 3.0 if quick else sc.simulation.t_end
    sc = sc.with_(simulation={"t_end": t_end})
    outer, inner = (2, 3) if quick else (5, 6)
    run, prepare, n = _prepared_loop(sc)
    pidac.simulate(sc)
    run()
    mujoco_step_time(sc.arm.runtime(), t_end=0.1)
    from pidac.sim.batch import blas_threads_limited
    T = {"simulate": [], "simulate_blas1": [], "loop": [], "mujoco_rk4": [], "mujoco_euler": []}
    clock = time.perf_counter
    for _ in range(outer):
        for _ in range(inner):
            t0 = clock()
            pidac.simulate(sc)
            T["simulate"].append(clock() - t0)
        with blas_threads_limited(1):
            for _ in range(inner):
                t0 = clock()
                pidac.simulate(sc)
                T["simulate_blas1"].append(clock() - t0)
        for _ in range(inner):
            prepared = prepare()
            t0 = clock()
            run(prepared)
            T["loop"].append(clock() - t0)
        for integ, key in (("RK4", "mujoco_rk4"), ("Euler", "mujoco_euler")):
            T[key].append(mujoco_step_time(sc.arm.runtime(), t_end=t_end, dt=sc.simulation.dt,
                                           substeps=sc.simulation.substeps, integrator=integ))
    st = {k: stats(v) for k, v in T.items()}
    ms = lambda k: st[k]["median"] * 1e3  # noqa: E731
    out = {
        "scenario": SCENARIO, "t_end_s": t_end, "samples": n, "substeps": sc.simulation.substeps,
        "simulate_ms": ms("simulate"),
        "simulate_p10_p90_ms": [st["simulate"]["p10"] * 1e3, st["simulate"]["p90"] * 1e3],
        "simulate_blas1_ms": ms("simulate_blas1"),
        "loop_ms": ms("loop"),
        "loop_per_sample_us": st["loop"]["median"] / n * 1e6,
        "mujoco_rk4_ms": ms("mujoco_rk4"), "mujoco_euler_ms": ms("mujoco_euler"),
        "repetitions": {k: v["n"] for k, v in st.items()},
    }
    out["realtime_factor_simulate"] = t_end / st["simulate"]["median"]
    out["realtime_factor_loop"] = t_end / st["loop"]["median"]
    out["realtime_factor_simulate_blas1"] = t_end / st["simulate_blas1"]["median"]
    out["ratio_mujoco_rk4_over_simulate"] = ratio(st["mujoco_rk4"]["median"], st["simulate"]["median"])
    out["ratio_mujoco_euler_over_simulate"] = ratio(st["mujoco_euler"]["median"], st["simulate"]["median"])
    out["ratio_mujoco_rk4_over_loop"] = ratio(st["mujoco_rk4"]["median"], st["loop"]["median"])
    out["simulate_ms_per_15s"] = ms("simulate") * 15.0 / t_end
    out["simulate_blas1_ms_per_15s"] = ms("simulate_blas1") * 15.0 / t_end
    out["loop_ms_per_15s"] = ms("loop") * 15.0 / t_end
    out["tanh_shortcut_exact"] = tanh_bound_holds(200_000 if quick else 5_000_000)
    return out


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
