"""The linear loop's pieces against independent truth: the compiled controller and ESDS
kernels stepped with small signals, the naive Euler ESDS matrices, the RK4 plant, and
python-control's own closed loop."""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from reference.naive import esds_linear_matrices

import pidac
from pidac.analysis.access import loop_spec
from pidac.analysis.controller_lin import controller_matrices
from pidac.analysis.esds_lin import esds_sample, stage_matrices
from pidac.analysis.loop import sampled_loop
from pidac.analysis.plant_lin import discrete_plant, reference_point
from pidac.blocks.esds import ESDSParams, esds_step

warnings.filterwarnings("ignore", category=RuntimeWarning)
T = 2e-3


@pytest.mark.parametrize("method", ["euler", "semi-implicit"])
@pytest.mark.parametrize("substeps", [1, 3])
def test_esds_matrices_replay_the_kernel_in_its_linear_region(method, substeps):
    rng = np.random.default_rng(3)
    p = ESDSParams(ur2=(1500.0, 900.0), s=(160.0, 90.0), phi=(2.0, 20.0), dt=T, substeps=substeps,
                   method=method).pack(2)
    from pidac.analysis.access import ESDSStage
    st = ESDSStage((1500.0, 900.0), (160.0, 90.0), (2.0, 20.0), method, substeps)
    A, B, Co, Do, Cs, Ds = stage_matrices(st, T, 2)
    x, xl, out = np.zeros(4), np.zeros(4), np.zeros(2)
    for _ in range(400):
        y = 1e-6 * rng.normal(size=2)
        sig = Cs @ xl + Ds @ y
        assert np.max(np.abs(sig)) < 1.0            # stayed in the boundary layer
        ref_out = Co @ xl + Do @ y
        xl = A @ xl + B @ y
        esds_step(p, x, y, out)
        np.testing.assert_allclose(x, xl, rtol=0, atol=1e-15)
        np.testing.assert_allclose(out, ref_out, rtol=0, atol=1e-15)


def test_euler_esds_matches_the_naive_lifted_recursion():
    for sub in (1, 2, 5):
        Ad, Bd = esds_sample(1500.0, 150.0, 20.0, T, sub, "euler")
        An, Bn = esds_linear_matrices(1500.0, 150.0, 20.0, T, sub)
        np.testing.assert_allclose(Ad, An, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(Bd, Bn, rtol=1e-14, atol=1e-14)


READINGS = [{}, {"memory": "prefilter"}, {"memory": "dac"}, {"lpf_position": "whole"},
            {"lpf_position": "none", "memory": "dac"}, {"esds_method": "semi-implicit", "esds_substeps": 3},
            {"kind": "pid"}, {"kind": "pid", "lpf_position": "whole"}, {"integral": "sum"}, {"esds": "joint"}]


@pytest.mark.parametrize("over", READINGS, ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()) or "default")
def test_controller_matrices_replay_the_compiled_controller(over):
    """Small inputs, ideal encoder, θ2 held (M̂ constant): the linear map is the controller."""
    sc = pidac.load_scenario("fig7-pidac-vertical").with_(controller={"encoder_resolution": 0.0, **over})
    spec = loop_spec(sc)
    ctl = pidac.Controller.from_scenario(sc)
    rng = np.random.default_rng(1)
    q0 = np.array([0.1, 0.3])
    c = controller_matrices(spec, spec.model_M(q0))
    x = np.zeros(c.A.shape[0])
    N = 300
    qm = q0 + 1e-5 * np.cumsum(rng.normal(size=(N, 2)), axis=0)
    qm[:, 1] = q0[1]
    ref = np.zeros((N, 3, 2))
    ref[:, 0] = q0 + 1e-5 * rng.normal(size=(N, 2))
    ref[:, 1] = 1e-4 * rng.normal(size=(N, 2))
    ref[:, 2] = 1e-3 * rng.normal(size=(N, 2))
    x[0:2] = qm[0]                                 # the ESDS starts at the first reading
    worst, scale = 0.0, 0.0
    for k in range(N):
        tau = np.zeros(2)
        ctl.step_with_reference(qm[k].copy(), k * T, np.ascontiguousarray(ref[k]), tau)
        w = np.concatenate([qm[k], ref[k, 0], ref[k, 1], spec.model_M(qm[k]) @ ref[k, 2]])
        tau_l = c.C @ x + c.D @ w
        x = c.A @ x + c.B @ w
        worst, scale = max(worst, np.max(np.abs(tau - tau_l))), max(scale, np.max(np.abs(tau)))
    assert worst < 1e-10 * max(scale, 1e-3)


def test_discrete_plant_matches_the_rk4_plant_for_small_torques():
    sc = pidac.load_scenario("fig7-pidac-vertical").with_(simulation={"friction": "none"})
    spec = loop_spec(sc)
    t = 0.6
    q, dq, ddq = reference_point(spec, t)
    P = discrete_plant(spec, t)
    tau0 = spec.need(q, dq, ddq)                   # friction "none": the exact need
    plant = pidac.plants.make_plant(sc)
    dtau = np.array([2e-4, -1e-4])
    runs = []
    for d in (0.0, 1.0):
        plant.reset(q.copy(), dq.copy())
        traj = []
        for _ in range(5):
            plant.step(tau0 + d * dtau)
            traj.append(np.concatenate([plant.q, plant.dq]))
        runs.append(np.array(traj))
    delta = runs[1] - runs[0]
    x = np.zeros(4)
    A, B = np.asarray(P.A), np.asarray(P.B)
    pred = []
    for _ in range(5):
        x = A @ x + B @ dtau
        pred.append(x.copy())
    np.testing.assert_allclose(delta, np.array(pred), rtol=2e-3, atol=1e-12)


@pytest.mark.parametrize("delay", [0, 2])
def test_assembled_closed_loop_poles_equal_python_control_feedback(delay):
    import control
    spec = loop_spec(pidac.load_scenario("fig7-pidac-vertical"), delay=delay)
    lp = sampled_loop(spec, 0.0)
    fb = control.feedback(lp.K, control.series(lp.Dl, lp.P), sign=+1)
    p1 = np.sort_complex(lp.poles)
    p2 = np.sort_complex(np.asarray(control.poles(fb)))
    assert p1.shape == p2.shape
    np.testing.assert_allclose(p1, p2, atol=1e-9)
