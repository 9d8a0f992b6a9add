"""The compiled URDF loop (pidac.sim.loop_model) against the Python loop running the same
compiled plant and controller sample: the same log, bit for bit, through a payload change."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("casadi")

import pidac.sim.simulate as simmod  # noqa: E402
from pidac.codegen.build import find_compiler  # noqa: E402
from pidac.sim.scenario import load_scenario  # noqa: E402

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def test_compiled_urdf_loop_equals_python_loop_on_the_compiled_plant(monkeypatch):
    from pidac.plants.compiled_urdf import CompiledUrdfPlant
    from pidac.sim.setup import setup_run
    sc = load_scenario("ur5-pidac-si").with_(simulation={"t_end": 0.8}, payload=[{"t": 0.5, "mp": 3.0}])
    run = setup_run(sc)
    ex = simmod.Execution(run, stride=1, log_sigma=True)
    assert ex.model_loop is not None                      # the compiled loop runs
    ex.advance(run.n_samples)
    fast = ex.result()

    def plant(scenario, **_):
        s, arm = scenario.simulation, scenario.arm.runtime()
        p = CompiledUrdfPlant(arm, dt=s.dt, substeps=s.substeps, friction=s.friction, friction_eps=s.friction_eps)
        p.reset(s.initial_angle)
        return p
    monkeypatch.setattr(simmod, "make_plant", plant)
    slow = simmod.simulate(sc, log_stride=1, observers=(lambda *a: None,))   # an observer: the Python loop
    for name in ("theta", "theta_d", "tau", "flags", "sigma_hat"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
    assert not np.array_equal(fast.sigma_hat[0], fast.sigma_hat[-1])   # the identifier ran


def test_compiled_false_keeps_the_python_path():
    from pidac.sim.setup import setup_run
    sc = load_scenario("ur5-pidac-si").with_(simulation={"t_end": 0.02})
    run = setup_run(sc, compiled=False)
    ex = simmod.Execution(run, stride=1, log_sigma=True)
    assert ex.model_loop is None and not run.controller.compiled
    assert type(ex.plant).__name__ == "PinocchioPlant"
