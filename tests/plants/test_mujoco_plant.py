"""MuJoCo as an independent check of the arm model and of the native plant.

Truth here is MuJoCo's own rigid-body algorithms (CRB mass matrix, RNE bias forces, its RK4)
applied to the physical description (masses, lengths, inertias) of :func:`arm_mjcf`, compared
with the closed form of Eq. 4-6 in the base parameters J1..J9 and with NativePlant.
Measured numbers are printed (``pytest -s``) and recorded as junit properties.
"""
from __future__ import annotations

import math
import sys

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from pidac.models.paper_arm import ArmParams, bias, inertia  # noqa: E402
from pidac.plants.mujoco import (MASS_FLOOR, MujocoPlant, arm_mjcf, mujoco_step_time,  # noqa: E402
                                open_loop_torque)
from pidac.plants.native import NativePlant  # noqa: E402

Q_HANG = (-0.5 * math.pi, 0.0)


def random_arm(rng, plane) -> ArmParams:
    l1, l2 = rng.uniform(0.08, 0.3, 2)
    return ArmParams(
        plane=plane, m1=rng.uniform(0.05, 0.5), m2=rng.uniform(0.05, 0.5), mj2=rng.uniform(0, 0.6),
        mp=rng.uniform(0, 0.4), l1=l1, l2=l2, lg1=l1 * rng.uniform(0, 1), lg2=l2 * rng.uniform(0, 1),
        ig1=rng.uniform(1e-5, 1e-3), ig2=rng.uniform(1e-5, 1e-3), cv1=rng.uniform(0, 1e-2),
        cv2=rng.uniform(0, 1e-2), cc1=rng.uniform(0, 0.05), cc2=rng.uniform(0, 0.05),
        g=rng.uniform(1, 20), rotor_inertia=tuple(rng.uniform(0, 1e-3, 2)))


def arm_cases():
    rng = np.random.default_rng(20240604)
    cases = []
    for plane in ("vertical", "horizontal"):
        cases.append(pytest.param(ArmParams.paper(plane), id=f"paper-{plane}"))
        cases.append(pytest.param(ArmParams.paper(plane, m1=0.0, mj2=0.0, mp=0.0, lg2=0.0,
                                                  rotor_inertia=(5e-4, 2e-4)), id=f"massless-{plane}"))
        for i in range(3):
            cases.append(pytest.param(random_arm(rng, plane), id=f"random{i}-{plane}"))
    return cases


def model_arrays(m) -> dict:
    """Every numeric array of an MjModel, plus the fields of opt and stat."""
    out = {}
    for name in dir(m):
        if name.startswith("_"):
            continue
        try:
            v = getattr(m, name)
        except Exception:  # noqa: BLE001 - some attributes are not readable; they are not data
            continue
        if isinstance(v, np.ndarray):
            out[name] = v.copy()
    for sub in ("opt", "stat"):
        s = getattr(m, sub)
        for name in dir(s):
            v = getattr(s, name) if not name.startswith("_") else None
            if isinstance(v, (int, float, np.ndarray)) and not isinstance(v, bool):
                out[f"{sub}.{name}"] = np.array(v)
    return out


def model_diff(a, b) -> list[str]:
    A, B = model_arrays(a), model_arrays(b)
    assert A.keys() == B.keys()
    return sorted(k for k in A if A[k].shape != B[k].shape
                  or not np.allclose(A[k], B[k], rtol=1e-13, atol=1e-16))


def run(plant, t_end=2.0, q0=Q_HANG, amplitude=0.3):
    """Open loop: the same piecewise-constant torque sequence, angles at every sample."""
    plant.reset(q0, (0.0, 0.0))
    n = int(round(t_end / plant.dt))
    out = np.empty((n + 1, 2))
    out[0] = plant.q
    for k in range(n):
        plant.step(open_loop_torque(k * plant.dt, amplitude))
        out[k + 1] = plant.q
    return out


def report(record_property, name, value):
    print(f"{name} = {value:.3e}")
    record_property(name, float(value))


# ----------------------------------------------------------------------------- the model itself

def test_missing_mujoco_gives_clear_import_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # makes `import mujoco` raise ImportError
    with pytest.raises(ImportError, match=r"MuJoCo is not installed: pip install mujoco"):
        MujocoPlant(ArmParams.paper())


def test_mjcf_structure():
    arm = ArmParams.paper(torque_limit=(1.0, 0.5))
    m = mujoco.MjModel.from_xml_string(arm_mjcf(arm, frictionloss=True, timestep=1e-4, integrator="RK4"))
    assert (m.nq, m.nv, m.nu, m.nbody, m.ngeom) == (2, 2, 2, 5, 0)
    assert m.opt.timestep == 1e-4 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    np.testing.assert_array_equal(m.opt.gravity, [0, -9.81, 0])
    np.testing.assert_array_equal(m.body_mass[1:], [arm.m1, arm.mj2, arm.m2, arm.mp])
    np.testing.assert_array_equal(m.dof_frictionloss, [arm.cc1, arm.cc2])
    np.testing.assert_array_equal(m.dof_damping, [arm.cv1, arm.cv2])
    np.testing.assert_array_equal(m.actuator_ctrlrange, [[-1.0, 1.0], [-0.5, 0.5]])
    m0 = mujoco.MjModel.from_xml_string(arm_mjcf(ArmParams.paper("horizontal", m1=0.0), frictionloss=False,
                                                 timestep=1e-4, integrator="Euler"))
    np.testing.assert_array_equal(m0.dof_frictionloss, [0, 0])
    assert m0.body_mass[1] == MASS_FLOOR and not m0.actuator_ctrllimited.any()
    np.testing.assert_array_equal(m0.opt.gravity, [0, 0, -9.81])


@pytest.mark.parametrize("arm", arm_cases())
def test_mass_matrix_and_bias_equal_closed_form(arm, record_property):
    """MuJoCo's M - diag(Ia) == inertia(J, q) and qfrc_bias - qfrc_passive == bias(J, ., 'none')."""
    plant = MujocoPlant(arm, friction="none")
    J, Ia = arm.base_params(), np.diag(arm.rotor_inertia)
    rng = np.random.default_rng(7)
    err_m = err_h = 0.0
    for _ in range(250):
        q, dq = rng.uniform(-math.pi, math.pi, 2), rng.uniform(-6, 6, 2)
        M_ref = inertia(J, q)
        err_m = max(err_m, np.abs(plant.mass_matrix(q) - Ia - M_ref).max() / np.abs(M_ref).max())
        h_ref = bias(J, q, dq, friction="none")
        s2, c1, c12 = math.sin(q[1]), math.cos(q[0]), math.cos(q[0] + q[1])
        scale = max(  # size of the individual terms, so a cancelling sum is not a small denominator
            abs(0.5 * J[2] * dq[1] * (2 * dq[0] + dq[1]) * s2) + abs(J[3] * dq[0]) + abs(J[7] * c1) + abs(J[8] * c12),
            abs(0.5 * J[2] * dq[0] ** 2 * s2) + abs(J[5] * dq[1]) + abs(J[8] * c12))
        err_h = max(err_h, np.abs(plant.bias_forces(q, dq) - h_ref).max() / scale)
    report(record_property, "mass_matrix_max_rel_err", err_m)
    report(record_property, "bias_max_rel_err", err_h)
    assert err_m < 1e-10
    assert err_h < 1e-10
    if arm.plane == "horizontal":  # gravity along the hinge axes: no joint torque at all
        assert np.abs(plant.bias_forces(rng.uniform(-3, 3, 2), (0.0, 0.0))).max() < 1e-15


# ----------------------------------------------------------------------------- run-time changes

CHANGES = {
    "payload": (ArmParams.paper(), ArmParams.paper(mp=0.25)),
    "payload-from-zero": (ArmParams.paper(mp=0.0), ArmParams.paper(mp=0.25)),
    "every-field": (ArmParams.paper(lg1=0.0, mj2=0.0, mp=0.0),
                    ArmParams(plane="horizontal", m1=0.2, m2=0.0, mj2=0.3, mp=0.3, l1=0.2, l2=0.1,
                              lg1=0.15, lg2=0.1, ig1=1e-3, ig2=2e-4, cv1=1e-3, cv2=0.0, cc1=0.02,
                              cc2=0.0, g=9.7, rotor_inertia=(5e-4, 2e-4), torque_limit=(1.0, 0.5))),
}


@pytest.mark.parametrize("friction", ["tanh", "frictionloss"])
@pytest.mark.parametrize("change", list(CHANGES))
def test_set_arm_equals_freshly_compiled_model(change, friction):
    a, b = CHANGES[change]
    plant, fresh = MujocoPlant(a, friction=friction), MujocoPlant(b, friction=friction)
    assert model_diff(plant.model, fresh.model)  # the two arms do differ
    plant.reset((0.3, -0.4), (0.5, 0.2), t0=1.0)
    plant.set_arm(b)
    np.testing.assert_array_equal(plant.q, [0.3, -0.4])  # state untouched (mj_setConst uses scratch data)
    np.testing.assert_array_equal(plant.dq, [0.5, 0.2])
    assert plant.t == 1.0
    assert model_diff(plant.model, fresh.model) == []
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, dq = rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
        np.testing.assert_allclose(plant.mass_matrix(q), fresh.mass_matrix(q), rtol=1e-14, atol=0)
        np.testing.assert_allclose(plant.bias_forces(q, dq), fresh.bias_forces(q, dq), rtol=1e-13, atol=1e-16)
    fresh.reset((0.3, -0.4), (0.5, 0.2), t0=1.0)
    for k in range(500):
        tau = open_loop_torque(k * 2e-3)
        np.testing.assert_array_equal(plant.step(tau), fresh.step(tau))
    np.testing.assert_allclose(plant.q, fresh.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(plant.dq, fresh.dq, rtol=0, atol=1e-11)


def test_editing_masses_without_setconst_leaves_derived_constants_stale():
    a, b = CHANGES["payload"]
    plant, fresh = MujocoPlant(a), MujocoPlant(b)
    m = plant.model
    m.body_mass[plant._ids["payload"]] = b.mp
    stale = model_diff(m, fresh.model)
    print("stale after editing body_mass only:", stale)
    assert {"body_subtreemass", "dof_invweight0", "body_invweight0", "dof_M0", "actuator_acc0",
            "stat.meaninertia", "stat.meanmass"} <= set(stale)
    mujoco.mj_setConst(m, mujoco.MjData(m))
    print("still stale after mj_setConst alone:", model_diff(m, fresh.model))
    plant.set_arm(b)
    assert model_diff(plant.model, fresh.model) == []


def test_payload_change_mid_run_matches_native():
    a, b = CHANGES["payload"]
    native, mj = NativePlant(a, friction="tanh"), MujocoPlant(a, friction="tanh")
    for p in (native, mj):
        p.reset(Q_HANG)
    for k in range(1000):
        if k == 500:
            native.set_arm(b)
            mj.set_arm(b)
        tau = open_loop_torque(k * 2e-3)
        native.step(tau)
        mj.step(tau)
    np.testing.assert_allclose(mj.q, native.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(mj.dq, native.dq, rtol=0, atol=1e-9)


# ----------------------------------------------------------------------------- open-loop runs

@pytest.mark.parametrize("plane,q0", [("vertical", Q_HANG), ("horizontal", (0.0, 0.0))])
def test_open_loop_native_vs_mujoco_tanh(plane, q0, record_property):
    """Same ODE, same RK4 (20 x 0.1 ms per 2 ms sample): the difference must be far below the
    integrator's own truncation error, measured here by halving the step of the native plant.
    Friction evaluated per RK4 stage (mjcb_passive) is what makes the ODEs identical; holding it
    over the step (qfrc_applied) is first order in the friction term and visibly worse."""
    arm = ArmParams.paper(plane)
    qn = run(NativePlant(arm, friction="tanh"), q0=q0)
    trunc = np.abs(run(NativePlant(arm, friction="tanh", substeps=40), q0=q0) - qn).max()
    d_stage = np.abs(run(MujocoPlant(arm, friction="tanh"), q0=q0) - qn).max()
    d_step = np.abs(run(MujocoPlant(arm, friction="tanh", friction_eval="step"), q0=q0) - qn).max()
    report(record_property, f"{plane}_rk4_truncation_rad", trunc)
    report(record_property, f"{plane}_native_vs_mujoco_tanh_stage_rad", d_stage)
    report(record_property, f"{plane}_native_vs_mujoco_tanh_step_rad", d_step)
    assert np.ptp(qn, axis=0).min() > 0.05  # the arm does move (and reverses: friction switches)
    assert 1e-8 < trunc < 1e-4
    assert d_stage < 1e-3 * trunc
    assert 100 * d_stage < d_step < 1e-2


@pytest.mark.parametrize("friction", ["sign", "none"])
def test_open_loop_sign_and_no_friction_native_vs_mujoco(friction, record_property):
    """'none' runs plain mj_step(model, data, substeps); 'sign' the per-stage callback."""
    arm = ArmParams.paper(rotor_inertia=(5e-4, 2e-4))
    d = np.abs(run(MujocoPlant(arm, friction=friction)) - run(NativePlant(arm, friction=friction))).max()
    report(record_property, f"native_vs_mujoco_{friction}_rad", d)
    assert d < 1e-9


def test_frictionloss_vs_tanh_measured(record_property):
    """MuJoCo's constraint dry friction is not sign(): measure how far it is from tanh."""
    arm = ArmParams.paper()
    qn = run(NativePlant(arm, friction="tanh"))
    q_fl = run(MujocoPlant(arm, friction="frictionloss"))
    q_stiff = run(MujocoPlant(arm, friction="frictionloss", frictionloss_solref=(2e-4, 1.0)))
    q_none = run(NativePlant(arm, friction="none"))
    for name, q in (("frictionloss_default", q_fl), ("frictionloss_solref_2e-4", q_stiff)):
        assert np.isfinite(q).all()
        assert np.abs(q - Q_HANG).max() < 1.0  # bounded, like the tanh run (about 0.33 rad)
        report(record_property, f"{name}_vs_tanh_rad", np.abs(q - qn).max())
    report(record_property, "no_friction_vs_tanh_rad", np.abs(q_none - qn).max())
    assert np.abs(qn - Q_HANG).max() < 1.0


@pytest.mark.parametrize("integrator", ["Euler", "implicitfast"])
def test_other_integrators_measured(integrator, record_property):
    arm = ArmParams.paper()
    d = np.abs(run(MujocoPlant(arm, friction="tanh", integrator=integrator))
               - run(NativePlant(arm, friction="tanh"))).max()
    report(record_property, f"{integrator}_vs_native_rk4_rad", d)
    assert np.isfinite(d) and d < 0.05


# ----------------------------------------------------------------------------- interface

def test_interface_torque_limit_and_time():
    arm = ArmParams.paper(torque_limit=(0.05, 0.02))
    mj, native = MujocoPlant(arm), NativePlant(arm)
    for p in (mj, native):
        p.reset(Q_HANG, (0.1, -0.1), t0=2.0)
    np.testing.assert_array_equal(mj.q, Q_HANG)
    np.testing.assert_array_equal(mj.dq, [0.1, -0.1])
    for k in range(100):
        tau = (1.0 * (-1) ** k, -3.0)
        applied = mj.step(tau)
        np.testing.assert_array_equal(applied, native.step(tau))
        np.testing.assert_array_equal(applied, [0.05 * (-1) ** k, -0.02])
        np.testing.assert_array_equal(mj.data.ctrl, applied)
    assert mj.t == pytest.approx(2.2, abs=1e-12)
    np.testing.assert_allclose(mj.q, native.q, rtol=0, atol=1e-12)


def test_passive_callback_is_restored():
    calls = []

    def other(m, d):
        calls.append(1)

    plant = MujocoPlant(ArmParams.paper())
    plant.reset(Q_HANG)
    for prev in (None, other):
        mujoco.set_mjcb_passive(prev)
        try:
            plant.step((0.1, 0.0))
            assert mujoco.get_mjcb_passive() is prev
        finally:
            mujoco.set_mjcb_passive(None)
    assert calls == []  # another callback is not called for this plant's own model


def test_invalid_options():
    arm = ArmParams.paper()
    for kw in (dict(friction="coulomb"), dict(friction_eval="rk"), dict(dt=0.0), dict(substeps=0),
               dict(friction_eps=0.0), dict(integrator="Verlet")):
        with pytest.raises(ValueError):
            MujocoPlant(arm, **kw)


@pytest.mark.parametrize("integrator", ["RK4", "Euler"])
def test_mujoco_step_time(integrator, record_property):
    t = mujoco_step_time(ArmParams.paper(), t_end=1.0, integrator=integrator)
    report(record_property, f"mujoco_step_time_1s_{integrator}_s", t)
    assert 0.0 < t < 60.0
