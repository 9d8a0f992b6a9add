"""The MuJoCo plant in the closed loop: cross-check and the experiment scenarios (issue 4)."""
import numpy as np
import pytest

import pidac
from pidac.sim.scenario import load_scenario

pytest.importorskip("mujoco")


def test_closed_loop_native_and_mujoco_agree():
    """Same controller, same friction model (tanh evaluated in every RK4 stage on both plants).

    Open loop the two plants agree to roundoff (tests/test_mujoco_plant.py). In the loop the
    controller sees encoder-quantized angles, so the torques stay identical unless a difference
    crosses a quantization level; the bound 1e-6 rad is 1/1500 of one encoder count (1.57 mrad)
    and far above the roundoff that accumulates in 3 s.
    """
    sc = load_scenario("fig8-pidac-si-vertical")
    rn = pidac.simulate(sc, t_end=3.0)
    rm = pidac.simulate(sc, t_end=3.0, plant="mujoco")
    assert np.max(np.abs(rn.theta - rm.theta)) < 1e-6
    assert np.max(np.abs(rn.tau - rm.tau)) < 1e-6
    np.testing.assert_allclose(rn.sigma_hat[-1], rm.sigma_hat[-1], rtol=1e-6, atol=1e-9)


def test_frictionloss_changes_the_run_measurably_but_boundedly():
    sc = load_scenario("fig7-pidac-vertical")
    rt = pidac.simulate(sc, t_end=3.0, plant="mujoco")
    rf = pidac.simulate(sc.with_(simulation={"plant": "mujoco", "friction": "frictionloss"}), t_end=3.0)
    d = np.max(np.abs(rt.theta - rf.theta))
    assert not rf.diverged
    assert 1e-6 < d < 0.05      # dry friction as a soft constraint is not sign(): visible, bounded


def test_experiment_scenarios_run_on_mujoco_and_flag_saturation():
    for name in ("fig9-exp-pid", "fig10-exp-pidac", "fig11-exp-pidac-si"):
        sc = load_scenario(name)
        assert sc.simulation.plant == "mujoco" and sc.payload[0].t == 10.0
        assert sc.payload[0].mp == pytest.approx(sc.arm.mp + 0.150)
        r = pidac.simulate(sc, t_end=1.0)
        assert not r.diverged
        assert np.all(np.abs(r.tau) <= np.array(sc.arm.torque_limit) + 1e-12)


def test_frictionloss_on_native_plant_is_a_clear_error():
    from pidac.sim.scenario import ScenarioError
    with pytest.raises(ScenarioError, match="frictionloss"):
        pidac.simulate("fig10-exp-pidac", plant="native", t_end=0.1)
