"""Sensor and sample faults in the linear loop: a frozen encoder, dropped samples, spikes.

The loop of :mod:`.tracking` (error coordinates, the torque the reference needs as the
disturbance) stepped with the plant and the controller apart, so the measurement can be
overridden (the order of :mod:`pidac.sim.loop`):

    θ_m(k) = θ_d(k) + δθ(k) + spike(k), or the last reading while the encoder is frozen
    dropped sample: the controller is not stepped and the actuator keeps the last command
    τ(k) = τ_cmd(k − d);  x(k+1) = Φ x(k) + Γ (τ(k) − τ_need(k))

What it leaves out is what makes a real freeze worse: after the thaw the reading jumps by
the motion missed; past ``glitch_threshold`` (0.2 rad) the controller holds its torque and
restarts the ESDS (:mod:`pidac.control.controller`), and the ESDS saturates on the jump.
``thaw_jump`` reports that jump, so the cases where the linear picture stops are visible.
Units: rad, s.
"""
from __future__ import annotations

import math

import numpy as np

from .access import LoopSpec
from .controller_lin import controller_matrices
from .plant_lin import discrete_plant, reference_point
from .tracking import _inputs

__all__ = ["freeze_check", "simulate_faults"]


def simulate_faults(spec: LoopSpec, U: np.ndarray, *, freeze: tuple | None = None, drop=None, spikes=None,
                    delay: int | None = None, t_conf: float = 0.0) -> dict:
    """Linear run over the inputs U (:func:`pidac.analysis.tracking._inputs`).

    ``freeze``: (t0, t1) [s] of a frozen encoder; ``drop``: bool array, dropped samples;
    ``spikes``: array (N, n) added to the reading [rad]. Returns the true error θ_d − θ per
    sample (N, n) and the jump of the reading at the thaw (n,) [rad]."""
    n, N, T = spec.n, U.shape[0], spec.dt
    d = spec.delay if delay is None else int(delay)
    P = discrete_plant(spec, t_conf)
    Phi, Gam = np.asarray(P.A, float), np.asarray(P.B, float)
    c = controller_matrices(spec, spec.model_M(reference_point(spec, t_conf)[0]))
    xp = np.zeros(2 * n)
    xp[n:] = -reference_point(spec, 0.0)[1]
    xc = np.zeros(c.A.shape[0])
    buf = [np.zeros(n) for _ in range(d)]
    cmd = np.zeros(n)
    hold = None
    jump = np.zeros(n)
    err = np.empty((N, n))
    for k in range(N):
        t = k * T
        qd = U[k, n:2 * n]
        reading = qd + xp[:n] + (spikes[k] if spikes is not None else 0.0)
        frozen = freeze is not None and freeze[0] <= t < freeze[1]
        if frozen:
            hold = reading if hold is None else hold
            reading = hold
        elif hold is not None:
            jump = reading - hold
            hold = None
        err[k] = -xp[:n]
        if drop is None or not drop[k]:
            w = np.concatenate([reading, U[k, n:4 * n]])
            cmd = c.C @ xc + c.D @ w
            xc = c.A @ xc + c.B @ w
        if d:
            buf.append(cmd.copy())
            tau = buf.pop(0)
        else:
            tau = cmd
        xp = Phi @ xp + Gam @ (tau + U[k, 4 * n:])
        if not np.all(np.isfinite(xp)) or np.max(np.abs(xp[:n])) > 10.0:
            err[k:] = np.nan
            break
    return {"error": err, "thaw_jump": jump}


def freeze_check(spec: LoopSpec, t0: float = 5.0, duration: float = 0.1, factor: float = 2.0,
                 t_end: float | None = None) -> dict:
    """The frozen-encoder fault of the fault table in the linear loop: the largest error
    without and with a freeze over [t0, t0 + duration), the bound ``factor`` × the first, and
    the reading's jump at the thaw [rad]."""
    t_end = spec.t_end if t_end is None else t_end
    U = _inputs(spec, int(round(t_end / spec.dt)))
    T = spec.dt
    base = simulate_faults(spec, U)["error"]
    fr = simulate_faults(spec, U, freeze=(t0 - 0.5 * T, t0 + duration - 0.5 * T))
    mx = np.nanmax(np.abs(base), axis=0) if np.all(np.isfinite(base)) else np.full(spec.n, math.inf)
    e = fr["error"]
    mf = np.max(np.abs(e), axis=0) if np.all(np.isfinite(e)) else np.full(spec.n, math.inf)
    return {"max_error": mx, "max_error_frozen": mf, "bound": factor * mx,
            "kept": bool(np.all(mf <= factor * mx)), "thaw_jump": np.abs(fr["thaw_jump"])}


def freeze_family(sc, factors=(0.25, 0.5, 1.0, 2.0, 4.0), t0: float = 5.0, duration: float = 0.1) -> list[dict]:
    """The frozen-encoder check along a family of designs: Kp, Ki, Kd and the LPF cut-off of
    ``sc`` scaled by each factor c (Kp, Kd by c, Ki by c², cut-off by c: the loop's frequency
    scale). Per design: predicted RMS after the change, max error without and with the freeze,
    the bound, the thaw jump [rad], and whether the loop is stable at all."""
    from .access import loop_spec
    from .analyze import analyze_spec
    from .tracking import after_change_spec, predict_tracking
    out = []
    c0 = sc.controller
    for c in factors:
        keys = {"kp": [v * c for v in c0.kp], "ki": [v * c * c for v in c0.ki], "kd": [v * c for v in c0.kd],
                "lpf_cutoff_hz": min(c0.lpf_cutoff_hz * c, 0.45 / sc.simulation.dt)}
        s = sc.with_(controller=keys)
        spec = loop_spec(s)
        a = analyze_spec(spec, configs=2, quasi_linear=False)
        row = {"factor": c, "stable": a.stable}
        if a.frozen_stable:
            tr = predict_tracking(spec, 0.0, after_change_spec(spec, s))
            fz = freeze_check(spec, t0, duration)
            row.update(rms_after=tr["rms_after"], **fz)
        out.append(row)
    return out
