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
