"""PID-DAC+SI on the Panda identifies (short), and a costly projection is not made every sample."""
from __future__ import annotations

import numpy as np

import pidac
from pidac.control.controller import Controller
from pidac.control.flags import Flag
from pidac.paper.robots_metrics import gravity_columns


def test_panda_si_identifies_the_payload_gravity():
    """The controller's model assumes no payload; the arm carries 2 kg at the flange. After 3 s
    the identified gravity torque error at the task's postures is below the
    model's: at most half of it (independent truth: the plant's model with the payload)."""
    sc = pidac.load_scenario("panda-pidac-si").with_(
        arm={"mp": 2.0}, payload=[], controller={"model_payload": 0.0})
    res = pidac.simulate(sc, t_end=3.0)
    assert not res.diverged
    model = sc.arm.runtime()
    truth, wrong, est = res.sigma_true, model.with_payload(0.0).params(), res.sigma_hat[-1]
    grav = gravity_columns(model)
    z = np.zeros(model.n)
    qs = [np.asarray(sc.reference.offset) + 0.3 * np.sin(a) for a in np.linspace(0, 2 * np.pi, 9)]
    e_model = max(np.linalg.norm(model.regressor(q, z, z)[:, grav] @ (wrong - truth)[grav]) for q in qs)
    e_est = max(np.linalg.norm(model.regressor(q, z, z)[:, grav] @ (est - truth)[grav]) for q in qs)
    assert e_model > 5.0                               # N m: 2 kg at the flange matters
    assert e_est < 0.5 * e_model                       # measured: 0.44 after 3 s


class _Counting:
    """A URDF model that counts its projections (everything else delegated)."""

    def __init__(self, m):
        self._m, self.calls = m, 0

    def __getattr__(self, name):
        return getattr(self._m, name)

    def with_payload(self, mass):
        return _Counting(self._m.with_payload(mass))

    def project(self, sigma, P=None):
        self.calls += 1
        return self._m.project(sigma, P)


def test_costly_projection_at_most_every_250_samples():
    sc = pidac.load_scenario("panda-pidac-si").with_(controller={"mass_matrix": "estimate"})
    model = _Counting(sc.arm.runtime())
    cfg = sc.controller.runtime()
    ctl = Controller(cfg, model, dt=sc.simulation.dt, reference=sc.reference.runtime())
    bad = model.params().copy()
    bad[: len(bad) // 2] *= -1.0                      # an estimate whose M̂ is indefinite
    ctl.state.sigma[...] = bad
    taus = []
    for k in range(600):
        t = k * ctl.dt
        taus.append(ctl.step(ctl.reference(t)[0], t))
        if k == 0:
            assert ctl.flags & Flag.MHAT_NOT_PD
    assert 1 <= model.calls <= 3                       # 600 samples: at t = 0, 0.5 s (, 1.0 s)
    assert np.all(np.isfinite(taus))
    M = np.asarray(ctl.state.M)
    assert np.linalg.eigvalsh(0.5 * (M + M.T))[0] > 0  # the DAC's M̂ is positive definite
