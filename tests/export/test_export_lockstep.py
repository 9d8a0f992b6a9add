"""The exported C against the Python controller: lockstep over whole runs, closed loop, reset.

Lockstep: the C step is fed the measured angles the Python controller saw over a whole run
(the scenario's plant in pidac's Python loop) and must give the same τ, σ̂ and flags, to 1e-12
relative per sample (the C is the same arithmetic in the same order, so in practice equal).
The option variants cover the C's compile-time branches the built-in scenarios do not.
"""
from __future__ import annotations

import numpy as np
import pytest

import pidac
from export_helpers import assert_rel, exported, needs_c, record
from pidac.export.loader import simulate_with
from pidac.sim.scenario import load_scenario

pytestmark = needs_c

RTOL = 1e-12


def _variants():
    f8 = load_scenario("fig8-pidac-si-improved")
    f7 = load_scenario("fig7-pidac-vertical")
    f8v = load_scenario("fig8-pidac-si-vertical")
    return {
        # glitches, a frozen encoder that thaws (re-sync), noise: the sense path's checks
        "faults": f8.with_(faults={"spike_prob": 0.005, "spike_mag": 0.5, "freeze_start": 6.2, "freeze_end": 6.26,
                                   "noise_std": 1e-4}, controller={"glitch_threshold": 0.02}),
        # the other readings of Eq. 1, the other ESDS discretization, Σe, a truncating encoder,
        # saturation with anti-windup
        "readings": f7.with_(controller={"memory": "prefilter", "lpf_position": "whole",
                                         "esds_method": "semi-implicit", "esds_substeps": 2, "integral": "sum",
                                         "integral_limit": 0.5, "encoder_rounding": "floor",
                                         "torque_limit": [0.4, 0.15]}),
        # M̂ from the estimates with the nominal fallback, friction feedforward at θ_m, forgetting
        # with a trace bound, detection resetting all but friction, excitation gate
        "estimate": f8v.with_(controller={"mass_matrix": "estimate", "mhat_fallback": "nominal",
                                          "feedforward": "gravity+friction", "identification": {
                                              "forgetting": 0.995, "trace_max": 1e3, "detect": True,
                                              "reset_scope": "payload", "excitation": 0.1,
                                              "feedforward_at": "measured"}}),
        # PID (no DAC) with the identifier on filtered signals, a full covariance reset, the clamp
        # projection, no low-pass, the dac memory
        "pid-svf": f8.with_(controller={"kind": "pid", "lpf_position": "none", "memory": "dac", "identification": {
            "filter_columns": False, "reset_scope": "all", "projection_mode": "clamp"}}),
    }


SCENARIOS = ["fig7-pidac-vertical", "fig8-pidac-si-improved", "fig6-pid-vertical", "fig8-pidac-si-vertical",
             "pid-gravity-ff-vertical", "pidac-mhat-zero", "pidac-si-improved-mhat", "si-exciting",
             "faults", "readings", "estimate", "pid-svf"]
_RUNS: dict = {}


def _scenario(name):
    return _variants()[name] if name in ("faults", "readings", "estimate", "pid-svf") else name


def _run(name):
    if name not in _RUNS:
        _RUNS[name] = record(_scenario(name))
    return _RUNS[name]


@pytest.mark.parametrize("name", SCENARIOS)
def test_lockstep_whole_run(name):
    """τ, σ̂ and flags of the C step (its own reference) equal the Python controller's, every sample."""
    r = _run(name)
    _, c = exported(_scenario(name))
    K = r["t"].shape[0]
    assert K * 2e-3 >= 14.99 or name == "readings"     # a whole 15 s run (the variant may diverge)
    tau, sig, flags = np.zeros((K, c.n)), np.zeros((K, c.p)), np.zeros(K, dtype=np.int64)
    out = np.zeros(c.n)
    for k in range(K):
        c.step(r["q"][k], r["t"][k], out=out)
        tau[k], sig[k], flags[k] = out, c.sigma, int(c.flags)
    assert_rel(tau, r["tau"], RTOL, f"{name}: τ")
    assert_rel(sig, r["sigma"], RTOL, f"{name}: σ̂")
    np.testing.assert_array_equal(flags, r["flags"])
    if name == "faults":                     # the checks were exercised
        assert np.any(flags & int(pidac.Flag.GLITCH)) and np.any(flags & int(pidac.Flag.RESYNC))
    if name == "readings":
        assert np.any(flags & int(pidac.Flag.SATURATED))


@pytest.mark.parametrize("name", ["fig8-pidac-si-improved", "si-exciting"])
def test_lockstep_with_reference_from_the_caller(name):
    """The step variant fed the recorded θ_d, θ̇_d, θ̈_d gives the same as the Python controller."""
    r = _run(name)
    _, c = exported(_scenario(name))
    c.reset()
    K = r["t"].shape[0]
    tau = np.zeros((K, c.n))
    for k in range(K):
        c.step_with_reference(r["q"][k], r["t"][k], r["ref"][k], tau[k])
    assert_rel(tau, r["tau"], RTOL, f"{name}: τ (step_ref)")
    np.testing.assert_allclose(c.reference(r["t"][-1]), r["ref"][-1], rtol=1e-15, atol=0)


@pytest.mark.parametrize("name", ["fig7-pidac-vertical", "fig8-pidac-si-improved"])
def test_closed_loop_rms_matches_python(name):
    """The C step driving pidac's plant gives the Python run's RMS error within 1 %."""
    _, c = exported(name)
    c.reset()
    res_c = simulate_with(name, c)
    res_py = pidac.simulate(name)
    assert not res_c.diverged and not res_py.diverged
    rc, rp = np.array(res_c.summary()["rms_error"]), np.array(res_py.summary()["rms_error"])
    assert np.all(np.abs(rc - rp) <= 0.01 * rp), (rc, rp)


def test_reset_starts_again():
    """After reset the C gives the first samples again, bit for bit; flags and σ̂ as at the start."""
    r = _run("fig8-pidac-si-improved")
    _, c = exported("fig8-pidac-si-improved")
    c.reset()
    first = [c.step(r["q"][k], r["t"][k]) for k in range(400)]
    s400 = c.sigma
    c.reset()
    np.testing.assert_array_equal(c.sigma, pidac.Controller.from_scenario("fig8-pidac-si-improved").sigma)
    again = [c.step(r["q"][k], r["t"][k]) for k in range(400)]
    np.testing.assert_array_equal(np.array(first), np.array(again))
    np.testing.assert_array_equal(c.sigma, s400)
