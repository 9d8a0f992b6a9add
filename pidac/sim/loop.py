"""The closed loop: plant sampled every T with zero-order hold, controller, faults, logging.

Per sample k (t = k·T):
1. payload events due by t switch the plant's true parameters (and what an oracle sees)
2. sensor: θ_true(k) + faults (seeded noise, spikes, a frozen encoder) → controller
   (a dropped sample keeps the previous command and skips the controller)
3. torque: the command, optionally one sample late (actuator delay), saturated by the plant
4. log, then the plant advances over [t_k, t_k+1] (sample-time jitter stretches the interval)
5. divergence: a non-finite state or |θ| past ``bound`` stops the run and is reported

Steps 2-3 are :func:`sample_io`, shared by the compiled native loop (:func:`run_native`) and
the Python loop that drives any other plant (:func:`run_plant`, e.g. MuJoCo).
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import njit
from ..control.controller import controller_step
from ..plants.native import clip_torque, rk4_advance
from ..blocks.reference import reference_into

__all__ = ["run_native", "run_plant", "sample_io", "FAULT_FIELDS", "LoopBuffers"]

# fault pack: noise_std [rad], spike_prob, spike_mag [rad], freeze_t0, freeze_t1 [s],
# drop_prob, jitter (fraction of T), delay (samples: 0 or 1)
FAULT_FIELDS = ("noise_std", "spike_prob", "spike_mag", "freeze_t0", "freeze_t1",
                "drop_prob", "jitter", "delay")


@njit
def sample_io(k, t, x, cp, cs, rp, fp, rnd, J_true, arm_true, ref, qs, hold, tau):
    """Steps 2-3 for sample k: writes the torque to apply into ``tau``; returns fault bits.

    x: plant state [θ, θ̇]; hold (3, 2) rows = [last command, unused, last sensor reading]
    (the caller seeds row 2 with the initial angle, so an encoder frozen from t = 0 reads it).
    rnd (n, 7): seeded columns [spike, spike sign 1, spike sign 2, drop, noise 1, noise 2,
    jitter]: uniforms on [0, 1) except the noise (standard normal); 0 rows when no fault is on.
    """
    reference_into(rp, t, ref)
    have_rnd = rnd.shape[0] > 0
    for j in range(2):
        qs[j] = x[j]
        if have_rnd and fp[0] > 0.0:
            qs[j] += fp[0] * rnd[k, 4 + j]
    if fp[3] <= t < fp[4]:
        qs[0], qs[1] = hold[2, 0], hold[2, 1]        # frozen encoder: last reading repeats
    else:
        hold[2, 0], hold[2, 1] = qs[0], qs[1]
    if have_rnd and fp[1] > 0.0 and rnd[k, 0] < fp[1]:
        for j in range(2):
            qs[j] += fp[2] * (1.0 if rnd[k, 1 + j] < 0.5 else -1.0)
    flags = 0
    if have_rnd and fp[5] > 0.0 and rnd[k, 3] < fp[5]:
        flags = 64                                     # dropped: actuator keeps the last command
        cmd0, cmd1 = hold[0, 0], hold[0, 1]
    else:
        flags = controller_step(cp, cs, qs, t, ref, J_true, arm_true, tau)
        cmd0, cmd1 = tau[0], tau[1]
    if fp[7] >= 1.0:
        tau[0], tau[1] = hold[0, 0], hold[0, 1]        # one-sample actuator delay
    else:
        tau[0], tau[1] = cmd0, cmd1
    hold[0, 0], hold[0, 1] = cmd0, cmd1
    return flags


@njit
def run_native(cp, cs, rp, fp, rnd, ev_t, ev_J, arm, lim, fmode, eps, dt, nsub, x, n, bound,
               stride, log_t, log_q, log_qd, log_tau, log_sigma, log_flags):
    """Compiled closed loop over n samples on the native plant; returns (samples done, diverged).

    ev_t (n_ev,), ev_J (n_ev + 1, 9): true J before the first event and after each one.
    Logs every ``stride``-th sample into the preallocated arrays (log_sigma may have 0 rows).
    """
    ref = np.zeros((3, 2))
    qs = np.zeros(2)
    tau = np.zeros(2)
    hold = np.zeros((3, 2))
    hold[2, 0], hold[2, 1] = x[0], x[1]
    sigma = cs[4]
    J = ev_J[0]
    ie = 0
    n_ev = ev_t.shape[0]
    have_sigma = log_sigma.shape[0] > 0
    for k in range(n):
        t = k * dt
        while ie < n_ev and t >= ev_t[ie] - 1e-12:
            ie += 1
            J = ev_J[ie]
        flags = sample_io(k, t, x, cp, cs, rp, fp, rnd, J, arm, ref, qs, hold, tau)
        clip_torque(tau, lim)
        if k % stride == 0:
            r = k // stride
            log_t[r] = t
            log_q[r, 0], log_q[r, 1] = x[0], x[1]
            log_qd[r, 0], log_qd[r, 1] = ref[0, 0], ref[0, 1]
            log_tau[r, 0], log_tau[r, 1] = tau[0], tau[1]
            log_flags[r] = flags
            if have_sigma:
                for i in range(9):
                    log_sigma[r, i] = sigma[i]
        h = dt
        if rnd.shape[0] > 0 and fp[6] > 0.0:
            h = dt * (1.0 + fp[6] * (2.0 * rnd[k, 6] - 1.0))
        rk4_advance(J, arm, fmode, eps, x, tau[0], tau[1], h / nsub, nsub)
        if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])
                and math.isfinite(x[3])) or abs(x[0]) > bound or abs(x[1]) > bound:
            return k + 1, True
    return n, False


def run_plant(plant, cp, cs, rp, fp, rnd, events, n, dt, bound, stride, logs):
    """The same loop in Python around any plant with the plant interface (e.g. MuJoCo).

    ``events``: list of (t, ArmParams) applied with ``plant.set_arm``. Returns (done, diverged).
    """
    log_t, log_q, log_qd, log_tau, log_sigma, log_flags = logs
    ref = np.zeros((3, 2))
    qs = np.zeros(2)
    tau = np.zeros(2)
    hold = np.zeros((3, 2))
    x = np.zeros(4)
    hold[2] = plant.q
    sigma = cs[4]
    J = plant.arm.base_params()
    arm = plant.arm.armature()
    pending = sorted(events, key=lambda e: e[0])
    for k in range(n):
        t = k * dt
        while pending and t >= pending[0][0] - 1e-12:
            plant.set_arm(pending.pop(0)[1])
            J = plant.arm.base_params()
        x[:2] = plant.q
        x[2:] = plant.dq
        flags = sample_io(k, t, x, cp, cs, rp, fp, rnd, J, arm, ref, qs, hold, tau)
        applied = plant.step(tau)
        if k % stride == 0:
            r = k // stride
            log_t[r] = t
            log_q[r] = x[:2]
            log_qd[r] = ref[0]
            log_tau[r] = applied
            log_flags[r] = flags
            if log_sigma.shape[0] > 0:
                log_sigma[r] = sigma
        q = plant.q
        if not np.all(np.isfinite(q)) or not np.all(np.isfinite(plant.dq)) or np.max(np.abs(q)) > bound:
            return k + 1, True
    return n, False


class LoopBuffers:
    """Preallocated log arrays for a run of n samples logged every ``stride``."""

    def __init__(self, n: int, stride: int, log_sigma: bool):
        m = (n + stride - 1) // stride
        self.t = np.zeros(m)
        self.q = np.zeros((m, 2))
        self.qd = np.zeros((m, 2))
        self.tau = np.zeros((m, 2))
        self.sigma = np.zeros((m if log_sigma else 0, 9))
        self.flags = np.zeros(m, dtype=np.int64)

    def as_tuple(self):
        return self.t, self.q, self.qd, self.tau, self.sigma, self.flags


