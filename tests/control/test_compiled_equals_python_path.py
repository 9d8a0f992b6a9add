"""The two compositions of a controller sample agree bit for bit on the paper's arm.

``Controller(..., compiled=True)`` runs the whole sample as one compiled kernel
(pidac.control.paper_step); ``compiled=False`` composes the same phases from Python around the
model's methods (the path every other model takes). Fed the same readings, they must give the
same torques, flags and estimates, for every controller option the paper's scenarios use.
"""
from __future__ import annotations

import numpy as np
import pytest

import pidac
from pidac.control.controller import Controller
from pidac.control.layout import PS, W

SCENARIOS = ["fig6-pid-vertical", "fig7-pidac-vertical", "fig8-pidac-si-vertical", "fig8-pidac-si-improved",
             "pid-gravity-ff-vertical", "pidac-oracle", "pidac-mhat-zero", "pidac-mhat-scaled",
             "pidac-si-improved-mhat", "si-exciting"]


@pytest.mark.parametrize("name", SCENARIOS)
def test_python_composition_replays_the_compiled_one(name):
    sc = pidac.load_scenario(name)
    res = pidac.simulate(sc, t_end=3.0)
    cfg, arm, dt = sc.controller.runtime(), sc.arm.runtime(), sc.simulation.dt
    ref = sc.reference.runtime()
    a = Controller(cfg, arm, dt=dt, reference=ref, compiled=True)
    b = Controller(cfg, arm, dt=dt, reference=ref, compiled=False)
    for c in (a, b):
        c.state.psc[PS.TRUE] = arm.params()
        c.state.work[W.ARM_TRUE] = arm.armature
    rng = np.random.default_rng(1)
    for k, q in enumerate(res.theta):
        qs = q + (0.3 if k == 700 else 0.0) * rng.standard_normal(2)     # one glitch on the way
        ta = a.step(qs, k * dt)
        tb = b.step(qs, k * dt)
        assert np.array_equal(ta, tb), (k, ta, tb)
        assert a.flags == b.flags, k
    assert np.array_equal(a.sigma, b.sigma) and np.array_equal(a.P, b.P)


def test_both_paths_flag_a_non_finite_estimate_the_same_way():
    sc = pidac.load_scenario("fig8-pidac-si-vertical").with_(controller={"identification": {"warmup": 100.0}})
    cfg, arm, dt = sc.controller.runtime(), sc.arm.runtime(), sc.simulation.dt
    ctls = [Controller(cfg, arm, dt=dt, compiled=c) for c in (True, False)]
    for c in ctls:
        c.state.sigma[8] = np.nan               # a gravity estimate gone bad; J1-J3 still finite
    taus = [c.step(np.zeros(2), 0.0) for c in ctls]
    assert ctls[0].flags == ctls[1].flags and ctls[0].flags & pidac.Flag.MHAT_NOT_PD
    assert np.array_equal(taus[0], taus[1])
