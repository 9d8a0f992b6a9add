"""Reference trajectories θ_d(t) with θ̇_d, θ̈_d, for n joints.

``kind = "sine"`` (the paper's task, Sec. 4): θ_d,j(t) = c_j + A_j·sin(2π (t - t_id)/P_j + φ_j),
with analytic derivatives; the paper has A = 0.7 rad, P = 5 s, c = φ = 0 on both joints.

Optional identification phase (not in the paper) for t < t_id: a distinct multi-sine per
joint about the offset, θ_d,j = c_j + w(t)·Σ_i a_ij sin(ω_ij t + φ_ij), faded in and out by the smooth window w(t)
(quintic smoothstep over ``fade`` seconds at each end), so θ_d, θ̇_d, θ̈_d are continuous at 0
and at t_id; afterwards the task starts at phase φ_j.

``kind = "samples"``: a table of [θ_d, θ̇_d, θ̈_d] per controller sample (from a CSV file or an
array, see :mod:`pidac.sim.trajectory`), read at the sample nearest t.

Parameter pack ``rp``: [kind, n, t_id, fade, n_comp, dt_table, A (n), P (n), c (n), φ (n),
a (n·n_comp), ω (n·n_comp), φ_ms (n·n_comp)], joint-major; ``table`` (N, 3, n) for samples
(an empty (0, 3, n) array for the sine).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit
from ..params import check, param

__all__ = ["ReferenceConfig", "reference_into", "pack_reference", "default_multisine", "KINDS"]

KINDS = ("sine", "samples")


@dataclass(frozen=True)
class ReferenceConfig:
    """The reference trajectory (``[reference]`` of a scenario). Scalars apply to every joint."""
    kind: str = param("sine", doc="the paper's sine, or samples from a CSV file", choices=KINDS)
    amplitude: float | tuple[float, ...] = param(0.7, doc="A in θ_d = c + A sin(2π t/P + φ)", unit="rad",
                                                 ge=0, le=3.0, source="Sec. 4")
    period: float | tuple[float, ...] = param(5.0, doc="P", unit="s", gt=0, source="Sec. 4")
    offset: float | tuple[float, ...] = param(0.0, doc="c", unit="rad", ge=-10.0, le=10.0)
    phase: float | tuple[float, ...] = param(0.0, doc="φ", unit="rad", ge=-100.0, le=100.0)
    identification_phase: float = param(0.0, doc="multi-sine before the task (0 = none; else >= 1 s)",
                                        unit="s", ge=0)
    multisine_amplitude: float = param(0.5, doc="peak of the multi-sine", unit="rad", ge=0, le=1.5)
    file: str = param("", doc="samples: CSV with a header row, column t, then θ_d per joint (and "
                      "optionally θ̇_d, then θ̈_d per joint); relative to the scenario file")

    def __post_init__(self):
        for name in ("amplitude", "period", "offset", "phase"):
            v = getattr(self, name)
            if isinstance(v, list):
                object.__setattr__(self, name, tuple(v))
        check(self, "reference.")
        if 0 < self.identification_phase < 1.0:
            raise ValueError("reference.identification_phase must be 0 or at least 1 s (fade in and out)")
        if self.kind == "samples" and not self.file:
            raise ValueError("reference.kind = 'samples' needs reference.file (or an array from Python)")

    def per_joint(self, name: str, n: int) -> np.ndarray:
        """A sine field as n values (a scalar broadcast); ValueError on a wrong length."""
        v = getattr(self, name)
        a = np.asarray(v, dtype=float)
        if a.ndim == 0:
            return np.full(n, float(a))
        if a.shape != (n,):
            raise ValueError(f"reference.{name} needs one value per joint ({n}) or one for all, got {list(v)}")
        return a


@njit
def _window(t, t_id, fade):
    """Quintic smoothstep up over [0, fade], down over [t_id - fade, t_id]: (w, w', w'')."""
    if t <= 0.0 or t >= t_id:
        return 0.0, 0.0, 0.0
    sgn = 1.0
    if t < fade:
        u = t / fade
    elif t > t_id - fade:
        u = (t_id - t) / fade
        sgn = -1.0
    else:
        return 1.0, 0.0, 0.0
    w = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
    dw = 30.0 * u * u * (1.0 - u) * (1.0 - u) / fade * sgn
    ddw = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / (fade * fade)
    return w, dw, ddw


@njit
def reference_into(rp, table, t, out):
    """out (3, n) = [θ_d, θ̇_d, θ̈_d] at time t [rad, rad/s, rad/s²]."""
    n = int(rp[1])
    if rp[0] == 1.0:                       # samples: the row nearest t
        k = int(math.floor(t / rp[5] + 0.5))
        k = min(max(k, 0), table.shape[0] - 1)
        for i in range(3):
            for j in range(n):
                out[i, j] = table[k, i, j]
        return
    t_id, fade = rp[2], rp[3]
    nc = int(rp[4])
    o = 6
    if t < t_id:
        w, dw, ddw = _window(t, t_id, fade)
        oa = o + 4 * n
        for j in range(n):
            s = 0.0
            ds = 0.0
            dds = 0.0
            for i in range(nc):
                a = rp[oa + j * nc + i]
                om = rp[oa + n * nc + j * nc + i]
                ph = rp[oa + 2 * n * nc + j * nc + i]
                sn = math.sin(om * t + ph)
                cs = math.cos(om * t + ph)
                s += a * sn
                ds += a * om * cs
                dds -= a * om * om * sn
            out[0, j] = rp[o + 2 * n + j] + w * s      # about the task's centre c_j
            out[1, j] = dw * s + w * ds
            out[2, j] = ddw * s + 2.0 * dw * ds + w * dds
        return
    tt = t - t_id
    for j in range(n):
        A, om = rp[o + j], 2.0 * math.pi / rp[o + n + j]
        arg = om * tt + rp[o + 3 * n + j]
        sn = math.sin(arg)
        cs = math.cos(arg)
        out[0, j] = rp[o + 2 * n + j] + A * sn
        out[1, j] = A * om * cs
        out[2, j] = -A * om * om * sn


def default_multisine(amplitude: float = 0.5, n: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A distinct multi-sine per joint (amplitudes a, angular frequencies ω, phases φ), shape (n, 4).

    Frequencies 0.3-2.1 Hz for the first two joints, stretched by 11 % per further joint, so
    joint accelerations are not collinear; Schroeder-like phases keep the peak near
    ``amplitude`` rad, inside the arm's range.
    """
    base = np.array([[0.31, 0.73, 1.27, 1.93], [0.43, 0.97, 1.51, 2.11]])
    f = np.vstack([base[j] if j < 2 else base[j % 2] * (1.0 + 0.11 * j) for j in range(n)])
    a = np.full((n, 4), amplitude / 4 * 1.6)
    k = np.arange(4)
    phi = np.vstack([-np.pi * k * (k + 1) / 4 + 0.5 * j for j in range(n)])
    return a, 2 * np.pi * f, phi


def pack_reference(cfg: ReferenceConfig, n: int, *, dt_table: float = 0.0, fade: float = 0.5):
    """``rp`` for :func:`reference_into` (module docstring); the table goes separately."""
    kind = float(KINDS.index(cfg.kind))
    a, om, ph = default_multisine(cfg.multisine_amplitude, n)
    head = [kind, float(n), cfg.identification_phase, fade, float(a.shape[1]), dt_table]
    return np.concatenate((head, cfg.per_joint("amplitude", n), cfg.per_joint("period", n),
                           cfg.per_joint("offset", n), cfg.per_joint("phase", n),
                           a.ravel(), om.ravel(), ph.ravel()))
