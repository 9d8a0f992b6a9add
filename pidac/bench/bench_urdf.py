"""URDF arms: Pinocchio's algorithms on the Panda from Python, and a 15 s Panda run per plant.

Measured side by side in one run (interleaved repetitions, medians, :mod:`pidac.bench._common`):

- ``pin_*``: Pinocchio's ``computeJointTorqueRegressor``, ``crba``, ``rnea``, ``aba`` called
  from Python on the 7-joint Panda (fingers locked), one random state per repetition;
- ``model_*``: :class:`pidac.models.urdf_model.UrdfModel` on the same arm: the base regressor
  Y_b (with the friction and armature columns), M(q) (crba), M(q; σ) for a given σ (Jacobians
  and spatial inertias), h(q, q̇);
- ``project_ms``: one :meth:`UrdfModel.project` of an indefinite estimate (σ_b perturbed by
  30 % per entry, fixed seed);
- ``run_pinocchio_s`` / ``run_mujoco_s``: a 15 s Panda run (2 ms samples, 20 RK4 sub-steps of
  0.1 ms) under a PD law with gravity feedforward from the model,
  τ = g(q) + K_p (q_d - q) - K_d q̇, K_p = ω² diag M(q₀), K_d = 2ω diag M(q₀), ω = 20 rad/s,
  q_d = q₀ + 0.2 sin(2π t / 5) rad on every joint, q₀ the Panda's usual home posture; the wall
  time includes the PD law and g(q) from Python (``pd_law_us`` per sample, measured apart);
  ``run_*_cpu_s`` is the process CPU time of the same run (less sensitive to other load).
  Targets (issue 11): <= 5 s on the Pinocchio plant, <= 3 s on MuJoCo.

``quick``: a 1 s run and few repetitions (indicative only).
Run standalone: ``python -m pidac.bench.bench_urdf [--quick] [--json FILE]``.
"""
from __future__ import annotations

import time

import numpy as np

from pidac.bench._common import interleaved, standalone

Q_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def _algorithms(model, reps: int) -> dict:
    import pinocchio as pin
    pm = model.pinocchio_model()
    d = pm.createData()
    rng = np.random.default_rng(0)
    n, calls = model.n, 200
    Q = [(rng.uniform(-2, 2, n), rng.normal(size=n), rng.normal(size=n)) for _ in range(calls)]
    sig = model.params() * 1.01

    def loop(fn):
        def run():
            for q, v, a in Q:
                fn(q, v, a)
        return run, calls

    cands = {
        "pin_regressor": loop(lambda q, v, a: pin.computeJointTorqueRegressor(pm, d, q, v, a)),
        "pin_crba": loop(lambda q, v, a: pin.crba(pm, d, q)),
        "pin_rnea": loop(lambda q, v, a: pin.rnea(pm, d, q, v, a)),
        "pin_aba": loop(lambda q, v, a: pin.aba(pm, d, q, v, a)),
        "model_regressor": loop(model.regressor),
        "model_inertia": loop(lambda q, v, a: model.inertia(q)),
        "model_inertia_sigma": loop(lambda q, v, a: model.inertia(q, sig)),
        "model_bias": loop(lambda q, v, a: model.bias(q, v)),
    }
    r = interleaved(cands, reps)
    return {f"{k}_us": v["median"] * 1e6 for k, v in r.items()}


def _run(plant, model, t_end: float) -> tuple[float, float, float]:
    """Wall and CPU time [s] of the PD run on ``plant``, and the final tracking error [rad]."""
    dt = plant.dt
    M0 = np.diag(model.inertia(Q_HOME))
    w = 20.0
    kp, kd = w * w * M0, 2.0 * w * M0
    plant.reset(Q_HOME)
    plant.step(model.gravity(Q_HOME))      # warm-up: compiled kernels loaded before timing
    plant.reset(Q_HOME)
    steps = int(round(t_end / dt))
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(steps):
        q, dq = plant.q, plant.dq
        qd = Q_HOME + 0.2 * np.sin(2 * np.pi * k * dt / 5.0)
        plant.step(model.gravity(q) + kp * (qd - q) - kd * dq)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    qd = Q_HOME + 0.2 * np.sin(2 * np.pi * steps * dt / 5.0)
    return wall, cpu, float(np.max(np.abs(plant.q - qd)))


def _pd_law_us(model, reps: int = 2000) -> float:
    q, dq = Q_HOME.copy(), np.zeros(7)
    kp = kd = np.ones(7)
    t0 = time.perf_counter()
    for k in range(reps):
        qd = Q_HOME + 0.2 * np.sin(2 * np.pi * k * 2e-3 / 5.0)
        model.gravity(q) + kp * (qd - q) - kd * dq
    return (time.perf_counter() - t0) / reps * 1e6


def measure(quick: bool = False) -> dict:
    """Run this benchmark (shorter with ``quick``) and return its figures as a JSON-friendly dict; the keys
    name their units (``_s``, ``_us``)."""
    from pidac.models.robots import robot
    from pidac.plants.mujoco_urdf import MujocoUrdfPlant
    from pidac.plants.pinocchio import PinocchioPlant
    model = robot("panda")
    out = _algorithms(model, 5 if quick else 31)
    bad = model.params() * (1 + 0.3 * np.random.default_rng(1).standard_normal(model.base.rank))
    t0 = time.perf_counter()
    model.project(bad)
    out["project_ms"] = (time.perf_counter() - t0) * 1e3
    out["project_newton_steps"] = model.last_projection["newton_steps"]
    t_end = 1.0 if quick else 15.0
    out["t_end_s"] = t_end
    out["pd_law_us"] = _pd_law_us(model)
    for name, plant in (("pinocchio", PinocchioPlant(model)), ("mujoco", MujocoUrdfPlant(model))):
        wall, cpu, err = _run(plant, model, t_end)
        out[f"run_{name}_s"] = wall
        out[f"run_{name}_cpu_s"] = cpu
        out[f"run_{name}_final_error_rad"] = err
        out[f"realtime_factor_{name}"] = t_end / wall
    out["target_pinocchio_s"], out["target_mujoco_s"] = 5.0, 3.0
    full = t_end == 15.0
    out["met_pinocchio"] = bool(full and out["run_pinocchio_s"] <= 5.0)
    out["met_mujoco"] = bool(full and out["run_mujoco_s"] <= 3.0)
    out["base_parameters"] = model.base.rank
    out["base_inertial"] = model.base.group_ranks["inertial"]
    out["base_condition_number"] = model.base.condition_number
    return out


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
