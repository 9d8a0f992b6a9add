"""The URDF plants against each other and against independent truth.

* MuJoCo (its own URDF parser, CRB and RNE) vs Pinocchio: M and the bias forces to 1e-10
  relative on random states, for the paper arm, the UR5 (rotor inertia, a payload with inertia,
  a joint locked at 0.7 rad) and the Panda (fingers locked at 0.02 m);
* open loop under the same torques (both RK4 at 0.1 ms): MuJoCo vs the Pinocchio plant, and
  the Pinocchio plant on the paper arm's URDF vs the paper arm's native plant (Eq. 4-6, a
  different implementation of the same ODE);
* a payload changed at run time == the plant built with that payload;
* energy: without friction or torque the Pinocchio plant conserves ½q̇ᵀMq̇ + U to RK4 accuracy.
"""
from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from pidac.models.paper_arm import ArmParams  # noqa: E402
from pidac.models.robots import robot  # noqa: E402
from pidac.plants.mujoco_urdf import MujocoUrdfPlant  # noqa: E402
from pidac.plants.native import NativePlant  # noqa: E402
from pidac.plants.pinocchio import PinocchioPlant  # noqa: E402

ARMS = {
    "paper": lambda: robot("paper"),
    "ur5": lambda: robot("ur5", payload_mass=1.2, armature=[0.05, 0.05, 0.04, 0.01, 0.01],
                         payload_inertia=(2e-3, 3e-3, 4e-3), locked_joints={"wrist_3_joint": 0.7}),
    "panda": lambda: robot("panda", payload_mass=0.6,
                           locked_joints={"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}),
}


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request):
    return ARMS[request.param]()


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / (np.max(np.abs(b)) + 1e-300))


def test_mujoco_mass_matrix_and_bias_match_pinocchio(arm):
    mj = MujocoUrdfPlant(arm)
    n, sig = arm.n, arm.standard_params()
    fc = sig[11 * n:12 * n]
    rng = np.random.default_rng(0)
    worst_M = worst_h = 0.0
    for _ in range(20):
        q, dq = rng.uniform(-np.pi, np.pi, n), rng.normal(0, 2, n)
        worst_M = max(worst_M, rel(mj.mass_matrix(q), arm.inertia(q) + np.diag(arm.armature)))
        worst_h = max(worst_h, rel(mj.bias_forces(q, dq), arm.bias(q, dq) - fc * np.sign(dq)))
    print(f"MuJoCo vs Pinocchio: M {worst_M:.1e}, h {worst_h:.1e} relative")
    assert worst_M < 1e-10 and worst_h < 1e-10


def torques(arm, q0, steps, dt=2e-3):
    """Gravity at q0 plus a few sines of 10 % of it: the arm moves but stays bounded for 1 s."""
    g0 = arm.gravity(q0)
    amp = 0.1 * max(float(np.abs(g0).max()), 0.05)
    k = np.arange(1, arm.n + 1)
    return [g0 + amp * np.sin(2 * np.pi * (0.7 * k) * i * dt + k) for i in range(steps)]


@pytest.mark.parametrize("friction", ["tanh", "sign", "none"])
def test_open_loop_mujoco_equals_pinocchio_plant(arm, friction):
    if friction == "sign" and arm.n > 2:
        pytest.skip("the arms of example-robot-data have no Coulomb friction: same as none")
    q0 = np.full(arm.n, 0.3)
    plants = [PinocchioPlant(arm, friction=friction), MujocoUrdfPlant(arm, friction=friction)]
    for p in plants:
        p.reset(q0)
    for tau in torques(arm, q0, 250 if arm.n > 2 else 500):
        a, b = (p.step(tau) for p in plants)
        np.testing.assert_array_equal(a, b)
    dq_err = np.max(np.abs(plants[0].dq - plants[1].dq))
    q_err = np.max(np.abs(plants[0].q - plants[1].q))
    moved = np.max(np.abs(plants[0].q - q0))
    print(f"open loop {friction}: |Δq| {q_err:.1e} rad, |Δq̇| {dq_err:.1e} rad/s (moved {moved:.2f} rad)")
    assert moved > 0.01 and q_err < 1e-9 and dq_err < 1e-8


@pytest.mark.parametrize("friction", ["tanh", "sign"])
def test_paper_urdf_plant_equals_native_plant(friction):
    urdf_arm = robot("paper")
    plants = [PinocchioPlant(urdf_arm, friction=friction), NativePlant(ArmParams.paper(), friction=friction)]
    q0 = np.array([-1.2, 0.4])
    for p in plants:
        p.reset(q0, np.zeros(2))
    for tau in torques(urdf_arm, q0, 1000):
        for p in plants:
            p.step(tau)
    err = np.max(np.abs(plants[0].q - plants[1].q))
    print(f"paper arm, Pinocchio plant vs native plant ({friction}), 2 s: {err:.1e} rad")
    assert err < 1e-9


def test_payload_change_at_run_time(arm):
    q0 = np.full(arm.n, -0.2)
    heavy = arm.with_payload(arm.payload_mass + 1.5)
    changed = [PinocchioPlant(arm), MujocoUrdfPlant(arm)]
    built = [PinocchioPlant(heavy), MujocoUrdfPlant(heavy)]
    for p in changed:
        p.set_payload(heavy.payload_mass)
        assert p.true_model.payload_mass == heavy.payload_mass
    for p in changed + built:
        p.reset(q0)
    for tau in torques(heavy, q0, 100):
        for p in changed + built:
            p.step(tau)
    assert np.max(np.abs(changed[0].q - built[0].q)) == 0.0
    assert np.max(np.abs(changed[1].q - built[1].q)) < 1e-13
    assert np.max(np.abs(changed[1].q - changed[0].q)) < 1e-10
    q = np.linspace(-1, 1, arm.n)
    assert rel(changed[1].mass_matrix(q), heavy.inertia(q) + np.diag(heavy.armature)) < 1e-10


def test_energy_conserved_without_friction_and_torque():
    m = robot("ur5", payload_mass=0.5)         # the UR5's URDF has no damping
    assert np.all(m.standard_params()[60:72] == 0)
    p = PinocchioPlant(m, friction="none")
    pm = m.pinocchio_model()
    d = pm.createData()

    def energy(q, v):
        return 0.5 * v @ pin.crba(pm, d, q) @ v + pin.computePotentialEnergy(pm, d, q)

    p.reset(np.array([0.1, -1.0, 1.2, 0.3, -0.5, 0.2]), np.array([0.5, -0.3, 0.2, 1.0, -1.0, 0.5]))
    e0 = energy(p.q, p.dq)
    for _ in range(100):
        p.step(np.zeros(6))
    drift = abs(energy(p.q, p.dq) - e0) / abs(e0)
    print(f"energy drift over 0.2 s: {drift:.1e} relative")
    assert drift < 1e-9


def test_interface_and_limits():
    m = robot("panda")
    p = PinocchioPlant(m)
    p.reset(np.zeros(7))
    applied = p.step(np.full(7, 500.0))
    np.testing.assert_array_equal(applied, m.effort_limit)
    assert p.t == pytest.approx(2e-3) and p.n == 7 and p.dt == 2e-3
    q = p.q
    q[:] = 9.0
    assert np.all(p.q != 9.0)                   # copies
    mj = MujocoUrdfPlant(m, torque_limit=False)
    mj.reset(np.zeros(7))
    np.testing.assert_array_equal(mj.step(np.full(7, 500.0)), np.full(7, 500.0))
    for bad in ({"dt": 0.0}, {"substeps": 0}, {"friction": "viscous"}, {"friction_eps": -1.0}):
        with pytest.raises(ValueError):
            PinocchioPlant(m, **bad)
    with pytest.raises(ValueError, match="shape"):
        p.step(np.zeros(6))


def test_make_urdf_plant_by_name():
    from pidac.plants.urdf import make_urdf_plant
    m = robot("paper")
    assert isinstance(make_urdf_plant(m, "native", substeps=10), PinocchioPlant)
    mj = make_urdf_plant(m, "mujoco", dt=1e-3)
    assert isinstance(mj, MujocoUrdfPlant) and mj.dt == 1e-3
    with pytest.raises(ValueError, match="unknown plant 'ode'"):
        make_urdf_plant(m, "ode")
    with pytest.raises(ValueError, match="non-finite"):
        m.project(np.full(m.base.rank, np.nan))


def test_mujoco_dry_friction_only_in_frictionloss_mode():
    m = robot("paper")
    fc = m.params()[m.friction_index[:, 1]]
    assert np.all(fc > 0)
    np.testing.assert_array_equal(MujocoUrdfPlant(m, friction="frictionloss").model.dof_frictionloss, fc)
    np.testing.assert_array_equal(MujocoUrdfPlant(m, friction="tanh").model.dof_frictionloss, 0.0)
    np.testing.assert_array_equal(MujocoUrdfPlant(m).model.dof_damping, m.params()[m.friction_index[:, 0]])
