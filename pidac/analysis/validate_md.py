"""Markdown of the validation section (:mod:`pidac.analysis.validate` measures, this writes)."""
from __future__ import annotations

import math

__all__ = ["markdown"]


def _g(v) -> str:
    return "∞" if not math.isfinite(v) else (f"{v:.3g}" if v < 1e4 else f"{v:.1e}")


def _limit_for(row, limits):
    if row["ratio"] is None:
        return None
    base = row["row"].split(",")[0]
    key = (base, "kd" if ", Ia 0" in row["row"] and "Kd 1.5" not in row["row"] else "ia")
    return limits.get(key)


def markdown(rows, limits, lc, meas) -> dict:
    """The section and its numbers (see :func:`pidac.analysis.validate.validation_section`)."""
    lines = ["| sweep | row | T·Kd/λ_min | predicted (growth G) | frozen-time | simulated | agree |",
             "|---|---|---|---|---|---|---|"]
    near_ok, far_rows = [], []
    for r in rows:
        lim = _limit_for(r, limits)
        dist = abs(r["ratio"] / lim - 1.0) if lim else None
        if dist is not None:
            r["distance_from_limit"] = dist
            (far_rows if dist > 0.05 else near_ok).append(r)
        sim = "stable" if r["simulated_stable"] else f"diverged at {r['t_diverged']:.2f} s"
        ratio = f"{r['ratio']:.2f}" + (f" ({dist * 100:+.0f} % from limit)" if dist is not None else "") if r["ratio"] else "—"
        lines.append(f"| {r['family']} | {r['row']} | {ratio} | {'stable' if r['predicted_stable'] else 'diverges'} "
                     f"(G {_g(r['pass_growth'])}) | {'stable' if r['frozen_stable'] else 'unstable'} | {sim} | "
                     f"{'yes' if r['agree'] else '**no**'} |")
    n_ok = sum(r["agree"] for r in rows)
    n_frozen = sum(r["frozen_agree"] for r in rows)
    far_ok = all(r["agree"] for r in far_rows)
    lim_txt = "; ".join(f"{b} by {'Kd (Ia = 0)' if v == 'kd' else 'rotor inertia (Kd = 1.5)'}: {x:.3f}"
                        for (b, v), x in limits.items())
    bad = [r for r in rows if not r["agree"]]
    frozen_bad = [r for r in rows if not r["frozen_agree"]]
    md = ["## Stability analysis against simulation", "",
          "Predicted: `pidac analyze` (linearized sampled loop, MIMO, frozen at points along the reference; "
          "a loop unstable only on a stretch of the reference is predicted to diverge when its growth "
          "over the stretch, G, exceeds 10). Simulated: the full run, diverged or not.", "", *lines, "",
          f"**Agreement**: {n_ok}/{len(rows)} rows ({100 * n_ok / len(rows):.0f} %); every one of the "
          f"{len(far_rows)} sweep rows more than 5 % from the predicted limit agrees: {'yes' if far_ok else 'no'}. "
          f"The frozen-time verdict alone agrees on {n_frozen}/{len(rows)}. Predicted limit of T·Kd/λ_min: "
          f"{lim_txt} (the exact-velocity limit is 2).", ""]
    if bad:
        md += ["Disagreements:", ""] + [f"- {r['row']}: predicted {'stable' if r['predicted_stable'] else 'diverges'}, "
                                        f"simulated {'stable' if r['simulated_stable'] else 'diverged'} "
                                        f"(max |p| {r['max_pole_modulus']:.4f}, G {_g(r['pass_growth'])})." for r in bad] + [""]
    moving = [r for r in frozen_bad if r["max_pole_modulus"] > 1.0 + 1e-6]
    marginal = [r for r in frozen_bad if r["max_pole_modulus"] <= 1.0 + 1e-6]
    if moving:
        md += ["Where the frozen-time verdict alone is wrong, the effect it misses is the motion: "
               + "; ".join(f"{r['row']}: max |p| {r['max_pole_modulus']:.4f} at θ2 = 0, growth G = "
                           f"{_g(r['pass_growth'])} over the unstable stretch" for r in moving)
               + ". These loops are unstable only near θ2 = 0 (smallest λ_min(M)), which the reference "
                 "crosses at 0.88 rad/s, so the growth stays small; the rows that diverge grow by G > 100.", ""]
    if marginal:
        md += ["Marginal rows (a pole at z = 1 up to rounding: the 'prefilter' and 'dac' memories integrate a "
               "derivative, and with M̂ ≈ 0 nothing closes that integrator): "
               + ", ".join(r["row"] for r in marginal) + ". They do not diverge, and do not track either: the "
                 "report measures 0.6-1.5 rad RMS for them.", ""]
    md += _cycle_md(lc, meas)
    return {"markdown": "\n".join(md), "rows": rows, "agreement": n_ok / len(rows), "far_rows_agree": far_ok,
            "limits": {f"{b}:{v}": x for (b, v), x in limits.items()}, "limit_cycle": lc, "measured": meas}


def _cycle_md(lc, meas) -> list[str]:
    out = ["### The limit cycle at M̂ ≥ 1.1 M", "",
           "Pole pairs of fig7 (working) with M̂ = s·M at θ = 0, least damped below 40 Hz (the DAC loop; "
           "the 74 Hz velocity-loop pair is left out), and the spectral peak of the simulated joint-1 error "
           "after the change (`pidac-mhat-scaled`, seeds 0..2, start perturbed by 1e-6 rad).", "",
           "| M̂ = s·M | linear: least-damped pair | quasi-linear (ESDS under quantization) | sine describing "
           "function of ESDS 2: crossing | simulated peaks (seeds), joint-1 error RMS |", "|---|---|---|---|---|"]
    for s, p in lc.items():
        c = p["sine_df_crossing"]
        m = meas[s]
        out.append(f"| {s:g} | {p['linear_hz']:.1f} Hz, ζ {p['linear_damping']:.3f} | {p['quasi_linear_hz']:.1f} Hz, "
                   f"ζ {p['quasi_linear_damping']:.3f} (ESDS-2 gain {', '.join(f'{g:.2f}' for g in p['esds2_gain_noise'])}) | "
                   + (f"{c['hz']:.1f} Hz at gain {c['gain']:.2f}" if c else "none") + " | "
                   + ", ".join(f"{x['peak_hz']:.1f} Hz ({x['rms'] * 1e3:.1f} mrad)" for x in m) + " |")
    sig = lc[min(lc)]["sigma_rms"]
    out += ["", "The linear loop (ESDS in its boundary layer) has no pole pair near 5.5 Hz and stays stable "
            "for these s: it misses the ESDS leaving its linear region. Under the encoder's quantization alone "
            f"the boundary-layer variable of ESDS stage 2 has RMS {', '.join(f'{v:.2f}' for v in sig[2:])} φ "
            "(stage 1: " + ", ".join(f"{v:.2f}" for v in sig[:2]) + " φ): stage 2 is saturated most of the time. "
            "Its random-input describing function moves the DAC loop's pair down to the quasi-linear "
            "frequency and lowers its damping as s grows; a large "
            "oscillation lowers stage 2's gain further, and the sinusoidal describing function puts the "
            "pair on the unit circle at the crossing frequency (ζ < 0 in the quasi-linear column: the pair "
            "already grows there). What remains between that and the "
            "measured 5.4-5.9 Hz is what a one-harmonic, one-nonlinearity describing function leaves out "
            "(both ESDS stages and the quantizer at once).", ""]
    return out

