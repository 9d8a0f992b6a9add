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


def _exciting_errors():
    """Relative errors of the base parameters carrying >= 1 % of the torque energy at the end of
    panda-pidac-si-exciting's 6 s exciting phase (the report's metric)."""
    from pidac.paper.robots_metrics import energy_share, reference_rows, relative_errors
    sc = pidac.load_scenario("panda-pidac-si-exciting")
    t_id, dt = sc.reference.identification_phase, sc.simulation.dt
    res = pidac.simulate(sc, t_end=t_id + 0.01)
    model = sc.arm.runtime()
    share = energy_share(model, reference_rows(pidac.Controller.from_scenario(sc), 0.0, t_id, dt),
                         res.sigma_true_before)
    big = np.flatnonzero(share >= 0.01)
    k = round(t_id / dt) // sc.simulation.log_stride
    return relative_errors(res.sigma_hat[k], res.sigma_true_before, big)


def test_exciting_phase_identifies_the_energetic_base_parameters():
    """Measured: 6 base parameters carry >= 1 % of the torque energy; median 2.7 %, worst 7.9 %,
    5 of 6 within 5 %. (With the base set LAPACK's pivoting chose on one BLAS kernel, before the
    fixed-order QR: 8 such parameters, median 0.9 %, worst 8.5 %, 7 of 8. The scenario before, with gains ρ* = 2.07
    times higher, the controller unaware of the effort limits and the paper's 4000-count encoder,
    chattered into the effort limits; the identifier fitted the commanded, not the applied torque,
    and its median error was 5-52 % depending on last-digit details.)"""
    e = _exciting_errors()
    assert len(e) == 6 and np.median(e) < 0.03 and np.max(e) < 0.15
    assert np.sum(e <= 0.05) >= 5
