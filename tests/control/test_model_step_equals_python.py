"""The compiled URDF sample (pidac.control.model_step, generated C model code) against the
Python composition around the model's methods (Pinocchio), sample by sample on recorded signals:
the same state in, the same torque, flags and state out to 1e-12."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("casadi")

from pidac.codegen.build import find_compiler  # noqa: E402
from pidac.control.controller import Controller  # noqa: E402
from pidac.flags import Flag  # noqa: E402
from pidac.sim.scenario import load_scenario  # noqa: E402
from pidac.sim.setup import make_plant  # noqa: E402

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")

DT = 0.002


def _pair(name, **changes):
    sc = load_scenario(name)
    cfg = sc.controller.runtime()
    ident = changes.pop("identification", None)
    if ident:
        cfg = dataclasses.replace(cfg, identification=dataclasses.replace(cfg.identification, **ident))
    cfg = dataclasses.replace(cfg, **changes)
    model, ref = sc.controller_arm.runtime(), sc.reference.runtime()
    py = Controller(cfg, model, dt=DT, reference=ref, compiled=False)
    cc = Controller(cfg, model, dt=DT, reference=ref, compiled=True)
    assert cc.compiled and not py.compiled
    return sc, py, cc


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.max(np.abs(a), initial=0.0)
    return np.max(np.abs(a - b), initial=0.0) / (scale if scale > 0 else 1.0)


def _replay(sc, py, cc, n, nan_at=None):
    """Closed loop on the Python controller (the recording); at each sample the compiled one gets
    the Python one's state and the same reading; returns the worst relative differences and flags."""
    plant = make_plant(sc)
    worst = dict(tau=0.0, sigma=0.0, P=0.0, M=0.0, work=0.0)
    flags = []
    for k in range(n):
        if k == n // 2:
            plant.set_payload(sc.payload[0].mp if sc.payload else 1.0)
        if nan_at is not None and k == nan_at:
            py.state.sigma[3] = np.nan
        for a, b in zip(cc.state, py.state):
            a[...] = b
        q = plant.q.copy()
        t = k * DT
        tau_c = cc.step(q, t)
        tau_p = py.step(q, t)
        assert cc.flags == py.flags, (k, cc.flags, py.flags)
        flags.append(int(py.flags))
        for key, a, b in (("tau", tau_p, tau_c), ("sigma", py.state.sigma, cc.state.sigma),
                          ("P", py.state.P, cc.state.P), ("M", py.state.M, cc.state.M),
                          ("work", py.state.work, cc.state.work)):
            if np.all(np.isfinite(a)):
                worst[key] = max(worst[key], _rel(a, b))
            else:
                np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        plant.step(tau_p)
    return worst, flags


def test_panda_pidac_si_compiled_sample_equals_python_composition():
    sc, py, cc = _pair("panda-pidac-si")
    worst, flags = _replay(sc, py, cc, 500)
    assert py.n_updates > 300                         # the identifier ran (warm-up 0.3 s)
    assert all(v <= 1e-12 for v in worst.values()), worst


def test_ur5_esds_signals_estimate_mass_and_friction_feedforward():
    """With the ESDS signals (θ̈ from the differentiator) the RLS update amplifies rounding: one
    ulp of noise on Λ moves the Python path's own σ̂ by ~1e-11 on this run. The model outputs
    (Λ, M) agree to 1e-12; σ̂ and τ agree within what that ulp noise does to the Python path."""
    from pidac.blocks.online_id import online_update
    from pidac.control.layout import MISC, PV, RG, W
    sc, py, cc = _pair("ur5-pidac-si", mass_matrix="estimate", mhat_fallback="nominal",
                       feedforward="gravity+friction", identification={"signals": "esds", "filter_columns": False})
    plant, rng = make_plant(sc), np.random.default_rng(0)
    worst = dict(lam=0.0, M=0.0, sigma=0.0, tau=0.0, ulp_sigma=0.0)
    for k in range(400):
        for a, b in zip(cc.state, py.state):
            a[...] = b
        before = [a.copy() for a in py.state]
        q, t = plant.q.copy(), k * DT
        tau_c, tau_p = cc.step(q, t), py.step(q, t)
        assert cc.flags == py.flags
        worst["lam"] = max(worst["lam"], _rel(py.state.regs[RG.LAM], cc.state.regs[RG.LAM]))
        worst["M"] = max(worst["M"], _rel(py.state.M, cc.state.M))
        worst["sigma"] = max(worst["sigma"], _rel(py.state.sigma, cc.state.sigma))
        worst["tau"] = max(worst["tau"], _rel(tau_p, tau_c))
        # the Python path's own update again, with Λ rounded differently by one ulp
        Lam = py.state.regs[RG.LAM] * (1.0 + 2.2e-16 * rng.standard_normal(py.state.regs[RG.LAM].shape))
        sig, P, w, ms = before[1], before[2], before[3], before[5]
        pv = py.params.pvec
        _, updated = online_update(py.params.idc, sig, P, w, Lam, py.state.work[W.TAU_ID].copy(), ms, pv[PV.SIG0],
                                   pv[PV.PDIR], pv[PV.FMASK], t, True, py.state.misc[MISC.AMAX])
        if updated:
            worst["ulp_sigma"] = max(worst["ulp_sigma"], _rel(py.state.sigma, sig))
        plant.step(tau_p)
    assert py.n_updates > 150
    assert worst["lam"] <= 1e-12 and worst["M"] <= 1e-12, worst
    assert worst["sigma"] <= worst["ulp_sigma"] and worst["tau"] <= worst["ulp_sigma"], worst


@pytest.mark.parametrize("fallback", ["nominal", "none"])
def test_nan_estimate_is_flagged_the_same_way(fallback):
    """A NaN in σ̂ during the warm-up (no update yet): M̂ is flagged on both paths, sample for
    sample; at the first update the identifier restarts (flagged) on both."""
    sc, py, cc = _pair("panda-pidac-si", mass_matrix="estimate", mhat_fallback=fallback)
    worst, flags = _replay(sc, py, cc, 200, nan_at=50)
    pd, restart = int(Flag.MHAT_NOT_PD), int(Flag.IDENTIFIER_RESTART)
    assert not any(f & pd for f in flags[:50])
    assert all(f & pd for f in flags[50:150])                   # warm-up 0.3 s: σ̂ stays NaN
    assert any(f & restart for f in flags[150:])
    assert worst["tau"] <= 1e-12, worst


def test_compiled_is_the_default_and_a_projection_keeps_python():
    sc = load_scenario("panda-pidac-si")
    assert Controller.from_scenario(sc).compiled
    assert not Controller.from_scenario(sc, compiled=False).compiled
    cfg = sc.controller.runtime()
    proj = dataclasses.replace(cfg, identification=dataclasses.replace(cfg.identification, projection=True))
    model = sc.controller_arm.runtime()
    assert not Controller(proj, model, dt=DT).compiled
    with pytest.raises(ValueError, match="projection"):
        Controller(proj, model, dt=DT, compiled=True)


def test_compiled_urdf_step_does_not_allocate_with_out():
    import tracemalloc
    sc = load_scenario("panda-pidac-si")
    c = Controller.from_scenario(sc)
    q, out = np.array(sc.simulation.initial_angle, float), np.zeros(7)
    for k in range(200):
        c.step(q, k * DT, out)
    tracemalloc.start()
    before = tracemalloc.take_snapshot()
    for k in range(200, 400):
        c.step(q, k * DT, out)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in after.compare_to(before, "filename") if s.size_diff > 0)
    assert grown < 2000, grown
