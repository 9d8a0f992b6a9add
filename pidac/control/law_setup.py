"""From a ``[controller]`` section and a robot model to a baseline law's parameters and state.

The gains come from the one rule of :mod:`pidac.control.laws.gains` (``law.gains = "rule"``)
or from ``[controller.law]`` (``"explicit"``); the rule's inputs are what the controller
knows: the sample period T [s], its ESDS stages (UR², S, φ of Table 2), the nominal inertia
M̂(θ_c) at the reference's centre θ_c and over the workspace, with the rotor inertia it knows
[kg m²], and for Slotine-Li the reference-velocity regressor along the reference.

The paper's arm takes :func:`pidac.control.laws.gains.paper_arm_gains` (M̂ over θ2 ∈ [-π, π],
M depends on θ2 only); another model takes M̂ at 73 seeded uniform draws of θ in
θ_c ± π (stated here, as the rule's workspace sample).
"""
from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import numpy as np

from ..blocks.reference import reference_into
from ..models.paper_arm import ArmParams
from .laws.ctc import CTCParams
from .laws.gains import GainRule, Gains
from .laws.indi import INDIParams
from .laws.pd_gravity import PDGravityParams
from .laws.slotine_li import SlotineLiParams
from .laws.tdc import TDCParams

__all__ = ["LawSetup", "build_law", "reference_regressor", "reference_samples"]

_UNBOUNDED = 1e300          # "no projection": a box no finite estimate reaches


class LawSetup(NamedTuple):
    """A law ready to run: its parameter object, packed parameters and fresh state."""
    params: Any             # CTCParams, PDGravityParams, TDCParams, INDIParams or SlotineLiParams
    packed: Any
    state: Any              # None for PD + gravity (no state)
    gains: Gains | None     # the rule's outcome (None with explicit gains)
    yfun: Any               # Slotine-Li: Y(θ, θ̇, θ̇_r, θ̈_r) -> (n, p); else None


def reference_regressor(model):
    """Y(θ, θ̇, θ̇_r, θ̈_r) (n, p) of ``model`` for Slotine-Li, or ValueError (one line).

    The paper's arm: :func:`pidac.models.slotine_li_regressor.slotine_li_regressor_into`; another
    model: its ``reference_regressor(q, dq, dq_r, ddq_r)`` method, where it has one."""
    if isinstance(model, ArmParams):
        from ..models.slotine_li_regressor import slotine_li_regressor_into
        out = np.zeros((2, 9))

        def paper_y(q, dq, dq_r, ddq_r):
            slotine_li_regressor_into(q, dq, dq_r, ddq_r, out)
            return out
        return paper_y
    fn = getattr(model, "reference_regressor", None)
    if fn is None:
        raise ValueError(f"kind = 'slotine-li' needs the reference-velocity regressor of the model; "
                         f"{type(model).__name__} has none")
    return fn


def reference_samples(rp, rtab, n: int, dt: float, horizon: float = 5.0) -> np.ndarray:
    """[θ_d, θ̇_d, θ̈_d] (k, 3, n) at t = 0, T, .. < horizon [s] (the table's length if shorter)."""
    k = max(1, round(horizon / dt))
    if rtab.shape[0] > 0:
        k = min(k, rtab.shape[0])
    out = np.zeros((k, 3, n))
    for i in range(k):
        reference_into(rp, rtab, i * dt, out[i])
    return out


@functools.lru_cache(maxsize=64)
def _design(rule: GainRule, dt: float, stages: tuple, M0: tuple, Ms: tuple) -> Gains:
    """:meth:`GainRule.design` memoized (the stability scans take a moment; runs repeat them)."""
    return rule.design(dt=dt, stages=stages, M0=np.array(M0), M_samples=np.array(Ms))


def _key(a) -> tuple:
    return tuple(map(tuple, np.asarray(a, float).reshape(-1, np.asarray(a).shape[-1])))


def _rule_gains(cfg, model, dt: float, arm: np.ndarray, refs: np.ndarray, rule: GainRule) -> Gains:
    stages = tuple(tuple(float(np.min(v)) for v in (e.ur2, e.s, e.phi))
                   for e in (cfg.esds_params(1, dt), cfg.esds_params(2, dt)))
    n = model.n
    if isinstance(model, ArmParams):
        J = model.base_params()
        M0 = model.inertia(np.zeros(2), J) + np.diag(arm)
        Ms = np.array([model.inertia(np.array([0.0, q2]), J) + np.diag(arm)
                       for q2 in np.linspace(-math.pi, math.pi, 73)])
    else:
        qc = refs[:, 0].mean(axis=0)
        M0 = np.asarray(model.inertia(qc), float) + np.diag(arm)
        qs = qc + np.random.default_rng(0).uniform(-math.pi, math.pi, (73, n))
        Ms = np.array([np.asarray(model.inertia(q), float) + np.diag(arm) for q in qs])
    return _design(rule, float(dt), stages, _key(M0), tuple(_key(m) for m in Ms))


def build_law(cfg, model, dt: float, arm, rp, rtab) -> LawSetup:
    """The law of ``cfg.kind`` on ``model`` (module docstring); ``arm``: the rotor inertia the
    controller knows (n,) [kg m²]; ``rp, rtab``: the packed reference. ValueError (one line)."""
    law, n, kind = cfg.law, model.n, cfg.kind
    arm = np.asarray(arm, float)
    refs = reference_samples(rp, rtab, n, dt)
    rule = GainRule(g_factor=law.indi_g_factor, box_factor=law.slotine_box_factor)
    g = _rule_gains(cfg, model, dt, arm, refs, rule) if law.gains == "rule" else None
    explicit = law.gains == "explicit"
    ex = law.explicit
    ilim = math.inf if cfg.integral_limit is None else cfg.integral_limit
    yfun = None
    p: Any
    if kind == "ctc":
        if explicit:
            p = CTCParams(kp=ex("kp", n), kd=ex("kd", n), ki=ex("ki", n, 0.0), dt=dt, integral_limit=ilim)
        else:
            assert g is not None
            c = g.ctc()
            p = CTCParams(kp=c.kp, kd=c.kd, ki=c.ki, dt=dt, integral_limit=ilim)
    elif kind == "pd-gravity":
        p = PDGravityParams(kp=ex("kp", n), kd=ex("kd", n)) if g is None else g.pd_gravity()
    elif kind in ("tdc", "indi"):
        M0 = _centre_inertia(model, arm, refs) if g is None else np.array(g.M0)
        kp, kd = (ex("kp", n), ex("kd", n)) if g is None else (g.omega ** 2, 2 * g.zeta * g.omega)
        if kind == "tdc":
            scale = law.tdc_mbar_scale if law.tdc_mbar_scale is not None else (g.tdc_c if g else 0.0)
            if not scale > 0:
                raise ValueError("kind = 'tdc': the gain rule found no stable M̄ = c·M̂(θ0); set "
                                 "controller.law.tdc_mbar_scale")
            p = TDCParams(kp=kp, kd=kd, Mbar=scale * M0, accel_delay=law.tdc_accel_delay)
        else:
            cut = law.indi_cutoff_hz if law.indi_cutoff_hz is not None else (
                g.omega / (2 * math.pi) if g else 4.0)
            mu = law.indi_mu if law.indi_mu is not None else (g.omega_i * dt if g else 0.01)
            p = INDIParams(G0=np.linalg.inv(M0), kp=kp, kd=kd, dt=dt, cutoff_hz=cut,
                           adaptive=law.indi_adaptive, mu=mu, g_factor=law.indi_g_factor,
                           estimate=law.indi_estimate)
    elif kind == "slotine-li":
        yfun = reference_regressor(model)
        p = _slotine_li(cfg, model, dt, arm, refs, g, yfun)
    else:
        raise ValueError(f"kind = '{kind}' is not a baseline law")
    packed = p.pack(n)
    state = None if kind == "pd-gravity" else p.fresh_state(n)
    return LawSetup(p, packed, state, g, yfun)


def _centre_inertia(model, arm, refs) -> np.ndarray:
    """M̂(θ_c) + diag(Ia) at the reference's centre θ_c (explicit gains: M̄ and G0 still need it)."""
    qc = np.zeros(2) if isinstance(model, ArmParams) else refs[:, 0].mean(axis=0)
    return np.asarray(model.inertia(qc), float) + np.diag(arm)


def _slotine_li(cfg, model, dt, arm, refs, g, yfun) -> SlotineLiParams:
    """Γ, K_D, Λ by the rule (Y along the reference at θ̇_r = θ̇_d) or explicit; σ0 = the model's σ."""
    law, n = cfg.law, model.n
    s0 = np.asarray(model.params(), float)
    Y = np.array([np.array(yfun(r[0].copy(), r[1].copy(), r[1].copy(), r[2].copy()), dtype=float)
                  for r in refs])
    rule_g = g
    if rule_g is None:       # explicit K_D, Λ: Γ by the same excitation normalization, with this K_D
        kd = np.asarray(law.explicit("kd", n), float)
        exc = np.mean(np.sum(Y ** 2 / kd[None, :, None], axis=1), axis=0)
        lam = float(np.mean(law.explicit("kp", n)))
        gamma = np.where(exc > 0, (lam / 5.0) / np.where(exc > 0, exc, 1.0), 0.0)
        f = law.slotine_box_factor
        lo, hi = np.where(s0 >= 0, s0 / f, s0 * f), np.where(s0 >= 0, s0 * f, s0 / f)
        base = SlotineLiParams(sigma0=s0, gamma=gamma, lo=lo, hi=hi, kd=tuple(kd),
                               lam=tuple(law.explicit("kp", n)), armature=tuple(arm), dt=dt)
    else:
        base = rule_g.slotine_li(s0, Y, tuple(arm))
    lo, hi = np.array(base.lo), np.array(base.hi)
    if not law.slotine_projection:
        lo, hi = np.full_like(lo, -_UNBOUNDED), np.full_like(hi, _UNBOUNDED)
    return SlotineLiParams(sigma0=s0, gamma=np.array(base.gamma) * law.slotine_gamma_scale, lo=lo, hi=hi,
                           kd=base.kd, lam=base.lam, armature=base.armature, dt=dt)
