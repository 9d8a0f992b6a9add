"""The gain rule (pidac.control.laws.gains) and the linearized loop it uses (.stability):
every designed property checked independently (polynomial roots, the physical M of
reference.naive, a time-domain run of the linear loop against its spectral radius)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from reference.naive import physical_M

from pidac.blocks.esds import ESDSParams, esds_step
from pidac.control.laws.common import LawError
from pidac.control.laws.ctc import CTCParams
from pidac.control.laws.gains import GainRule, paper_arm_gains
from pidac.control.laws.indi import INDIParams
from pidac.control.laws.slotine_li import SlotineLiParams
from pidac.control.laws.stability import tdc_radius
from pidac.control.laws.tdc import TDCParams, tdc_law
from pidac.models.paper_arm import ArmParams

STAGES = [(1500.0, 160.0, 2.0), (1500.0, 150.0, 20.0)]       # Table 2, read as stages
DT = 2e-3


@pytest.fixture(scope="module")
def design():
    arm = ArmParams.paper(rotor_inertia=(5e-4, 5e-4))
    return arm, *paper_arm_gains(arm, DT, STAGES)


def test_bandwidth_is_the_smaller_bound(design):
    _, g, _, _ = design
    w_s = math.sqrt(1500.0 * 150.0 / 20.0)                    # the slower (acceleration) stage
    assert g.omega_D == pytest.approx(w_s / 5.0, rel=1e-12)
    assert g.omega == pytest.approx(min(g.omega_D, g.omega_T), rel=1e-12)
    assert g.omega_i == pytest.approx(g.omega / 5.0, rel=1e-12)


def test_ctc_and_pid_place_the_poles(design):
    _, g, _, _ = design
    c = g.ctc()
    roots = np.sort(np.roots([1.0, c.kd, c.kp, c.ki]).real)
    np.testing.assert_allclose(roots, [-g.omega, -g.omega, -g.omega_i], rtol=1e-5)
    p = g.pid()
    for j, lam in enumerate(g.lam):         # the PID is λ_j times the CTC's acceleration gains
        assert (p.kp[j] / lam, p.kd[j] / lam, p.ki[j] / lam) == pytest.approx((c.kp, c.kd, c.ki), rel=1e-12)


def test_torque_gains_respect_the_sampled_loop_bound(design):
    arm, g, _, _ = design
    phys = dict(dataclasses.asdict(arm), plane="vertical")
    kd = np.diag(g.pid().kd)
    rho = max(np.max(np.linalg.eigvals(np.linalg.solve(physical_M(phys, (0.0, q2), arm.rotor_inertia), kd)).real)
              for q2 in np.linspace(-math.pi, math.pi, 361))
    assert DT * rho <= 2 * (1 - g.margin) + 1e-9
    assert g.sampled_loop()["pid"] == pytest.approx(DT * rho, rel=1e-3)


def test_slotine_li_double_pole_and_adaptation_rate(design):
    arm, g, J, Y = design
    sl = g.slotine_li(J, Y, arm.rotor_inertia)
    kd = np.array(sl.kd)
    np.testing.assert_allclose(kd / np.array(g.lam), g.omega, rtol=1e-12)   # -K_D/λ = -Λ = -ω
    assert sl.lam == pytest.approx(g.omega)
    rate = np.array(sl.gamma) * np.mean(np.sum(Y ** 2 / kd[None, :, None], axis=1), axis=0)
    np.testing.assert_allclose(rate, g.omega_i, rtol=1e-9)
    assert np.all(np.array(sl.lo) <= J) and np.all(J <= np.array(sl.hi))


def test_tdc_and_indi_design_points_are_linearly_stable(design):
    _, g, _, _ = design
    a, b = g.tdc_interval
    assert a < g.tdc_c < b
    kp, kd = g.omega ** 2, 2 * g.omega
    assert tdc_radius(g.tdc_c, kp, kd, STAGES, DT) < 1.0
    assert tdc_radius(a * 0.9, kp, kd, STAGES, DT) > 1.0 and tdc_radius(b * 1.1, kp, kd, STAGES, DT) > 1.0
    assert max(g.indi_radius) < 1.0
    np.testing.assert_allclose(np.array(g.tdc().Mbar), g.tdc_c * np.array(g.M0), rtol=1e-12)


def _linear_tdc_run(c, kp, kd, steps=4000):
    """The loop of .stability in the time domain: unit inertia, ZOH, ESDS twice, TDC."""
    p1, p2 = (ESDSParams(ur2=u, s=s, phi=ph, dt=DT).pack(1) for u, s, ph in STAGES)
    par = TDCParams(kp=kp, kd=kd, Mbar=c)
    pk, st = par.pack(1), par.fresh_state(1)
    th, om = 1e-9, 0.0
    x1, x2 = np.zeros(2), np.zeros(2)
    tp, ve, ae, out, ref = np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros((3, 1))
    peak = []
    for k in range(steps):
        q = np.array([th])
        esds_step(p1, x1, q, ve)
        esds_step(p2, x2, ve, ae)
        tdc_law(pk, st, ref, q, ve, ae, tp, out)
        th, om = th + DT * om + 0.5 * DT * DT * out[0], om + DT * out[0]
        tp[0] = out[0]
        peak.append(abs(th))
    return max(peak[:200]), max(peak[-200:])


def test_spectral_radius_predicts_the_time_domain(design):
    _, g, _, _ = design
    kp, kd = g.omega ** 2, 2 * g.omega
    start, end = _linear_tdc_run(g.tdc_c, kp, kd)
    assert end < 1e-3 * start                      # ρ < 1: decays
    start, end = _linear_tdc_run(0.3, kp, kd)
    assert tdc_radius(0.3, kp, kd, STAGES, DT) > 1.0
    assert end > 1e3 * start                       # ρ > 1: grows (still inside the boundary layer)


@pytest.mark.parametrize("make", [
    lambda: GainRule(margin=1.0), lambda: GainRule(separation=0.5), lambda: GainRule(zeta=float("nan")),
    lambda: CTCParams(dt=0.0), lambda: CTCParams(kp=-1.0).pack(2), lambda: CTCParams(kd=(1, 2, 3)).pack(2),
    lambda: TDCParams(accel_delay=2), lambda: TDCParams(Mbar=np.eye(3)).pack(2),
    lambda: INDIParams(G0=np.zeros((2, 2))).pack(2), lambda: INDIParams(G0=np.eye(2), cutoff_hz=300.0),
    lambda: INDIParams(G0=np.eye(2), estimate="rows"), lambda: INDIParams(G0=np.eye(2), mu=2.5),
    lambda: SlotineLiParams(sigma0=[1.0], gamma=[1.0], lo=[2.0], hi=[3.0]),
    lambda: SlotineLiParams(sigma0=[1.0, 2.0], gamma=[1.0], lo=[0.0], hi=[3.0]),
])
def test_bad_parameters_raise_one_line(make):
    with pytest.raises(LawError) as err:
        make()
    assert "\n" not in str(err.value)
