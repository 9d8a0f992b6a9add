"""n is free: a 3-joint arm written in the tests runs PID, PID-DAC and PID-DAC+SI through the
library's blocks and loop.

The arm (tests/sim/three_link.py) is a planar chain of point masses in the Jacobian-transpose
form; its naive twin (tests/reference/chain_naive.py) is Newton's laws on every mass. The
controller is pidac.Controller on that model, the loop pidac.sim.loop.run_python.
"""
from __future__ import annotations

import numpy as np
import pytest
from reference.chain_naive import ChainPlant, inverse_dynamics
from three_link import ThreeLink

from pidac.blocks.online_id import IdentificationConfig
from pidac.blocks.reference import ReferenceConfig
from pidac.control.config import ControllerConfig
from pidac.control.controller import Controller
from pidac.sim.faults import FaultConfig, fault_pack
from pidac.sim.loop import new_logs, new_loop_state, run_python

DT = 2e-3
ARM = ThreeLink()


def test_regressor_equals_newton_euler():
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(300):
        arm = ThreeLink(masses=tuple(rng.uniform(0.05, 2.0, 3)), lengths=tuple(rng.uniform(0.05, 0.5, 3)),
                        cv=tuple(rng.uniform(0, 0.01, 3)), cc=tuple(rng.uniform(0, 0.05, 3)),
                        payload=float(rng.uniform(0, 0.5)))
        q, dq, ddq = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3), rng.uniform(-20, 20, 3)
        tau = inverse_dynamics(q, dq, ddq, arm.masses_now, arm.lengths, arm.cv, arm.cc, arm.g)
        got = arm.regressor(q, dq, ddq) @ arm.params()
        worst = max(worst, np.max(np.abs(got - tau)) / max(1.0, np.max(np.abs(tau))))
        np.testing.assert_allclose(arm.inertia(q) @ ddq + arm.bias(q, dq), tau, rtol=0, atol=1e-12 * max(1, abs(tau).max()))
    assert worst < 1e-12


def _run(cfg, ref, t_end, arm=ARM):
    ctl = Controller(cfg, arm, dt=DT, reference=ref)
    plant = ChainPlant(arm, dt=DT, substeps=2, friction_eps=1e-2)
    n_samples = int(round(t_end / DT))
    L = new_loop_state(3, np.zeros(3))
    logs = new_logs(n_samples, 1, 3, 9, True)
    fp, rnd = fault_pack(FaultConfig(), n_samples, 3, 0)
    done, div = run_python(plant, ctl, L, fp, rnd, [], 0, n_samples, DT, 6.28, 1, logs)
    return ctl, logs, done, div


def _gains(kind, **kw):
    # one stated rule: T·Kd/λ_min(M + Ia) = 1 (half the sampled-loop bound), Kp = 4 Kd, Ki = Kd / 2
    lam = min(np.linalg.eigvalsh(ARM.inertia(q) + np.diag(ARM.armature)).min()
              for q in np.random.default_rng(0).uniform(-np.pi, np.pi, (300, 3)))
    kd = lam / DT
    return ControllerConfig(kind=kind, kp=(4 * kd,) * 3, ki=(0.5 * kd,) * 3, kd=(kd,) * 3, **kw)


@pytest.fixture(scope="module")
def tracking():
    ref = ReferenceConfig(amplitude=0.5)
    out = {}
    for name, cfg in [("pid", _gains("pid")), ("pidac", _gains("pidac")),
                      ("pidac-si", _gains("pidac", mass_matrix="estimate",
                                          identification=IdentificationConfig(enabled=True)))]:
        ctl, logs, done, div = _run(cfg, ref, 3.0)
        e = logs.qd[:done] - logs.q[:done]
        out[name] = (div, np.sqrt(np.mean(e[done // 2:] ** 2, axis=0)), ctl)
    return out


def test_every_controller_is_stable_on_three_joints(tracking):
    for name, (div, rms, _) in tracking.items():
        assert not div, name
        assert np.all(np.isfinite(rms)), name


def test_pidac_tracks_far_better_than_pid_under_gravity(tracking):
    rms_pid, rms_dac, rms_si = tracking["pid"][1], tracking["pidac"][1], tracking["pidac-si"][1]
    assert np.all(rms_dac < 0.03), rms_dac              # rad, second half of a 0.5 rad sine
    assert rms_pid[0] > 10 * rms_dac[0], (rms_pid, rms_dac)
    assert np.all(rms_si < 0.03), rms_si
    assert tracking["pidac-si"][2].n_updates > 1000


def test_identification_converges_on_an_exciting_trajectory():
    ref = ReferenceConfig(amplitude=0.0, identification_phase=4.0, multisine_amplitude=0.4)
    cfg = _gains("pidac", identification=IdentificationConfig(enabled=True, signals="svf", sigma0="nominal",
                                                             warmup=0.3))
    arm = ARM.with_payload(0.15)          # the controller's model assumes no payload
    cfg_model = cfg
    ctl = Controller(cfg_model, ARM, dt=DT, reference=ref)
    plant = ChainPlant(arm, dt=DT, substeps=2, friction_eps=1e-2)
    n_samples = int(round(3.5 / DT))
    L = new_loop_state(3, np.zeros(3))
    logs = new_logs(n_samples, 1, 3, 9, True)
    fp, rnd = fault_pack(FaultConfig(), n_samples, 3, 0)
    done, div = run_python(plant, ctl, L, fp, rnd, [], 0, n_samples, DT, 6.28, 1, logs)
    assert not div
    truth = arm.params()[:3]
    start = ARM.params()[:3]
    err = np.abs(ctl.sigma[:3] - truth) / truth
    assert np.all(err < 0.03), (ctl.sigma[:3], truth)
    assert np.abs(start[2] - truth[2]) / truth[2] > 0.3     # it had something to learn
