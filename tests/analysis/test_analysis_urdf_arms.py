"""The linear analysis on URDF arms (n joints, through the RobotModel protocol)."""
from __future__ import annotations

import math
from itertools import permutations

import numpy as np
import pytest

import pidac
from pidac.analysis import analyze
from pidac.analysis.access import loop_spec
from pidac.analysis.margins import loci
from pidac.analysis.plant_lin import reference_point


def test_loci_continuation_is_the_best_permutation():
    """The assignment solver picks the permutation a search over all n! would pick."""
    rng = np.random.default_rng(0)
    L = np.cumsum(0.05 * (rng.normal(size=(60, 4, 4)) + 1j * rng.normal(size=(60, 4, 4))), axis=0)
    L += np.eye(4) * np.arange(4)
    ref = np.linalg.eigvals(L)
    perms = [list(p) for p in permutations(range(4))]
    for i in range(1, len(ref)):
        ref[i] = ref[i, min(perms, key=lambda p: np.sum(np.abs(ref[i, p] - ref[i - 1])))]
    np.testing.assert_array_equal(loci(L), ref)


def test_spec_of_a_urdf_arm_uses_the_model_and_the_task_sine():
    sc = pidac.load_scenario("panda-pidac")
    spec = loop_spec(sc)
    model = sc.arm.runtime()
    assert spec.n == 7 and len(spec.esds1.ur2) == 7
    q, dq, ddq = reference_point(spec, 1.3)
    w = 2 * math.pi / sc.reference.period
    np.testing.assert_allclose(q, np.array(sc.reference.offset) + sc.reference.amplitude * math.sin(w * 1.3))
    np.testing.assert_allclose(spec.plant_M(q), model.inertia(q) + np.diag(model.armature), rtol=1e-12)
    # h without Coulomb: rnea at q̈ = 0 plus viscous friction only
    v = np.full(7, 0.3)
    h = model.bias(q, v) - np.asarray(model.pinocchio_model().friction) * np.sign(v)
    np.testing.assert_allclose(spec.plant_h(q, v), h, rtol=1e-9, atol=1e-9)


def test_spec_reference_is_the_controllers_task_sine_with_phase_after_the_identification_phase():
    """θ_d of the spec equals the controller's own reference (per-joint phase, the task started
    after panda-pidac-si-exciting's 6 s identification phase), position, velocity, acceleration."""
    sc = pidac.load_scenario("panda-pidac-si-exciting").with_(
        reference={"phase": [0.1 * j for j in range(7)]})
    spec = loop_spec(sc)
    ctl = pidac.Controller.from_scenario(sc)
    for t in (6.4, 7.3, 9.9):
        np.testing.assert_allclose(np.array(reference_point(spec, t)), ctl.reference(t), rtol=1e-9, atol=1e-12)


def test_tune_on_a_urdf_arm_scales_the_rule_per_joint(tmp_path, capsys):
    """pidac tune on a URDF arm: the written gains are per-joint scales of the gain rule's (the
    rule's K_p/K_d and K_i/K_d kept), inside the scale box, and the evaluation it printed is the
    one the tuner recomputes on the written file."""
    import math

    import tomllib

    from pidac.analysis.design import design_of
    from pidac.analysis.gain_rule import rule_gains
    from pidac.analysis.tuner import URDF_SCALE, Constraints, Problem
    from pidac.cli import main
    out = tmp_path / "t.toml"
    code = main(["tune", "ur5-pidac", "--delay", "1", "--noise", "1e-5", "--min-delay-margin", "1.5",
                 "--maxiter", "1", "--popsize", "1", "--methods", "euler", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code in (0, 1) and out.exists()
    c = tomllib.loads(out.read_text())["controller"]
    sc = pidac.load_scenario("ur5-pidac")
    r = sc.reference
    g = rule_gains(sc.arm.runtime(), q0=r.offset, amplitude=r.amplitude, period=r.period, dt=sc.simulation.dt)
    s = np.array(c["kd"]) / np.array(g.kd)
    assert np.all(s >= URDF_SCALE[0] * (1 - 1e-5)) and np.all(s <= URDF_SCALE[1] * (1 + 1e-5))
    np.testing.assert_allclose(np.array(c["kp"]) / np.array(c["kd"]), 1.0, rtol=1e-5)
    np.testing.assert_allclose(np.array(c["ki"]) / np.array(c["kd"]), 1 / 30, rtol=1e-4)
    tuned = pidac.load_scenario(out)
    prob = Problem(tuned, Constraints(delay=1, noise=1e-5, min_delay_margin=1.5))
    e = prob.evaluate(design_of(prob.base))
    assert ("feasible" if e.feasible else "INFEASIBLE") in printed and (code == 0) == bool(e.feasible)
    if math.isfinite(e.delay_margin_samples):
        assert f"delay margin {e.delay_margin_samples:.2f}" in printed


@pytest.mark.parametrize("name", ["panda-pidac", "ur5-pidac"])
def test_rule_gains_have_the_gain_margin_of_two_the_rule_states(name):
    """The gain rule keeps T·ρ(M⁻¹K_d) <= 1, half the sampled derivative loop's bound: the MIMO
    analysis (ESDS, DAC, ZOH plant) should find a gain margin near 2 (6 dB), and the loop with
    every gain tripled unstable."""
    r = analyze(name, configs=2, quasi_linear=False)
    assert r.stable and r.frozen_stable
    assert 4.5 < r.gain_margin_db < 8.0
    c = pidac.load_scenario(name).controller
    hot = pidac.load_scenario(name).with_(controller={k: [3 * v for v in getattr(c, k)] for k in ("kp", "ki", "kd")})
    assert not analyze(hot, configs=2, quasi_linear=False).frozen_stable


def test_analyze_cli_on_a_urdf_arm(capsys):
    from pidac.cli import main
    assert main(["analyze", "ur5-pidac"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("ur5-pidac: STABLE") and "gain margin" in out
