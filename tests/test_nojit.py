"""The compiled kernels agree with the very same source run as plain Python (NUMBA_DISABLE_JIT=1).

A subprocess with NUMBA_DISABLE_JIT=1 runs :func:`kernel_outputs` (this file, run as a script)
and dumps every kernel's output to a temporary .npz; the parent computes the same with the
compiled kernels and compares them to 1e-12. A second subprocess re-runs a subset of the
kernel checks of the other test files in plain Python.
"""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


def kernel_outputs() -> dict:
    """Run every block kernel on fixed pseudo-random inputs; return the results by name."""
    from pidac import _jit
    from pidac.models.paper_arm import (ArmParams, accel, bias_into, inertia_into, inertia_is_pd,
                                        project_inertia, regressor_into)
    from pidac.blocks.esds import ESDSParams, esds_reset, esds_step
    from pidac.blocks.encoder import quantize_into
    from pidac.blocks.filters import LowPassParams, SVFParams, lpf_reset, lpf_step, svf_reset, svf_step
    from pidac.blocks.rls import rls_update
    from pidac.blocks.pid import PIDParams, pid_step
    from pidac.plants.native import clip_torque, rk4_advance

    rng = np.random.default_rng(70)
    out = {"jit_disabled": np.array(_jit.JIT_DISABLED)}
    J = ArmParams.paper(rotor_inertia=(5e-4, 2e-4)).base_params()
    arm = np.array([5e-4, 2e-4])

    # arm: M, h (three friction modes), Λ, θ̈, and the identity Λ J = M θ̈ + h
    X = rng.uniform(-3, 3, (200, 6))
    X[::7, 2] = 0.0
    M, h, L = np.empty((200, 2, 2)), np.empty((200, 3, 2)), np.empty((200, 2, 9))
    acc, ident = np.empty((200, 3, 2)), np.empty(200)
    for i, row in enumerate(X):
        # Python floats: with NumPy scalars the sign() in arm.py fails in plain Python (see below)
        q1, q2, v1, v2, a1, a2 = (float(v) for v in row)
        inertia_into(J, q2, M[i])
        for mode in range(3):
            bias_into(J, q1, q2, v1, v2, mode, 1e-3, h[i, mode])
            acc[i, mode] = accel(J, arm, mode, 1e-3, q1, q2, v1, v2, a1, a2)
        regressor_into(q1, q2, v1, v2, a1, a2, L[i])
        ident[i] = np.max(np.abs(L[i] @ J - (M[i] @ [a1, a2] + h[i, 2])))
    out.update(inertia=M, bias=h, regressor=L, accel=acc, identity_residual=ident)

    # plant: RK4 under held torques, torque clipping
    x = np.array([0.3, -0.4, 1.0, -2.0])
    traj = []
    for k in range(50):
        tau = np.array([0.2 * math.sin(0.1 * k), -0.1])
        clip_torque(tau, np.array([0.15, np.inf]))
        rk4_advance(J, arm, 1, 1e-3, x, tau[0], tau[1], 1e-4, 20, 0)
        traj.append(x.copy())
    out["rk4"] = np.array(traj)

    # encoder
    q = rng.uniform(-7, 7, 500)
    for mode in (0, 1):
        o = np.empty_like(q)
        quantize_into(q, 2 * math.pi / 4000, bool(mode), o)
        out[f"quantize{mode}"] = o

    # ESDS: both methods, 1 and 3 substeps, 2 channels with different parameters
    y = np.cumsum(rng.normal(size=(400, 2)) * 0.02, axis=0)
    for method in ("euler", "semi-implicit"):
        for sub in (1, 3):
            p = ESDSParams(ur2=(1500.0, 900.0), s=(160.0, 90.0), phi=(2.0, 20.0),
                           substeps=sub, method=method).pack(2)
            xs, o, rec = np.zeros(4), np.zeros(2), []
            esds_reset(xs, y[0].copy(), np.zeros(2))
            for yk in y:
                esds_step(p, xs, yk, o)
                rec.append(np.concatenate([xs, o]))
            out[f"esds_{method}_{sub}"] = np.array(rec)

    # low-pass and SVF
    u = rng.normal(size=(400, 2))
    p = LowPassParams(4.0, 2e-3).pack()
    z, o, rec = np.zeros(2), np.zeros(2), []
    lpf_reset(p, z, np.array([0.5, -0.5]))
    for uk in u:
        lpf_step(p, z, uk, o)
        rec.append(o.copy())
    out["lpf"] = np.array(rec)
    Ad, Bd = SVFParams(8.0, 2e-3).matrices()
    zs, rec = np.zeros((2, 4)), []
    svf_reset(zs, np.array([0.1, 0.2]))
    for uk in u:
        svf_step(Ad, Bd, zs, uk)
        rec.append(zs.copy())
    out["svf"] = np.array(rec)

    # PID with clamp and output limit
    p = PIDParams(kp=(1.5, 0.7), ki=(0.05, 3.0), kd=(1.5, 0.2), integral_limit=(0.2, 0.5),
                  output_limit=(0.8, 1.2)).pack(2)
    I, o, rec = np.zeros(2), np.zeros(2), []
    for e, de in zip(rng.normal(size=(400, 2)) * 0.5, rng.normal(size=(400, 2))):
        sat = pid_step(p, I, e, de, o)
        rec.append(np.concatenate([o, I, [float(sat)]]))
    out["pid"] = np.array(rec)

    # RLS (Eq. 10-11) with and without forgetting, then projection and the PD test
    for lam, tmax in ((1.0, math.inf), (0.98, 50.0)):
        sigma, P, W = np.zeros(9), 100.0 * np.eye(9), np.zeros((21, 2))
        rec = []
        Lk = np.empty((2, 9))
        for k in range(300):
            q1, q2, v1, v2, a1, a2 = (float(v) for v in rng.uniform(-3, 3, 6))
            regressor_into(q1, q2, v1, v2, a1, a2, Lk)
            e2 = rls_update(lam, tmax, sigma, P, Lk, Lk @ J + 0.01 * rng.normal(size=2), W)
            rec.append(np.concatenate([sigma, P.ravel(), [e2]]))
        out[f"rls_{lam}"] = np.array(rec)
    S = rng.normal(size=(300, 9)) * 0.01
    pd, ch = np.empty(300), np.empty(300)
    for i in range(300):
        pd[i] = inertia_is_pd(S[i])
        ch[i] = project_inertia(S[i], 1e-5, 0.05 if i % 2 else 0.0)
    out.update(projected=S, pd_before=pd, changed=ch)
    return out


def _nojit_env():
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), env.get("PYTHONPATH", "")])
    return env


def test_kernels_plain_python_equal_compiled(tmp_path):
    from pidac.models.paper_arm import regressor_into
    from pidac.blocks.rls import rls_update
    assert hasattr(regressor_into, "py_func") and hasattr(rls_update, "py_func")  # compiled here

    dump = tmp_path / "nojit.npz"
    r = subprocess.run([sys.executable, str(Path(__file__)), str(dump)], env=_nojit_env(), cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    plain = dict(np.load(dump))
    compiled = kernel_outputs()
    assert bool(plain.pop("jit_disabled")) and not bool(compiled.pop("jit_disabled"))
    assert set(plain) == set(compiled)
    worst = {}
    for name, c in compiled.items():
        p = plain[name]
        assert p.shape == c.shape, name
        scale = max(1.0, float(np.max(np.abs(c))))
        worst[name] = float(np.max(np.abs(p - c))) / scale
        assert worst[name] <= 1e-12, (name, worst[name])
    print("plain Python vs compiled, worst (scaled) difference:",
          f"{max(worst.values()):.1e} ({max(worst, key=worst.get)})")
    assert np.max(compiled["identity_residual"]) < 1e-12


def test_sign_friction_plant_runs_in_plain_python():
    """sign(v) on NumPy scalars in plain Python (it once raised TypeError: numpy bool subtract)."""
    code = ("from pidac.plants.native import NativePlant\nfrom pidac.models.paper_arm import ArmParams\n"
            "import numpy as np\nfrom pidac.models.paper_arm import regressor_into\n"
            "p = NativePlant(ArmParams.paper(), friction='sign'); p.reset((0, 0), (1, -1)); p.step((0, 0))\n"
            "x = np.ones(6); regressor_into(*x, np.empty((2, 9)))\n")
    r = subprocess.run([sys.executable, "-c", code], env=_nojit_env(), cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]


_STEPS = """
import sys, numpy as np, pidac
sc = pidac.load_scenario("fig8-pidac-si-vertical")
c = pidac.Controller.from_scenario(sc)
q = np.load(sys.argv[1])
out = np.array([c.step(q[k], k * sc.simulation.dt) for k in range(q.shape[0])])
np.save(sys.argv[2], out)
"""


def test_controller_step_plain_python_equals_compiled(tmp_path):
    """``Controller.step``'s flat entry (the carved views) in plain Python gives the compiled
    torques, on the angles of a real run."""
    import pidac
    sc = pidac.load_scenario("fig8-pidac-si-vertical")
    q = np.ascontiguousarray(pidac.simulate(sc, t_end=0.6).theta)
    np.save(tmp_path / "q.npy", q)
    r = subprocess.run([sys.executable, "-c", _STEPS, str(tmp_path / "q.npy"), str(tmp_path / "tau.npy")],
                       env=_nojit_env(), cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    c = pidac.Controller.from_scenario(sc)
    compiled = np.array([c.step(q[k], k * sc.simulation.dt) for k in range(q.shape[0])])
    plain = np.load(tmp_path / "tau.npy")
    assert plain.shape == compiled.shape == (q.shape[0], 2)
    assert np.max(np.abs(plain - compiled)) <= 1e-12 * max(1.0, float(np.max(np.abs(compiled))))


SUBSET = [
    "tests/models/test_paper_arm.py::test_regressor_identity_1000_random_arms_and_states",
    "tests/models/test_paper_arm.py::test_M_h_energy_against_physical_lagrangian_and_eq4",
    "tests/models/test_paper_arm.py::test_friction_tanh_and_forward_dynamics_against_physics",
    "tests/plants/test_native_plant.py::test_rk4_order_four_against_solve_ivp",
    "tests/blocks/test_esds.py::test_linear_region_matches_exact_euler_z_transfer",
    "tests/blocks/test_esds.py::test_saturation_step_is_exactly_ur2_dt",
    "tests/blocks/test_esds.py::test_class_kernel_and_naive_loop_agree",
    "tests/blocks/test_filters.py::test_lpf_class_equals_lfilter",
    "tests/blocks/test_filters.py::test_svf_kernel_multichannel_independent",
    "tests/blocks/test_pid.py",
    "tests/blocks/test_encoder.py",
    "tests/blocks/test_rls.py::test_rls_step_by_step_equals_paper_equations_with_inv",
    "tests/blocks/test_rls.py::test_rls_equals_batch_eq9",
    "tests/blocks/test_rls.py::test_zero_regressor_changes_nothing_without_forgetting",
    "tests/models/test_paper_arm.py::test_project_inertia_makes_pd_and_leaves_rest",
]


def test_kernel_checks_pass_in_plain_python():
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
                        *SUBSET], env=_nojit_env(), cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert " passed" in r.stdout and "failed" not in r.stdout


if __name__ == "__main__":
    np.savez(sys.argv[1], **kernel_outputs())
