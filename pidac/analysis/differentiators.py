"""The differentiators compared under the 2π/4000 encoder: noise, lag, frequency response.

Candidates (velocity from the quantized angle; the blocks' own docstrings give equations and
sources). The linear ones get the ESDS's lag: their one parameter is solved (brentq) so that
the velocity's phase at 5 Hz equals that of Table 2's ESDS stage 1; then noise compares at
equal lag. Levant has no linear region: L (the bound on the third derivative it can follow)
at 1e3 and 1e4 rad/s³.

- ESDS, Table 2 (UR² 1500/1500, S 160/150, φ 2/20, explicit Euler), cascade for acceleration;
- Levant order 2, explicit and implicit Euler;
- backward difference + Butterworth low-pass of order 1 and 2 (cut-off matched);
- constant-acceleration Kalman, r = res²/12, q = r·ω⁶ (ω matched).

Measures, on the 2 ms sample:
- noise: RMS of (v̂ − θ̇) per encoder count [(rad/s)/count] on a quantized ramp θ = 0.5 t
  (exact for every candidate without quantization, so all of it is quantization), and the same
  for the acceleration [(rad/s²)/count];
- lag: phase of v̂ against the true θ̇ at 1 and 5 Hz [deg] for a 0.05 rad sine, unquantized
  (amplitude matters only for Levant, which has no linear region);
- frequency response |v̂/θ̇| and phase over 0.5-100 Hz (same sine fits), in a figure.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["candidates", "differentiator_section", "measure"]

T = 2e-3
RES = 2 * math.pi / 4000


def _matched(build, lo, hi, target_deg, dt):
    """The parameter in [lo, hi] whose velocity phase at 5 Hz is ``target_deg`` (brentq on log)."""
    from scipy.optimize import brentq

    def f(x):
        return math.degrees(np.angle(_sine_gain(lambda: build(math.exp(x)), 5.0, dt=dt))) - target_deg
    return math.exp(brentq(f, math.log(lo), math.log(hi), xtol=1e-4))


def candidates(dt: float = T, res: float = RES) -> dict:
    """name → factory of a fresh 1-channel block with ``reset(y0)`` and ``step(y) -> (v, a)``;
    the linear blocks' parameter matched to the ESDS's phase at 5 Hz (module docstring)."""
    from ..blocks.backward_difference import (
        BackwardDifference,
        BackwardDifferenceParams,
    )
    from ..blocks.esds import CascadeESDS, ESDSParams
    from ..blocks.kalman import KalmanCA, KalmanParams
    from ..blocks.levant import Levant, LevantParams
    r = res ** 2 / 12 if res > 0 else 1e-12

    def esds():
        return CascadeESDS(ESDSParams(1500.0, 160.0, 2.0, dt), ESDSParams(1500.0, 150.0, 20.0, dt), n=1)

    def bd(order, fc):
        return BackwardDifference(BackwardDifferenceParams(order, fc, dt), n=1)

    def kal(w):
        return KalmanCA(KalmanParams(q=r * w ** 6, r=r, dt=dt), n=1)

    target = math.degrees(np.angle(_sine_gain(esds, 5.0, dt=dt)))
    fc = {o: _matched(lambda x, o=o: bd(o, x), 5.0, 0.49 / dt, target, dt) for o in (1, 2)}
    wk = _matched(kal, 5.0, 5000.0, target, dt)
    out = {"ESDS (Table 2, Euler)": esds}
    for L in (1e3, 1e4):
        for m in ("explicit", "implicit"):
            out[f"Levant n=2, {m}, L = {L:g}"] = (lambda L=L, m=m: Levant(LevantParams(2, L, dt, m), n=1))
    for o in (1, 2):
        out[f"backward diff + LPF{o} {fc[o]:.1f} Hz"] = (lambda o=o: bd(o, fc[o]))
    out[f"Kalman CA, q = r·{wk:.0f}⁶"] = lambda: kal(wk)
    return out


def _run(make, y):
    d = make()
    d.reset(y[0])
    out = np.empty((len(y), 2))
    for k, yk in enumerate(y):
        v, a = d.step(np.array([yk]))
        out[k] = v[0], a[0]
    return out


def _sine_gain(make, f_hz, amp=0.05, dt=T):
    """Complex v̂/θ̇ for θ = amp·sin(ωt) (least-squares fit over the second half)."""
    w = 2 * math.pi * f_hz
    n = max(1500, int(6.0 / (f_hz * dt)))
    t = np.arange(n) * dt
    v = _run(make, amp * np.sin(w * t))[:, 0]
    k = slice(n // 2, None)
    A = np.column_stack([np.cos(w * t[k]), -np.sin(w * t[k])])
    (re, im), *_ = np.linalg.lstsq(A, v[k], rcond=None)
    return complex(re, im) / (amp * w)            # θ̇ = amp·ω·cos(ωt) = Re(amp·ω e^{jωt})


def measure(dt: float = T, res: float = RES, freqs=None) -> list[dict]:
    """One row per candidate: noise per count, lag at 1 and 5 Hz, and the frequency response."""
    freqs = np.geomspace(0.5, 100.0, 14) if freqs is None else np.asarray(freqs, float)
    t = np.arange(int(4.0 / dt)) * dt
    ramp = res * np.round(0.5 * t / res)
    rows = []
    for name, make in candidates(dt, res).items():
        out = _run(make, ramp)
        m = t >= 1.0
        rows.append({
            "name": name,
            "vel_rms_per_count": float(np.sqrt(np.mean((out[m, 0] - 0.5) ** 2)) / res),
            "acc_rms_per_count": float(np.sqrt(np.mean(out[m, 1] ** 2)) / res),
            "phase_1hz": math.degrees(np.angle(_sine_gain(make, 1.0, dt=dt))),
            "phase_5hz": math.degrees(np.angle(_sine_gain(make, 5.0, dt=dt))),
            "freqs": freqs.tolist(), "response": [_sine_gain(make, f, dt=dt) for f in freqs]})
    return rows


def differentiator_section(out_dir, dt: float = T, res: float = RES) -> str:
    """The comparison as a Markdown section; writes ``differentiators.png`` into ``out_dir``."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = measure(dt, res)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for r in rows:
        g = np.asarray(r["response"])
        a1.semilogx(r["freqs"], 20 * np.log10(np.abs(g)), "o-", ms=3, label=r["name"])
        a2.semilogx(r["freqs"], np.degrees(np.angle(g)), "o-", ms=3)
    a1.set_ylabel("|v̂ / θ̇| [dB]")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [Hz]")
    a1.legend(fontsize=7)
    a1.grid(True, which="both", alpha=0.3)
    a2.grid(True, which="both", alpha=0.3)
    a1.set_title(f"velocity estimate per true velocity, 0.05 rad sine, T = {dt * 1e3:g} ms", fontsize=9)
    fig.tight_layout()
    path = Path(out_dir) / "differentiators.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    table = ["| differentiator | velocity RMS error per count [(rad/s)/count] | acceleration RMS per count "
             "[(rad/s²)/count] | phase at 1 Hz [deg] | phase at 5 Hz [deg] |", "|---|---|---|---|---|"]
    for r in rows:
        table.append(f"| {r['name']} | {r['vel_rms_per_count']:.1f} | {r['acc_rms_per_count']:.3g} | "
                     f"{r['phase_1hz']:.2f} | {r['phase_5hz']:.2f} |")
    md = ["## Differentiators under the 2π/4000 encoder", "",
          f"Velocity (and acceleration) from the quantized angle, T = {dt * 1e3:g} ms, one count = "
          f"{res * 1e3:.3f} mrad. Noise: a quantized ramp θ = 0.5 t rad (every candidate is exact on "
          "it without quantization), RMS error after 1 s per count. Lag: phase of the velocity "
          "estimate against the true velocity for a 0.05 rad sine, no quantization. The linear "
          "candidates are matched to the ESDS's phase at 5 Hz (`pidac.analysis.differentiators`), "
          "so their noise compares at equal lag.", "",
          *table, "", f"![differentiators]({path.name})", ""]
    return "\n".join(md)
