"""The linearized sampled loop of one joint under a law, for the gain rule.

One joint of unit inertia under zero-order hold,

    θ(k+1) = θ(k) + T θ̇(k) + ½T² τ(k),   θ̇(k+1) = θ̇(k) + T τ(k),

the shared sense phase (the ESDS twice, :func:`pidac.blocks.esds.esds_step`, inside its
boundary layer where it is linear: no quantization, no saturation) and the law's own kernel,
at rest (θ_d = 0). The closed-loop matrix A is built column by column from one sample's
response to a small perturbation of each state (the kernels are linear there); the loop is
stable iff its spectral radius ρ(A) < 1. A law that inverts a model M̂ = c·M sees this loop
with inertia 1 and model c in every mode of M, so c is the only model parameter.

What it leaves out: the ESDS's sliding-mode saturation (its rate limits UR²), the encoder,
the coupling through M(θ) away from θ0, gravity's slope: a linear-stable design can still
fall into a limit cycle, which only the closed-loop runs show.
"""
from __future__ import annotations

import numpy as np

from ...blocks.esds import ESDSParams, esds_step
from .ctc import ctc_law
from .indi import INDIParams, indi_law
from .tdc import TDCParams, tdc_law

__all__ = ["indi_radius", "loop_radius", "stable_interval", "tdc_radius"]


_NOT_STATE = {"wk", "W", "G", "kappa", "started"}


def _packs(stages, dt):
    return [ESDSParams(ur2=u, s=s, phi=ph, dt=dt).pack(1) for u, s, ph in stages]


def loop_radius(law: str, params, stages, dt: float) -> float:
    """ρ(A) of the module docstring for ``law`` in {"ctc", "tdc", "indi"} with its 1-joint
    ``params`` (for "ctc" a pair (CTCParams, c)); ``stages``: the ESDS (ur2, s, phi) of each stage."""
    p1, p2 = _packs(stages, dt)
    if law == "ctc":
        cparams, c = params
        pk, st0 = cparams.pack(1), cparams.fresh_state(1)
    else:
        pk, st0 = params.pack(1), params.fresh_state(1)
    if law == "indi":
        st0.started[0] = 1.0
    # the dynamic states; workspaces and (with adaptation off) constant estimates are not
    dyn = [f for f in st0._fields if f not in _NOT_STATE]
    sizes = [2, 2, 2, 1] + [getattr(st0, f).size for f in dyn]
    cuts = np.cumsum([0] + sizes)
    ref = np.zeros((3, 1))

    def step(x):
        parts = [x[cuts[i]:cuts[i + 1]].copy() for i in range(len(sizes))]
        plant, x1, x2, tp = parts[:4]
        fields = {f: getattr(st0, f).copy() for f in st0._fields}
        for f, v in zip(dyn, parts[4:]):
            fields[f] = v.reshape(getattr(st0, f).shape)
        st = type(st0)(**fields)
        qm = plant[:1].copy()
        ve, ae, out = np.zeros(1), np.zeros(1), np.zeros(1)
        esds_step(p1, x1, qm, ve)
        esds_step(p2, x2, ve, ae)
        if law == "tdc":
            tdc_law(pk, st, ref, qm, ve, ae, tp, out)
        elif law == "indi":
            indi_law(pk, st, ref, qm, ve, ae, tp, out)
        else:
            ctc_law(pk, st, ref, qm, ve, np.array([[c]]), np.zeros(1), out)
        u = out[0]
        nxt = [np.array([plant[0] + dt * plant[1] + 0.5 * dt * dt * u, plant[1] + dt * u]), x1, x2, out]
        return np.concatenate(nxt + [getattr(st, f).ravel() for f in dyn])

    x0 = np.concatenate([np.zeros(7)] + [getattr(st0, f).ravel() for f in dyn])
    base = step(x0)
    eps = 1e-7
    A = np.column_stack([(step(x0 + eps * np.eye(x0.size)[i]) - base) / eps for i in range(x0.size)])
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def stable_interval(radius, lo: float, hi: float, n: int = 60, iters: int = 40):
    """(a, b): the interval of c in [lo, hi] (log scale) around the most stable c where
    radius(c) < 1, edges refined by bisection; None if no c is stable."""
    cs = np.geomspace(lo, hi, n)
    r = np.array([radius(c) for c in cs])
    k = int(np.argmin(r))
    if r[k] >= 1.0:
        return None

    def edge(inside, outside):
        for _ in range(iters):
            mid = np.sqrt(inside * outside)
            inside, outside = (mid, outside) if radius(mid) < 1.0 else (inside, mid)
        return inside

    i = k
    while i > 0 and r[i - 1] < 1.0:
        i -= 1
    j = k
    while j < n - 1 and r[j + 1] < 1.0:
        j += 1
    a = cs[i] if i == 0 else edge(cs[i], cs[i - 1])
    b = cs[j] if j == n - 1 else edge(cs[j], cs[j + 1])
    return float(a), float(b)


def tdc_radius(c: float, kp: float, kd: float, stages, dt: float) -> float:
    """ρ(A) of the linearized sampled TDC loop (module docstring) with M̄ = c·M, gains kp (1/s²), kd (1/s),
    ESDS ``stages``, period dt (s); stable iff < 1."""
    return loop_radius("tdc", TDCParams(kp=kp, kd=kd, Mbar=c), stages, dt)


def indi_radius(c: float, kp: float, kd: float, cutoff_hz: float, stages, dt: float) -> float:
    """ρ(A) of the linearized sampled INDI loop (module docstring) with the model M̂ = c·M (so G0 = 1/c),
    gains kp (1/s²), kd (1/s), the filter at cutoff_hz (Hz), ESDS ``stages``, period dt (s); stable iff <
    1."""
    return loop_radius("indi", INDIParams(G0=[[1.0 / c]], kp=kp, kd=kd, dt=dt, cutoff_hz=cutoff_hz,
                                          adaptive=False), stages, dt)
