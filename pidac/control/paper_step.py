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

from .._jit import njit
from ..blocks.online_id import I, online_update
from ..blocks.reference import reference_into
from ..models.paper_arm import (gravity_into, inertia_into, inertia_is_pd, project_consistent,
                                project_inertia, regressor_into, sgn, static_regressor_into)
from .layout import MISC, C, CtlParams, CtlState, W
from .phases import act, combine_static_columns, identification_signals, sense

__all__ = ["paper_step", "paper_step_flat", "unflatten"]

_MHAT_NOT_PD = 4


@njit
def _mass(P, S):
    """Step 6 into S.M (2, 2); returns fault bits."""
    src = int(P.cfg[C.MASS_MATRIX])
    M, arm = S.M, P.armature
    q2 = S.work[W.QM, 1]
    flags = 0
    if src == 0:
        inertia_into(P.sigma_nom, q2, M)
    elif src == 1:
        s = S.sig_tmp
        for i in range(s.shape[0]):
            s[i] = S.sigma[i]
        if not (math.isfinite(s[0]) and math.isfinite(s[1]) and math.isfinite(s[2])):
            flags |= _MHAT_NOT_PD
            for i in range(s.shape[0]):
                s[i] = P.sigma_nom[i]
        elif not inertia_is_pd(s):
            flags |= _MHAT_NOT_PD
            fb = int(P.cfg[C.MHAT_FALLBACK])
            if fb == 1:
                project_inertia(s, P.idc[I.JMIN], P.idc[I.MARGIN])
            elif fb == 2:
                for i in range(s.shape[0]):
                    s[i] = P.sigma_nom[i]
        inertia_into(s, q2, M)
    elif src == 3:
        for a in range(2):
            for b in range(2):
                M[a, b] = 0.0
        return flags
    else:
        inertia_into(S.sigma_true, q2, M)
        arm = S.arm_true
    M[0, 0] += arm[0]
    M[1, 1] += arm[1]
    if src == 4:
        s = P.cfg[C.MASS_SCALE]
        for a in range(2):
            for b in range(2):
                M[a, b] *= s
    return flags


@njit
def _feedforward(P, S, ref):
    """Step 7 into work row FF."""
    ff = int(P.cfg[C.FEEDFORWARD])
    out = S.work[W.FF]
    if P.cfg[C.FEEDFORWARD_AT] != 0.0:
        gravity_into(S.sigma, S.work[W.QM, 0], S.work[W.QM, 1], out)
    else:
        gravity_into(S.sigma, ref[0, 0], ref[0, 1], out)
    if ff == 2:
        for j in range(2):
            v = ref[1, j]
            out[j] += S.sigma[int(P.fidx[j, 0])] * v + S.sigma[int(P.fidx[j, 1])] * (sgn(v))


@njit
def _identify(P, S, t, learn):
    """Step 5; returns fault bits."""
    wk = S.work
    identification_signals(P, S)
    qf, dqf, ddqf = wk[W.QF], wk[W.DQF], wk[W.DDQF]
    regressor_into(qf[0], qf[1], dqf[0], dqf[1], ddqf[0], ddqf[1], S.Lam)
    if P.idc[I.SIGNALS] != 0.0 and P.idc[I.FILTER_COLUMNS] != 0.0:
        qm, vel = wk[W.QM], wk[W.VEL]
        static_regressor_into(qm[0], qm[1], vel[0], vel[1], S.Ys)
        static_regressor_into(qf[0], qf[1], dqf[0], dqf[1], S.Ys_f)
        combine_static_columns(P, S, S.Ys, S.Ys_f)
    flags, updated = online_update(P.idc, S.sigma, S.P, S.rls_w, S.Lam, wk[W.TAU_ID], S.id_ms,
                                   P.sigma0, P.pdir, P.fmask, t, learn, S.misc[MISC.AMAX])
    if updated and P.idc[I.PROJECTION] != 0.0:
        project_consistent(S.sigma, S.P, P.idc[I.JMIN], P.idc[I.MARGIN], P.idc[I.PROJECTION] >= 2.0)
    return flags


@njit
def paper_step(P, S, q_sensor, t, ref, tau_out):
    """One controller sample (module docstring); ref (3, 2) = [θ_d, θ̇_d, θ̈_d].

    Writes the torque command into tau_out (2,) and returns the fault bits of this sample.
    """
    flags, ok, just_started = sense(P, S, q_sensor, t, ref, tau_out)
    if not ok:
        return flags
    if P.idc[I.ENABLED] != 0.0:
        # on the first sample (and after a re-sync) τ(k-1) was never applied: filter, don't learn
        flags |= _identify(P, S, t, not just_started)
    have_ff = P.cfg[C.FEEDFORWARD] > 0.0
    if have_ff:
        _feedforward(P, S, ref)
    if P.cfg[C.KIND] != 0.0:
        flags |= _mass(P, S)
    return flags | act(P, S, ref, have_ff, tau_out)


@njit
def unflatten(pb, lp, sb, ls, dims):
    """(CtlParams, CtlState) as views into the flat buffers of :func:`pidac.control.layout.flatten`."""
    n, p, nsv = dims[0], dims[1], dims[2]
    P = CtlParams(pb[lp[0]:lp[1]], pb[lp[1]:lp[2]], pb[lp[2]:lp[3]], pb[lp[3]:lp[4]], pb[lp[4]:lp[5]],
                  pb[lp[5]:lp[6]], pb[lp[6]:lp[7]].reshape((4, 4)), pb[lp[7]:lp[8]], pb[lp[8]:lp[9]],
                  pb[lp[9]:lp[10]], pb[lp[10]:lp[11]], pb[lp[11]:lp[12]], pb[lp[12]:lp[13]],
                  pb[lp[13]:lp[14]], pb[lp[14]:lp[15]].reshape((n, 2)))
    S = CtlState(sb[ls[0]:ls[1]], sb[ls[1]:ls[2]], sb[ls[2]:ls[3]], sb[ls[3]:ls[4]], sb[ls[4]:ls[5]],
                 sb[ls[5]:ls[6]].reshape((p, p)), sb[ls[6]:ls[7]].reshape((2 * p + n + 1, n)),
                 sb[ls[7]:ls[8]].reshape((nsv, 4)), sb[ls[8]:ls[9]], sb[ls[9]:ls[10]],
                 sb[ls[10]:ls[11]].reshape((3, n)), sb[ls[11]:ls[12]], sb[ls[12]:ls[13]],
                 sb[ls[13]:ls[14]], sb[ls[14]:ls[15]].reshape((n, p)), sb[ls[15]:ls[16]].reshape((n, p)),
                 sb[ls[16]:ls[17]].reshape((n, p)), sb[ls[17]:ls[18]].reshape((n, n)),
                 sb[ls[18]:ls[19]].reshape((dims[3], n)), sb[ls[19]:ls[20]], sb[ls[20]:ls[21]],
                 sb[ls[21]:ls[22]], sb[ls[22]:ls[23]].reshape((3, n)))
    return P, S


@njit
def paper_step_flat(pb, lp, sb, ls, dims, rp, rtab, q_sensor, t, tau_out):
    """:func:`paper_step` on two flat buffers with the reference evaluated inside: the entry
    point of ``Controller.step`` (unboxing two buffers instead of about forty arrays)."""
    P, S = unflatten(pb, lp, sb, ls, dims)
    reference_into(rp, rtab, t, S.ref)
    return paper_step(P, S, q_sensor, t, S.ref, tau_out)
