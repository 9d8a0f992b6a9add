"""Bode and Nyquist figures of the loop broken at the actuators, margins marked (matplotlib, Agg).

MIMO: the characteristic loci λ_i(e^{jωT}) of L = −z⁻ᵈK P (:mod:`.margins`), one curve per
locus. Bode: |λ_i| in dB and arg λ_i in degrees against frequency in Hz, with the gain
crossover (phase margin) and the phase crossing (gain margin) marked. Nyquist: the loci in
the complex plane, the point −1, the unit circle, the same two points.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .margins import frequency_grid, loci, loop_margins

__all__ = ["plot_loop"]


def _phase(lam) -> np.ndarray:
    """arg λ in degrees, in [−360, 0) (so −180°, the critical phase, sits mid-plot)."""
    return np.degrees(np.angle(lam)) % 360.0 - 360.0


def _margin_points(lam, w):
    """(ω, λ) of the |λ| = 1 crossings and of the negative-real-axis crossings of one locus."""
    gc, pc = [], []
    mag = np.abs(lam) - 1.0
    for i in np.flatnonzero(mag[:-1] * mag[1:] < 0):
        f = mag[i] / (mag[i] - mag[i + 1])
        gc.append((w[i] + f * (w[i + 1] - w[i]), lam[i] + f * (lam[i + 1] - lam[i])))
    im = lam.imag
    for i in np.flatnonzero(im[:-1] * im[1:] < 0):
        f = im[i] / (im[i] - im[i + 1])
        z = lam[i] + f * (lam[i + 1] - lam[i])
        if z.real < 0:
            pc.append((w[i] + f * (w[i + 1] - w[i]), z))
    if lam[-1].real < 0 and abs(lam[-1].imag) < 1e-9 * max(1.0, abs(lam[-1])):
        pc.append((w[-1], lam[-1]))
    return gc, pc


def plot_loop(loop, out_dir: Path, title: str, stable: bool) -> list[Path]:
    """Write ``bode.png`` and ``nyquist.png`` of one :class:`~pidac.analysis.loop.SampledLoop`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    dt = loop.P.dt
    w = frequency_grid(dt, points=800)
    L = -loop.loop_response(w)
    m = loop_margins(L, w, dt, stable=stable)
    ev = loci(L)
    f = w / (2 * math.pi)
    text = (f"GM {m.gain_margin_db:.2f} dB, GM down {m.gain_reduction_margin_db:.1f} dB, "
            f"PM {m.phase_margin_deg:.1f}°, DM {m.delay_margin_samples:.2f} samples")
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    for b in range(ev.shape[1]):
        lam = ev[:, b]
        a1.semilogx(f, 20 * np.log10(np.abs(lam)), label=f"locus {b + 1}")
        a2.semilogx(f, _phase(lam), ".", ms=1.5, label=f"locus {b + 1}")
        gc, pc = _margin_points(lam, w)
        for wc, z in gc:
            a1.plot(wc / 2 / math.pi, 0.0, "ko")
            a2.plot(wc / 2 / math.pi, _phase(np.array([z]))[0], "ko")
        for wp, z in pc:
            a1.plot(wp / 2 / math.pi, 20 * math.log10(abs(z)), "rs")
    a1.axhline(0.0, color="k", lw=0.6)
    a2.axhline(-180.0, color="r", lw=0.6, ls="--")
    a2.set_ylim(-360, 0)
    a1.set_ylabel("|λ| [dB]")
    a2.set_ylabel("arg λ [deg]")
    a2.set_xlabel("frequency [Hz]")
    a1.set_title(f"{title}\n{text}  (● gain crossover, ■ phase crossing)", fontsize=9)
    a1.legend(fontsize=8)
    a1.grid(True, which="both", alpha=0.3)
    a2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    out_dir = Path(out_dir)
    bode = out_dir / "bode.png"
    fig.savefig(bode, dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    th = np.linspace(0, 2 * math.pi, 400)
    ax.plot(np.cos(th), np.sin(th), color="0.6", lw=0.8, label="unit circle")
    for b in range(ev.shape[1]):
        lam = ev[:, b]
        line, = ax.plot(lam.real, lam.imag, label=f"locus {b + 1}")
        ax.plot(lam.real, -lam.imag, color=line.get_color(), ls=":", lw=0.8)
        gc, pc = _margin_points(lam, w)
        for _, z in gc:
            ax.plot(z.real, z.imag, "ko")
        for _, z in pc:
            ax.plot(z.real, z.imag, "rs")
    ax.plot(-1.0, 0.0, "r+", ms=14, mew=2, label="−1")
    ax.set_xlim(-3, 1.5)
    ax.set_ylim(-2.25, 2.25)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("Re λ")
    ax.set_ylabel("Im λ")
    ax.set_title(f"{title}\n{text}", fontsize=9)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    nyq = out_dir / "nyquist.png"
    fig.savefig(nyq, dpi=110)
    plt.close(fig)
    return [bode, nyq]
