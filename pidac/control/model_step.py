"""One controller sample on any arm with generated model code, compiled whole.

The composition of :mod:`pidac.control.paper_step` (sense → Λ → identify → M, feedforward →
act) with the model steps as calls of the C functions of :mod:`pidac.codegen` (through their
addresses, :func:`pidac.codegen.ccall.call3`) instead of the paper arm's inlined closed form.
It is the same composition as :class:`pidac.control.controller.Controller`'s Python path on a
URDF model, call for call; the tests check both agree to 1e-12 per sample.

Model steps (the functions of :mod:`pidac.codegen.functions`, addresses in ``fa`` by :data:`FN`):

5. Λ = Y(θ_f, θ̇_f, θ̈_f) at the identification signals; with ``filter_columns``
   Λ = Yd(θ_f, θ̇_f, θ̈_f) + F[Ys(θ_m, θ̇_e)] (:func:`~pidac.control.phases.combine_static_columns`);
   the RLS and identifier (:func:`pidac.blocks.online_id.online_update`). The model's
   projection (a convex program) is not compiled: a controller with ``projection`` takes the
   Python path.
6. M for the DAC term: M0(θ_m; σ) + diag(I_a known) with σ the nominal (``nominal``), σ̂
   (``estimate``: not finite → nominal, flagged; not positive definite by a Cholesky
   factorization → flagged, used as is or replaced by the nominal by ``mhat_fallback``), the
   true one (``true``, ``scaled-true`` times s), or 0.
7. the identified feedforward g(θ; σ̂) at θ_d or θ_m (+ σ̂_fv θ̇_d + σ̂_fc sgn θ̇_d); not finite
   when an inertial entry of σ̂ is not (then flagged and held by step 9, as on the Python path).

No allocation: the C functions' outputs (column-major) go through the scratch ``cb``
(n p + 2 n² floats), every loop is explicit (no BLAS).
"""
from __future__ import annotations

import enum
import math

from .._jit import borrowed, njit
from ..blocks.online_id import I, online_update
from ..blocks.reference import reference_into
from ..codegen.ccall import call3
from ..flags import Flag
from ..models.paper_arm import sgn
from .layout import JV, MISC, PS, PV, RG, C, W, flat_views
from .phases import act, combine_static_columns, identification_signals, sense

__all__ = ["FN", "model_step", "model_step_arrays", "model_step_flat", "scratch_size"]

#: indices of the function addresses in ``fa``
FN = enum.IntEnum("FN", [("Y", 0), ("YS", 1), ("YD", 2), ("YG", 3), ("M", 4), ("M0", 5), ("G", 6)])
_FN_NAMES = ("Y", "Ys", "Yd", "Yg", "M", "M0", "g")
_MHAT_NOT_PD = int(Flag.MHAT_NOT_PD)


def scratch_size(n: int, p: int) -> int:
    """Length of the scratch ``cb`` for n joints, p parameters."""
    return n * p + 2 * n * n


def addresses(lib):
    """The int64 array ``fa`` of a :class:`pidac.codegen.build.CompiledModel`."""
    import numpy as np
    return np.array([lib.addresses[k] for k in _FN_NAMES], dtype=np.int64)


@njit(inline="always")
def _matrix(addr, a0, a1, a2, buf, out):
    """out (r, c) ← the column-major output of the function at addr."""
    r, c = out.shape
    call3(addr, a0, a1, a2, buf)
    for k in range(c):
        for i in range(r):
            out[i, k] = buf[k * r + i]


@njit(inline="always")
def _is_pd(A, L, n):
    """Whether the symmetric A (n, n, its lower triangle) is positive definite (Cholesky into L)."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = v / d
    return True


@njit(inline="always")
def _mass(cfg, pvec, jvec, sigma, psc, wk, M, fa, cb):
    """Step 6 into M (n, n); returns fault bits."""
    n = M.shape[0]
    src = int(cfg[C.MASS_MATRIX])
    qm = wk[W.QM]
    buf = cb[0:n * n]
    if src == 3:
        for a in range(n):
            for b in range(n):
                M[a, b] = 0.0
        return 0
    flags = 0
    s = psc[PS.TMP]
    arm = jvec[JV.ARM]
    if src == 0:
        _matrix(fa[FN.M0], qm, pvec[PV.NOM], qm, buf, M)
    elif src == 1:
        finite = True
        for i in range(s.shape[0]):
            s[i] = sigma[i]
            finite = finite and math.isfinite(s[i])
        if not finite:
            flags = _MHAT_NOT_PD
            _matrix(fa[FN.M0], qm, pvec[PV.NOM], qm, buf, M)
        else:
            _matrix(fa[FN.M0], qm, s, qm, buf, M)
            for a in range(n):
                M[a, a] += arm[a]
            if _is_pd(M, cb[n * n:2 * n * n].reshape((n, n)), n):
                return flags
            flags = _MHAT_NOT_PD
            if int(cfg[C.MHAT_FALLBACK]) != 2:
                return flags                  # "none": M̂ as it is (the projection is not compiled)
            _matrix(fa[FN.M0], qm, pvec[PV.NOM], qm, buf, M)
    else:
        _matrix(fa[FN.M0], qm, psc[PS.TRUE], qm, buf, M)
        arm = wk[W.ARM_TRUE]
    for a in range(n):
        M[a, a] += arm[a]
    if src == 4:
        sc = cfg[C.MASS_SCALE]
        for a in range(n):
            for b in range(n):
                M[a, b] *= sc
    return flags


@njit(inline="always")
def _feedforward(cfg, pvec, jvec, sigma, wk, ref, fa):
    """Step 7 into row FF."""
    out = wk[W.FF]
    at = wk[W.QM] if cfg[C.FEEDFORWARD_AT] != 0.0 else ref[0]
    call3(fa[FN.G], at, sigma, at, out)
    # a non-finite inertial estimate makes ĝ non-finite, as the model's matrix product does
    # (the generated g skips the parameters gravity does not depend on); the inertial base
    # parameters come first, before the friction ones (ordered by standard index)
    z = 0.0
    for i in range(sigma.shape[0]):
        if pvec[PV.FMASK, i] != 0.0:
            break
        z += 0.0 * sigma[i]
    for j in range(out.shape[0]):
        out[j] = out[j] + z
    if int(cfg[C.FEEDFORWARD]) == 2:
        for j in range(out.shape[0]):
            v = ref[1, j]
            out[j] = out[j] + sigma[int(jvec[JV.FVISC, j])] * v + sigma[int(jvec[JV.FCOUL, j])] * sgn(v)


@njit(inline="always")
def model_step_arrays(cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp,
                      esds, sigma, Pc, rls_w, svf, id_ms, ms, wk, regs, M, psc, dz, fa, cb,
                      q_sensor, t, ref, tau_out):
    """One sample (module docstring) on the fields of CtlParams and CtlState, in order, then
    the function addresses ``fa`` (len(FN),) int64 and the scratch ``cb``; returns the flags."""
    n, p = regs.shape[1], regs.shape[2]
    svf_on = idc[I.SIGNALS] != 0.0
    flags, ok, just_started = sense(cfg, svf_on, pv, pa, esds[0], esds[1], dp, dz, ms, wk, svf, q_sensor, ref,
                                    tau_out)
    if not ok:
        return flags
    if idc[I.ENABLED] != 0.0:
        A, B = svfm[0:4], svfm[4]
        Lam = regs[RG.LAM]
        identification_signals(svf_on, A, B, jvec[JV.ARM], wk, svf, ms)
        qf, dqf, ddqf = wk[W.QF], wk[W.DQF], wk[W.DDQF]
        buf = cb[0:n * p]
        if svf_on and idc[I.FILTER_COLUMNS] != 0.0:
            Ys, zero = regs[RG.YS], regs[RG.YS_F]
            _matrix(fa[FN.YS], wk[W.QM], wk[W.VEL], qf, buf, Ys)
            _matrix(fa[FN.YD], qf, dqf, ddqf, buf, Lam)
            for a in range(n):
                for k in range(p):
                    zero[a, k] = 0.0
            combine_static_columns(A, B, Lam, svf, Ys, zero)
        else:
            _matrix(fa[FN.Y], qf, dqf, ddqf, buf, Lam)
        f, updated = online_update(idc, sigma, Pc, rls_w, Lam, wk[W.TAU_ID], id_ms, pvec[PV.SIG0],
                                   pvec[PV.PDIR], pvec[PV.FMASK], t, not just_started, ms[MISC.AMAX])
        flags |= f
    have_ff = cfg[C.FEEDFORWARD] > 0.0
    if have_ff:
        _feedforward(cfg, pvec, jvec, sigma, wk, ref, fa)
    if cfg[C.KIND] != 0.0:
        flags |= _mass(cfg, pvec, jvec, sigma, psc, wk, M, fa, cb)
    return flags | act(cfg, pid, lpf, jvec[JV.TLIM], wk, M, ref, have_ff, tau_out)


@njit
def model_step(P, S, fa, cb, q_sensor, t, ref, tau_out):
    """One controller sample (module docstring); ref (3, n) = [θ_d, θ̇_d, θ̈_d]. Writes the
    torque command into tau_out (n,) and returns the fault bits of this sample."""
    cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp = P
    esds, sigma, Pc, rls_w, svf, id_ms, ms, wk, regs, M, psc, dz = S
    return model_step_arrays(cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp, esds, sigma, Pc, rls_w, svf,
                             id_ms, ms, wk, regs, M, psc, dz, fa, cb, q_sensor, t, ref, tau_out)


@njit
def model_step_flat(pb, lp, sb, ls, dims, rp, rtab, fa, cb, q_sensor, t, tau_out):
    """:func:`model_step` on two flat buffers with the reference evaluated inside (the entry
    point of ``Controller.step``, as :func:`pidac.control.paper_step.paper_step_flat`)."""
    P, S = flat_views(pb, lp, sb, ls, dims)
    rp, rtab, fa, cb = borrowed(rp), borrowed(rtab), borrowed(fa), borrowed(cb)
    cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp = P
    esds, sigma, Pc, rls_w, svf, id_ms, ms, wk, regs, M, psc, dz = S
    ref = wk[W.REF0:W.REF0 + 3]
    reference_into(rp, rtab, t, ref)
    return model_step_arrays(cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp, esds, sigma, Pc, rls_w, svf,
                             id_ms, ms, wk, regs, M, psc, dz, fa, cb, q_sensor, t, ref, tau_out)
