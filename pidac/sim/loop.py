"""The closed loop: plant sampled every T with zero-order hold, controller, faults, observers.

Per sample k (t = k·T):

1. payload events due by t switch the plant's true parameters (and what an oracle sees);
2. sensor: θ_true(k) + faults (:func:`pidac.sim.faults.sensor_read`) → controller; a dropped
   sample keeps the previous command and skips the controller;
3. torque: the command, ``delay`` samples late (:func:`pidac.sim.faults.actuator_delay`),
   saturated by the plant;
4. observers: the log (every ``stride``-th sample) and, when enabled, the per-sample checks of
   :mod:`pidac.sim.monitor`; then the plant advances over [t_k, t_k+1] (jitter stretches it);
5. divergence: a non-finite state or |θ| past ``bound`` stops the run and is reported.

Two implementations of these steps, one per kind of plant:

- :func:`run_compiled`: the paper arm's native plant (RK4, :mod:`pidac.plants.native`) and its
  compiled controller, all in one compiled loop; it runs samples k0..k1-1 and keeps its state in
  :class:`LoopState`, so a long run (the soak) goes chunk by chunk;
- :func:`run_python`: any plant with the plant interface (MuJoCo, Pinocchio, a replay of
  recorded angles) and any :class:`~pidac.control.controller.Controller`, in Python, with
  observer callables for anything else (the identification study's replay).

The tests check the two give the same log on the paper arm.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import borrowed, njit
from ..blocks.reference import reference_into
from ..control.layout import PS, C, W
from ..flags import Flag
from ..control.paper_step import paper_step_arrays
from ..plants.native import clip_torque, rk4_advance
from .faults import MAX_DELAY, actuator_delay, jitter_interval, sensor_read
from .monitor import monitor_nonfinite, monitor_sample

_DROPPED = int(Flag.DROPPED_SAMPLE)
_STALE_LIMIT = int(Flag.STALE_LIMIT)
_BRAKE = 2.0                      # the code of controller.stale_action = "brake"

__all__ = ["LoopState", "Logs", "new_loop_state", "new_logs", "run_compiled", "run_python"]


class LoopState(NamedTuple):
    """The loop's own state (what persists between chunks of one run)."""
    ref: np.ndarray        # (3, n) reference of the sample
    qs: np.ndarray         # (n,) sensor reading
    cmd: np.ndarray        # (n,) controller command
    last_cmd: np.ndarray   # (n,) last command (kept on a dropped sample)
    tau: np.ndarray        # (n,) torque applied
    last_read: np.ndarray  # (n,) encoder's last reading (a frozen encoder repeats it)
    ring: np.ndarray       # (MAX_DELAY, n) actuator delay line
    ipos: np.ndarray       # (2,) int64: delay-line position, payload events applied


class Logs(NamedTuple):
    """Preallocated logs, one row every ``stride`` samples (σ̂ may have 0 rows)."""
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    sigma: np.ndarray
    flags: np.ndarray


def new_loop_state(n: int, q0) -> LoopState:
    """A fresh loop state for n joints starting at angles q0 (rad)."""
    z = np.zeros
    return LoopState(z((3, n)), z(n), z(n), z(n), z(n), np.array(q0, dtype=float), z((MAX_DELAY, n)),
                     z(2, dtype=np.int64))


def new_logs(n_samples: int, stride: int, n: int, p: int, log_sigma: bool) -> Logs:
    """Empty logs for n_samples samples kept every ``stride``-th, n joints, p parameters (σ̂ logged only if
    ``log_sigma``)."""
    m = (n_samples + stride - 1) // stride
    return Logs(np.zeros(m), np.zeros((m, n)), np.zeros((m, n)), np.zeros((m, n)),
                np.zeros((m if log_sigma else 0, p)), np.zeros(m, dtype=np.int64))


@njit
def _log(logs, r, t, q, ref, tau, sigma, flags):
    logs.t[r] = t
    for j in range(tau.shape[0]):
        logs.q[r, j] = q[j]
        logs.qd[r, j] = ref[0, j]
        logs.tau[r, j] = tau[j]
    logs.flags[r] = flags
    if logs.sigma.shape[0] > 0:
        for i in range(sigma.shape[0]):
            logs.sigma[r, i] = sigma[i]


@njit
def run_compiled(P, S, L, rp, rtab, fp, rnd, ev_t, ev_sigma, arm, lim, fmode, eps, dt, nsub, x,
                 k0, k1, bound, stride, logs, mon, angle_sum):
    """Samples k0..k1-1 of the closed loop on the paper arm's native plant; returns
    (samples done, diverged). ev_t (n_ev,), ev_sigma (n_ev + 1, 9): the true J before the
    first event and after each one; x = [θ, θ̇] is advanced in place; ``mon.st`` empty: no checks;
    ``angle_sum``: the plant's cos(θ1 + θ2) (:data:`pidac.models.paper_arm.ANGLE_SUM_CODES`)."""
    n = 2
    # views of these without reference counts (the caller holds them for the call)
    P, S, L, logs, mon = borrowed(P), borrowed(S), borrowed(L), borrowed(logs), borrowed(mon)
    rp, rtab, fp, rnd, ev_t, ev_sigma, arm, x = (borrowed(rp), borrowed(rtab), borrowed(fp), borrowed(rnd),
                                                 borrowed(ev_t), borrowed(ev_sigma), borrowed(arm), borrowed(x))
    cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp = P
    esds, sigma, Pc, rls_w, svf, id_ms, ms, wk, regs, M, psc, dz = S
    sig_true = psc[PS.TRUE]
    ev = L.ipos
    n_ev = ev_t.shape[0]
    checks = mon.st.shape[0] > 0
    J = ev_sigma[ev[1]]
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
            flags = _DROPPED                               # dropped: actuator keeps the last command
            for j in range(n):
                L.cmd[j] = L.last_cmd[j]
        else:
            flags = paper_step_arrays(cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp, esds, sigma, Pc,
                                      rls_w, svf, id_ms, ms, wk, regs, M, psc, dz, L.qs, t, L.ref, L.cmd)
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
            rk4_advance(J, arm, fmode, eps, x, L.tau[0], L.tau[1], jitter_interval(k, dt, fp, rnd) / nsub, nsub,
                        angle_sum)
        finite = True
        for i in range(2 * n):
            if not math.isfinite(x[i]):
                finite = False
        if checks and (bad or not finite):
            monitor_nonfinite(mon, k)
        if not finite or abs(x[0]) > bound or abs(x[1]) > bound:
            return k + 1, True
    return k1, False


def run_python(plant, ctl, L: LoopState, fp, rnd, events, k0: int, k1: int, dt: float, bound: float,
               stride: int, logs: Logs, observers=()):
    """Samples k0..k1-1 of the same loop in Python around any plant and controller; returns
    (samples done, diverged).

    ``events``: time-ordered list of (t, payload mass) applied with ``plant.set_payload``
    (``L.ipos[1]`` counts those applied); the controller's oracle then sees
    ``plant.true_model``. ``observers``: callables ``obs(k, t, q_true, ref, tau, flags, ctl)``
    called every sample after the plant step.
    """
    S = ctl.state
    ev = L.ipos
    brake = getattr(ctl.config, "stale_action", None) == "brake"

    def truth():
        m = plant.true_model
        S.psc[PS.TRUE] = m.params()
        S.work[W.ARM_TRUE] = m.armature
    truth()
    for k in range(k0, k1):
        t = k * dt
        changed = False
        while ev[1] < len(events) and t >= events[ev[1]][0] - 1e-12:
            plant.set_payload(events[ev[1]][1])
            ev[1] += 1
            changed = True
        if changed:
            truth()
        q = plant.q
        reference_into(ctl._rp, ctl._rtab, t, L.ref)
        if sensor_read(k, t, q, fp, rnd, L.last_read, L.qs):
            flags = _DROPPED                               # dropped: actuator keeps the last command
            L.cmd[:] = L.last_cmd
        else:
            flags = ctl.step_with_reference(L.qs, t, L.ref, L.cmd)
        L.last_cmd[:] = L.cmd
        actuator_delay(fp, L.ring, ev[0:1], L.cmd, L.tau)
        if flags & _STALE_LIMIT and brake:
            plant.reset(plant.q, np.zeros(len(L.tau)), getattr(plant, "t", t) + dt)   # the arm braked
            applied = np.zeros(len(L.tau))
        else:
            applied = np.asarray(plant.step(L.tau), dtype=float)
        if k % stride == 0:
            _log(logs, k // stride, t, q, L.ref, applied, S.sigma, flags)
        for obs in observers:
            obs(k, t, q, L.ref, applied, flags, ctl)
        qn, dqn = plant.q, plant.dq
        if not (np.all(np.isfinite(qn)) and np.all(np.isfinite(dqn))) or np.max(np.abs(qn)) > bound:
            return k + 1, True
    return k1, False
