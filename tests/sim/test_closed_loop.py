"""Closed-loop properties against known truth (issue 3)."""
import math

import numpy as np
import pytest

import pidac
from pidac.models.paper_arm import ArmParams, forward_dynamics, inertia, regressor
from pidac.blocks.dac import dac_compose
from pidac.blocks.filters import LowPassParams
from pidac.blocks.rls import RLS
from pidac.sim.scenario import load_scenario


def _dac_iterate(lpf_pos, n=40, seed=0):
    """A frozen arm state: θ̈ = M⁻¹(τ - h) with M, h fixed; exact θ̈ fed back each sample."""
    rng = np.random.default_rng(seed)
    J = ArmParams.paper().base_params()
    q = rng.uniform(-1, 1, 2)
    M = inertia(J, q)
    h = rng.normal(size=2)
    ddq_d = rng.normal(size=2)
    lpf_p = LowPassParams(4.0, 2e-3).pack()
    lpf_z = np.zeros(2)
    mem = np.zeros((3, 2))               # rows τ_applied(k-1), v(k-1), d(k-1)
    tau = np.zeros(2)
    tmp = np.zeros((2, 2))
    zero = np.zeros(2)
    accs = []
    for _ in range(n):
        acc = np.linalg.solve(M, mem[0] - h)    # the arm's acceleration under the last torque
        accs.append(acc)
        dac_compose(0, lpf_pos, M, ddq_d, acc, zero, lpf_p, lpf_z, mem, tmp, tau)
        mem[0] = tau                            # τ_applied(k-1) for the next sample
    return np.array(accs), ddq_d, lpf_p


def test_dac_with_exact_M_and_signals_reaches_reference_acceleration_in_one_sample():
    accs, ddq_d, _ = _dac_iterate(lpf_pos=2)   # no filter: τ(k) = τ(k-1) + M(θ̈_d - θ̈)
    np.testing.assert_allclose(accs[1:], np.tile(ddq_d, (len(accs) - 1, 1)), rtol=1e-12, atol=1e-12)


def test_dac_through_the_lpf_converges_at_the_filter_pole():
    """d(k) = LPF[τ(k-1) + M(θ̈_d - θ̈)] with exact θ̈ = M⁻¹(τ(k-1) - h): the filter's input is the
    constant M θ̈_d + h, so d follows the LPF step response and the acceleration error decays as
    (-a1)^k, a1 the filter's denominator coefficient."""
    accs, ddq_d, lpf_p = _dac_iterate(lpf_pos=0, n=800)
    err = np.linalg.norm(accs - ddq_d, axis=1)
    assert err[-1] < 1e-9 * err[0]
    assert err[200] / err[199] == pytest.approx(-lpf_p[2], rel=1e-6)


def _inverse_dynamics_peak(arm: ArmParams, amp=0.7, period=5.0):
    """max_t |(M + Ia) θ̈_d + h(θ_d, θ̇_d)| along the paper's reference, per joint."""
    J = arm.base_params()
    w = 2 * math.pi / period
    peak = np.zeros(2)
    for t in np.linspace(0, period, 2001):
        q = np.full(2, amp * math.sin(w * t))
        dq = np.full(2, amp * w * math.cos(w * t))
        ddq = np.full(2, -amp * w * w * math.sin(w * t))
        tau = regressor(q, dq, ddq) @ J + arm.armature * ddq
        peak = np.maximum(peak, np.abs(tau))
    return peak


def test_pid_horizontal_tracks_within_the_derived_bound():
    """PID as a spring Kp against the inverse-dynamics torque of the reference: |e| ≲ τ_peak / Kp.

    With Kd and Ki adding phase but little static stiffness at 0.2 Hz, the error after the start
    transient stays below 1.5 τ_peak / Kp (the 1.5 covers the ESDS/encoder effects and the
    transient coupling). In the vertical plane the same bound holds with gravity in τ_peak.
    """
    sc = load_scenario("fig5-pid-horizontal")
    res = pidac.simulate(sc, t_end=7.4)           # before the payload change
    assert not res.diverged
    bound = 1.5 * _inverse_dynamics_peak(sc.arm) / np.array(sc.controller.kp)
    e = np.abs(res.error[res.t > 2.0]).max(axis=0)
    assert np.all(e < bound), (e, bound)
    sv = load_scenario("fig6-pid-vertical")
    rv = pidac.simulate(sv, t_end=7.4)
    bound_v = 1.5 * _inverse_dynamics_peak(sv.arm) / np.array(sv.controller.kp)
    ev = np.abs(rv.error[rv.t > 2.0]).max(axis=0)
    assert np.all(ev < bound_v), (ev, bound_v)
    # and gravity makes the vertical error much larger than the horizontal one
    assert ev[0] > 10 * e[0]


def test_identification_fed_true_states_recovers_J():
    """The paper's RLS fed exact θ, θ̇, θ̈ (not the ESDS) from a closed-loop run recovers J1..J9."""
    sc = load_scenario("fig7-pidac-vertical").with_(simulation={"friction": "sign"}, payload=[])
    res = pidac.simulate(sc, t_end=6.0)
    arm = sc.arm.runtime()
    J = arm.base_params()
    # the log holds θ at sample instants and τ held over the next sample; recompute θ̇ by the plant
    plant = pidac.plants.native.NativePlant(arm, friction="sign")
    plant.reset(res.theta[0], (0.0, 0.0))
    rls = RLS(np.zeros(9), 1e6 * np.eye(9))   # weak prior: P0 = 100 I biases the tiny J4, J6 by ~1e-6
    for k in range(len(res.t) - 1):
        q, dq = plant.q, plant.dq
        ddq = forward_dynamics(J, q, dq, res.tau[k], armature=arm.armature, friction="sign")
        if min(abs(dq[0]), abs(dq[1])) > 1e-6:          # sign(0) is undefined: skip exact stops
            rls.update(regressor(q, dq, ddq), res.tau[k] - arm.armature * ddq)
        plant.step(res.tau[k])
    np.testing.assert_allclose(plant.q, res.theta[-1], atol=1e-9)   # replay matches the logged run
    rel = np.abs(rls.sigma - J) / np.abs(J)
    assert np.all(rel < 1e-3), rel


def test_pidac_nominal_M_uses_the_initial_payload():
    sc = load_scenario("fig7-pidac-vertical")
    cp = pidac.Controller.from_scenario(sc)
    assert cp.model.mp == pytest.approx(0.1)
    assert cp.config.mass_matrix == "nominal"


def test_payload_change_switches_the_true_parameters():
    res = pidac.simulate("fig8-pidac-si-vertical", t_end=8.0)
    assert res.t_change == pytest.approx(7.5)
    np.testing.assert_allclose(res.sigma_true, ArmParams.paper(mp=0.25, rotor_inertia=(5e-4, 5e-4)).base_params())
    np.testing.assert_allclose(res.sigma_true_before, ArmParams.paper().base_params())


def test_printed_variants_diverge_and_are_reported_not_raised():
    for name in ("fig5-pid-horizontal-printed", "fig7-pidac-vertical-printed"):
        res = pidac.simulate(name, t_end=2.0)
        s = res.summary()
        assert s["diverged"] is True and 0 < s["t_diverged"] < 1.0
        assert all(v is None or math.isnan(v) for v in s["rms_error"])


def test_working_variants_are_stable_and_vertical_pid_is_worse():
    r5 = pidac.simulate("fig5-pid-horizontal", t_end=5.0)
    r6 = pidac.simulate("fig6-pid-vertical", t_end=5.0)
    r7 = pidac.simulate("fig7-pidac-vertical", t_end=5.0)
    assert not (r5.diverged or r6.diverged or r7.diverged)
    rms = lambda r: np.sqrt(np.mean(r.error[r.t > 1.0] ** 2))  # noqa: E731
    assert rms(r6) > 5 * rms(r5)
    assert rms(r6) > 5 * rms(r7)


def test_too_stiff_friction_smoothing_is_refused_with_the_needed_value():
    """tanh(θ̇/ε) with ε below h·C_c/(2.5 λ_min) makes RK4 unstable near θ̇ = 0: a clear error."""
    from pidac.plants.native import min_friction_eps
    from pidac.sim.scenario import ScenarioError
    arm = ArmParams.paper()
    need = min_friction_eps(arm, 1e-4)
    lam = min(np.linalg.eigvalsh(inertia(arm.base_params(), [0.0, q2]))[0] for q2 in np.linspace(-4, 4, 801))
    assert need == pytest.approx(1e-4 * 0.012 / (2.5 * lam), rel=1e-3)
    sc = load_scenario("fig5-pid-horizontal-printed")
    with pytest.raises(ScenarioError, match="friction_eps"):
        pidac.simulate(sc.with_(simulation={"friction_eps": need / 2}), t_end=0.1)
    pidac.simulate(sc.with_(simulation={"friction_eps": need / 2, "substeps": 60}), t_end=0.1)


def test_controller_class_replays_the_compiled_loop_bit_for_bit():
    """Controller.step (flat buffers, Python entry, the scenario's reference inside) == the
    controller inside the compiled loop (pidac.sim.loop.run_compiled)."""
    from pidac.control.controller import Controller
    sc = load_scenario("fig8-pidac-si-vertical")
    res = pidac.simulate(sc, t_end=3.0)
    c = Controller.from_scenario(sc)
    out = np.zeros(2)
    taus = np.zeros_like(res.tau)
    for k, t in enumerate(res.t):
        taus[k] = c.step(np.ascontiguousarray(res.theta[k]), t, out)
    np.testing.assert_array_equal(taus, res.tau)
    np.testing.assert_array_equal(c.sigma, res.sigma_hat[-1])
    c.reset()
    assert np.all(c.sigma == 0) and np.all(c.P == 100.0 * np.eye(9))


def test_sigma_true_is_the_arm_at_the_end_with_several_events():
    sc = load_scenario("fig7-pidac-vertical").with_(payload=[{"t": 2.0, "mp": 0.25}, {"t": 20.0, "mp": 0.5}])
    r = pidac.simulate(sc, t_end=5.0)
    np.testing.assert_allclose(r.sigma_true, sc.arm.replace(mp=0.25).base_params())
    sc0 = load_scenario("fig7-pidac-vertical").with_(payload=[{"t": 0.0, "mp": 0.3}])
    r0 = pidac.simulate(sc0, t_end=0.5)
    np.testing.assert_allclose(r0.sigma_true_before, sc0.arm.replace(mp=0.3).base_params())


def test_encoder_frozen_from_the_start_reads_the_initial_angle():
    sc = load_scenario("fig5-pid-horizontal").with_(simulation={"initial_angle": [0.3, -0.2]},
                                                   faults={"freeze_start": 0.0, "freeze_end": 0.02})
    r = pidac.simulate(sc, t_end=0.04)
    # had the frozen encoder read 0/0, the thaw at 0.02 s would be a 0.3 rad jump: a glitch
    assert not (r.flags & 2).any()
