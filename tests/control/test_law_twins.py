"""Each compiled law equals its naive twin (tests/reference/baselines_naive.py, written without
pidac) to 1e-12 over 1,000 steps of random inputs, for 2 and 3 joints."""
from __future__ import annotations

import numpy as np
import pytest
from reference.baselines_naive import (
    CTCNaive,
    INDINaive,
    PDGravityNaive,
    SlotineLiNaive,
    TDCNaive,
)

from pidac.control.laws.ctc import CTC, CTCParams
from pidac.control.laws.indi import INDI, INDIParams
from pidac.control.laws.pd_gravity import PDGravity, PDGravityParams
from pidac.control.laws.slotine_li import SlotineLi, SlotineLiParams
from pidac.control.laws.tdc import TDC, TDCParams

STEPS = 1000
TOL = 1e-12


def assert_close(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    err = np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))
    assert err <= TOL, f"{what}: {err:.3e}"
    return err


def spd(rng, n):
    A = rng.standard_normal((n, n))
    return A @ A.T + n * np.eye(n)


def inputs(rng, n):
    return rng.standard_normal((3, n)), rng.standard_normal(n), rng.standard_normal(n)


@pytest.mark.parametrize("n", [2, 3])
def test_ctc_equals_twin(n):
    rng = np.random.default_rng(n)
    kp, kd, ki = rng.uniform(0, 500, n), rng.uniform(0, 50, n), rng.uniform(0, 2000, n)
    law, twin = CTC(CTCParams(kp=tuple(kp), kd=tuple(kd), ki=tuple(ki), dt=2e-3), n), CTCNaive(kp, kd, ki, 2e-3)
    for _ in range(STEPS):
        ref, qm, dq = inputs(rng, n)
        M, h = spd(rng, n), rng.standard_normal(n)
        assert_close(law.step(ref, qm, dq, M, h), twin.step(ref, qm, dq, M, h), "CTC τ")
    assert_close(law.state.I, twin.I, "CTC ∫e")


@pytest.mark.parametrize("n", [2, 3])
def test_pd_gravity_equals_twin(n):
    rng = np.random.default_rng(10 + n)
    kp, kd = rng.uniform(0, 20, n), rng.uniform(0, 2, n)
    law, twin = PDGravity(PDGravityParams(kp=tuple(kp), kd=tuple(kd)), n), PDGravityNaive(kp, kd)
    for _ in range(STEPS):
        ref, qm, dq = inputs(rng, n)
        g = rng.standard_normal(n)
        assert_close(law.step(ref, qm, dq, g), twin.step(ref, qm, dq, g), "PD+g τ")


@pytest.mark.parametrize("n,delay", [(2, 0), (2, 1), (3, 0)])
def test_tdc_equals_twin(n, delay):
    rng = np.random.default_rng(20 + n + delay)
    kp, kd, Mbar = rng.uniform(0, 500, n), rng.uniform(0, 50, n), spd(rng, n) * 1e-3
    law = TDC(TDCParams(kp=tuple(kp), kd=tuple(kd), Mbar=Mbar, accel_delay=delay), n)
    twin = TDCNaive(kp, kd, Mbar, delay)
    for _ in range(STEPS):
        ref, qm, dq = inputs(rng, n)
        ddq, tp = rng.standard_normal(n) * 10, rng.standard_normal(n)
        assert_close(law.step(ref, qm, dq, ddq, tp), twin.step(ref, qm, dq, ddq, tp), "TDC τ")


def _g0(rng, n):
    d = rng.uniform(50, 500, n)
    G0 = np.diag(d)
    for i in range(n):
        for j in range(n):
            if i != j:   # small enough that no clamped Ĝ is singular: the twin has no reset
                G0[i, j] = rng.uniform(-1, 1) * min(d) / (8 * (n - 1))
    return G0


@pytest.mark.parametrize("n,estimate", [(2, "elements"), (2, "columns"), (3, "elements"), (3, "columns")])
def test_indi_equals_twin(n, estimate):
    rng = np.random.default_rng(30 + n + len(estimate))
    G0 = _g0(rng, n)
    kp, kd = rng.uniform(0, 500, n), rng.uniform(0, 50, n)
    par = INDIParams(G0=G0, kp=tuple(kp), kd=tuple(kd), dt=2e-3, cutoff_hz=5.0, mu=0.05, eps=1e-4,
                     g_factor=2.0, estimate=estimate)
    law = INDI(par, n)
    twin = INDINaive(G0, kp, kd, 2e-3, 5.0, 0.05, 1e-4, 2.0, True, estimate)
    clamped = 0
    for _ in range(STEPS):
        ref, qm, dq = inputs(rng, n)
        ddq, tp = rng.standard_normal(n) * 10, rng.standard_normal(n)
        assert_close(law.step(ref, qm, dq, ddq, tp), twin.step(ref, qm, dq, ddq, tp), "INDI τ")
        assert_close(law.state.G, twin.G, "INDI Ĝ")
        assert law.flags == twin.flags == 0
        clamped += int(np.any(np.isclose(law.state.G, law.p.lo) | np.isclose(law.state.G, law.p.hi)))
    assert clamped > 0, "the clamp was never exercised"


@pytest.mark.parametrize("n,p", [(2, 9), (3, 5)])
def test_slotine_li_equals_twin(n, p):
    rng = np.random.default_rng(40 + n)
    s0 = rng.uniform(0.5, 2.0, p)
    gamma, lo, hi = rng.uniform(0, 5, p), s0 * 0.7, s0 * 1.5
    kd, lam, ia = rng.uniform(0, 2, n), rng.uniform(1, 30, n), rng.uniform(0, 1e-3, n)
    law = SlotineLi(SlotineLiParams(sigma0=s0, gamma=gamma, lo=lo, hi=hi, kd=tuple(kd), lam=tuple(lam),
                                    armature=tuple(ia), dt=2e-3), n)
    twin = SlotineLiNaive(s0, gamma, lo, hi, kd, lam, ia, 2e-3)
    projected = 0
    for _ in range(STEPS):
        ref, qm, dq = inputs(rng, n)
        for a, b in zip(law.reference(ref, qm, dq), twin.reference(ref, qm, dq)):
            assert_close(a, b, "Slotine-Li θ̇_r, θ̈_r")
        Y = rng.standard_normal((n, p))
        assert_close(law.step(Y), twin.step(Y), "Slotine-Li τ")
        assert_close(law.sigma, twin.sigma, "Slotine-Li σ̂")
        assert bool(law.flags & 1) == twin.projected
        projected += twin.projected
    assert 0 < projected < STEPS, "the projection was never (or always) active"
