"""The closed loop of a URDF arm, compiled whole: the compiled plant and the compiled sample.

The steps of :mod:`pidac.sim.loop` (payload events, sensor faults, dropped samples, actuator
delay, saturation, log, checks, plant, divergence) with the plant of
:mod:`pidac.plants.compiled_urdf` (generated ABA, RK4 sub-steps) and the controller sample of
:mod:`pidac.control.model_step` (generated model code). :func:`pidac.sim.loop.run_python` with a
:class:`~pidac.plants.compiled_urdf.CompiledUrdfPlant` runs the same steps from Python; the
tests check both give the same log.
"""
from __future__ import annotations

import math

from .._jit import borrowed, njit
from ..blocks.reference import reference_into
from ..control.layout import PS, C, W
from ..control.model_step import model_step_arrays
from ..flags import Flag
from ..plants.compiled_urdf import urdf_rk4_advance
from ..plants.native import clip_torque
from .faults import actuator_delay, jitter_interval, sensor_read
from .loop import _BRAKE, _STALE_LIMIT, _log
from .monitor import monitor_nonfinite, monitor_sample

__all__ = ["run_compiled_model"]

_DROPPED = int(Flag.DROPPED_SAMPLE)


@njit
def run_compiled_model(P, S, L, rp, rtab, fp, rnd, ev_t, ev_sigma, ev_mp, arm_true, fa, cb, fd, fv, fc, lim,
                       fmode, eps, dt, nsub, x, pwk, k0, k1, bound, stride, logs, mon):
    """Samples k0..k1-1; returns (samples done, diverged). ev_t (n_ev,); ev_sigma (n_ev + 1, p)
    the true base parameters (what an oracle sees) and ev_mp (n_ev + 1, 1) the payload [kg],
    before the first event and after each one; x = [q; q̇] (2n,) advanced in place."""
    # views of these without reference counts (the caller holds them for the call)
    P, S, L, logs, mon = borrowed(P), borrowed(S), borrowed(L), borrowed(logs), borrowed(mon)
    rp, rtab, fp, rnd, ev_t, ev_sigma, arm_true, x, pwk = (borrowed(rp), borrowed(rtab), borrowed(fp), borrowed(rnd),
                                                           borrowed(ev_t), borrowed(ev_sigma), borrowed(arm_true),
                                                           borrowed(x), borrowed(pwk))
    cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp = P
    esds, sigma, Pc, rls_w, svf, id_ms, ms, wk, regs, M, psc, dz = S
    n = L.qs.shape[0]
    sig_true = psc[PS.TRUE]
    ev = L.ipos
    n_ev = ev_t.shape[0]
    checks = mon.st.shape[0] > 0
    for j in range(n):
        wk[W.ARM_TRUE, j] = arm_true[j]
    for k in range(k0, k1):
        t = k * dt
        while ev[1] < n_ev and t >= ev_t[ev[1]] - 1e-12:
            ev[1] += 1
        J = ev_sigma[ev[1]]
        for i in range(J.shape[0]):
            sig_true[i] = J[i]
        reference_into(rp, rtab, t, L.ref)
        flags = 0
        if sensor_read(k, t, x, fp, rnd, L.last_read, L.qs):
            flags = _DROPPED
            for j in range(n):
                L.cmd[j] = L.last_cmd[j]
        else:
            flags = model_step_arrays(cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp, esds, sigma, Pc, rls_w,
                                      svf, id_ms, ms, wk, regs, M, psc, dz, fa, cb, L.qs, t, L.ref, L.cmd)
        for j in range(n):
            L.last_cmd[j] = L.cmd[j]
        actuator_delay(fp, L.ring, ev[0:1], L.cmd, L.tau)
        clip_torque(L.tau, lim)
        if k % stride == 0:
            _log(logs, k // stride, t, x, L.ref, L.tau, sigma, flags)
        bad = monitor_sample(mon, k, flags, L.ref, x, L.tau, sigma, Pc) if checks else False
        if flags & _STALE_LIMIT and cfg[C.STALE_ACTION] == _BRAKE:
            for j in range(n):
                x[n + j] = 0.0                             # the brake holds the arm where it is
        else:
            urdf_rk4_advance(fd, x, L.tau, ev_mp[ev[1]], fv, fc, fmode, eps, jitter_interval(k, dt, fp, rnd) / nsub,
                             nsub, pwk)
        finite = True
        for i in range(2 * n):
            if not math.isfinite(x[i]):
                finite = False
        if checks and (bad or not finite):
            monitor_nonfinite(mon, k)
        big = False
        for j in range(n):
            if abs(x[j]) > bound:
                big = True
        if not finite or big:
            return k + 1, True
    return k1, False
