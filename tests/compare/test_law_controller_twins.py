"""The law controller equals the law kernel's naive twin (tests/reference/baselines_naive.py) on
the inputs it recorded: 1,000 samples of the paper arm's closed loop, every kind.

At each sample the controller's sense phase leaves θ_m, θ̇_e, θ̈_e in its work rows; the twin is
fed those, the reference, τ(k-1) (the torque sent the sample before) and, for CTC and
PD + gravity, M̂, ĥ, ĝ of Eq. 4 transcribed in tests/reference/naive.py (not pidac's model);
for Slotine-Li Y is pidac's regressor (checked against the Christoffel-form truth in
tests/control/test_slotine_li_regressor.py). No torque limit: the sent torque is the law's.
Tolerance 1e-12 relative (INDI: times cond(Ĝ), the agreement two stable solves can have).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from reference.baselines_naive import (
    CTCNaive,
    INDINaive,
    PDGravityNaive,
    SlotineLiNaive,
    TDCNaive,
)
from reference.naive import eq4_h, eq4_J, eq4_M

import pidac
from pidac.control.law_controller import LawController
from pidac.control.layout import W
from pidac.models.slotine_li_regressor import slotine_li_regressor

STEPS = 1000
TOL = 1e-12


def twin(ctl):
    p = ctl.law.params
    if isinstance(ctl.law.packed, tuple) and ctl.kind == "ctc":
        return CTCNaive(p.kp, p.kd, p.ki, p.dt)
    if ctl.kind == "pd-gravity":
        return PDGravityNaive(p.kp, p.kd)
    if ctl.kind == "tdc":
        return TDCNaive(p.kp, p.kd, np.array(p.Mbar), p.accel_delay)
    if ctl.kind == "indi":
        return INDINaive(p.G0, p.kp, p.kd, p.dt, p.cutoff_hz, p.mu, p.eps, p.g_factor, p.adaptive, p.estimate)
    return SlotineLiNaive(p.sigma0, p.gamma, p.lo, p.hi, p.kd, p.lam, p.armature, p.dt)


@pytest.mark.parametrize("name", ["compare-ctc-oracle", "compare-ctc-nominal", "compare-pd-gravity",
                                  "compare-tdc", "compare-indi", "compare-indi-columns", "compare-slotine-li"])
def test_law_controller_equals_the_twin_on_recorded_inputs(name):
    sc = pidac.load_scenario(name)
    ctl = pidac.Controller.from_scenario(sc)
    assert isinstance(ctl, LawController)
    plant = pidac.plants.make_plant(sc)
    arm = sc.arm.runtime()
    J = eq4_J(dataclasses.asdict(arm))          # nominal = true here: no payload change in 2 s
    Ia = np.asarray(arm.rotor_inertia)
    tw = twin(ctl)
    dt = sc.simulation.dt
    worst = 0.0
    tau_prev = np.zeros(2)
    for k in range(STEPS):
        t = k * dt
        ref = ctl.reference(t)
        tau = ctl.step(plant.q, t)
        if ctl.flags & (pidac.Flag.GLITCH | pidac.Flag.NONFINITE_INPUT):
            np.testing.assert_array_equal(tau, tau_prev)   # held; the law did not run
            break                                          # (a diverging loop: TDC, INDI)
        wk = ctl.state.work
        qm, dq, ddq = wk[W.QM].copy(), wk[W.VEL].copy(), wk[W.ACC].copy()
        if ctl.kind == "ctc":
            want = tw.step(ref, qm, dq, eq4_M(J, qm) + np.diag(Ia), eq4_h(J, qm, dq))
        elif ctl.kind == "pd-gravity":
            want = tw.step(ref, qm, dq, eq4_h(J, qm, np.zeros(2)))
        elif ctl.kind in ("tdc", "indi"):
            want = tw.step(ref, qm, dq, ddq, tau_prev)
        else:
            dqr, ddqr = tw.reference(ref, qm, dq)
            want = tw.step(slotine_li_regressor(qm, dq, dqr, ddqr))
        if not np.all(np.isfinite(want)):
            break                                    # TDC / INDI on this loop: see the report
        # two backward-stable solves of Ĝ Δτ = r agree to ~ε·cond(Ĝ), not better
        tol = TOL * (np.linalg.cond(tw.G) if ctl.kind == "indi" else 1.0)
        err = float(np.max(np.abs(tau - want) / np.maximum(1.0, np.abs(want))))
        worst = max(worst, err)
        assert err <= tol, (name, k, tau, want)
        tau_prev = tau.copy()
        plant.step(tau)
        if not np.all(np.isfinite(plant.q)) or np.max(np.abs(plant.q)) > 6.0:
            break
    assert k > 50, f"{name}: the loop ended after {k} samples"
    if ctl.kind == "slotine-li":
        np.testing.assert_allclose(ctl.sigma, tw.sigma, rtol=1e-12, atol=1e-15)
