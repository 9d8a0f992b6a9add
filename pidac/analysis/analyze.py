"""``analyze(scenario)``: the linearized sampled closed loop over the reference, and a verdict.

At each configuration (:func:`pidac.analysis.plant_lin.configurations`: points over one
reference period and the one of smallest λ_min(M + Ia)) the loop of :mod:`.loop` gives the
closed-loop poles, the margins of :mod:`.margins` (loop broken at the actuators, MIMO), the
noise gain and the ESDS boundary-layer RMS under the encoder's quantization (q/√12).

Verdict. Frozen-time: stable where every pole lies inside the unit circle. The reference
moves, so a loop unstable only near some configurations (the sampled derivative loop near
θ2 = 0, where λ_min(M) is smallest) is unstable only while the arm passes there; the
growth over the longest such stretch is G = Π_k max|p(θ_d(kT))| (frozen poles on a grid of
100 points per period). The loop is predicted to diverge when G > ``GROWTH_LIMIT`` = 10: a
decade of growth of the quantization-excited mode (0.45 mrad RMS) takes it out of the
ESDS's linear region; G is reported, so the verdict's sensitivity to this limit shows.
"""
from __future__ import annotations

import math

import numpy as np

from .access import LoopSpec, loop_spec
from .describing import random_input_gains
from .loop import sampled_loop
from .margins import frequency_grid, loop_margins
from .plant_lin import configurations
from .result import AnalysisResult, ConfigResult

__all__ = ["GROWTH_LIMIT", "analyze", "analyze_spec", "config_result", "critical_pole", "pass_growth"]

GROWTH_LIMIT = 10.0


def critical_pole(poles, dt: float) -> tuple[float, float, float]:
    """(frequency [Hz], modulus, damping ζ) of the least-damped complex pole (ζ of s = ln(p)/T);
    the largest real pole if none is complex."""
    p = np.asarray(poles, complex)
    cplx = p[p.imag > 1e-12]
    cand = cplx if cplx.size else p[np.argsort(-np.abs(p))][:1]
    s = np.log(cand) / dt
    zeta = -s.real / np.maximum(np.abs(s), 1e-300)
    i = int(np.argmin(zeta))
    return float(abs(s[i].imag) / (2 * math.pi)), float(abs(cand[i])), float(zeta[i])


def config_result(spec: LoopSpec, t: float, delay: int | None = None, w=None) -> ConfigResult:
    """Poles, margins, noise gain and ESDS σ/φ RMS of the loop frozen at time t."""
    lp = sampled_loop(spec, t, delay)
    w = frequency_grid(spec.dt) if w is None else w
    n = spec.n
    pmax = float(np.max(np.abs(lp.poles)))
    m = loop_margins(-lp.loop_response(w), w, spec.dt, stable=pmax < 1.0)
    hz, mod, zeta = critical_pole(lp.poles, spec.dt)
    q_rms = spec.encoder_resolution / math.sqrt(12.0)
    ng = lp.h2(slice(0, n), slice(0, n))
    sig = lp.h2(slice(2 * n, None), slice(0, n)) * q_rms
    lam = float(np.linalg.eigvalsh(spec.plant_M(lp.q))[0])
    return ConfigResult(t=float(t), q=tuple(float(v) for v in lp.q), lambda_min=lam, stable=pmax < 1.0,
                        max_pole_modulus=pmax, critical_pole_hz=hz, critical_pole_modulus=mod,
                        critical_damping=zeta, gain_margin_db=m.gain_margin_db,
                        gain_reduction_margin_db=m.gain_reduction_margin_db,
                        phase_margin_deg=m.phase_margin_deg, delay_margin_samples=m.delay_margin_samples,
                        noise_gain=float(np.max(ng)), esds_sigma_rms=tuple(float(v) for v in sig))


def pass_growth(spec: LoopSpec, delay: int | None = None, points: int = 100) -> float:
    """Growth factor of the frozen-time loop over the longest unstable stretch of one period."""
    N = spec.period / spec.dt / points                  # samples per grid point
    ts = [spec.period * k / points for k in range(points)]
    logp = np.array([math.log(np.max(np.abs(sampled_loop(spec, t, delay).poles))) for t in ts])
    if np.all(logp > 0):
        return math.inf
    best, run = 0.0, 0.0
    for v in np.concatenate([logp, logp]):              # cyclic: a stretch may wrap around
        run = run + v * N if v > 0 else 0.0
        best = max(best, run)
    return float(math.exp(min(best, 700.0)))


def analyze_spec(spec: LoopSpec, *, delay: int | None = None, configs: int = 6,
                 quasi_linear: bool = True) -> AnalysisResult:
    """:func:`analyze` on a :class:`LoopSpec` (the tuner's entry: no scenario validation)."""
    d = spec.delay if delay is None else int(delay)
    w = frequency_grid(spec.dt)
    res = [config_result(spec, t, d, w) for t in configurations(spec, configs)]
    frozen = all(r.stable for r in res)
    # unstable somewhere: the largest pole; else the least-damped oscillation (the slow
    # integrator poles, ~0.9999 everywhere, would pick an arbitrary configuration)
    worst = (max(res, key=lambda r: r.max_pole_modulus) if not frozen
             else max(res, key=lambda r: r.critical_pole_modulus))
    growth = 1.0 if frozen else pass_growth(spec, d)
    q_rms = spec.encoder_resolution / math.sqrt(12.0)
    ql = None
    if quasi_linear and q_rms > 0 and frozen:
        g1, g2, r, lp = random_input_gains(spec, worst.t, q_rms)
        hz, mod, _ = critical_pole(lp.poles, spec.dt)
        ql = {"esds1_gain": g1.tolist(), "esds2_gain": g2.tolist(), "sigma_rms": r.tolist(),
              "max_pole_modulus": float(np.max(np.abs(lp.poles))), "critical_pole_hz": hz,
              "critical_pole_modulus": mod}

    def worst_of(key, fn):
        vals = [getattr(r, key) for r in res]
        return float(fn(vals))

    return AnalysisResult(
        scenario=spec.name, delay=d, stable=bool(frozen or growth <= GROWTH_LIMIT), frozen_stable=frozen,
        max_pole_modulus=max(r.max_pole_modulus for r in res), gain_margin_db=worst_of("gain_margin_db", min),
        phase_margin_deg=worst_of("phase_margin_deg", min),
        delay_margin_samples=worst_of("delay_margin_samples", min), noise_gain=worst_of("noise_gain", max),
        critical_pole_hz=worst.critical_pole_hz, critical_pole_modulus=worst.critical_pole_modulus,
        pass_growth=growth, growth_limit=GROWTH_LIMIT, quantization_rms=q_rms,
        esds_linear=all(max(r.esds_sigma_rms) <= 1.0 / 3.0 for r in res),
        worst=worst, configs=tuple(res), quasi_linear=ql)


def analyze(scenario, *, delay: int | None = None, payload: float | None = None, configs: int = 6,
            quasi_linear: bool = True) -> AnalysisResult:
    """The linearized sampled closed loop of ``scenario`` (a Scenario, built-in name or TOML
    path): poles, margins, noise gain and a verdict (module docstring). ``delay`` [samples]
    overrides ``faults.delay``; ``payload`` [kg] replaces the plant's m_p (the controller's
    model keeps its own: the payload-dropped fault is ``payload=0``)."""
    from ..sim.scenario import Scenario, load_scenario
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if delay is not None and not (isinstance(delay, int) and 0 <= delay <= 50):
        raise ValueError(f"delay must be a whole number of samples in [0, 50], got {delay!r}")
    from ..sim.batch import blas_threads_limited
    with blas_threads_limited(1):           # small matrices: BLAS threads only cost time here
        return analyze_spec(loop_spec(sc, payload=payload, delay=delay), delay=delay, configs=configs,
                            quasi_linear=quasi_linear)

