"""Measures of a run used by the report: RMS windows, high-frequency content, limit cycles."""
from __future__ import annotations

import math

import numpy as np

__all__ = ["rms_window", "hf_rms", "dominant_frequency", "rms_norm"]


def rms_window(res, t0: float = 0.0, t1: float = math.inf) -> np.ndarray:
    """RMS of θ_d - θ (true angles) per joint over [t0, t1); NaN for a diverged run."""
    if res.diverged:
        return np.full(2, np.nan)
    m = (res.t >= t0 - 1e-12) & (res.t < t1 - 1e-12)
    if not np.any(m):
        return np.full(2, np.nan)
    return np.sqrt(np.mean(res.error[m] ** 2, axis=0))


def rms_norm(v) -> float:
    """One number for two joints: sqrt(mean of the squared per-joint RMS)."""
    v = np.asarray(v, dtype=float)
    return float(np.sqrt(np.mean(v**2)))


def hf_rms(res, t0: float, t1: float = math.inf, f_cut: float = 3.0) -> np.ndarray:
    """RMS per joint of the error above ``f_cut`` Hz (4th-order Butterworth high-pass, zero phase)
    over [t0, t1). The paper's reference is 0.2 Hz, so this isolates "high-frequency vibration"."""
    if res.diverged or res.t.size < 64:
        return np.full(2, np.nan)
    dt = float(res.t[1] - res.t[0])
    from scipy import signal
    sos = signal.butter(4, f_cut, btype="high", fs=1.0 / dt, output="sos")
    hp = signal.sosfiltfilt(sos, res.error, axis=0)
    m = (res.t >= t0 - 1e-12) & (res.t < t1 - 1e-12)
    if not np.any(m):
        return np.full(2, np.nan)
    return np.sqrt(np.mean(hp[m] ** 2, axis=0))


def dominant_frequency(res, t0: float, t1: float = math.inf, f_min: float = 1.0, joint: int = 1) -> float:
    """Frequency [Hz] of the largest peak of the error spectrum above ``f_min`` in [t0, t1)."""
    m = (res.t >= t0) & (res.t < t1)
    if res.diverged or np.count_nonzero(m) < 256:
        return math.nan
    dt = float(res.t[1] - res.t[0])
    from scipy import signal
    f, p = signal.welch(res.error[m, joint], fs=1.0 / dt, nperseg=min(1024, np.count_nonzero(m)))
    k = f >= f_min
    return float(f[k][np.argmax(p[k])])
