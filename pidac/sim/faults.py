"""Faults injected between the plant and the controller (``[faults]`` of a scenario).

Per sample k (t = k·T), around the controller:

- sensor: θ_sensor = θ_true + noise_std·N(0, 1) (seeded, before the encoder); a frozen encoder
  over [freeze_start, freeze_end) repeats its last reading; a repeated frame (probability
  repeat_prob per sample) gives the previous sample's reading again (the same reading twice in
  a row); a spike adds ±spike_mag on every joint with probability spike_prob;
- a dropped sample (probability drop_prob) skips the controller: the actuator keeps its last
  command (flag ``DROPPED_SAMPLE``);
- the command reaches the actuator ``delay`` samples late (the first ``delay`` samples apply 0);
- sample-time jitter stretches the plant's interval by a uniform factor in ±jitter·T
  (native plant only).

Random draws are made once per run from ``numpy.random.default_rng([seed, 1])``, columns
[spike, spike sign (n), drop, noise (n), jitter], so a run is reproducible bit for bit; the
repeated frame's column is appended from ``default_rng([seed, 2])`` (the other columns stay
those of a run without it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import njit
from ..params import check, param

__all__ = ["FaultConfig", "sensor_read", "actuator_delay", "fault_pack", "jitter_interval",
           "FP", "MAX_DELAY"]

MAX_DELAY = 50
#: indices of the fault pack
FP_NOISE, FP_SPIKE_P, FP_SPIKE_MAG, FP_FREEZE0, FP_FREEZE1, FP_DROP, FP_JITTER, FP_DELAY, FP_REPEAT = range(9)
FP = ("noise_std", "spike_prob", "spike_mag", "freeze_start", "freeze_end", "drop_prob", "jitter", "delay",
      "repeat_prob")


@dataclass(frozen=True)
class FaultConfig:
    """Faults of one run; all off by default."""
    noise_std: float = param(0.0, doc="sensor noise before the encoder", unit="rad", ge=0, le=1)
    spike_prob: float = param(0.0, doc="probability of an encoder spike per sample", ge=0, le=1)
    spike_mag: float = param(0.0, doc="spike height", unit="rad", ge=0, le=100)
    freeze_start: float = param(0.0, doc="frozen encoder from", unit="s", ge=0)
    freeze_end: float = param(0.0, doc="frozen encoder until", unit="s", ge=0)
    drop_prob: float = param(0.0, doc="probability of a dropped controller sample", ge=0, le=1)
    jitter: float = param(0.0, doc="sample-time jitter, fraction of T (uniform ±)", ge=0, lt=0.5)
    delay: int = param(0, doc="actuator delay", unit="samples", ge=0, le=MAX_DELAY)
    repeat_prob: float = param(0.0, doc="probability per sample that the encoder gives its previous "
                               "reading again (a repeated frame)", ge=0, le=1)

    def __post_init__(self):
        check(self, "faults.")
        if self.freeze_end < self.freeze_start:
            raise ValueError("faults.freeze_end must not be before freeze_start")

    def any_random(self) -> bool:
        """Whether any fault draws random numbers (noise, spikes, drops, jitter or repeated frames)."""
        return any(v > 0 for v in (self.noise_std, self.spike_prob, self.drop_prob, self.jitter,
                                   self.repeat_prob))


def fault_pack(f: FaultConfig, n_samples: int, n: int, seed: int):
    """(fp (9,), rnd (n_samples, 4 + 2n) or (0, 4 + 2n)) for the loop kernels."""
    fp = np.array([float(getattr(f, k)) for k in FP])
    width = 3 + 2 * n
    if not f.any_random():
        return fp, np.zeros((0, width + 1))
    rng = np.random.default_rng([seed, 1])
    rnd = np.zeros((n_samples, width + 1))
    rnd[:, :width] = rng.random((n_samples, width))
    rnd[:, 2 + n:2 + 2 * n] = rng.standard_normal((n_samples, n))
    if f.repeat_prob > 0:
        rnd[:, width] = np.random.default_rng([seed, 2]).random(n_samples)
    return fp, rnd


@njit
def sensor_read(k, t, q_true, fp, rnd, last, qs):
    """The reading the controller gets at sample k into qs (n,); returns True if the sample is
    dropped. ``last`` (n,) holds the encoder's last reading (seed it with the initial angle)."""
    n = qs.shape[0]
    have = rnd.shape[0] > 0
    for j in range(n):
        qs[j] = q_true[j]
        if have and fp[FP_NOISE] > 0.0:
            qs[j] += fp[FP_NOISE] * rnd[k, 2 + n + j]
    if fp[FP_FREEZE0] <= t < fp[FP_FREEZE1] or (have and fp[FP_REPEAT] > 0.0 and rnd[k, 3 + 2 * n]
                                                < fp[FP_REPEAT]):
        for j in range(n):
            qs[j] = last[j]                          # frozen encoder, repeated frame: last reading again
    else:
        for j in range(n):
            last[j] = qs[j]
    if have and fp[FP_SPIKE_P] > 0.0 and rnd[k, 0] < fp[FP_SPIKE_P]:
        for j in range(n):
            qs[j] += fp[FP_SPIKE_MAG] * (1.0 if rnd[k, 1 + j] < 0.5 else -1.0)
    return have and fp[FP_DROP] > 0.0 and rnd[k, 1 + n] < fp[FP_DROP]


@njit
def actuator_delay(fp, ring, pos, cmd, tau):
    """τ applied = the command of ``delay`` samples ago (ring (MAX_DELAY, n), pos (1,) int);
    ring starts at zero. With delay 0, τ = cmd."""
    d = int(fp[FP_DELAY])
    n = cmd.shape[0]
    if d == 0:
        for j in range(n):
            tau[j] = cmd[j]
        return
    i = pos[0]
    for j in range(n):
        tau[j] = ring[i, j]
        ring[i, j] = cmd[j]
    pos[0] = (i + 1) % d


@njit
def jitter_interval(k, dt, fp, rnd):
    """The plant's interval for sample k [s]: T, stretched by the seeded jitter."""
    if rnd.shape[0] > 0 and fp[FP_JITTER] > 0.0:
        return dt * (1.0 + fp[FP_JITTER] * (2.0 * rnd[k, rnd.shape[1] - 2] - 1.0))   # column 2 + 2n
    return dt
