"""The model-free phases of one controller sample, for n joints (compiled kernels).

A sample (Fig. 2 and Fig. 4 of the paper) is composed as

    sense → [model: Λ for the identifier] → identify → [model: M for the DAC, feedforward] → act

where the bracketed steps evaluate the robot model (compiled for the paper's arm in
:mod:`pidac.control.paper_step`, or any :class:`~pidac.models.protocol.RobotModel` from Python
in :class:`pidac.control.controller.Controller`) and the rest is here:

:func:`sense`
  1. encoder: θ_m = quantize(θ_sensor)                               (Table 1 resolution)
  2. input check on the raw reading: a non-finite reading, one outside ±``angle_limit``, or a
     jump larger than ``glitch_threshold`` in one sample holds the previous torque and raises
     a flag (the blocks are not fed the bad value). After ``glitch_resync`` consecutive jumps
     that agree with each other (a new level inside the range), the level is accepted (flag
     ``RESYNC``) and the differentiators restart there: a frozen encoder that thaws is a real jump.
  2b. stale reading (``stale_detect``, not in the paper): no joint's reading has changed, and
     some joint j should have moved by more than ``stale_counts`` encoder counts since its own
     reading last changed, at the speed min(|v0_j|, |θ̇_d,j|) per sample (v0_j: its count rate
     at that change, Δθ_m,j / samples since the change before), plus how far it was then ahead of
     its reference (it may wait for the reference to catch up), counted only while it follows
     the command (v0_j of the sign of θ̇_d,j, |v0_j| ≥ ``stale_follow`` |θ̇_d,j|, and its error
     then within ``stale_error``), from ``stale_limit`` s after the (re)start (its transient). An
     arm at rest, commanded to rest, reversing or not following the command (a PID arm lagging
     and sticking) is never stale. While stale (flag ``STALE``) the angle is predicted as
     θ_m = θ_d - e0 (e0: each joint's tracking error at its last change), the differentiator
     is restarted on the predicted motion (θ_d, θ̇_d, θ̈_d) and the identifier pauses. The jump
     check compares with the prediction, so a thawed reading within ``glitch_threshold`` of it
     is accepted at once (``STALE | RESYNC``; the ESDS restarts at it with the predicted
     velocity and acceleration, the integral and filters go on), while a spike is rejected as
     before. Past ``stale_limit`` s of unchanged reading (flag ``STALE_LIMIT``) the output is
     the safe one (``stale_action``: hold τ(k-1), zero, or zero with the brake, which the
     simulation loop and the real-time client apply), latched until ``reset()``
     (``stale_resume = "latch"``, the default) or, with "thaw", until the reading changes; that
     thaw is checked against the frozen reading and restarts the differentiators.
  3. ESDS twice: θ̇_e = x2 of stage 1 fed θ_m; θ̈_e = x2 of stage 2 fed θ̇_e   (Eq. 2-3);
     or, with ``differentiator``, Levant's robust exact differentiator, a backward difference with
     a low-pass, or a Kalman filter on a constant-acceleration model (pidac.blocks.levant,
     backward_difference, kalman)
  4. e = θ_d - θ_m, ė = θ̇_d - θ̇_e
:func:`identification_signals`
  Λ's inputs: (θ_m, θ̇_e, θ̈_e) as the paper, or the 4th-order state-variable filter F on θ_m
  and on τ(k-1) (``signals = "svf"``), and the torque the identifier fits,
  τ_id = τ(k-1) - Ia_known θ̈ (the armature the controller knows is not in Λ).
:func:`act`
  7. PID (with ESDS ė) plus the optional identified feedforward; for PID-DAC the feedforward is
     added outside the DAC memory (the memory holds τ(k-1) - ff(k-1)), else the memory
     integrates it
  8. Eq. 1 under the chosen reading (:func:`pidac.blocks.dac.dac_compose`)
  9. a non-finite torque holds the previous one (flagged) and leaves no trace in the blocks'
     memory; saturation to ``torque_limit`` with conditional-integration anti-windup (flagged)
"""
from __future__ import annotations

import math

from .._jit import njit
from ..blocks.backward_difference import bd_reset, bd_step
from ..blocks.dac import dac_compose
from ..blocks.encoder import quantize_into
from ..blocks.esds import esds_reset, esds_step
from ..blocks.filters import lpf_step, svf_reset, svf_step
from ..blocks.kalman import kalman_reset, kalman_step
from ..blocks.levant import levant_reset, levant_step
from ..blocks.pid import pid_step
from ..blocks.subnormal import flush
from ..flags import Flag
from .layout import MISC, C, W

__all__ = ["sense", "identification_signals", "combine_static_columns", "act"]


_NONFINITE_INPUT, _GLITCH, _SATURATED, _NONFINITE_OUTPUT, _RESYNC = (
    int(Flag.NONFINITE_INPUT), int(Flag.GLITCH), int(Flag.SATURATED), int(Flag.NONFINITE_OUTPUT), int(Flag.RESYNC))
_STALE, _STALE_LIMIT = int(Flag.STALE), int(Flag.STALE_LIMIT)
_NO_CHANGE_YET = -1e18      # N_SAME of a joint whose reading has not changed since the start
#: the rows a stale onset restores (the PID integral, the low-pass, the DAC memory), in the order
#: of W.SNAP_INTEGRAL ..
_SNAPPED = (int(W.INTEGRAL), int(W.LPF), int(W.MEM_APPLIED), int(W.MEM_V), int(W.MEM_D))


@njit(inline="always")
def sense(cfg, svf_on, pv, pa, xv, xa, dp, dz, ms, wk, svf, q_sensor, ref, tau_out):
    """Steps 1-4; returns (flags, ok, pause). When not ok, tau_out holds τ(k-1) (or the stale
    safe output). pause: the identifier must not learn from this sample (the first one, a
    re-sync, or a predicted angle).

    cfg: the packed options; pv, pa / xv, xa: ESDS stage 1, 2 parameters / states; dp, dz: the
    pack and state (2n, 6) of another differentiator (``differentiator``); ms: misc scalars;
    wk: the per-joint rows; svf: the filter channels (reset at the start when svf_on).
    """
    n = q_sensor.shape[0]
    flags = 0
    qm, q_prev, cand = wk[W.QM], wk[W.Q_PREV], wk[W.CAND]
    bad = 0
    detect = cfg[C.STALE_DETECT] != 0.0
    stale = 0               # 0 a fresh reading, 1 predicted (stale), 2 the safe output
    thr = cfg[C.GLITCH_THRESHOLD]
    finite = True
    outside = False
    for j in range(n):
        if not math.isfinite(q_sensor[j]):
            finite = False
        elif abs(q_sensor[j]) > cfg[C.ANGLE_LIMIT]:
            outside = True
    if not finite:
        bad = _NONFINITE_INPUT
        ms[MISC.N_GLITCH] = 0.0
    elif outside:
        bad = _GLITCH              # outside the arm's range: a sensor fault, however long it lasts
        ms[MISC.N_GLITCH] = 0.0
    else:
        quantize_into(q_sensor, cfg[C.ENCODER_RESOLUTION], cfg[C.ENCODER_ROUNDING] != 0.0, qm)
        if detect and ms[MISC.INIT] != 0.0:
            stale = _stale_check(cfg, ms, wk, qm, ref)
        if stale == 2:
            return _stale_safe_output(cfg, wk, tau_out), False, False
        jump = False
        if ms[MISC.INIT] != 0.0 and stale == 0:
            for j in range(n):
                if abs(qm[j] - q_prev[j]) > thr:
                    jump = True
        if jump:
            # count it towards a re-sync only while the jumped readings agree with each other
            agree = ms[MISC.N_GLITCH] > 0.0
            for j in range(n):
                if abs(qm[j] - cand[j]) > thr:
                    agree = False
            ms[MISC.N_GLITCH] = ms[MISC.N_GLITCH] + 1.0 if agree else 1.0
            for j in range(n):
                cand[j] = qm[j]
            if ms[MISC.N_GLITCH] >= cfg[C.GLITCH_RESYNC]:
                ms[MISC.INIT] = 0.0   # persistent jump: accept the new level, restart the ESDS there
                flags |= _RESYNC
            else:
                bad = _GLITCH
    if bad != 0:
        for j in range(n):
            tau_out[j] = wk[W.MEM_APPLIED, j]
        if ms[MISC.STALE] != 0.0:     # a spike, or a thaw not yet accepted: still stale
            bad |= _STALE | (_STALE_LIMIT if ms[MISC.STALE] == 2.0 else 0)
        return bad, False, False
    ms[MISC.N_GLITCH] = 0.0
    kind = int(cfg[C.DIFFERENTIATOR])
    if detect:
        if stale == 1:
            flags |= _STALE
            if ms[MISC.N_STALE] == 0.0 and kind == 0:   # onset: restart on the predicted motion
                esds_reset(xv, qm, ref[1])
                esds_reset(xa, ref[1], ref[2])
        elif ms[MISC.STALE] != 0.0:
            flags |= _stale_thaw(ms, kind, xv, xa, qm, wk)
        if stale == 1:
            ms[MISC.N_STALE] += 1.0
        else:
            _stale_fresh(cfg, ms, wk, qm, ref)
    just_started = ms[MISC.INIT] == 0.0
    e, de = wk[W.E], wk[W.DE]
    if just_started:
        for j in range(n):
            e[j] = 0.0
        if kind == 0:
            esds_reset(xv, qm, e)
            esds_reset(xa, e, e)
        else:
            _other_reset(kind, dz[0:n], qm)
        ms[MISC.INIT] = 1.0
        if svf_on:
            svf_reset(svf[0:n], qm)
        if detect:
            _stale_start(ms, wk, qm)
    for j in range(n):
        q_prev[j] = qm[j]
    vel, acc = wk[W.VEL], wk[W.ACC]
    if kind == 0:
        esds_step(pv, xv, qm, vel)
        esds_step(pa, xa, vel, acc)
    else:
        _other_step(kind, dp, dz, qm, vel, acc)
    for j in range(n):
        e[j] = ref[0, j] - qm[j]
        de[j] = ref[1, j] - vel[j]
    return flags, True, just_started or flags != 0


# ---- the stale reading (step 2b): plain scalar code on the rows Q_RAW (the last accepted raw
# reading), N_SAME (samples since joint j's reading changed), V0 (its count rate then [rad per
# sample]), SD (the distance it should have moved since [rad]), E0 (its error then [rad])

@njit(inline="always")
def _stale_check(cfg, ms, wk, qm, ref):
    """0: a fresh reading; 1: stale, qm ← θ_d - e0 (the prediction); 2: stale past the limit."""
    n = qm.shape[0]
    q_raw, nsame, v0, sd, e0 = wk[W.Q_RAW], wk[W.N_SAME], wk[W.V0], wk[W.SD], wk[W.E0]
    if ms[MISC.STALE] == 2.0 and cfg[C.STALE_RESUME] == 0.0:
        return 2                # latched until reset() (stale_resume = "latch")
    for j in range(n):
        if qm[j] != q_raw[j]:
            return 0
    if ms[MISC.STALE] == 2.0:
        return 2
    if ms[MISC.N_SAME] == 0.0:
        for j in range(n):       # the state the last changed reading left (restored at an onset)
            for r in range(5):
                wk[W.SNAP_INTEGRAL + r, j] = wk[_SNAPPED[r], j]
    if ms[MISC.STALE] == 0.0:
        if ms[MISC.N_RUN] * cfg[C.SAMPLE_TIME] < cfg[C.STALE_LIMIT]:
            return 0            # the start transient: armed stale_limit s after a (re)start
        bound = cfg[C.STALE_COUNTS] * cfg[C.ENCODER_RESOLUTION]
        over = False
        for j in range(n):
            if sd[j] + _stale_motion(cfg, v0[j], ref[1, j], e0[j]) > bound + _stale_lead(ref[1, j], e0[j]):
                over = True
        if not over:
            return 0            # unchanged, as the motion allows
        ms[MISC.STALE] = 1.0
        ms[MISC.N_STALE] = 0.0
        for j in range(n):       # undo what the unchanged readings before the onset did to the torque
            for r in range(5):
                wk[_SNAPPED[r], j] = wk[W.SNAP_INTEGRAL + r, j]
    if (ms[MISC.N_SAME] + 1.0) * cfg[C.SAMPLE_TIME] > cfg[C.STALE_LIMIT]:
        ms[MISC.STALE] = 2.0
        for j in range(n):
            wk[W.Q_PREV, j] = q_raw[j]      # the thaw is checked against the frozen reading
        return 2
    ms[MISC.N_SAME] += 1.0
    for j in range(n):
        nsame[j] += 1.0          # so a thaw's count rate is over the whole stretch
        qm[j] = ref[0, j] - e0[j]
    return 1


@njit(inline="always")
def _stale_motion(cfg, v0, dqd, e0):
    """How far [rad] a joint should move in this sample: its count rate v0 [rad per sample] at
    its last change, at most the commanded |θ̇_d| T, while it follows the command (the same sign,
    |v0| ≥ ``stale_follow`` |θ̇_d| T, its error e0 then within ``stale_error``); else 0 (at rest,
    reversing, or not following: a stalled arm)."""
    cmd = dqd * cfg[C.SAMPLE_TIME]
    if v0 * cmd <= 0.0 or abs(v0) < cfg[C.STALE_FOLLOW] * abs(cmd) or abs(e0) > cfg[C.STALE_ERROR]:
        return 0.0
    return min(abs(v0), abs(cmd))


@njit(inline="always")
def _stale_lead(dqd, e0):
    """How far [rad] a joint was ahead of its reference at its last change (0 if behind): it may
    wait that much longer for the reference to catch up before it should move."""
    if dqd > 0.0:
        return max(0.0, -e0)
    if dqd < 0.0:
        return max(0.0, e0)
    return 0.0


@njit(inline="always")
def _stale_safe_output(cfg, wk, tau_out):
    """The safe output past ``stale_limit``: hold τ(k-1), or zero (kept as τ(k-1); also with the
    brake, which the loop applies on STALE_LIMIT); the flags."""
    n = tau_out.shape[0]
    zero = cfg[C.STALE_ACTION] != 0.0
    for j in range(n):
        if zero:
            wk[W.MEM_APPLIED, j] = 0.0
        tau_out[j] = wk[W.MEM_APPLIED, j]
    return _STALE | _STALE_LIMIT


@njit(inline="always")
def _stale_fresh(cfg, ms, wk, qm, ref):
    """An accepted fresh reading: each joint's count rate, distance and error since its change."""
    n = qm.shape[0]
    q_raw, nsame, v0, sd, e0 = wk[W.Q_RAW], wk[W.N_SAME], wk[W.V0], wk[W.SD], wk[W.E0]
    changed = False
    for j in range(n):
        if qm[j] != q_raw[j]:
            changed = True
            # a count rate needs two changes: none before the first (nsame < 0 since the start)
            v0[j] = (qm[j] - q_raw[j]) / (nsame[j] + 1.0) if nsame[j] >= 0.0 else 0.0
            nsame[j] = 0.0
            sd[j] = 0.0
            e0[j] = ref[0, j] - qm[j]
            q_raw[j] = qm[j]
        else:
            nsame[j] += 1.0
            sd[j] += _stale_motion(cfg, v0[j], ref[1, j], e0[j])
    ms[MISC.N_SAME] = 0.0 if changed else ms[MISC.N_SAME] + 1.0
    ms[MISC.N_RUN] += 1.0


@njit(inline="always")
def _stale_thaw(ms, kind, xv, xa, qm, wk):
    """The reading moved again after a stale stretch (accepted): restart the ESDS at it with the
    predicted velocity and acceleration (riding through), or from rest (after the safe output)."""
    if ms[MISC.STALE] == 2.0:
        ms[MISC.INIT] = 0.0
    elif kind == 0:
        esds_reset(xv, qm, wk[W.VEL])
        esds_reset(xa, wk[W.VEL], wk[W.ACC])
    ms[MISC.STALE] = 0.0
    ms[MISC.N_STALE] = 0.0
    return _STALE | _RESYNC


@njit(inline="always")
def _stale_start(ms, wk, qm):
    """Start (and restart): the reading as the last change, at rest."""
    n = qm.shape[0]
    for j in range(n):
        wk[W.Q_RAW, j] = qm[j]
        wk[W.N_SAME, j] = _NO_CHANGE_YET
        wk[W.V0, j] = 0.0
        wk[W.SD, j] = 0.0
        wk[W.E0, j] = 0.0
    ms[MISC.STALE] = 0.0
    ms[MISC.N_STALE] = 0.0
    ms[MISC.N_SAME] = 0.0
    ms[MISC.N_RUN] = 0.0


@njit
def _other_reset(kind, z, qm):
    """Start a non-ESDS differentiator at rest on the first reading."""
    if kind == 1:
        levant_reset(z, qm)
    elif kind == 2:
        bd_reset(z, qm)
    else:
        kalman_reset(z, qm)


@njit
def _other_step(kind, dp, dz, qm, vel, acc):
    """θ̇_e, θ̈_e from Levant's differentiator (1), a backward difference (2) or a Kalman filter (3)."""
    n = qm.shape[0]
    z = dz[0:n]
    if kind == 1:
        out = dz[n:2 * n]
        levant_step(dp, z, qm, out)
        for j in range(n):
            vel[j] = out[j, 1]
            acc[j] = out[j, 2]
    elif kind == 2:
        bd_step(dp, z, qm, vel, acc)
    else:
        kalman_step(dp, z, qm, vel, acc)


@njit(inline="always")
def identification_signals(svf_on, A, B, armature, wk, z, ms):
    """Λ's inputs into rows QF, DQF, DDQF (θ, θ̇, θ̈ to evaluate Λ at), τ_id into TAU_ID,
    max|θ̈| into misc AMAX. With svf_on this steps the filter channels z of θ_m and τ(k-1)."""
    n = wk.shape[1]
    qf, dqf, ddqf, tau_id = wk[W.QF], wk[W.DQF], wk[W.DDQF], wk[W.TAU_ID]
    amax = 0.0
    if not svf_on:
        qm, vel, acc = wk[W.QM], wk[W.VEL], wk[W.ACC]
        for j in range(n):
            qf[j], dqf[j], ddqf[j] = qm[j], vel[j], acc[j]
            amax = max(amax, abs(acc[j]))
            tau_id[j] = wk[W.MEM_APPLIED, j] - armature[j] * acc[j]
    else:
        uin = wk[W.UIN]
        svf_step(A, B, z[0:n], wk[W.QM])
        for j in range(n):
            uin[j] = wk[W.MEM_APPLIED, j]
        svf_step(A, B, z[n:2 * n], uin)
        for j in range(n):
            qf[j], dqf[j], ddqf[j] = z[j, 0], z[j, 1], z[j, 2]
            amax = max(amax, abs(z[j, 2]))
            tau_id[j] = z[n + j, 0] - armature[j] * z[j, 2]
    ms[MISC.AMAX] = amax


@njit(inline="always")
def combine_static_columns(A, B, Lam, z, Ys_raw, Ys_filt):
    """``filter_columns``: Λ ← Λ - Ys(Fθ, Fθ̇) + F[Ys(θ_m, θ̇_e)], i.e. the gravity and Coulomb
    columns filtered as columns (as τ is), the rest evaluated at the filtered signals."""
    n, p = Lam.shape
    for a in range(n):
        for k in range(p):
            c = 2 * n + a * p + k
            z0, z1, z2, z3 = z[c, 0], z[c, 1], z[c, 2], z[c, 3]
            u = Ys_raw[a, k]
            if u == 0.0 and z0 == 0.0 and z1 == 0.0 and z2 == 0.0 and z3 == 0.0:
                Lam[a, k] = Lam[a, k] - Ys_filt[a, k] + 0.0   # a column at rest stays 0 (about
                continue                                      # half of a URDF arm's are zero)
            for i in range(4):
                # flushed: a column that stays 0 decays into subnormals (pidac.blocks.subnormal)
                z[c, i] = flush(A[i, 0] * z0 + A[i, 1] * z1 + A[i, 2] * z2 + A[i, 3] * z3 + B[i] * u)
            Lam[a, k] = Lam[a, k] - Ys_filt[a, k] + z[c, 0]


@njit(inline="always")
def act(cfg, pid, lpf, tlim, wk, M, ref, have_ff, tau_out):
    """Steps 7-9 (module docstring); M holds M for the DAC term, row FF the feedforward.
    Writes the torque into tau_out (n,) and returns the fault bits."""
    n = tau_out.shape[0]
    flags = 0
    I_, lpf_z, ff_prev, e = wk[W.INTEGRAL], wk[W.LPF], wk[W.FF_PREV], wk[W.E]
    u, iold, ffv, tau = wk[W.U], wk[W.IOLD], wk[W.FF], wk[W.TAU]
    mem = wk[W.MEM_APPLIED:W.MEM_APPLIED + 3]
    for j in range(n):
        iold[j] = I_[j]
    pid_step(pid, I_, e, wk[W.DE], u)
    for j in range(n):
        wk[W.SAVE_Z, j] = lpf_z[j]
        wk[W.SAVE_V, j] = mem[1, j]
        wk[W.SAVE_D, j] = mem[2, j]
    lpf_pos = int(cfg[C.LPF_POSITION])
    if cfg[C.KIND] == 0.0:
        if have_ff:
            for j in range(n):
                u[j] += ffv[j]
        for j in range(n):
            mem[1, j] = u[j]
        if lpf_pos == 1:
            lpf_step(lpf, lpf_z, u, tau)
        else:
            for j in range(n):
                tau[j] = u[j]
    else:
        m0 = wk[W.MEM0]                    # τ_applied(k-1), put back after Eq. 1
        for j in range(n):
            m0[j] = mem[0, j]
            if have_ff:
                mem[0, j] -= ff_prev[j]
        dac_compose(int(cfg[C.MEMORY]), lpf_pos, M, ref[2], wk[W.ACC], u, lpf, lpf_z, mem,
                    wk[W.TMP0:W.TMP0 + 2], tau)
        for j in range(n):
            mem[0, j] = m0[j]
        if have_ff:
            for j in range(n):
                tau[j] += ffv[j]
    finite = True
    for j in range(n):
        if not math.isfinite(tau[j]):
            finite = False
    if not finite:
        for j in range(n):
            tau[j] = mem[0, j]
            I_[j] = iold[j]
            lpf_z[j] = wk[W.SAVE_Z, j]
            mem[1, j] = wk[W.SAVE_V, j]
            mem[2, j] = wk[W.SAVE_D, j]
        flags |= _NONFINITE_OUTPUT
    elif have_ff:
        for j in range(n):
            ff_prev[j] = ffv[j]
    for j in range(n):
        if tau[j] > tlim[j] or tau[j] < -tlim[j]:
            tau[j] = tlim[j] if tau[j] > 0.0 else -tlim[j]
            flags |= _SATURATED
            if e[j] * tau[j] > 0.0:
                I_[j] = iold[j]       # conditional integration: do not wind up into the limit
    for j in range(n):
        mem[0, j] = tau[j]
        tau_out[j] = tau[j]
    return flags
