"""Controller safety and identifier numerics (issue 6, items 2 and 3).

- a non-finite or absurd encoder reading never reaches the torque: the step holds the previous
  torque and raises a fault flag; a persistent jump is re-synced after ``glitch_resync`` samples
- a non-finite torque is replaced by the previous one (flagged)
- torque saturation with conditional-integration anti-windup: the integrator does not wind up
- a non-positive-definite M̂ is flagged and replaced by the documented fallback
- at rest (no excitation) σ̂ does not drift and P stays bounded, with and without forgetting
- P stays exactly symmetric and positive definite over long runs
Property-based (hypothesis): random reading sequences and random σ̂ through the controller step.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import pidac
from pidac import Flag
from pidac.blocks.online_id import IdentificationConfig
from pidac.blocks.pid import PIDParams
from pidac.blocks.rls import rls_update
from pidac.control.config import ControllerConfig
from pidac.control.controller import Controller
from pidac.control.layout import JV, W
from pidac.models.paper_arm import ArmParams, inertia, inertia_is_pd, project_inertia, regressor
from pidac.paper.soak import run_checked
from pidac.sim.scenario import load_scenario

NONFINITE, GLITCH, MHAT, SAT, NONFINITE_OUT = (Flag.NONFINITE_INPUT, Flag.GLITCH, Flag.MHAT_NOT_PD,
                                               Flag.SATURATED, Flag.NONFINITE_OUTPUT)
DT = 2e-3


def _ref(t):
    """The paper's reference [θ_d, θ̇_d, θ̈_d] at t, both joints."""
    w = 2 * math.pi / 5
    r = np.empty((3, 2))
    r[0], r[1], r[2] = 0.7 * math.sin(w * t), 0.7 * w * math.cos(w * t), -0.7 * w * w * math.sin(w * t)
    return r


def _on_grid(q):
    """Angles that the encoder reads exactly (multiples of its resolution)."""
    res = 2 * math.pi / 4000
    return res * np.round(np.asarray(q, float) / res)


def _held(r, *rows):
    """A reference table (N, 3, 2) for the controller: ``r`` (3, 2) from t = 0 on, or one row
    per sample (the controller reads the row nearest t and keeps the last one)."""
    return np.array([r, *rows], dtype=float)


def _controller(name="fig7-pidac-vertical", reference=None, **changes) -> Controller:
    """The scenario's controller on its arm, options changed; the reference inside is the
    paper's sine (= :func:`_ref`) unless a table is given."""
    sc = load_scenario(name)
    cfg = sc.controller.runtime()
    if changes:
        cfg = dataclasses.replace(cfg, **changes)
    return Controller(cfg, sc.arm.runtime(), dt=DT, reference=reference)


def test_reference_inside_is_the_papers_sine():
    """The tests below feed readings made from _ref(t) and let the controller evaluate its own
    reference (the default, the paper's sine): the two must agree."""
    c = _controller()
    for k in (0, 1, 17, 1250, 2500, 7499):
        t = k * DT
        c.step(_ref(t)[0], t)
        np.testing.assert_allclose(c.state.work[W.REF0:W.REF0 + 3], _ref(t), rtol=1e-12, atol=1e-15)


def _warm(c: Controller, n=50):
    """n samples of a sensor that follows the reference with a small lag; returns the next k."""
    for k in range(n):
        t = k * DT
        c.step(_ref(t)[0] * 0.98, t)
        assert c.flags & (NONFINITE | GLITCH) == 0
    return n


# ------------------------------------------------------------------ input check

@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_reading_holds_the_previous_torque_and_flags(bad):
    c = _controller()
    k = _warm(c)
    tau_prev = c.step(_ref(k * DT)[0], k * DT)
    for i in range(1, 60):                      # far longer than glitch_resync: never accepted
        t = (k + i) * DT
        tau = c.step([bad, 0.1], t)
        assert c.flags & NONFINITE
        np.testing.assert_array_equal(tau, tau_prev)
    t = (k + 60) * DT
    tau = c.step(_ref(t)[0], t)        # the sensor comes back
    assert c.flags & (NONFINITE | GLITCH) == 0 and np.all(np.isfinite(tau))


def test_nan_on_the_very_first_sample_gives_zero_torque_and_leaves_the_state_untouched():
    c, fresh = _controller(), _controller()
    tau = c.step([math.nan, math.nan], 0.0)
    assert c.flags == NONFINITE
    np.testing.assert_array_equal(tau, [0.0, 0.0])
    q = np.array([0.01, -0.02])
    np.testing.assert_array_equal(c.step(q, DT), fresh.step(q, DT))


@pytest.mark.parametrize("jump", [0.5, 100.0, 1e300])
def test_single_glitch_is_flagged_and_held(jump):
    c = _controller()
    k = _warm(c)
    tau_prev = c.step(_ref(k * DT)[0], k * DT)
    t = (k + 1) * DT
    tau = c.step(_ref(t)[0] + [jump, 0.0], t)
    assert c.flags & GLITCH
    np.testing.assert_array_equal(tau, tau_prev)
    t = (k + 2) * DT
    c.step(_ref(t)[0], t)
    assert c.flags & GLITCH == 0


def test_persistent_jump_is_resynced_after_glitch_resync_samples():
    c = _controller()
    n_resync = c.config.glitch_resync
    k = _warm(c)
    tau_prev = c.step(_ref(k * DT)[0], k * DT)
    offset = np.array([0.0, 0.5])               # e.g. an encoder that skipped 0.5 rad for good
    held, resynced = [], []
    for i in range(1, 40):
        t = (k + i) * DT
        tau = c.step(_ref(t)[0] + offset, t)
        held.append(bool(c.flags & GLITCH))
        resynced.append(bool(c.flags & Flag.RESYNC))
        if held[-1]:
            np.testing.assert_array_equal(tau, tau_prev)
        assert np.all(np.isfinite(tau))
    assert held[:n_resync - 1] == [True] * (n_resync - 1)
    assert not any(held[n_resync - 1:])          # accepted from the n-th jump on
    assert resynced.index(True) == n_resync - 1 and sum(resynced) == 1   # and that sample is flagged
    esv = c.state.esds[0]                        # ESDS stage-1 state [x1 (n), x2 (n)] restarted at the new level
    assert abs(esv[1] - (_ref((k + 39) * DT)[0, 1] + 0.5)) < 0.05


def test_nonfinite_torque_is_replaced_by_the_previous_one():
    r = np.zeros((3, 2))
    r1 = r.copy()
    r1[0] = [1.0, 1.0]         # e = 1 → Kp e = 1e308
    r1[1] = [1.0, 1.0]         # ė ≈ 1 → Kd ė = 1e308: the sum overflows
    c = Controller(ControllerConfig(kind="pid", lpf_position="none"), ArmParams.paper(), dt=DT,
                   reference=_held(r, r1))
    # ControllerConfig bounds the gains (<= 1e4); the PID block itself takes any gain, so the
    # packed PID parameters are replaced to make the torque overflow
    c.params.pid[:] = PIDParams(kp=1e308, ki=0.0, kd=1e308, dt=DT).pack(2)
    c.step([0.0, 0.0], 0.0)
    assert c.flags == 0
    tau = c.step([0.0, 0.0], DT)
    assert c.flags & NONFINITE_OUT
    np.testing.assert_array_equal(tau, [0.0, 0.0])
    assert np.all(np.isfinite(c.state.work[W.INTEGRAL]))   # the integrator was restored too


# ------------------------------------------------------------------ saturation, anti-windup

def _gravity_cannot_be_held(lim, controller_knows: bool):
    sc = load_scenario("fig6-pid-vertical").with_(
        arm={"torque_limit": list(lim)}, payload=[],
        controller={"torque_limit": list(lim) if controller_knows else None})
    return run_checked(sc, t_end=10.0, keep_state=True)


def test_saturation_with_anti_windup_does_not_wind_up_the_integrator():
    lim = (0.4, 0.4)        # the arm needs ~1.2 N m at joint 1 to hold itself up: it hangs
    r = _gravity_cannot_be_held(lim, controller_knows=True)
    assert not r.diverged and "saturated" in r.faults and r.saturated_samples > 3000
    assert r.max_error[0] > 1.0                   # the error is large and persistent (e1 > 0 throughout) ...
    I = r.controller.state.work[W.INTEGRAL]
    # ... but ∫e dt only grows in the samples that were not saturated (the Kd ė chatter
    # brings the command below the limit now and then): at most (n - n_sat)·T·max|e|
    unsat = r.samples - r.saturated_samples
    assert abs(I[0]) <= unsat * DT * r.max_error[0], (I, unsat)
    tau_prev = r.controller.state.work[W.MEM_APPLIED]
    assert np.all(np.abs(tau_prev) <= np.array(lim) + 1e-15)   # stored τ(k-1) is the clipped one
    # the same limit in the actuator only (the controller does not know): the integrator winds up
    r2 = _gravity_cannot_be_held(lim, controller_knows=False)
    assert "saturated" not in r2.faults
    I2 = r2.controller.state.work[W.INTEGRAL]
    assert abs(I2[0]) > 4 * abs(I[0]), (I2, I)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3)), min_size=5, max_size=40),
       st.floats(0.05, 2.0))
def test_torque_never_exceeds_the_controller_limit(readings, lim):
    c = _controller("fig8-pidac-si-vertical", torque_limit=(lim, lim))
    for k, q in enumerate(readings):
        tau = c.step(q, k * DT)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= lim)


# ------------------------------------------------------------------ M̂ not positive definite

def _si_controller(fallback):
    return _controller("fig8-pidac-si-vertical", mhat_fallback=fallback)


@pytest.mark.parametrize("fallback", ["nominal", "projection", "none"])
def test_mhat_not_pd_is_flagged_and_the_fallback_used(fallback):
    c = _si_controller(fallback)          # σ0 = 0 (Table 2): M̂ = 0 at the start, not PD
    q = _on_grid([0.1, 0.4])              # M is built at the encoder reading
    tau = c.step(q, 0.0)
    assert c.flags & MHAT and np.all(np.isfinite(tau))
    M_used = c.state.M
    arm = c.params.jvec[JV.ARM]                     # the rotor inertia the controller knows
    if fallback == "nominal":
        expect = inertia(c.model.params(), q) + np.diag(arm)
    elif fallback == "projection":
        s = c.sigma.copy()
        project_inertia(s, c.config.identification.jmin, c.config.identification.margin)
        expect = inertia(s, q) + np.diag(arm)
    else:                                 # "none": documented as unsafe, used as is
        expect = inertia(c.sigma, q) + np.diag(arm)
    np.testing.assert_allclose(M_used, expect, rtol=1e-12, atol=1e-15)
    if fallback != "none":
        assert np.linalg.eigvalsh(M_used).min() > 0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=9, max_size=9), st.floats(-math.pi, math.pi))
def test_projection_fallback_gives_a_positive_definite_M_for_any_estimate(sigma, q2):
    c = _si_controller("projection")
    c.state.sigma[:] = sigma
    c.step([0.0, q2], 0.0)
    if not inertia_is_pd(np.asarray(sigma)):
        assert c.flags & MHAT
    s = np.array(sigma)
    project_inertia(s, c.config.identification.jmin, c.config.identification.margin)
    M = inertia(s, [0.0, q2])
    assert np.linalg.eigvalsh(M).min() > 0


def test_mhat_not_pd_appears_in_the_summary():
    s = pidac.simulate("fig8-pidac-si-vertical", t_end=0.5).summary()
    assert "mhat_not_pd" in s["faults"]


# ------------------------------------------------------------------ at rest: no drift, P bounded

def _at_rest(forgetting, trace_max, n=20000):
    """Horizontal arm held exactly at rest (sensor constant, θ_d = θ): τ = 0 is consistent."""
    sc = load_scenario("fig7-pidac-vertical").with_(arm={"plane": "horizontal"}, payload=[])
    ident = IdentificationConfig(enabled=True, sigma0="nominal", forgetting=forgetting,
                                 trace_max=None if math.isinf(trace_max) else trace_max)
    cfg = dataclasses.replace(sc.controller.runtime(), mass_matrix="estimate", identification=ident)
    q = _on_grid([0.3, -0.2])             # so that e = θ_d - θ_m is exactly 0 and τ stays 0
    r = np.zeros((3, 2))
    r[0] = q
    c = Controller(cfg, sc.arm.runtime(), dt=DT, reference=_held(r))
    sigma0 = c.sigma
    traces = []
    for k in range(n):
        c.step(q, k * DT)
        if k % 1000 == 0:
            traces.append(np.trace(c.state.P))
    P = c.P
    return c, sigma0, np.array(traces), P


def test_at_rest_without_forgetting_no_drift_and_P_non_increasing():
    c, sigma0, traces, P = _at_rest(1.0, math.inf)
    np.testing.assert_array_equal(c.sigma, sigma0)          # bit for bit: nothing to learn, nothing moves
    assert np.all(np.diff(traces) <= 1e-12 * traces[0])
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0 and np.trace(P) <= 900.0


def test_at_rest_with_forgetting_P_blows_up_unless_trace_bounded():
    c, sigma0, traces, P = _at_rest(0.999, math.inf)
    np.testing.assert_array_equal(c.sigma, sigma0)
    assert traces[-1] > 1e8 * traces[0]                      # λ^-N in the unexcited directions: the reason for trace_max
    c, sigma0, traces, P = _at_rest(0.999, 1e3)
    np.testing.assert_array_equal(c.sigma, sigma0)
    assert np.all(traces <= 1e3 * (1 + 1e-12))
    np.testing.assert_array_equal(P, P.T)
    assert np.linalg.eigvalsh(P).min() > 0


@pytest.mark.parametrize("forgetting,trace_max", [(1.0, math.inf), (0.99, math.inf), (0.99, 50.0)])
def test_rls_at_rest_with_noisy_torque(forgetting, trace_max):
    """The RLS block alone: at-rest regressor (only the gravity columns), consistent τ + noise."""
    rng = np.random.default_rng(0)
    J = pidac.ArmParams.paper().base_params()
    q = np.array([0.3, -0.2])
    Lam = regressor(q, [0.0, 0.0], [0.0, 0.0])
    sigma = J * (1 + 0.2 * rng.standard_normal(9))          # start off the truth
    start = sigma.copy()
    P = 100.0 * np.eye(9)
    W = np.zeros((2 * 9 + 2 + 1, 2))
    for k in range(20000):
        rls_update(forgetting, trace_max, sigma, P, Lam, Lam @ J + 1e-3 * rng.standard_normal(2), W)
        assert np.all(np.isfinite(P)) and np.all(np.isfinite(sigma))
    np.testing.assert_array_equal(sigma[:7], start[:7])     # unexcited: K is exactly zero there
    np.testing.assert_allclose(Lam @ sigma, Lam @ J, atol=2e-3)   # the excited combination is learned
    np.testing.assert_array_equal(P, P.T)
    ev = np.linalg.eigvalsh(P)
    assert ev.min() > 0
    if forgetting == 1.0:
        assert ev.max() <= 100.0 * (1 + 1e-12)
    elif math.isinf(trace_max):
        assert ev.max() > 1e80                               # blows up: λ^-20000 = 2e87
    else:
        assert np.trace(P) <= trace_max * (1 + 1e-12)


@pytest.mark.parametrize("forgetting,trace_max", [(1.0, None), (0.999, 1.0)])
def test_closed_loop_at_rest_P_bounded_gravity_estimates_hold(forgetting, trace_max):
    """Vertical arm held at θ = 0 by PID-DAC+SI (amplitude 0). Not exactly at rest: encoder
    quantization makes the loop dither by a count, a little excitation. J1..J7 are not
    identifiable from it and wander (not asserted); P and the gravity terms J8, J9 are."""
    ident = {"sigma0": "nominal", "forgetting": forgetting, "trace_max": trace_max}
    sc = load_scenario("fig8-pidac-si-vertical").with_(reference={"amplitude": 0.0}, payload=[],
                                                       controller={"identification": ident})
    r = run_checked(sc, t_end=120.0, keep_state=True)
    assert r.ok and r.nonfinite_samples == 0 and r.p_max_asymmetry == 0.0 and r.p_cholesky_failures == 0
    traces = np.array([w[4] for w in r.windows])
    if forgetting == 1.0:
        assert np.all(np.diff(traces) <= 1e-9 * traces[0])          # never grows
        J = sc.arm.base_params()
        np.testing.assert_allclose(r.controller.state.sigma[7:9], J[7:9], rtol=0.10)
    else:
        assert np.all(traces <= trace_max * (1 + 1e-12))
    assert max(r.max_error) < 0.05


# ------------------------------------------------------------------ P over a long run

@pytest.mark.parametrize("ident", [
    {},                                                          # the paper: λ = 1, no bound
    {"sigma0": "nominal", "forgetting": 0.995, "trace_max": 10.0, "detect": True, "projection": True},
])
def test_P_symmetric_positive_definite_over_a_long_run(ident):
    sc = load_scenario("fig8-pidac-si-vertical").with_(controller={"identification": ident})
    r = run_checked(sc, t_end=180.0)            # 90 000 samples, P checked at every one
    assert not r.diverged and r.nonfinite_samples == 0
    assert r.p_max_asymmetry == 0.0             # exactly symmetric, every sample
    assert r.p_cholesky_failures == 0 and r.p_min_eig > 0
    if "trace_max" in ident:
        assert r.p_max_trace <= ident["trace_max"] * (1 + 1e-12)


# ------------------------------------------------------------------ property: any readings

_reading = st.one_of(
    st.floats(-1.0, 1.0),                                    # plausible
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e17]),
    st.floats(allow_nan=True, allow_infinity=True))


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(_reading, _reading), min_size=1, max_size=60),
       st.sampled_from(["fig6-pid-vertical", "fig7-pidac-vertical", "fig8-pidac-si-vertical"]))
def test_any_reading_sequence_gives_finite_torque_and_nonfinite_is_held(readings, name):
    c = _controller(name)
    prev = np.zeros(2)
    for k, q in enumerate(readings):
        tau = c.step(q, k * DT)
        assert np.all(np.isfinite(tau))
        if not (math.isfinite(q[0]) and math.isfinite(q[1])):
            assert c.flags & NONFINITE
            np.testing.assert_array_equal(tau, prev)
        if c.flags & GLITCH:
            np.testing.assert_array_equal(tau, prev)
        prev = tau


def test_persistent_absurd_reading_never_reaches_the_torque():
    """A level outside ±angle_limit is never re-synced to, however long it persists."""
    c = _controller()
    k = _warm(c)
    for i in range(1, 20):
        t = (k + i) * DT
        tau = c.step([1e3, 0.0], t)
        assert np.all(np.abs(tau) < 100.0) and c.flags & GLITCH, (i, tau, c.flags)


def test_identifier_overflow_restarts_instead_of_freezing_the_torque():
    """At rest with forgetting and no trace bound, P grows as λ^-k until it overflows; the
    identifier restarts at σ0, P0 (flag identifier_restart) and the loop keeps computing torques."""
    cfg = ControllerConfig(kind="pidac", mass_matrix="estimate",
                           identification=IdentificationConfig(enabled=True, forgetting=0.95))
    c = Controller(cfg, ArmParams.paper(), dt=DT, reference=_held(np.zeros((3, 2))))
    q = np.zeros(2)
    restart_at, nonfinite = None, 0
    for k in range(16000):                      # 32 s: 0.95^-k overflows near k = 13800
        c.step(q, k * DT)
        if c.flags & Flag.IDENTIFIER_RESTART and restart_at is None:
            restart_at = k
        nonfinite += bool(c.flags & Flag.NONFINITE_OUTPUT)
    assert restart_at is not None and 10000 < restart_at < 16000
    assert nonfinite <= 1
    assert np.all(np.isfinite(c.sigma)) and np.all(np.isfinite(c.P))
    assert np.all(np.isfinite(c.state.work[W.LPF]))   # the LPF state was not poisoned


def test_scattered_spikes_never_resync():
    """Five jumps in a row that disagree with each other are spikes, not a new level."""
    c = _controller()
    k = _warm(c)
    for i, spike in enumerate([0.5, -0.5, 0.6, -0.4, 0.7, -0.6, 0.5]):
        t = (k + 1 + i) * DT
        c.step(_ref(t)[0] + [spike, 0.0], t)
        assert c.flags & GLITCH and not c.flags & Flag.RESYNC


def test_first_sample_does_not_learn_from_the_torque_never_applied():
    cfg = ControllerConfig(kind="pidac", identification=IdentificationConfig(enabled=True, sigma0="nominal"))
    c = Controller(cfg, ArmParams.paper(), dt=DT, reference=_held(np.zeros((3, 2))))
    s0 = c.sigma
    c.step(np.zeros(2), 0.0)
    np.testing.assert_array_equal(c.sigma, s0)
    c.step(np.zeros(2), DT)
    assert not np.array_equal(c.sigma, s0)


def test_out_buffer_is_checked():
    c = _controller(reference=_held(np.zeros((3, 2))))
    for bad in (np.zeros(1), np.zeros(4)[::2], np.zeros(2, np.float32), [0.0, 0.0]):
        with pytest.raises(ValueError, match="out must be"):
            c.step(np.zeros(2), 0.0, out=bad)


def test_python_api_rejects_what_scenarios_reject():
    with pytest.raises(ValueError, match="p0"):
        IdentificationConfig(p0=math.inf)
    with pytest.raises(ValueError, match="torque_limit"):
        ControllerConfig(torque_limit=(1.0, -1.0))
    with pytest.raises(ValueError, match="angle_limit"):
        ControllerConfig(angle_limit=math.nan)
    with pytest.raises(ValueError, match="glitch_resync"):
        ControllerConfig(glitch_resync=0)
