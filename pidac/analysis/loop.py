"""The sampled closed loop at one configuration: plant, encoder, controller, actuator delay.

Per sample k (the order of :mod:`pidac.sim.loop`):

    θ_m(k) = θ(k) + n(k)                     encoder: unit gain + quantization noise n
    τ_cmd(k) = K(z)[θ_m, θ_d, θ̇_d, a_ff](k)   linear controller (:mod:`.controller_lin`)
    τ(k) = τ_cmd(k − d)                       d samples of actuator delay
    x(k+1) = Φ x(k) + Γ (τ(k) + w(k))         ZOH-sampled linearized arm, w a torque disturbance

Closed loop (state [x, x_c, shift register]) built from the matrices; inputs
[n, θ_d, θ̇_d, a_ff, w] (n each), outputs [τ_cmd, δθ, σ/φ of each ESDS stage]. θ_d enters
at the controller only; in the error coordinates of :mod:`.tracking` the measurement is
θ_d + δθ + n, so θ_d is fed to the ``n`` port as well. The loop broken at the actuator,
G(z) = z⁻ᵈ K(z) P(z) (positive feedback; L = −G for the margins), is formed with
``control.series``. Noise gain: the discrete H2 norm n → τ_cmd = RMS torque per RMS of
white encoder noise [N m/rad], worst joint; quantization of step q is white with RMS q/√12.
MIMO over all joints: the coupling through M(q) is kept.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .access import LoopSpec
from .controller_lin import ControllerLTI, controller_matrices
from .plant_lin import discrete_plant, reference_point

__all__ = ["PORTS", "SampledLoop", "closed_loop_ss", "delay_ss", "h2_rows", "sampled_loop", "smith_gramian",
           "stein_gramian", "stein_residual"]

PORTS = ("n", "theta_d", "dtheta_d", "a_ff", "w")


def delay_ss(n: int, d: int, dt: float):
    """z⁻ᵈ·I_n as a discrete StateSpace (a shift register of d·n states)."""
    import control
    if d == 0:
        return control.ss([], [], [], np.eye(n), dt)
    N = d * n
    A = np.zeros((N, N))
    A[n:, :-n] = np.eye(N - n)
    B = np.zeros((N, n))
    B[:n] = np.eye(n)
    C = np.zeros((n, N))
    C[:, -n:] = np.eye(n)
    return control.ss(A, B, C, np.zeros((n, n)), dt)


# SciPy solves the Stein equation of more than 10 states through the bilinear map to a
# continuous Lyapunov equation, and warns "Input "a" has an eigenvalue pair whose sum is very
# close to or exactly zero" when two mapped eigenvalues nearly cancel next to the largest (a
# closed-loop mode near z = -1 beside one near z = 1, as a lightly damped ESDS stage and an
# integrator give); it then perturbs the problem. The message is about SciPy's method, not the
# user's input, and printed in the middle of `pidac reproduce`'s progress lines: it is
# silenced here and the residual decides instead (:func:`stein_gramian`).
_PAIR_WARNING = 'Input "a" has an eigenvalue pair'


def stein_residual(A, W, Q) -> float:
    """max |A W Aᵀ − W + Q| relative to max(|W|, |Q|)."""
    scale = max(np.max(np.abs(W)), np.max(np.abs(Q)), np.finfo(float).tiny)
    return float(np.max(np.abs(A @ W @ A.T - W + Q)) / scale)


def smith_gramian(A, Q, max_doublings: int = 64) -> np.ndarray:
    """W = Σ_k A^k Q (A^k)ᵀ by Smith's doubling (W ← W + A_k W A_kᵀ, A_k ← A_k²) for a Schur
    stable A: each step doubles the terms summed, so a pole at radius 1 - ε needs about
    log2(1/ε) steps; stops when a step changes W by less than one part in 1e16."""
    W, Ak = np.array(Q, float), np.array(A, float)
    for _ in range(max_doublings):
        dW = Ak @ W @ Ak.T
        W = W + dW
        if np.max(np.abs(dW)) <= 1e-16 * np.max(np.abs(W)):
            break
        Ak = Ak @ Ak
    return W


def stein_gramian(A, Q, rtol: float = 1e-9) -> np.ndarray:
    """W with A W Aᵀ − W + Q = 0 for a Schur-stable A: SciPy's ``solve_discrete_lyapunov``,
    its eigenvalue-pair warning silenced (see the comment above); if its residual
    (:func:`stein_residual`) exceeds ``rtol``, Smith's doubling, the one of the two with the
    smaller residual."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=_PAIR_WARNING, category=RuntimeWarning)
        W = scipy.linalg.solve_discrete_lyapunov(A, Q)
    r = stein_residual(A, W, Q) if np.all(np.isfinite(W)) else np.inf
    if r <= rtol:
        return W
    W2 = smith_gramian(A, Q)
    return W2 if stein_residual(A, W2, Q) < r else W


def h2_rows(A, B, C, D) -> np.ndarray:
    """RMS of each output for unit-variance white noise on every input: sqrt(diag(C W Cᵀ + D Dᵀ)),
    W the controllability Gramian (A W Aᵀ − W + B Bᵀ = 0, :func:`stein_gramian`); inf if A is
    not Schur stable."""
    if A.size and np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        return np.full(C.shape[0], np.inf)
    W = stein_gramian(A, B @ B.T)
    return np.sqrt(np.maximum(np.diag(C @ W @ C.T + D @ D.T), 0.0))


def closed_loop_ss(P, c: ControllerLTI, Dl, dt: float):
    """The closed loop (module docstring) as a ``control`` StateSpace."""
    import control
    Phi, Gam, Cp = (np.asarray(m, float) for m in (P.A, P.B, P.C))
    Ad, Bd, Cd, Dd = (np.asarray(m, float).reshape(s) for m, s in
                      ((Dl.A, Dl.A.shape), (Dl.B, Dl.B.shape), (Dl.C, Dl.C.shape), (Dl.D, Dl.D.shape)))
    n = Cp.shape[0]
    npl, nc, nd = Phi.shape[0], c.A.shape[0], Ad.shape[0]
    By, Dy = c.B[:, :n], c.D[:, :n]
    Br, Dr = c.B[:, n:], c.D[:, n:]                   # θ_d, θ̇_d, a_ff
    Cs_y, Cs_r = c.D_sig[:, :n], c.D_sig[:, n:]
    # τ_cmd = Ct x + Dt [n, r];  u = Cd x_d + Dd τ_cmd
    Ct = np.hstack([Dy @ Cp, c.C, np.zeros((n, nd))])
    Dt = np.hstack([Dy, Dr, np.zeros((n, n))])
    A = np.zeros((npl + nc + nd,) * 2)
    B = np.zeros((npl + nc + nd, 5 * n))
    A[:npl] = Gam @ Dd @ Ct
    A[:npl, :npl] += Phi
    A[:npl, npl + nc:] += Gam @ Cd
    B[:npl] = Gam @ Dd @ Dt
    B[:npl, 4 * n:] += Gam
    A[npl:npl + nc, :npl] = By @ Cp
    A[npl:npl + nc, npl:npl + nc] = c.A
    B[npl:npl + nc, :n] = By
    B[npl:npl + nc, n:4 * n] = Br
    if nd:
        A[npl + nc:] = Bd @ Ct
        A[npl + nc:, npl + nc:] += Ad
        B[npl + nc:] = Bd @ Dt
    ns = c.C_sig.shape[0]
    C = np.vstack([Ct, np.hstack([Cp, np.zeros((n, nc + nd))]),
                   np.hstack([Cs_y @ Cp, c.C_sig, np.zeros((ns, nd))])])
    D = np.vstack([Dt, np.zeros((n, 5 * n)), np.hstack([Cs_y, Cs_r, np.zeros((ns, n))])])
    return control.ss(A, B, C, D, dt)


@dataclass(frozen=True)
class SampledLoop:
    """One configuration's loop: plant ``P``, controller ``K`` (θ_m → τ_cmd), delay ``Dl``,
    the loop ``G = Dl K P`` (u → u), the closed loop ``cl`` (inputs :data:`PORTS`), its poles."""
    t: float
    q: np.ndarray
    P: object
    K: object
    Dl: object
    G: object
    cl: object
    poles: np.ndarray
    ctl: ControllerLTI
    Mhat: np.ndarray

    @property
    def n(self) -> int:
        """Number of joints n of the linearized loop."""
        return self.q.shape[0]

    def loop_response(self, w: np.ndarray) -> np.ndarray:
        """G(e^{jωT}) = z⁻ᵈ K P at the frequencies w [rad/s], (len(w), n, n): K and P each by
        their eigen-decomposition, the delay as the factor e^{−jωTd} (its shift register is a
        Jordan block, badly conditioned for a decomposition)."""
        from .margins import freq_response
        d = self.Dl.A.shape[0] // self.n
        zd = np.exp(-1j * w * self.P.dt * d)[:, None, None]
        return zd * (freq_response(self.K, w) @ freq_response(self.P, w))

    def h2(self, outputs: slice, inputs: slice) -> np.ndarray:
        """RMS of the chosen outputs per unit white noise on the chosen input ports."""
        A, B, C, D = (np.asarray(m, float) for m in (self.cl.A, self.cl.B, self.cl.C, self.cl.D))
        return h2_rows(A, B[:, inputs], C[outputs], D[outputs, inputs])


def controller_ss(spec: LoopSpec, Mhat):
    """The controller from θ_m to τ_cmd (reference inputs dropped) as a StateSpace, and its LTI."""
    import control
    c = controller_matrices(spec, Mhat)
    n = spec.n
    return control.ss(c.A, c.B[:, :n], c.C, c.D[:, :n], spec.dt), c


def sampled_loop(spec: LoopSpec, t: float, delay: int | None = None) -> SampledLoop:
    """The loop at the reference point of time t with ``delay`` samples (default spec.delay)."""
    import control
    d = spec.delay if delay is None else int(delay)
    q = reference_point(spec, t)[0]
    Mhat = spec.model_M(q)
    P = discrete_plant(spec, t)
    K, c = controller_ss(spec, Mhat)
    Dl = delay_ss(spec.n, d, spec.dt)
    G = control.series(P, K, Dl)                  # u → θ → τ_cmd → τ (Dl·K·P)
    cl = closed_loop_ss(P, c, Dl, spec.dt)
    return SampledLoop(t=t, q=q, P=P, K=K, Dl=Dl, G=G, cl=cl, poles=np.asarray(control.poles(cl)),
                       ctl=c, Mhat=Mhat)
