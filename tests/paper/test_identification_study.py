"""The improved identification of issue 7 (pidac.control.controller's identification options, the
studies' measures, the new scenarios) against independent truth.

- fed exact states, the controller's own identification kernel recovers J1..J9;
- consistent filtering: F Λ σ ≈ F τ on a slow trajectory, better with the columns filtered;
- the projection keeps M̂ positive definite, the P-consistent one is the least-squares shift;
- change detection fires once at the payload change and never before it (seeds 0-4);
- the issue's targets, asserted where the studies meet them with a wide margin;
- the limit-cycle detector on synthetic signals; the run replay reproduces the logged σ̂.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from pidac.blocks.online_id import I, IdentificationConfig, online_update
from pidac.blocks.reference import ReferenceConfig, pack_reference, reference_into
from pidac.control.config import ControllerConfig
from pidac.control.controller import Controller
from pidac.control.layout import JV, MISC, PV, RG, W
from pidac.control.phases import combine_static_columns, identification_signals
from pidac.models.paper_arm import (ArmParams, bias, forward_dynamics, inertia_is_pd, project_consistent,
                                    regressor_into, static_regressor_into)
from pidac.paper import studies
from pidac.plants.native import NativePlant
from pidac.sim.scenario import ScenarioError, load_scenario
from pidac.sim.simulate import simulate

DT = 2e-3
ARM = ArmParams.paper(rotor_inertia=(5e-4, 5e-4))
J_TRUE = ARM.base_params()
IA = ARM.armature


def _identify(P, S, t, learn=True):
    """Step 5 of a controller sample on the paper's arm (the identification), composed of the
    controller's compiled blocks in the order of pidac.control.paper_step.paper_step_arrays:
    Λ's inputs and τ_id, Λ (with the static columns filtered as columns if asked), the
    identifier's update, the projection. Reads θ_m, θ̇_e, θ̈_e, τ(k-1) from the rows QM, VEL,
    ACC, MEM_APPLIED of ``S.work``; returns the fault bits."""
    wk, Lam = S.work, S.regs[RG.LAM]
    svf_on = P.idc[I.SIGNALS] != 0.0
    A, B = P.svf[0:4], P.svf[4]
    identification_signals(svf_on, A, B, P.jvec[JV.ARM], wk, S.svf, S.misc)
    qf, dqf, ddqf = wk[W.QF], wk[W.DQF], wk[W.DDQF]
    regressor_into(qf[0], qf[1], dqf[0], dqf[1], ddqf[0], ddqf[1], Lam)
    if svf_on and P.idc[I.FILTER_COLUMNS] != 0.0:
        Ys, Ys_f = S.regs[RG.YS], S.regs[RG.YS_F]
        static_regressor_into(wk[W.QM, 0], wk[W.QM, 1], wk[W.VEL, 0], wk[W.VEL, 1], Ys)
        static_regressor_into(qf[0], qf[1], dqf[0], dqf[1], Ys_f)
        combine_static_columns(A, B, Lam, S.svf, Ys, Ys_f)
    flags, updated = online_update(P.idc, S.sigma, S.P, S.rls_w, Lam, wk[W.TAU_ID], S.id_ms, P.pvec[PV.SIG0],
                                   P.pvec[PV.PDIR], P.pvec[PV.FMASK], t, learn, S.misc[MISC.AMAX])
    if updated and P.idc[I.PROJECTION] != 0.0:
        project_consistent(S.sigma, S.P, P.idc[I.JMIN], P.idc[I.MARGIN], P.idc[I.PROJECTION] >= 2.0)
    return flags


def _kernel(ident: IdentificationConfig, model=ARM.replace(rotor_inertia=(0.0, 0.0))):
    """The controller's identification kernel with its packed config and fresh state."""
    c = Controller(ControllerConfig(kind="pidac", model_rotor_inertia=tuple(IA), identification=ident),
                   model, dt=DT)
    P, S = c.params, c.state
    wk = S.work

    def step(q, dq, ddq, tau_prev, t):
        wk[W.QM, :] = q
        wk[W.VEL, :] = dq
        wk[W.ACC, :] = ddq
        wk[W.MEM_APPLIED, :] = tau_prev
        return _identify(P, S, t)

    return step, SimpleNamespace(cfg=P.idc, sigma=S.sigma, P=S.P, Lam=S.regs[RG.LAM], wk=wk, ms=S.id_ms,
                                 svf_z=S.svf)


def _exciting_states(t_end=8.0):
    """A closed loop (PD + gravity on a distinct multi-sine per joint) on the native plant:
    true θ, θ̇, θ̈ and τ at every sample (θ̈ from the plant's own forward dynamics)."""
    rp = pack_reference(ReferenceConfig(amplitude=0.7, period=5.0, identification_phase=t_end,
                                        multisine_amplitude=0.5), 2, fade=0.5)
    table = np.zeros((0, 3, 2))
    plant = NativePlant(ARM, dt=DT, substeps=20, friction="sign")   # the regressor's own sign()
    plant.reset()
    ref = np.zeros((3, 2))
    out = []
    for k in range(int(t_end / DT)):
        t = k * DT
        reference_into(rp, table, t, ref)
        q, dq = plant.q, plant.dq
        tau = bias(J_TRUE, q, [0.0, 0.0]) + 8.0 * (ref[0] - q) + 0.5 * (ref[1] - dq)
        out.append((t, q, dq, forward_dynamics(J_TRUE, q, dq, tau, IA, friction="sign"), tau))
        plant.step(tau)
    return out


# ------------------------------------------------------------------ exact states

def test_identification_fed_true_states_recovers_J():
    step, st = _kernel(IdentificationConfig(enabled=True))   # the paper's RLS, σ0 = 0, P0 = 100
    for t, q, dq, ddq, tau in _exciting_states():
        step(q, dq, ddq, tau, t)                            # τ paired with the same sample's states
    rel = np.abs(st.sigma - J_TRUE) / J_TRUE
    assert np.all(rel < 1e-3), rel


# ------------------------------------------------------------------ consistent filtering

def _slow_loop(t_end=8.0):
    """The native plant (zero-order hold) under PD + gravity on a slow task that starts at rest,
    θ_d = A (1 - cos 2πt/5): exact θ, θ̇ at each sample and the torque held before it, τ(k-1),
    which is what the controller's identification pairs with θ(k)."""
    plant = NativePlant(ARM, dt=DT, substeps=20, friction="tanh")
    plant.reset()
    w, amp = 2 * np.pi / 5, np.array([0.5, 0.3])
    out, tau_prev = [], np.zeros(2)
    for k in range(int(t_end / DT)):
        t = k * DT
        q, dq = plant.q, plant.dq
        tau = bias(J_TRUE, q, [0.0, 0.0]) + 8.0 * (amp * (1 - np.cos(w * t)) - q) + 0.5 * (amp * w * np.sin(w * t) - dq)
        out.append((t, q, dq, tau_prev.copy()))
        plant.step(tau)
        tau_prev = tau
    return out


def _residuals(ident, data):
    """(t, F Λ σ_true − F τ, F τ) of the controller's kernel over the data."""
    step, st = _kernel(ident)
    R, F = [], []
    for t, q, dq, tau_prev in data:
        step(q, dq, np.zeros(2), tau_prev, t)               # the ESDS θ̈ is not used by "svf"
        R.append(st.Lam @ J_TRUE - st.wk[W.TAU_ID])
        F.append(st.wk[W.TAU_ID].copy())
    return np.array([d[0] for d in data]), np.array(R), np.array(F)


@pytest.fixture(scope="module")
def slow_loop():
    return _slow_loop()


def test_svf_consistency_on_a_slow_trajectory(slow_loop):
    """F Λ(F θ) σ ≈ F τ: the residual with the true σ is a small fraction of the torque
    (measured 0.24 % plain, 0.05 % with the gravity and Coulomb columns filtered)."""
    rel = {}
    for lab, ident in (("svf", IdentificationConfig(enabled=True, signals="svf")),
                       ("cols", IdentificationConfig(enabled=True, signals="svf", filter_columns=True))):
        t, R, F = _residuals(ident, slow_loop)
        m = t > 0.3                                          # after the filter's start-up
        rel[lab] = np.sqrt(np.mean(R[m] ** 2)) / np.sqrt(np.mean(F[m] ** 2))
    assert rel["svf"] < 5e-3
    assert rel["cols"] < 1e-3 and rel["cols"] < 0.5 * rel["svf"]


def test_filter_columns_is_consistent_from_the_first_sample(slow_loop):
    """With the columns filtered and their filters starting at zero like τ's, the residual stays
    below the detection threshold from the first sample (what is left is the half sample by
    which τ(k-1) lags the ZOH-filtered θ(k)); plain svf needs the warm-up: cos(F θ) is at full
    value at once while F τ starts at 0."""
    t, R, _ = _residuals(IdentificationConfig(enabled=True, signals="svf", filter_columns=True), slow_loop)
    t, Rp, _ = _residuals(IdentificationConfig(enabled=True, signals="svf"), slow_loop)
    first = t < 0.3
    assert np.abs(R[first]).max() < IdentificationConfig().detect_threshold
    assert np.abs(Rp[first]).max() > 0.5


# ------------------------------------------------------------------ projection

@pytest.mark.parametrize("mode", ["clamp", "consistent"])
def test_projection_restores_positive_definiteness(mode):
    rng = np.random.default_rng(3)
    for _ in range(200):
        s = J_TRUE * rng.uniform(-2, 2, 9)
        A = rng.standard_normal((9, 9))
        P = A @ A.T + 0.1 * np.eye(9)
        s0 = s.copy()
        # the controller's kernel (jmin 1e-5, margin 0.05; "consistent" shifts the others) ...
        project_consistent(s, P, 1e-5, 0.05, mode == "consistent")
        # ... and the model's method, on a copy, agree bit for bit
        np.testing.assert_array_equal(ARM.project(s0, P if mode == "consistent" else None,
                                                  jmin=1e-5, margin=0.05), s)
        assert inertia_is_pd(s)
        d = s[:3] - s0[:3]
        if mode == "clamp" or not np.any(d):
            np.testing.assert_array_equal(s[3:], s0[3:])      # friction and gravity left free
        else:                                                # the least-squares shift under P
            shift = P[3:, :3] @ np.linalg.solve(P[:3, :3], d)
            np.testing.assert_allclose(s[3:] - s0[3:], shift, rtol=1e-9, atol=1e-12)


def test_projection_keeps_mhat_positive_definite_in_closed_loop():
    r = simulate(load_scenario("fig8-pidac-si-improved").with_(
        controller={"identification": {"sigma0": "zero", "projection": True}}), t_end=10.0)
    S = r.sigma_hat[r.t >= 0.3 + DT]                         # updates start after the warm-up
    assert all(inertia_is_pd(s) for s in S)


# ------------------------------------------------------------------ change detection

@pytest.mark.parametrize("name", ["fig8-pidac-si-improved", "pid-gravity-ff-vertical", "si-exciting"])
def test_change_detection_fires_once_at_the_change(name):
    for r in studies.run_seeds(name, 5):
        resets = r.t[(r.flags & 32) > 0]
        assert len(resets) == 1, resets
        assert r.t_change <= resets[0] < r.t_change + 0.2


def test_tip_mass_reset_direction_is_dsigma_dmp():
    model = ARM.replace(rotor_inertia=(0.0, 0.0))
    ident = IdentificationConfig(enabled=True, reset_scope="tip-mass")
    c = Controller(ControllerConfig(identification=ident), model, dt=DT)
    d = c.params.pvec[PV.PDIR]
    np.testing.assert_array_equal(d, model.payload_direction())
    l1, l2, g = ARM.l1, ARM.l2, ARM.g
    np.testing.assert_allclose(d, [l1**2, l2**2, 2 * l1 * l2, 0, 0, 0, 0, l1 * g, l2 * g], rtol=1e-12, atol=1e-15)


# ------------------------------------------------------------------ the targets

def test_improved_si_targets_on_the_paper_trajectory():
    """Ĵ8, Ĵ9 within 3 % from 3 s after the change (measured: below 0.2 %); tracking after the
    change within 10 % of the oracle's (measured: about 0.35x, i.e. far better)."""
    imp = studies.run_seeds("fig8-pidac-si-improved", 5)
    ora = studies.run_seeds("pidac-oracle", 5)
    tc = imp[0].t_change
    for r in imp:
        e = studies.estimate_errors(r, tc + 3.0)
        assert e[7] < 0.03 and e[8] < 0.03
    a_imp = np.array([studies.rms_window(r, tc) for r in imp])
    a_ora = np.array([studies.rms_window(r, tc) for r in ora])
    assert np.all(a_imp.mean(0) <= 1.10 * a_ora.mean(0))
    assert np.all(a_imp.max(0) <= 1.10 * a_ora.max(0))


def test_si_exciting_targets():
    """Ĵ1..Ĵ3 within 10 % and Ĵ8, Ĵ9 within 3 % over the task, except the 3 s after the
    change (measured: about 1 % and 0.2 %)."""
    for r in studies.run_seeds("si-exciting", 5):
        t_id = 6.0
        e = np.maximum(studies.estimate_errors(r, t_id, r.t_change), studies.estimate_errors(r, r.t_change + 3.0))
        assert np.all(e[:3] < 0.10), e
        assert np.all(e[7:9] < 0.03), e


def test_gravity_feedforward_rescues_pid_in_the_vertical_plane():
    v = [studies.rms_norm(studies.rms_window(r)) for r in studies.run_seeds("fig6-pid-vertical", 2)]
    ff = [studies.rms_norm(studies.rms_window(r)) for r in studies.run_seeds("pid-gravity-ff-vertical", 2)]
    assert max(ff) < 0.1 * min(v)


def test_dac_feedforward_outside_the_memory_does_not_fight_the_pid():
    """Feedforward added inside the DAC memory would be integrated and cancelled by the PID (an
    error of ff/Kp ~ 0.6 rad); outside it, an exact frozen gravity ff only helps."""
    sc = load_scenario("fig7-pidac-vertical")
    ff = sc.with_(controller={"feedforward": "gravity", "identification": {"enabled": True, "sigma0": "nominal",
                                                                           "p0": 1e-12}})
    r0, r1 = simulate(sc, t_end=7.0), simulate(ff, t_end=7.0)
    assert studies.rms_norm(studies.rms_window(r1)) < studies.rms_norm(studies.rms_window(r0))


def test_mhat_limit_cycle_above_the_true_M_and_not_below():
    for r in studies.run_seeds("pidac-mhat-scaled", 3, controller={"mass_scale": 1.5}):
        lc = studies.limit_cycle(r, r.t_change + 0.5)
        assert lc["cycle"] and 4.0 <= lc["freq"] <= 7.0
    for r in studies.run_seeds("pidac-mhat-scaled", 3, controller={"mass_scale": 0.5}):
        assert not studies.limit_cycle(r, r.t_change + 0.5)["cycle"]


# ------------------------------------------------------------------ measures

def _fake(err, dt=DT, diverged=False):
    t = np.arange(err.shape[0]) * dt
    return SimpleNamespace(t=t, error=err, diverged=diverged)


def test_limit_cycle_detector_on_synthetic_errors():
    t = np.arange(int(6.0 / DT)) * DT
    rng = np.random.default_rng(0)
    slow = np.stack([0.01 * np.sin(2 * np.pi * 0.2 * t), 0.004 * np.sin(2 * np.pi * 0.2 * t)], 1)
    noise = 2e-4 * rng.standard_normal((t.size, 2))
    quiet = studies.limit_cycle(_fake(slow + noise), 0.5)
    assert quiet["cycle"] is False and quiet["band_rms"] < 0.5e-3
    cyc = slow + noise
    cyc[:, 1] += 5e-3 * np.sin(2 * np.pi * 5.4 * t) * (t > 3.0)
    loud = studies.limit_cycle(_fake(cyc), 0.5)
    assert loud["cycle"] is True and abs(loud["freq"] - 5.4) < 0.6
    assert studies.limit_cycle(_fake(cyc, diverged=True), 0.5)["cycle"] is None


def test_replay_reproduces_the_run_and_batch_equals_rls_without_prior_effect():
    r = simulate(load_scenario("fig8-pidac-si-improved"), t_end=4.0)
    t, L, T, upd, sig = studies.identification_data(r)
    np.testing.assert_array_equal(sig, r.sigma_hat)          # the same estimates, bit for bit
    assert not upd[t < 0.3].any() and upd[t >= 0.3 + DT].all()
    b = studies.batch_bound(r, [(0.3, 4.0)])[0]
    # with P0 = 100 the prior is negligible: RLS and batch agree on the well-determined terms
    np.testing.assert_allclose(b["rls"][7:9], b["batch"][7:9], atol=2e-4)


# ------------------------------------------------------------------ options

def test_defaults_are_the_papers_identification():
    p = IdentificationConfig()
    assert (p.signals, p.sigma0, p.p0, p.forgetting, p.detect, p.projection, p.filter_columns,
            p.warmup, p.excitation, p.trace_bound) == ("esds", "zero", 100.0, 1.0, False, False, False,
                                                       0.0, 0.0, math.inf)
    assert p.trace_max is None                  # unbounded is spelled None now (trace_bound = inf)
    # feedforward_at moved from the controller's options to the identification's
    assert ControllerConfig().feedforward == "none" and p.feedforward_at == "reference"


@pytest.mark.parametrize("bad", [{"refractory": -1.0}, {"blanking": 20.0}, {"reset_scope": "some"},
                                 {"projection_mode": "gentle"}, {"feedforward_at": "future"},
                                 {"filter_columns": "maybe"}])
def test_new_options_are_validated(bad):
    with pytest.raises(ScenarioError):
        load_scenario("fig8-pidac-si-improved").with_(controller={"identification": bad})


def test_study_scenarios_are_marked_and_load():
    for n in ("fig8-pidac-si-improved", "si-exciting", "pid-gravity-ff-vertical", "pidac-oracle",
              "pidac-mhat-zero", "pidac-mhat-scaled", "pidac-si-improved-mhat"):
        assert load_scenario(n).variant == "study"
