"""The exported C's stale-reading check (controller.stale_detect) against the Python controller.

Lockstep through a frozen encoder: the C step is fed the measured angles the Python controller
saw over a whole run with the encoder frozen (a 0.1 s freeze ridden through, a 1 s freeze that
reaches the safe output under each stale_action, latched to the end or thawed under each
stale_resume) and must give the same τ, σ̂ and flags (the
STALE and STALE_LIMIT bits included), to 1e-12 relative per sample. The freeze times (3.37 s)
are ones no built-in uses (as in tests/control/test_stale_reading.py). Without stale_detect the
check is not compiled in: the C then has no STALE bit, as the Python controller.
"""
from __future__ import annotations

import numpy as np
import pytest

import pidac
from export_helpers import assert_rel, exported, needs_c, record

pytestmark = needs_c

RTOL = 1e-12
STALE, LIMIT, RESYNC = int(pidac.Flag.STALE), int(pidac.Flag.STALE_LIMIT), int(pidac.Flag.RESYNC)


def _freeze(name, t0, seconds, **controller):
    return pidac.load_scenario(name).with_(faults={"freeze_start": t0, "freeze_end": t0 + seconds},
                                           controller=controller)


CASES = {
    "fig7-ride": ("fig7-pidac-vertical-tuned", 3.37, 0.1, {}),
    "fig8si-ride": ("fig8-pidac-si-vertical-tuned", 3.37, 0.1, {}),
    "fig7-limit-brake": ("fig7-pidac-vertical-tuned", 3.37, 1.0, {}),
    "fig8si-limit-brake": ("fig8-pidac-si-vertical-tuned", 3.37, 1.0, {}),
    "fig7-limit-hold": ("fig7-pidac-vertical-tuned", 3.37, 1.0, {"stale_action": "hold", "stale_resume": "thaw"}),
    "fig8si-limit-zero": ("fig8-pidac-si-vertical-tuned", 3.37, 1.0, {"stale_action": "zero", "stale_resume": "thaw"}),
    "fig7-limit-thaw": ("fig7-pidac-vertical-tuned", 3.37, 1.0, {"stale_resume": "thaw"}),
    "fig7-off": ("fig7-pidac-vertical-tuned", 3.37, 0.1, {"stale_detect": False}),
}


def _lockstep(sc, real="double"):
    r = record(sc)
    _, c = exported(sc, real=real)
    K = r["t"].shape[0]
    tau, sig, flags = np.zeros((K, c.n)), np.zeros((K, c.p)), np.zeros(K, dtype=np.int64)
    out = np.zeros(c.n)
    for k in range(K):
        c.step(r["q"][k], r["t"][k], out=out)
        tau[k], sig[k], flags[k] = out, c.sigma, int(c.flags)
    return r, tau, sig, flags


@pytest.mark.parametrize("case", list(CASES))
def test_lockstep_through_a_frozen_encoder(case):
    """τ, σ̂ and flags (STALE, STALE_LIMIT, RESYNC included) of the C equal the Python controller's."""
    name, t0, seconds, ctl = CASES[case]
    sc = _freeze(name, t0, seconds, **ctl)
    r, tau, sig, flags = _lockstep(sc)
    assert r["t"].shape[0] * sc.simulation.dt >= 14.99                     # a whole run
    assert_rel(tau, r["tau"], RTOL, f"{case}: τ")
    assert_rel(sig, r["sigma"], RTOL, f"{case}: σ̂")
    np.testing.assert_array_equal(flags, r["flags"])
    k0 = int(np.searchsorted(r["t"], t0))
    k1 = int(np.searchsorted(r["t"], t0 + seconds + 0.05))
    latched = seconds > sc.controller.stale_limit and sc.controller.stale_resume == "latch"
    if latched:
        # the safe output from the limit to the end of the run (stale_resume = "latch")
        k = int(np.flatnonzero(flags & LIMIT)[0])
        assert k0 < k < k1 and np.all(flags[k:] & (STALE | LIMIT) == STALE | LIMIT)
        assert not np.any(flags[k:] & RESYNC)
    elif ctl.get("stale_detect", True):
        # the check was exercised: flagged inside the freeze and only there, re-synced at the thaw
        k = np.flatnonzero(flags & STALE)
        assert k.size > 0 and k0 <= k[0] and k[-1] <= k1, (k[:3], k[-3:], k0, k1)
        assert np.any(flags[k0:k1] & RESYNC)
        assert np.any(flags & LIMIT) == (seconds > sc.controller.stale_limit)
    else:
        assert not np.any(flags & (STALE | LIMIT))


def test_the_check_is_compiled_in_only_when_chosen():
    """stale_detect = false: no stale code or state in the C (the state is smaller by 10 n + 4 values)."""
    on, c_on = exported("fig7-pidac-vertical-tuned")
    off, c_off = exported(pidac.load_scenario("fig7-pidac-vertical-tuned").with_(controller={"stale_detect": False}))
    assert "#define pidac_ctl_OPT_STALE 1".upper() in (on / "pidac_ctl.h").read_text().upper()
    assert "#define pidac_ctl_OPT_STALE 0".upper() in (off / "pidac_ctl.h").read_text().upper()
    assert c_on.state_size - c_off.state_size == (10 * c_on.n + 4) * 8


def test_float_build_flags_the_same_freeze():
    """The float build (single precision) through the 1 s freeze: the same STALE / STALE_LIMIT
    samples as the Python controller and τ within 1e-3 relative of its largest value."""
    sc = _freeze("fig7-pidac-vertical-tuned", 3.37, 1.0)
    r, tau, _, flags = _lockstep(sc, real="float")
    np.testing.assert_array_equal(flags & (STALE | LIMIT), r["flags"] & (STALE | LIMIT))
    scale = np.max(np.abs(r["tau"]), axis=0)
    assert np.all(np.abs(tau - r["tau"]) <= 1e-3 * scale), np.max(np.abs(tau - r["tau"]) / scale)


def test_closed_loop_with_the_brake_matches_python():
    """The C step driving pidac's plant (the Python loop, which brakes on STALE_LIMIT) through the
    1 s freeze: the same flags and the same true angles (to 1e-9 rad) as the Python controller
    stepping in the same loop."""
    from pidac.export.loader import simulate_with
    sc = _freeze("fig7-pidac-vertical-tuned", 3.37, 1.0)
    _, c = exported(sc)
    res_c = simulate_with(sc, c)
    res_py = simulate_with(sc, pidac.Controller.from_scenario(sc))
    assert np.any(np.asarray(res_py.flags) & LIMIT)
    np.testing.assert_array_equal(res_c.flags, res_py.flags)
    np.testing.assert_allclose(res_c.theta, res_py.theta, atol=1e-9, rtol=0)


@pytest.mark.parametrize("name", ["fig7-pidac-vertical-tuned", "fig8-pidac-si-vertical-tuned",
                                  "fig8-pidac-si-improved"])
def test_a_spike_inside_a_freeze_and_a_thaw_after_the_limit(name):
    """Scripted angles (a fault-free run's, frozen 1.0-1.2 s with a 0.5 rad spike at 1.1 s, then
    frozen 2.0-2.5 s, past the limit) into the Python controller and the C, alternating PFX_step
    and PFX_step_ref: the same τ and flags every sample (GLITCH | STALE at the spike), σ̂ at the end."""
    dt = pidac.load_scenario(name).simulation.dt
    q = pidac.simulate(name, t_end=3.0).theta.copy()
    t = np.arange(len(q)) * dt
    for a, b in ((1.0, 1.2), (2.0, 2.5)):
        i, j = int(np.searchsorted(t, a)), int(np.searchsorted(t, b))
        q[i:j] = q[i - 1]
    spike = int(np.searchsorted(t, 1.1))
    q[spike] += 0.5
    py = pidac.Controller.from_scenario(name)
    _, c = exported(name)
    seen = 0
    for k, qk in enumerate(q):
        tp = py.step(qk, t[k])
        if k % 2:
            tc = c.step(qk, t[k])
        else:
            tc = np.zeros(c.n)
            c.step_with_reference(qk, t[k], c.reference(t[k]), tc)
        assert_rel(tc, tp, RTOL, f"{name}: τ at sample {k}")
        assert int(c.flags) == int(py.flags), (k, c.flags, py.flags)
        seen |= int(py.flags)
        if k == spike:
            assert py.flags & pidac.Flag.GLITCH and py.flags & pidac.Flag.STALE
    assert seen & STALE and seen & LIMIT and seen & RESYNC
    assert_rel(c.sigma, py.sigma, RTOL, f"{name}: σ̂")
