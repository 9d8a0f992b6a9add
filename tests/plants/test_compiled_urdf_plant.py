"""The compiled URDF plant (generated ABA, pidac.plants.compiled_urdf) against Pinocchio's ABA
on random states, and in open loop against the Pinocchio plant and the MuJoCo plant (its own
URDF parser and dynamics), with the arms of test_urdf_plants (payload with inertia, rotor
inertia, locked joints)."""
from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")
pytest.importorskip("casadi")

from pidac.codegen.build import find_compiler  # noqa: E402
from pidac.plants.mujoco_urdf import MujocoUrdfPlant  # noqa: E402
from pidac.plants.pinocchio import PinocchioPlant  # noqa: E402
from test_urdf_plants import ARMS, rel, torques  # noqa: E402

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm(request):
    return ARMS[request.param]()


def test_generated_aba_equals_pinocchio_aba_on_random_states(arm):
    from pidac.codegen.library import plant_library_for
    lib = plant_library_for(arm)
    pm = arm.pinocchio_model()
    data = pm.createData()
    rng = np.random.default_rng(4)
    worst = 0.0
    mp = np.array([arm.payload_mass])
    for _ in range(1000):
        q, v, tau = rng.uniform(-np.pi, np.pi, arm.n), rng.normal(0, 2, arm.n), rng.normal(0, 5, arm.n)
        a = lib.call("fd", np.r_[q, v], tau, mp).ravel()
        worst = max(worst, rel(a, pin.aba(pm, data, q, v, tau)))
    print(f"generated ABA vs Pinocchio: {worst:.1e} relative")
    assert worst < 1e-10


@pytest.mark.parametrize("friction", ["tanh", "none"])
def test_open_loop_compiled_plant_equals_pinocchio_and_mujoco(arm, friction):
    from pidac.plants.compiled_urdf import CompiledUrdfPlant
    q0 = np.full(arm.n, 0.3)
    plants = [CompiledUrdfPlant(arm, friction=friction), PinocchioPlant(arm, friction=friction),
              MujocoUrdfPlant(arm, friction=friction)]
    for p in plants:
        p.reset(q0)
    for tau in torques(arm, q0, 250 if arm.n > 2 else 500):
        a, b, c = (p.step(tau) for p in plants)
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    moved = np.max(np.abs(plants[0].q - q0))
    for other, qtol, vtol in ((plants[1], 1e-11, 1e-10), (plants[2], 1e-9, 1e-8)):
        q_err = np.max(np.abs(plants[0].q - other.q))
        dq_err = np.max(np.abs(plants[0].dq - other.dq))
        print(f"compiled vs {type(other).__name__} ({friction}): |Δq| {q_err:.1e}, |Δq̇| {dq_err:.1e}")
        assert moved > 0.01 and q_err < qtol and dq_err < vtol


def test_payload_change_equals_a_plant_built_with_it(arm):
    from pidac.plants.compiled_urdf import CompiledUrdfPlant
    if arm.payload_frame is None:
        pytest.skip("no payload frame")
    q0 = np.full(arm.n, -0.2)
    changed, built = CompiledUrdfPlant(arm), CompiledUrdfPlant(arm.with_payload(arm.payload_mass + 1.5))
    changed.set_payload(arm.payload_mass + 1.5)
    for p in (changed, built):
        p.reset(q0)
    for tau in torques(arm, q0, 100):
        changed.step(tau)
        built.step(tau)
    np.testing.assert_array_equal(changed.q, built.q)
    np.testing.assert_array_equal(changed.dq, built.dq)


def test_make_plant_gives_the_compiled_plant_for_native_urdf_scenarios():
    import pidac
    from pidac.plants.compiled_urdf import CompiledUrdfPlant
    assert isinstance(pidac.plants.make_plant("ur5-pidac-si"), CompiledUrdfPlant)
    assert isinstance(pidac.plants.make_plant("ur5-pidac-si", compiled=False), PinocchioPlant)
