"""The baseline controllers (``kind`` = ctc, pd-gravity, tdc, indi, slotine-li) on the controller's phases.

:class:`LawController` is a :class:`~pidac.control.controller.Controller` whose sample keeps the
shared phases and replaces the law in the middle:

    sense (encoder, input checks, ESDS: θ_m, θ̇_e, θ̈_e; e, ė)        :func:`pidac.control.phases.sense`
    → identification (optional, as PID-DAC + SI; CTC / PD + gravity with mass_matrix = "estimate")
    → model phase (the model's methods: M̂(θ_m; σ), ĥ(θ_m, θ̇_e; σ), ĝ(θ_m; σ), or Slotine-Li's
      reference-velocity regressor Y(θ_m, θ̇_e, θ̇_r, θ̈_r))
    → law kernel (:mod:`pidac.control.laws`; equations and sources in each module):
        ctc        τ = M̂(θ̈_d + Kd ė + Kp e + Ki ∫e) + ĥ               (Drake's InverseDynamicsController)
        pd-gravity τ = Kp e + Kd ė + ĝ                                 (Takegaki and Arimoto 1981)
        tdc        τ = τ(k-1) - M̄ θ̈(k-1) + M̄(θ̈_d + Kd ė + Kp e)       (Youcef-Toumi and Ito 1990; Hsia)
        indi       τ = F[τ](k-1) + Ĝ⁻¹(v - F[θ̈_e])                     (Paparazzi stabilization_indi.c)
        slotine-li τ = Y σ̂ + Ia θ̈_r + K_D s,  σ̂̇ = Γ Yᵀ s, projected  (Slotine and Li 1987)
    → safety, as :func:`pidac.control.phases.act` steps 9: a non-finite torque holds τ(k-1)
      (flag NONFINITE_OUTPUT) and the law's state goes back to before the sample; saturation to
      ``torque_limit`` (flag SATURATED) with conditional integration for CTC's ∫e (the integral
      of a joint is not advanced when e_j·τ_j > 0 at the limit). τ(k-1), the torque actually
      sent, is kept in work row MEM_APPLIED (TDC and INDI read it).

Which σ the model phase uses is ``mass_matrix``: "nominal" (the controller's model), "estimate"
(the identifier's σ̂; non-finite or M̂ not positive definite: ``mhat_fallback`` as for the DAC,
flag MHAT_NOT_PD), "oracle" (the true σ and rotor inertia the loop writes into ``state``),
"scaled-true" (CTC: M̂ = s·M_true, ĥ = h_true). Law flags map to :class:`~pidac.control.flags.Flag`:
INDI's Ĝ reset and Slotine-Li's skipped update → LAW_ESTIMATE_RESET, Slotine-Li's clamp →
LAW_PROJECTED. Slotine-Li's σ̂ is mirrored into ``state.sigma`` (``sigma``), where the identifier
would keep its estimate. Every sample runs from Python around compiled kernels (no compiled loop).
Units: rad, rad/s, rad/s², N m, kg m².
"""
from __future__ import annotations

import numpy as np

from ..blocks.online_id import I
from .config import MASS_SOURCES as _MASS
from .controller import Controller
from .flags import Flag
from .law_config import LAW_KINDS
from .law_setup import build_law
from .laws.ctc import ctc_law
from .laws.indi import FLAG_G_RESET, indi_law
from .laws.pd_gravity import pd_gravity_law
from .laws.slotine_li import (
    FLAG_PROJECTED,
    FLAG_SKIPPED,
    slotine_li_law,
    slotine_li_reference,
)
from .laws.tdc import tdc_law
from .layout import JV, PS, PV, C, W
from .phases import sense

__all__ = ["LawController", "law_flags"]

_WORKSPACES = {"wk", "W"}     # law state fields that are scratch, not memory


def law_flags(kind: str, bits: int) -> int:
    """A law kernel's return bits as :class:`Flag` bits (module docstring)."""
    f = 0
    if kind == "indi" and bits & FLAG_G_RESET:
        f |= Flag.LAW_ESTIMATE_RESET
    if kind == "slotine-li":
        if bits & FLAG_SKIPPED:
            f |= Flag.LAW_ESTIMATE_RESET
        if bits & FLAG_PROJECTED:
            f |= Flag.LAW_PROJECTED
    return int(f)


class LawController(Controller, kinds=LAW_KINDS):
    """A baseline law on the controller's sense, identification and safety phases (module docstring).

    Same constructor as :class:`Controller` (``compiled`` must be None or False). ``law`` is the
    :class:`~pidac.control.law_setup.LawSetup` (parameters, packed parameters, state, the gain
    rule's outcome).
    """

    def __init__(self, config, model, *, dt: float, reference=None, compiled: bool | None = None,
                 prepare: bool = True):
        if config.kind not in LAW_KINDS:
            raise ValueError(f"LawController runs kinds {list(LAW_KINDS)}, got {config.kind!r}")
        if compiled:
            raise ValueError(f"kind = '{config.kind}' has no compiled sample; it runs from Python")
        super().__init__(config, model, dt=dt, reference=reference, compiled=False)
        self.kind = config.kind
        try:
            self.law = build_law(config, self.model, self.dt, self.params.jvec[JV.ARM], self._rp, self._rtab)
        except ValueError as e:
            raise ValueError(str(e).splitlines()[0]) from None
        # without a plant the truth is the model itself (a loop overwrites both every change)
        self.state.psc[PS.TRUE] = self.params.pvec[PV.NOM]
        self.state.work[W.ARM_TRUE] = self.params.jvec[JV.ARM]
        self._mem = [f for f in (self.law.state._fields if self.law.state is not None else ())
                     if f not in _WORKSPACES]
        self._saved = {f: getattr(self.law.state, f).copy() for f in self._mem}
        if self.kind == "slotine-li":
            self.state.sigma[...] = self.law.state.sigma

    def reset(self) -> None:
        """Back to the state at construction, the law's state included."""
        super().reset()
        if self.law.state is not None:
            for a, b in zip(self.law.state, self.law.params.fresh_state(self.n)):
                a[...] = b
        if self.kind == "slotine-li":
            self.state.sigma[...] = self.law.state.sigma

    def _compose(self, q, t: float, ref, out) -> int:
        """One sample (module docstring) with a given reference (3, n); returns the flags as an int
        (called by :meth:`Controller.step_with_reference`, which keeps ``flags``)."""
        P, S = self.params, self.state
        svf_on = P.idc[I.SIGNALS] != 0.0
        flags, ok, just_started = sense(P.cfg, svf_on, P.esds_v, P.esds_a, S.esds[0], S.esds[1], P.dif, S.dif,
                                        S.misc, S.work, S.svf, q, ref, out)
        if not ok:
            return int(flags)
        if P.idc[I.ENABLED] != 0.0:
            flags |= self._identify(t, svf_on, just_started)
        for f in self._mem:
            self._saved[f][...] = getattr(self.law.state, f)
        tau = S.work[W.TAU]
        flags |= self._law_step(ref, tau)
        return int(flags | self._safety(tau, out))

    # ---- phases
    def _model_sigma(self):
        """(σ, rotor inertia, flags) the model phase evaluates M̂, ĥ, ĝ with (``mass_matrix``)."""
        P, S = self.params, self.state
        src = _MASS[int(P.cfg[C.MASS_MATRIX])]
        nom, arm = P.pvec[PV.NOM], P.jvec[JV.ARM]
        if src == "nominal":
            return nom, arm, 0
        if src in ("oracle", "scaled-true"):
            return S.psc[PS.TRUE], S.work[W.ARM_TRUE], 0
        sig = S.sigma.copy()
        if not np.all(np.isfinite(sig)):
            return nom, arm, int(Flag.MHAT_NOT_PD)
        if not self.model.mass_is_pd(sig, S.work[W.QM].copy()):
            fb = self.config.mhat_fallback
            if fb == "projection":
                sig = self.model.project(sig, None, jmin=P.idc[I.JMIN], margin=P.idc[I.MARGIN])
            elif fb == "nominal":
                sig = nom
            return sig, arm, int(Flag.MHAT_NOT_PD)
        return sig, arm, 0

    def _law_step(self, ref, tau) -> int:
        """Model phase and law kernel; the raw torque into ``tau`` (n,). Returns Flag bits."""
        S, L, model, kind = self.state, self.law, self.model, self.kind
        wk = S.work
        qm, vel, acc = wk[W.QM], wk[W.VEL], wk[W.ACC]
        if kind == "ctc":
            sig, arm, f = self._model_sigma()
            M = np.asarray(model.inertia(qm.copy(), sig), dtype=float) + np.diag(arm)
            if self.config.mass_matrix == "scaled-true":
                M = M * self.config.mass_scale
            h = np.asarray(model.bias(qm.copy(), vel.copy(), sig), dtype=float)
            ctc_law(L.packed, L.state, ref, qm, vel, np.ascontiguousarray(M), h, tau)
            return f
        if kind == "pd-gravity":
            sig, _, f = self._model_sigma()
            g = np.asarray(model.gravity(qm.copy(), sig), dtype=float)
            pd_gravity_law(L.packed, ref, qm, vel, g, tau)
            return f
        if kind == "tdc":
            return int(tdc_law(L.packed, L.state, ref, qm, vel, acc, wk[W.MEM_APPLIED], tau))
        if kind == "indi":
            return law_flags(kind, indi_law(L.packed, L.state, ref, qm, vel, acc, wk[W.MEM_APPLIED], tau))
        st = L.state
        slotine_li_reference(L.packed, st, ref, qm, vel)
        Y = np.ascontiguousarray(L.yfun(qm.copy(), vel.copy(), st.wk[2].copy(), st.wk[3].copy()), dtype=float)
        bits = slotine_li_law(L.packed, st, Y, tau)
        S.sigma[...] = st.sigma
        return law_flags(kind, bits)

    def _safety(self, tau, out) -> int:
        """Step 9 of :func:`pidac.control.phases.act` for a law (module docstring)."""
        P, wk = self.params, self.state.work
        mem = wk[W.MEM_APPLIED]
        flags = 0
        if not np.all(np.isfinite(tau)):
            tau[...] = mem
            for f in self._mem:
                getattr(self.law.state, f)[...] = self._saved[f]
            if self.kind == "slotine-li":
                self.state.sigma[...] = self.law.state.sigma
            flags |= int(Flag.NONFINITE_OUTPUT)
        tlim = P.jvec[JV.TLIM]
        over = (tau > tlim) | (tau < -tlim)
        if over.any():
            np.clip(tau, -tlim, tlim, out=tau)
            flags |= int(Flag.SATURATED)
            if self.kind == "ctc":
                wind = over & (wk[W.E] * tau > 0.0)      # conditional integration
                self.law.state.I[wind] = self._saved["I"][wind]
        mem[...] = tau
        out[...] = tau
        return flags
