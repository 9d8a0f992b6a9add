"""URDF arms under the paper's controller: the Panda PID-DAC+SI step and 15 s runs (issue 11 targets).

- ``step_<scenario>_us``: ``Controller.step`` from Python (median, p90 over the samples after
  the identifier's warm-up) of ``panda-pidac`` and ``panda-pidac-si`` (PID-DAC + improved
  identification + gravity feedforward, 62 base parameters), fed the reference plus a fixed
  seeded 1 mrad perturbation, so that the RLS updates every sample; ``_cpu_mean_us`` the process
  CPU time per sample of the same loop (less sensitive to other load). Target: <= 25 µs.
- ``run_<plant>_s``: wall time of ``pidac.simulate("panda-pidac-si")`` over 15 s (2 ms samples,
  20 sub-steps of 0.1 ms) on the Pinocchio plant and on MuJoCo, the model built and the
  kernels compiled beforehand (one warm-up run of 0.1 s); ``run_<plant>_cpu_s`` the process
  CPU time. Targets: <= 5 s Pinocchio, <= 3 s MuJoCo.

``quick``: 1 s runs and fewer samples (indicative only, targets not judged).
Run standalone: ``python -m pidac.bench.bench_robots [--quick] [--json FILE]``.
"""
from __future__ import annotations

import time

import numpy as np

from pidac.bench._common import standalone, stats

SCENARIOS = ("panda-pidac", "panda-pidac-si")


def _step_times(name: str, samples: int) -> dict:
    """Per-sample seconds of ``Controller.step`` after 0.4 s of warm-up samples."""
    import pidac
    sc = pidac.load_scenario(name)
    ctl = pidac.Controller.from_scenario(sc)
    dt, n = ctl.dt, ctl.n
    rng = np.random.default_rng(0)
    noise = 1e-3 * rng.standard_normal((samples + 200, n))
    out = np.zeros(n)
    times = []
    c0 = 0.0
    for k in range(samples + 200):
        if k == 200:
            c0 = time.process_time()
        t = k * dt
        q = ctl.reference(t)[0] + noise[k]
        t0 = time.perf_counter()
        ctl.step(q, t, out=out)
        if k >= 200:
            times.append(time.perf_counter() - t0)
    cpu = (time.process_time() - c0) / samples          # includes the loop's reference and noise
    return {**stats(times), "cpu_mean": cpu, "updates": ctl.n_updates}


def _run_time(plant: str, t_end: float) -> tuple[float, float, bool]:
    import pidac
    pidac.simulate("panda-pidac-si", t_end=0.1, plant=plant)          # warm-up: model, kernels
    t0, c0 = time.perf_counter(), time.process_time()
    r = pidac.simulate("panda-pidac-si", t_end=t_end, plant=plant)
    return time.perf_counter() - t0, time.process_time() - c0, bool(r.diverged)


def measure(quick: bool = False) -> dict:
    """The figures of the module docstring (``quick``: 300 steps and 1 s runs, targets not judged)."""
    out = {}
    samples = 300 if quick else 3000
    for name in SCENARIOS:
        s = _step_times(name, samples)
        key = name.replace("-", "_")
        out[f"step_{key}_us"] = s["median"] * 1e6
        out[f"step_{key}_p90_us"] = s["p90"] * 1e6
        out[f"step_{key}_cpu_mean_us"] = s["cpu_mean"] * 1e6
        out[f"step_{key}_updates"] = s["updates"]
    t_end = 1.0 if quick else 15.0
    out["t_end_s"] = t_end
    for plant in ("native", "mujoco"):
        wall, cpu, div = _run_time(plant, t_end)
        out[f"run_{plant}_s"], out[f"run_{plant}_cpu_s"], out[f"run_{plant}_diverged"] = wall, cpu, div
    full = not quick
    out["target_step_us"], out["target_native_s"], out["target_mujoco_s"] = 25.0, 5.0, 3.0
    out["met_step"] = bool(full and out["step_panda_pidac_si_us"] <= 25.0)
    out["met_native"] = bool(full and out["run_native_s"] <= 5.0)
    out["met_mujoco"] = bool(full and out["run_mujoco_s"] <= 3.0)
    return out


def main(argv=None):
    """Run standalone: ``python -m pidac.bench.bench_robots [--quick] [--json FILE]``."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
