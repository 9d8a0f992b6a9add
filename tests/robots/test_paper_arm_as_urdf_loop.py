"""Issue 11 item 9: the paper's arm as a URDF through the same controller and loop gives the
same closed-loop log as the hand-written model (compiled loop, native plant) for PID-DAC.

Second implementation: Pinocchio (URDF, base parameters, ABA plant, Python loop) against the
closed-form Eq. 4-6 model in the compiled loop. The encoder is ideal here: a quantizer turns a
difference of one ulp at a rounding boundary into one encoder step (measured with the paper's
2π/4000: 1.7e-3 / 3.2e-3 rad after 1.6 s), which is not a model difference.
"""
from __future__ import annotations

import numpy as np

import pidac
from pidac.sim.scenario import parse_scenario


def _pair(t_end):
    sc = pidac.load_scenario("fig7-pidac-vertical").with_(controller={"encoder_resolution": 0.0})
    d = sc.model_dump()
    arm = {"robot": "paper", "mp": d["arm"]["mp"], "rotor_inertia": list(d["arm"]["rotor_inertia"])}
    sc_u = parse_scenario({**d, "arm": arm, "name": "paper-as-urdf"})
    return pidac.simulate(sc, t_end=t_end), pidac.simulate(sc_u, t_end=t_end)


def test_same_closed_loop_log_15s():
    a, b = _pair(15.0)
    assert a.meta["plant"] == b.meta["plant"] == "native"
    assert a.t_change == b.t_change == 7.5
    assert not a.diverged and not b.diverged
    assert np.max(np.abs(a.theta - b.theta)) < 1e-9
    assert np.max(np.abs(a.tau - b.tau)) < 1e-6
    assert np.max(np.abs(a.error)) > 1e-3           # a real trajectory, not a trivial one
