"""One controller sample on the paper's 2-link arm, compiled whole (the model's kernels inlined).

The composition is that of :mod:`pidac.control.phases` (sense → Λ → identify → M, feedforward
→ act), with the paper arm's compiled kernels (:mod:`pidac.models.paper_arm`) as the model
steps. :class:`pidac.control.controller.Controller` composes the same phases around any
:class:`~pidac.models.protocol.RobotModel` from Python; the tests check both agree bit for bit
on this arm.

The model steps (paper Eq. 6, 9 and the estimate checks):

5. Λ(θ, θ̇, θ̈) at the identification signals (Eq. 9); with ``filter_columns`` the static
   columns (J5, J7, J8, J9) filtered as columns; RLS and the identifier
   (:func:`pidac.blocks.online_id.online_update`); after an update, with ``projection``, J1-J3
   clamped so M̂ ≻ 0 for every θ2 (and with ``projection_mode = "consistent"`` the others
   shifted by their regression under P)
6. M for the DAC term (``mass_matrix``): the nominal model, the estimate M̂(σ̂) (not finite →
   nominal; not positive definite → flagged and by ``mhat_fallback`` used as is, projected,
   or replaced by the nominal M), the true M (oracle), s·M_true, or 0; plus the armature the
   controller knows (the true one for the oracle options)
7. the identified feedforward: the gravity part of Λσ̂ at θ_d or θ_m, [Ĵ8 cos θ1 + Ĵ9 cos(θ1 +
   θ2), Ĵ9 cos(θ1 + θ2)], with "gravity+friction" plus Ĵ4 θ̇_d1 + Ĵ5 sgn θ̇_d1, Ĵ6 θ̇_d2 +
   Ĵ7 sgn θ̇_d2
"""
from __future__ import annotations

import math

from .._jit import borrowed, njit
from ..blocks.online_id import I, online_update
from ..blocks.reference import reference_into
from ..models.paper_arm import (gravity_into, inertia_into, inertia_is_pd, project_consistent,
                                project_inertia, regressor_into, sgn, static_regressor_into)
from ..flags import Flag
from .layout import JV, MISC, PS, PV, RG, C, W, flat_views
from .phases import act, combine_static_columns, identification_signals, sense

__all__ = ["paper_step", "paper_step_arrays", "paper_step_flat"]

_MHAT_NOT_PD = int(Flag.MHAT_NOT_PD)


@njit(inline="always")
def _mass(cfg, idc, pvec, jvec, sigma, psc, wk, M):
    """Step 6 into M (2, 2); returns fault bits."""
    src = int(cfg[C.MASS_MATRIX])
    q2 = wk[W.QM, 1]
    flags = 0
    nom, s = pvec[PV.NOM], psc[PS.TMP]
    a0, a1 = jvec[JV.ARM, 0], jvec[JV.ARM, 1]
    if src == 0:
        inertia_into(nom, q2, M)
    elif src == 1:
        for i in range(s.shape[0]):
            s[i] = sigma[i]
        finite = True
        for i in range(s.shape[0]):
            finite = finite and math.isfinite(s[i])
        if not finite:
            flags |= _MHAT_NOT_PD
            for i in range(s.shape[0]):
                s[i] = nom[i]
        elif not inertia_is_pd(s):
            flags |= _MHAT_NOT_PD
            fb = int(cfg[C.MHAT_FALLBACK])
            if fb == 1:
                project_inertia(s, idc[I.JMIN], idc[I.MARGIN])
            elif fb == 2:
                for i in range(s.shape[0]):
                    s[i] = nom[i]
        inertia_into(s, q2, M)
    elif src == 3:
        for a in range(2):
            for b in range(2):
                M[a, b] = 0.0
        return flags
    else:
        inertia_into(psc[PS.TRUE], q2, M)
        a0, a1 = wk[W.ARM_TRUE, 0], wk[W.ARM_TRUE, 1]
    M[0, 0] += a0
    M[1, 1] += a1
    if src == 4:
        sc = cfg[C.MASS_SCALE]
        for a in range(2):
            for b in range(2):
                M[a, b] *= sc
    return flags


@njit(inline="always")
def _feedforward(cfg, jvec, sigma, wk, ref):
    """Step 7 into row FF."""
    out = wk[W.FF]
    if cfg[C.FEEDFORWARD_AT] != 0.0:
        gravity_into(sigma, wk[W.QM, 0], wk[W.QM, 1], out)
    else:
        gravity_into(sigma, ref[0, 0], ref[0, 1], out)
    if int(cfg[C.FEEDFORWARD]) == 2:
        for j in range(2):
            v = ref[1, j]
            out[j] += sigma[int(jvec[JV.FVISC, j])] * v + sigma[int(jvec[JV.FCOUL, j])] * (sgn(v))


@njit(inline="always")
def paper_step_arrays(cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp,
                      esds, sigma, Pc, rls_w, svf, id_ms, ms, wk, regs, M, psc, dz, q_sensor, t, ref, tau_out):
    """:func:`paper_step` on the fields of CtlParams and CtlState, in order: what a compiled
    loop calls after unpacking the two tuples once (passing a tuple costs a reference-count
    update per member)."""
    svf_on = idc[I.SIGNALS] != 0.0
    flags, ok, just_started = sense(cfg, svf_on, pv, pa, esds[0], esds[1], dp, dz, ms, wk, svf, q_sensor, ref,
                                    tau_out)
    if not ok:
        return flags
    if idc[I.ENABLED] != 0.0:
        # 5. identification; on the first sample (and after a re-sync) τ(k-1) was never
        # applied: filter, don't learn
        A, B = svfm[0:4], svfm[4]
        Lam = regs[RG.LAM]
        identification_signals(svf_on, A, B, jvec[JV.ARM], wk, svf, ms)
        qf, dqf, ddqf = wk[W.QF], wk[W.DQF], wk[W.DDQF]
        regressor_into(qf[0], qf[1], dqf[0], dqf[1], ddqf[0], ddqf[1], Lam)
        if svf_on and idc[I.FILTER_COLUMNS] != 0.0:
            Ys, Ys_f = regs[RG.YS], regs[RG.YS_F]
            static_regressor_into(wk[W.QM, 0], wk[W.QM, 1], wk[W.VEL, 0], wk[W.VEL, 1], Ys)
            static_regressor_into(qf[0], qf[1], dqf[0], dqf[1], Ys_f)
            combine_static_columns(A, B, Lam, svf, Ys, Ys_f)
        f, updated = online_update(idc, sigma, Pc, rls_w, Lam, wk[W.TAU_ID], id_ms, pvec[PV.SIG0],
                                   pvec[PV.PDIR], pvec[PV.FMASK], t, not just_started, ms[MISC.AMAX])
        flags |= f
        if updated and idc[I.PROJECTION] != 0.0:
            project_consistent(sigma, Pc, idc[I.JMIN], idc[I.MARGIN], idc[I.PROJECTION] >= 2.0)
    have_ff = cfg[C.FEEDFORWARD] > 0.0
    if have_ff:
        _feedforward(cfg, jvec, sigma, wk, ref)
    if cfg[C.KIND] != 0.0:
        flags |= _mass(cfg, idc, pvec, jvec, sigma, psc, wk, M)
    return flags | act(cfg, pid, lpf, jvec[JV.TLIM], wk, M, ref, have_ff, tau_out)


@njit
def paper_step(P, S, q_sensor, t, ref, tau_out):
    """One controller sample (module docstring); ref (3, 2) = [θ_d, θ̇_d, θ̈_d].

    Writes the torque command into tau_out (2,) and returns the fault bits of this sample.
    """
    cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp = P
    esds, sigma, Pc, rls_w, svf, id_ms, ms, wk, regs, M, psc, dz = S
    return paper_step_arrays(cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp, esds, sigma, Pc, rls_w, svf,
                             id_ms, ms, wk, regs, M, psc, dz, q_sensor, t, ref, tau_out)


@njit
def paper_step_flat(pb, lp, sb, ls, dims, rp, rtab, q_sensor, t, tau_out):
    """:func:`paper_step` on two flat buffers with the reference evaluated inside: the entry
    point of ``Controller.step`` (a call from Python unboxes two buffers instead of twenty
    arrays, and the arrays are carved out of them without reference counts)."""
    P, S = flat_views(pb, lp, sb, ls, dims)
    rp, rtab = borrowed(rp), borrowed(rtab)
    cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp = P
    esds, sigma, Pc, rls_w, svf, id_ms, ms, wk, regs, M, psc, dz = S
    ref = wk[W.REF0:W.REF0 + 3]
    reference_into(rp, rtab, t, ref)
    return paper_step_arrays(cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp, esds, sigma, Pc, rls_w, svf,
                             id_ms, ms, wk, regs, M, psc, dz, q_sensor, t, ref, tau_out)
