"""One rule for every law's gains: the same error dynamics, one bandwidth, one margin.

The rule (stated once, applied to every law, never tuned per result):

1. Design target, every law: a critically damped error, a double pole at -ω (ζ = 1), plus
   for the laws with an integral a third pole at -ω_i, ω_i = ω / N:
   (s² + 2ζω s + ω²)(s + ω_i) = s³ + (2ζω + ω_i) s² + (ω² + 2ζω ω_i) s + ω² ω_i.
2. Bandwidth: ω = min(ω_D, ω_T).
   ω_D = ω_s / N: N = ``separation`` (5) times below ω_s, the natural frequency
   √(UR²·S/φ) of the slowest stage of the shared differentiator (the ESDS in its boundary
   layer, X2/Y = K S s/(s² + K s + K S), K = UR²/φ).
   ω_T: the sampled derivative loop. For a torque gain K_D and inertia M it is stable for
   T·ρ(M⁻¹K_D) < 2 (T·Kd/λ_min < 2 for equal gains); the rule keeps
   T·max_θ ρ(M(θ)⁻¹K_D) <= 2(1 - μ), μ = ``margin`` (0.5, a gain margin of 2), for the
   largest K_D of any law (the PID's).
3. Per law, with λ_j = M̂_jj(θ0) (the nominal inertia seen by joint j at the task's centre,
   rotor inertia included; the decentralized-control scale):
   - PID (and PID-DAC's PID): Kp = λ(ω² + 2ζωω_i), Kd = λ(2ζω + ω_i), Ki = λω²ω_i [torque];
   - CTC: the same without λ [acceleration gains];
   - PD + gravity: Kp = λω², Kd = 2ζλω;
   - TDC: Kp = ω², Kd = 2ζω; M̄ = c·M̂(θ0) with c the geometric centre √(c_lo c_hi) of the
     interval of c for which the linearized sampled loop with the shared differentiator is
     stable (:mod:`.stability`), so c can be multiplied or divided by the same factor before
     instability (the margin asks for 1/(1 - μ) = 2; :attr:`Gains.tdc_interval` says if it
     holds). (The TDE condition ‖I - M⁻¹M̄‖ < 1 alone allows c up to 2, but with the ESDS's
     lag c = 0.1 already diverges.)
   - INDI: Kp = ω², Kd = 2ζω; G0 = M̂(θ0)⁻¹; filter cut-off ω (so h is rejected at the loop's
     bandwidth); clamp factor 2 (Paparazzi's INDI_ALLOWED_G_FACTOR); NLMS step μ_a = ω_i·T
     (an adaptation rate ω_i); :attr:`Gains.indi_radius` is the linearized loop's ρ for
     M̂/M = 1/f, 1, f (stable below 1 across the clamp range);
   - Slotine-Li: K_D = λω, Λ = ω (poles -K_D/λ and -Λ: the double pole at -ω);
     Γ_k = ω_i / mean_t Σ_j Y_jk² / K_D,j along the reference (the adaptation rate of a
     parameter alone is then ω_i); box σ0/f .. σ0·f per parameter (sign-aware), f = 3.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...blocks.pid import PIDParams
from .common import LawError, nested
from .ctc import CTCParams
from .indi import INDIParams
from .pd_gravity import PDGravityParams
from .slotine_li import SlotineLiParams
from .tdc import TDCParams

__all__ = ["GainRule", "Gains", "esds_bandwidth", "paper_arm_gains"]


def esds_bandwidth(ur2, s, phi) -> float:
    """√(UR²·S/φ) [rad/s], the natural frequency of an ESDS stage in its boundary layer (the
    smallest over channels when given per channel)."""
    w = np.sqrt(np.asarray(ur2, float) * np.asarray(s, float) / np.asarray(phi, float))
    return float(np.min(w))


@dataclass(frozen=True)
class GainRule:
    """The rule of the module docstring: zeta ζ, separation N, margin μ, clamp factors."""
    zeta: float = 1.0
    separation: float = 5.0
    margin: float = 0.5
    g_factor: float = 2.0
    box_factor: float = 3.0

    def __post_init__(self):
        for name, lo in (("zeta", 0.0), ("separation", 1.0), ("g_factor", 1.0), ("box_factor", 1.0)):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > lo):
                raise LawError(f"gain rule {name} must be finite and > {lo:g}, got {v!r}")
        if not (0 <= self.margin < 1):
            raise LawError(f"gain rule margin must be in [0, 1), got {self.margin!r}")

    def design(self, *, dt: float, stages, M0, M_samples) -> Gains:
        """Gains for sample period dt [s], the shared differentiator's ESDS stages (ur2, s, phi)
        each, the nominal inertia M0 (n, n) at the task's centre and M over the workspace
        (k, n, n) (both with the rotor inertia the controller knows) [kg m²]."""
        from .stability import indi_radius, stable_interval, tdc_radius
        omega_sensor = min(esds_bandwidth(*st) for st in stages)
        M0 = np.asarray(M0, float)
        Ms = np.asarray(M_samples, float)
        n = M0.shape[0]
        if M0.shape != (n, n) or Ms.ndim != 3 or Ms.shape[1:] != (n, n):
            raise LawError("gain rule: M0 must be (n, n) and M_samples (k, n, n)")
        lam = np.diag(M0).copy()
        lam_min = float(min(np.linalg.eigvalsh(M).min() for M in Ms))
        if not (lam_min > 0 and np.all(lam > 0)):
            raise LawError("gain rule: the inertia must be positive definite")
        rho = max(float(np.max(np.linalg.eigvals(np.linalg.solve(M, np.diag(lam))).real)) for M in Ms)
        z, N = self.zeta, self.separation
        w_D = omega_sensor / N
        w_T = 2.0 * (1.0 - self.margin) / (dt * (2.0 * z + 1.0 / N) * rho)
        w = min(w_D, w_T)
        kp, kd = w * w, 2 * z * w
        interval = stable_interval(lambda c: tdc_radius(c, kp, kd, stages, dt), 1e-4, 2.0)
        f = self.g_factor
        radii = tuple(indi_radius(c, kp, kd, w / (2 * math.pi), stages, dt) for c in (1 / f, 1.0, f))
        return Gains(dt=dt, zeta=z, omega=w, omega_i=w / N, omega_D=w_D, omega_T=w_T,
                     margin=self.margin, lam=tuple(float(x) for x in lam), lam_min=lam_min,
                     rho=rho, M0=nested(M0), g_factor=f, box_factor=self.box_factor,
                     tdc_interval=interval, indi_radius=radii)


@dataclass(frozen=True)
class Gains:
    """The outcome of :meth:`GainRule.design`, and every law's parameters from it."""
    dt: float
    zeta: float
    omega: float           # rad/s
    omega_i: float         # rad/s
    omega_D: float         # the differentiator's bound [rad/s]
    omega_T: float         # the sampled loop's bound [rad/s]
    margin: float
    lam: tuple             # λ_j [kg m²]
    lam_min: float         # min over the workspace of λ_min(M) [kg m²]
    rho: float             # max_θ ρ(M⁻¹ diag λ)
    M0: tuple
    g_factor: float
    box_factor: float
    tdc_interval: tuple | None     # stable c of M̄ = c·M̂(θ0) (linearized loop), None: none
    indi_radius: tuple             # ρ of INDI's linearized loop at M̂/M = 1/f, 1, f

    @property
    def tdc_c(self) -> float:
        """c of M̄ = c·M̂(θ0): the geometric centre of :attr:`tdc_interval` (0 if none)."""
        return math.sqrt(self.tdc_interval[0] * self.tdc_interval[1]) if self.tdc_interval else 0.0

    @property
    def _poly(self):
        w, wi, z = self.omega, self.omega_i, self.zeta
        return w * w + 2 * z * w * wi, 2 * z * w + wi, w * w * wi

    def pid(self) -> PIDParams:
        """PID gains per joint j: λ_j·(Kp, Ki, Kd) with Kp = ω² + 2ζωω_i, Kd = 2ζω + ω_i, Ki = ω²ω_i, the
        roots of (s + ω_i)(s² + 2ζωs + ω²)."""
        kp, kd, ki = self._poly
        lam = np.array(self.lam)
        return PIDParams(kp=_t(lam * kp), ki=_t(lam * ki), kd=_t(lam * kd), dt=self.dt)

    def ctc(self) -> CTCParams:
        """Computed-torque gains Kp = ω² + 2ζωω_i, Kd = 2ζω + ω_i, Ki = ω²ω_i: the error roots of (s + ω_i)(s²
        + 2ζωs + ω²)."""
        kp, kd, ki = self._poly
        return CTCParams(kp=kp, kd=kd, ki=ki, dt=self.dt)

    def pd_gravity(self) -> PDGravityParams:
        """PD+gravity gains: Kp = λ·ω², Kd = λ·2ζω per joint."""
        lam = np.array(self.lam)
        return PDGravityParams(kp=_t(lam * self.omega ** 2), kd=_t(lam * 2 * self.zeta * self.omega))

    def tdc(self) -> TDCParams:
        """TDC gains: Kp = ω², Kd = 2ζω and M̄ = c·M0."""
        return TDCParams(kp=self.omega ** 2, kd=2 * self.zeta * self.omega,
                         Mbar=self.tdc_c * np.array(self.M0))

    def indi(self, adaptive: bool = True, estimate: str = "elements") -> INDIParams:
        """INDI gains: Kp = ω², Kd = 2ζω, G0 = M0⁻¹, the filter at ω/2π Hz and the adaptation rate μ = ω_i·T."""
        return INDIParams(G0=np.linalg.inv(np.array(self.M0)), kp=self.omega ** 2,
                          kd=2 * self.zeta * self.omega, dt=self.dt,
                          cutoff_hz=self.omega / (2 * math.pi), adaptive=adaptive,
                          mu=self.omega_i * self.dt, g_factor=self.g_factor, estimate=estimate)

    def slotine_li(self, sigma0, Y_samples, armature=0.0) -> SlotineLiParams:
        """σ0 (p,) and Y (k, n, p) along the reference (Y(θ_d, θ̇_d, θ̇_d, θ̈_d))."""
        s0 = np.asarray(sigma0, float)
        Y = np.asarray(Y_samples, float)
        kd = np.array(self.lam) * self.omega
        excitation = np.mean(np.sum(Y ** 2 / kd[None, :, None], axis=1), axis=0)
        gamma = np.where(excitation > 0, self.omega_i / np.where(excitation > 0, excitation, 1.0), 0.0)
        f = self.box_factor
        lo = np.where(s0 >= 0, s0 / f, s0 * f)
        hi = np.where(s0 >= 0, s0 * f, s0 / f)
        return SlotineLiParams(sigma0=s0, gamma=gamma, lo=lo, hi=hi, kd=_t(kd),
                               lam=self.omega, armature=armature, dt=self.dt)

    def sampled_loop(self) -> dict:
        """T·max_θ ρ(M⁻¹K_D) of each torque-level law, against the bound 2 (the rule keeps <= 2(1-μ))."""
        kd = self._poly[1]
        return {"pid": self.dt * kd * self.rho, "pd_gravity": self.dt * 2 * self.zeta * self.omega * self.rho,
                "slotine_li": self.dt * self.omega * self.rho, "ctc_oracle": self.dt * kd,
                "tdc": self.dt * 2 * self.zeta * self.omega * self.tdc_c}


def _t(a) -> tuple:
    return tuple(float(x) for x in a)


def paper_arm_gains(arm, dt: float, stages, rule: GainRule = GainRule(), armature=None,
                    amplitude: float = 0.7, period: float = 5.0):
    """The rule for the paper's arm (``ArmParams``) and its sine task: (gains, σ0, Y along the
    reference). ``stages``: the ESDS (ur2, s, phi) of each stage; ``armature``: the rotor
    inertia the controller knows (default: the arm's). The one place that knows the paper arm."""
    from ...models.paper_arm import inertia
    from ...models.slotine_li_regressor import slotine_li_regressor
    J = arm.base_params()
    Ia = np.asarray(arm.rotor_inertia if armature is None else armature, float)
    M0 = inertia(J, (0.0, 0.0)) + np.diag(Ia)
    Ms = np.array([inertia(J, (0.0, q2)) + np.diag(Ia) for q2 in np.linspace(-math.pi, math.pi, 73)])
    gains = rule.design(dt=dt, stages=stages, M0=M0, M_samples=Ms)
    t = np.arange(0.0, period, dt)
    om = 2 * math.pi / period
    Y = np.array([slotine_li_regressor(np.full(2, amplitude * math.sin(om * tk)),
                                       np.full(2, amplitude * om * math.cos(om * tk)),
                                       np.full(2, amplitude * om * math.cos(om * tk)),
                                       np.full(2, -amplitude * om * om * math.sin(om * tk))) for tk in t])
    return gains, J, Y
