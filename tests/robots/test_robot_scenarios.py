"""The URDF built-ins: they load, follow the stated gain rule, stay inside the URDF limits, run."""
from __future__ import annotations

import numpy as np
import pytest

import pidac
from pidac.models.urdf_model import UrdfModel
from pidac.analysis.gain_rule import rule_gains
from pidac.sim.scenario import UrdfArm

NAMES = ["ur5-pid", "ur5-pidac", "ur5-pidac-si", "panda-pid", "panda-pidac", "panda-pidac-si",
         "panda-pidac-si-exciting"]


def test_builtins_listed_from_both_folders():
    names = pidac.builtin_names()
    assert set(NAMES) <= set(names)
    assert "fig7-pidac-vertical" in names          # the paper's folder is still read


@pytest.mark.parametrize("name", NAMES)
def test_loads_with_rule_gains_and_payload_at_flange(name):
    sc = pidac.load_scenario(name)
    assert isinstance(sc.arm, UrdfArm)
    model = sc.arm.runtime()
    assert isinstance(model, UrdfModel) and sc.arm.n == model.n == (6 if name.startswith("ur5") else 7)
    assert model.payload_frame == ("tool0" if name.startswith("ur5") else "panda_link8")
    assert model.payload_mass == sc.arm.config().mp and len(sc.payload) == 1
    assert sc.arm.with_payload(sc.payload[0].mp).payload_mass == sc.payload[0].mp
    r = sc.reference
    g = rule_gains(model, q0=r.offset, amplitude=r.amplitude, period=r.period, dt=sc.simulation.dt)
    for k in ("kp", "ki", "kd"):                    # the files hold the rule's values to 4 digits
        np.testing.assert_allclose(getattr(sc.controller, k), getattr(g, k), rtol=5e-4)


def test_gain_rule_is_the_effective_inertia_over_T_rho():
    """On a fixed posture (amplitude 0) the rule is λ_j / (T ρ) with λ_j = 1 / [M⁻¹]_jj and ρ the
    spectral radius of M⁻¹ diag(λ): check on the paper arm's closed-form M (Eq. 6) through its URDF,
    with ρ from the 2x2 characteristic polynomial."""
    sc = pidac.load_scenario("fig7-pidac-vertical")
    arm = sc.arm.runtime()
    q = np.array([0.3, 0.8])
    M = arm.inertia(q) + np.diag(arm.armature)
    lam = 1.0 / np.diag(np.linalg.inv(M))
    A = np.linalg.inv(M) * lam                     # M⁻¹ diag(λ): unit diagonal
    tr, det = np.trace(A), np.linalg.det(A)
    rho = tr / 2 + np.sqrt(tr * tr / 4 - det)
    g = rule_gains(arm, q0=q, amplitude=0.0, period=5.0, dt=0.002)
    assert g.rho == pytest.approx(rho, rel=1e-12) and rho > 1.0
    np.testing.assert_allclose(g.kd, lam / (0.002 * rho), rtol=1e-12)


@pytest.mark.parametrize("name", ["ur5-pid", "panda-pid"])
def test_gain_rule_keeps_the_sampled_derivative_loop_at_half_its_bound(name):
    """T·ρ(M(q)⁻¹ K_d) <= 1 (the bound 2 with a gain margin of 2) over the task, and = 1 at its worst."""
    sc = pidac.load_scenario(name)
    model, r, T = sc.arm.runtime(), sc.reference, sc.simulation.dt
    kd = np.array(sc.controller.kd)
    worst = 0.0
    for t in np.linspace(0.0, r.period, 101):
        q = np.asarray(r.offset) + r.amplitude * np.sin(2 * np.pi * t / r.period)
        M = model.inertia(q) + np.diag(model.armature)
        worst = max(worst, float(np.max(np.abs(np.linalg.eigvals(T * np.linalg.solve(M, np.diag(kd)))))))
    assert worst == pytest.approx(1.0, rel=2e-3)     # the files' 4 digits


# PID has no gravity model: the Panda sags 86 mrad on joint 6 in the first 0.3 s (PID-DAC: about 10)
@pytest.mark.parametrize("name,plant,bound", [("ur5-pidac", "native", 0.05), ("panda-pidac-si", "mujoco", 0.05),
                                              ("panda-pid", "native", 0.15)])
def test_runs_short(name, plant, bound):
    res = pidac.simulate(name, t_end=0.3, plant=plant)
    assert not res.diverged and res.theta.shape == (150, res.n)
    assert np.all(np.isfinite(res.tau))
    assert np.max(np.abs(res.error)) < bound         # tracks from the start (q0 = θ_d(0))


def test_payload_event_reaches_the_plant():
    sc = pidac.load_scenario("panda-pidac").with_(payload=[{"t": 0.1, "mp": 3.0}])
    res = pidac.simulate(sc, t_end=0.2)
    assert res.meta["sigma_true_events"][0][0] == pytest.approx(0.1)
    d = sc.arm.runtime().payload_direction()
    np.testing.assert_allclose(res.sigma_true - res.sigma_true_before, (3.0 - 0.5) * d, atol=1e-9)


def test_robots_report_end_to_end_short(tmp_path):
    """`pidac robots --t-end 0.5`: the section, its margin table from pidac analyze and the
    figures are written (short runs: no payload change reached, no ratio claims)."""
    from pidac.cli import main
    out = tmp_path / "r"
    assert main(["robots", "--out", str(out), "--t-end", "0.5"]) == 0
    text = (out / "robots.md").read_text()
    assert "| ur5-pidac | stable |" in text and "| panda-pidac | stable |" in text
    assert "T·ρ(M⁻¹K_d) <= 1" in text and "exciting phase" in text
    assert (out / "robots_ur5_error.png").stat().st_size > 0 and (out / "robots_panda_error.png").stat().st_size > 0
