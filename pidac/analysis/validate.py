"""The analysis against simulation, as a Markdown section for the report.

Rows: the report's stability sweeps (Kd × rotor inertia for PID and PID-DAC, the nine Eq. 1
readings of fig7 and fig8, the ESDS subscripts × discretization × sub-steps) and the
delay-1 and payload-dropped faults of the three working controllers. Each row: the verdict of
:func:`pidac.analysis.analyze` (and the frozen-time verdict alone) beside the simulated one
(:func:`pidac.simulate`: diverged or not). The predicted limit of T·Kd/λ_min is found by
bisection on Kd (no rotor inertia) and on the rotor inertia (Kd = 1.5).

The limit cycle: the predicted frequency of the critical pole pair — the linear loop, the
quasi-linear loop under quantization (random-input describing function of the ESDS), and the
sinusoidal-input describing function of ESDS stage 2 (where the DAC loop's pole pair crosses
the unit circle as the stage's gain drops) — against the spectral peak of simulated runs with
M̂ = s·M (s = 1.1, 1.5).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["CYCLE_SCALES", "LIMITS", "interleave", "limit_cycle_prediction", "measured_cycles", "predicted_limit",
           "validation_rows", "validation_section"]


def _sweep(load):
    """(family, label, scenario, T·Kd/λ_min or None) for every row of the report's sweeps."""
    rows = []
    for n in ("fig6-pid-vertical", "fig7-pidac-vertical"):
        sc = load(n)
        for ia in (0.0, 1e-4, 2e-4, 3e-4, 5e-4):
            s = sc.with_(arm={"rotor_inertia": [ia, ia]})
            rows.append(("Kd × rotor inertia", f"{n}, Kd 1.5, Ia {ia:g}", s, 2e-3 * 1.5 / s.arm.lambda_min()))
        for kd in (1.4, 1.3, 1.2, 1.0):
            s = sc.with_(arm={"rotor_inertia": [0.0, 0.0]}, controller={"kd": [kd, kd]})
            rows.append(("Kd × rotor inertia", f"{n}, Kd {kd}, Ia 0", s, 2e-3 * kd / s.arm.lambda_min()))
    for n in ("fig7-pidac-vertical", "fig8-pidac-si-vertical"):
        sc = load(n)
        for mem in ("applied", "prefilter", "dac"):
            for pos in ("dac-path", "whole", "none"):
                rows.append(("Eq. 1 readings", f"{n}, {mem}, {pos}",
                             sc.with_(controller={"memory": mem, "lpf_position": pos}), None))
    sc = load("fig7-pidac-vertical")
    for esds in ("stage", "joint"):
        for method, nsub in (("euler", 1), ("euler", 2), ("euler", 5), ("euler", 20), ("semi-implicit", 1)):
            rows.append(("ESDS", f"subscripts = {esds}, {method}, {nsub} sub-step(s)",
                         sc.with_(controller={"esds": esds, "esds_method": method, "esds_substeps": nsub}), None))
    return rows


def validation_rows(t_end: float | None = None, *, part: int = 0, parts: int = 1) -> list[dict]:
    """Predicted and simulated verdicts of every sweep row and of the two faults (with
    ``parts`` > 1: only the rows ``part::parts``, for a pool; :func:`interleave` puts them back)."""
    from ..sim.scenario import load_scenario
    from ..sim.simulate import simulate
    from .analyze import analyze
    out = []
    items = [(f, lab, sc, r, {}) for f, lab, sc, r in _sweep(load_scenario)]
    for name in ("fig6-pid-vertical", "fig7-pidac-vertical", "fig8-pidac-si-vertical"):
        sc = load_scenario(name)
        tc = sc.t_change if sc.t_change is not None else 0.5 * sc.simulation.t_end
        items.append(("faults", f"{name}, delay-1", sc.with_(faults={"delay": 1}), None, {}))
        items.append(("faults", f"{name}, payload-dropped", sc.with_(payload=[{"t": tc, "mp": 0.0}]), None,
                      {"payload": 0.0}))
    for fam, label, sc, ratio, kw in items[part::parts]:
        a = analyze(sc, **kw)
        s = simulate(sc, t_end=t_end)
        out.append({"family": fam, "row": label, "ratio": ratio, "predicted_stable": a.stable,
                    "frozen_stable": a.frozen_stable, "pass_growth": a.pass_growth,
                    "max_pole_modulus": a.max_pole_modulus, "critical_pole_hz": a.critical_pole_hz,
                    "simulated_stable": not s.diverged, "t_diverged": s.t_diverged,
                    "agree": a.stable == (not s.diverged), "frozen_agree": a.frozen_stable == (not s.diverged)})
    return out


def interleave(chunks: list[list]) -> list:
    """The rows of ``validation_rows(part=i, parts=len(chunks))`` for i = 0, 1, ... in the order
    of one ``validation_rows()``."""
    out = [None] * sum(len(c) for c in chunks)
    for i, c in enumerate(chunks):
        out[i::len(chunks)] = c
    return out


#: the stability limits the section predicts: (scenario, what varies, bracket)
LIMITS = tuple((b, v, lo, hi) for b in ("fig6-pid-vertical", "fig7-pidac-vertical")
               for v, lo, hi in (("kd", 1.2, 1.4), ("ia", 2e-4, 1e-4)))
#: the M̂ scales of the limit-cycle prediction and measurement
CYCLE_SCALES = (1.1, 1.5)


def predicted_limit(base: str, vary: str, lo: float, hi: float, iters: int = 10) -> float:
    """T·Kd/λ_min at the predicted stability limit: bisection on ``vary`` ("kd" with no rotor
    inertia, or "ia" with Kd = 1.5) between a stable ``lo`` and an unstable ``hi`` (Kd grows
    unstable upwards, rotor inertia downwards)."""
    from ..sim.scenario import load_scenario
    from .analyze import analyze
    sc = load_scenario(base)

    def make(v):
        if vary == "kd":
            return sc.with_(arm={"rotor_inertia": [0.0, 0.0]}, controller={"kd": [v, v]})
        return sc.with_(arm={"rotor_inertia": [v, v]}, controller={"kd": [1.5, 1.5]})

    a, b = lo, hi
    for _ in range(iters):
        m = 0.5 * (a + b)
        if analyze(make(m), quasi_linear=False).stable:
            a = m
        else:
            b = m
    s = make(0.5 * (a + b))
    return 2e-3 * s.controller.kd[0] / s.arm.lambda_min()


def limit_cycle_prediction(scale: float = 1.1) -> dict:
    """Predicted frequencies of the critical pole pair of fig7 with M̂ = s·M (module docstring)."""
    from ..sim.scenario import load_scenario
    from .access import loop_spec
    from .analyze import critical_pole
    from .describing import random_input_gains, scaled_esds
    from .loop import sampled_loop
    sc = load_scenario("fig7-pidac-vertical").with_(controller={"mass_matrix": "scaled-true", "mass_scale": scale})
    spec = loop_spec(sc)

    def below_40(p):                       # the DAC loop's pair, not the 74 Hz velocity-loop pair
        p = np.asarray(p)
        return p[np.abs(np.angle(p)) / (2 * math.pi * spec.dt) < 40.0]
    lin = critical_pole(below_40(sampled_loop(spec, 0.0).poles), spec.dt)
    g1, g2, r, lp = random_input_gains(spec, 0.0, spec.encoder_resolution / math.sqrt(12.0))
    ql = critical_pole(below_40(lp.poles), spec.dt)
    scan = []
    for g in np.geomspace(1.0, 0.03, 36):
        p = sampled_loop(scaled_esds(spec, g1, np.full(spec.n, g)), 0.0).poles
        osc = p[(p.imag > 1e-9) & (np.abs(np.angle(p)) / (2 * math.pi * spec.dt) > 1.0)]
        i = int(np.argmax(np.abs(osc)))
        scan.append((float(g), float(abs(osc[i])), float(abs(np.angle(osc[i])) / (2 * math.pi * spec.dt))))
    cross = None
    for (ga, ma, fa), (gb, mb, fb) in zip(scan, scan[1:]):
        if ma >= 1.0 > mb:                          # unstable above, stable below: the cycle settles here
            f = (ma - 1.0) / (ma - mb)
            cross = {"gain": ga + f * (gb - ga), "hz": fa + f * (fb - fa)}
    return {"scale": scale, "linear_hz": lin[0], "linear_damping": lin[2], "quasi_linear_hz": ql[0],
            "quasi_linear_damping": ql[2], "esds2_gain_noise": g2.tolist(), "sigma_rms": r.tolist(),
            "sine_df_crossing": cross, "scan": scan}


def measured_cycles(scale: float, seeds: int = 3) -> list[dict]:
    """Spectral peak (> 1 Hz) of the joint-1 error after the change, and its RMS, per seed."""
    from scipy import signal

    from ..sim.scenario import load_scenario
    from ..sim.simulate import simulate
    sc = load_scenario("pidac-mhat-scaled").with_(controller={"mass_scale": scale})
    out = []
    for s in range(seeds):
        r = simulate(sc.with_(simulation={"initial_perturbation": 1e-6, "seed": s}))
        e = r.error[r.t >= (r.t_change or 0.0) + 0.5]
        f, p = signal.welch(e[:, 0], fs=1.0 / sc.simulation.dt, nperseg=2048)
        k = f > 1.0
        out.append({"seed": s, "peak_hz": float(f[k][np.argmax(p[k])]), "rms": float(np.sqrt(np.mean(e[:, 0] ** 2)))})
    return out


def _verdict(v) -> str:
    return "stable" if v else "diverges"


def validation_section(t_end: float | None = None, seeds: int = 3) -> dict:
    """{"markdown", "rows", "agreement", "limits", "limit_cycle"}: the section (module docstring)."""
    from ..sim.batch import blas_threads_limited
    with blas_threads_limited(1):
        rows = validation_rows(t_end)
        limits = {(b, v): predicted_limit(b, v, lo, hi) for b, v, lo, hi in LIMITS}
        lc = {s: limit_cycle_prediction(s) for s in CYCLE_SCALES}
        meas = {s: measured_cycles(s, seeds) for s in CYCLE_SCALES}
    from .validate_md import markdown
    return markdown(rows, limits, lc, meas)
