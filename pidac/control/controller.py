"""The controller for a real arm: PID, PID-DAC (Eq. 1) or PID-DAC with online identification (Fig. 4).

``Controller(config, model, dt=..., reference=...)`` composes the blocks of
:mod:`pidac.control.phases` around a robot model (:class:`~pidac.models.protocol.RobotModel`);
``step(q_measured, t) -> τ`` runs one sample with the reference inside, ``flags`` tells what
that sample saw (:class:`~pidac.control.flags.Flag`), ``reset()`` starts again.

On the paper's arm the whole sample is one compiled kernel (:mod:`pidac.control.paper_step`);
on a URDF arm too, with the model steps calling the arm's generated C code
(:mod:`pidac.control.model_step`, :mod:`pidac.codegen`): ``step`` does not allocate with
``out=``. Otherwise (``compiled=False``, no C compiler or no ``codegen`` extra, a model
projection, any other model) the model steps (Λ, M̂, ĝ) are the model's own methods called from
Python between the compiled phases. All paths are the same composition; the tests check they
agree bit for bit on the paper's arm and to 1e-12 per sample on URDF arms.
"""
from __future__ import annotations

import math

import numpy as np

from .._jit import compiled_entry
from ..blocks.online_id import ID_STATE, I, online_update
from ..blocks.reference import ReferenceConfig, pack_reference, reference_into
from ..models.paper_arm import ArmParams
from .config import ControllerConfig
from .flags import Flag
from .layout import JV, MISC, PS, PV, RG, C, CtlParams, W, flatten, fresh_state, pack_config
from .model_step import addresses, model_step, model_step_flat, scratch_size
from .paper_step import paper_step, paper_step_flat
from .phases import act, combine_static_columns, identification_signals, sense

__all__ = ["Controller", "compiled_model_reason"]

# [controller] kind -> the Controller subclass that runs it (filled by Controller.__init_subclass__)
_KIND_CLASSES: dict[str, type] = {}

_F8 = np.dtype(np.float64)


def _known_armature(cfg: ControllerConfig, model) -> np.ndarray:
    v = cfg.model_rotor_inertia
    if v == "plant":
        return np.asarray(model.armature, dtype=float).copy()
    if v == "none":
        return np.zeros(model.n)
    return np.asarray(v, dtype=float)


def torque_limits(cfg: ControllerConfig, model) -> np.ndarray:
    """The controller-side saturation (n,) [N m]: ``torque_limit`` values, the model's actuator
    limits for ``"effort"`` (inf where it has none), or inf (None)."""
    v = cfg.torque_limit
    if v is None:
        return np.full(model.n, np.inf)
    if v == "effort":
        lim = getattr(model, "effort_limit", None)
        if lim is None:
            lim = getattr(model, "torque_limit", None)
        return np.full(model.n, np.inf) if lim is None else np.asarray(lim, dtype=float).copy()
    return np.asarray(v, dtype=float)


def pack_params(cfg: ControllerConfig, model, dt: float) -> CtlParams:
    """The packed parameters of a controller on ``model`` (its payload as ``model_payload`` says)."""
    n = model.n
    cfg.check_joints(n)
    sig_nom = np.asarray(model.params(), dtype=float)
    fidx = np.asarray(model.friction_index, dtype=int).reshape(n, 2)
    pvec = np.zeros((len(PV), sig_nom.size))
    pvec[PV.NOM] = sig_nom
    # σ̂(0); a nominal feedforward keeps it at the model's σ (the identification is then off)
    pvec[PV.SIG0] = sig_nom if cfg.feedforward_source == "nominal" else cfg.identification.initial_sigma(sig_nom)
    pvec[PV.PDIR] = np.asarray(model.payload_direction(), dtype=float)
    pvec[PV.FMASK, fidx.ravel()] = 1.0
    jvec = np.zeros((len(JV), n))
    jvec[JV.ARM] = _known_armature(cfg, model)
    jvec[JV.TLIM] = torque_limits(cfg, model)
    jvec[JV.FVISC], jvec[JV.FCOUL] = fidx[:, 0], fidx[:, 1]
    A, B = cfg.identification.svf(dt).matrices()
    return CtlParams(cfg=pack_config(cfg, dt), idc=cfg.identification.pack(), esds_v=cfg.esds_params(1, dt).pack(n),
                     esds_a=cfg.esds_params(2, dt).pack(n), pid=cfg.pid_params(dt).pack(n),
                     lpf=cfg.lpf_params(dt).pack(), svf=np.vstack([A, B]), pvec=pvec, jvec=jvec,
                     dif=cfg.differentiator_pack(dt))


class Controller:
    """One controller on one arm, sampled every ``dt`` [s]; see the module docstring.

    Parameters
    ----------
    config : ControllerConfig
        The options (``[controller]`` of a scenario).
    model : RobotModel
        The arm as the controller knows it (nominal parameters; ``config.model_payload``, when
        set, replaces its payload).
    dt : float
        Sample period T [s] (paper: 2 ms).
    reference : ReferenceConfig or array (N, 3, n), optional
        θ_d, θ̇_d, θ̈_d; an array holds one row per sample k·dt. Default: the paper's sine.
    compiled : bool, optional
        Run the sample as one compiled kernel (the paper's arm; a URDF arm with generated model
        code, see :func:`compiled_model_reason`) or as the phases composed from Python around
        the model's methods (any model). Default: compiled where it exists.
    prepare : bool, optional
        Compile (or load from numba's cache) the entry point of :meth:`step` now, so that the
        first sample of a real-time loop does not wait for it (default). ``False`` defers it to
        the first :meth:`step`: :func:`pidac.simulate` runs the sample inside its own compiled
        loop and never calls it.
    """

    def __init__(self, config: ControllerConfig, model, *, dt: float, reference=None,
                 compiled: bool | None = None, prepare: bool = True):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        if config.model_payload is not None:
            model = model.with_payload(config.model_payload)
        self.config, self.model, self.dt, self.n = config, model, float(dt), int(model.n)
        can = isinstance(model, ArmParams)
        self._lib = None                                  # the generated model code (URDF arms)
        if not can and compiled is not False:
            why = compiled_model_reason(config, model)
            if why is None:
                from ..codegen.library import library_for
                self._lib = library_for(model)
                if self._lib is None:
                    why = "no generated model code (see the notice above)"
            if compiled and why is not None:
                raise ValueError(f"no compiled controller step here: {why}")
        self._compiled = (can or self._lib is not None) if compiled is None else bool(compiled)
        self._rp, self._rtab = _pack_any_reference(reference, self.n, self.dt)
        params = pack_params(config, model, self.dt)
        p = params.pvec.shape[1]
        self._p = p
        self._pb, self.params, self._lp = flatten(params)
        self._sb, self.state, self._ls = flatten(fresh_state(self.n, p, params.pvec[PV.SIG0], config.identification.p0))
        self._dims = np.array([self.n, p, self.state.svf.shape[0], self.state.work.shape[0]], dtype=np.int64)
        self._tau = np.zeros(self.n)
        self._flags = 0
        self._cheap_projection = can                      # see _projection_due
        # views and model methods the Python composition uses every sample (looked up once)
        self._svf_ab = (self.params.svf[0:4], self.params.svf[4])
        self._signal_rows = (self.state.work[W.QF], self.state.work[W.DQF], self.state.work[W.DDQF])
        self._dynamic = getattr(model, "dynamic_regressor", None)   # optional: Y - Ys in one call
        self._no_static = np.zeros((self.n, p))
        self._arm_diag = np.diag(self.params.jvec[JV.ARM])
        self._t_projected, self._sigma_projected, self._t_now = -math.inf, None, 0.0
        self._fn = None        # the compiled entry of step(), resolved at its first call (_entry)
        # the compiled entry's arguments before (q, t, out): the buffers, layouts and reference,
        # and for generated model code its addresses and scratch
        self._entry_args = (self._pb, self._lp, self._sb, self._ls, self._dims, self._rp, self._rtab)
        if self._lib is not None:
            self._fa = addresses(self._lib)
            self._cb = np.zeros(scratch_size(self.n, p))
            self._entry_args += (self._fa, self._cb)
        if prepare and self._compiled:
            self._entry()

    def _entry(self):
        """The compiled entry point of :meth:`step`, compiled or loaded from numba's cache (at
        construction, or with ``prepare=False`` at the first step: a simulation that compiled it
        without calling it compiled the whole sample twice in the first ``pidac run``)."""
        kernel = paper_step_flat if self._lib is None else model_step_flat
        self._fn = compiled_entry(kernel, (*self._entry_args, np.zeros(self.n), 0.0, self._tau))
        return self._fn

    def __init_subclass__(cls, *, kinds=(), **kw):
        """A subclass declared ``class C(Controller, kinds=(...))`` runs those ``[controller]``
        kinds in :meth:`from_scenario` (:class:`~pidac.control.law_controller.LawController`:
        the baselines). Kept as a table here so that this module imports none of its
        subclasses (the imports go one way: law_controller → controller)."""
        super().__init_subclass__(**kw)
        for k in kinds:
            _KIND_CLASSES[k] = cls

    @classmethod
    def from_scenario(cls, scenario, *, reference=None, compiled: bool | None = None,
                      prepare: bool = True) -> "Controller":
        """The controller a scenario describes (a built-in name, a TOML path or a Scenario), with
        its reference inside: a Controller for ``kind`` = pid or pidac, the registered subclass
        for the others (``pidac.control`` imports :mod:`pidac.control.law_controller`);
        ``reference`` as :func:`pidac.sim.controller_inputs.reference_table`; ``compiled`` and
        ``prepare`` as in the constructor."""
        from ..sim.controller_inputs import controller_arguments
        from ..sim.scenario import ScenarioError
        sc, kw = controller_arguments(scenario, reference)
        kind = sc.controller.kind
        klass = Controller if kind in ("pid", "pidac") else _KIND_CLASSES.get(kind)
        if klass is None:
            raise ScenarioError(f"{sc.name}: controller.kind = {kind!r} has no controller class")
        try:
            return klass(**kw, compiled=compiled, prepare=prepare)
        except ValueError as e:
            raise ScenarioError(f"{sc.name}: {e}") from None

    @property
    def compiled(self) -> bool:
        """Whether a sample runs as one compiled kernel."""
        return self._compiled

    # ---- state, by name
    @property
    def flags(self) -> Flag:
        """What the last sample saw."""
        return Flag(self._flags)

    @property
    def sigma(self) -> np.ndarray:
        """The current estimate σ̂ (a copy)."""
        return self.state.sigma.copy()

    @property
    def P(self) -> np.ndarray:
        """The identifier's covariance (a copy)."""
        return self.state.P.copy()

    @property
    def n_updates(self) -> int:
        """Identifier updates so far."""
        return int(self.state.id_ms[ID_STATE.N_UPDATES])

    @property
    def regressor(self) -> np.ndarray:
        """Λ of the last identification sample (a copy)."""
        return self.state.regs[RG.LAM].copy()

    @property
    def tau_identified(self) -> np.ndarray:
        """The torque the identifier fitted in the last sample (a copy)."""
        return self.state.work[W.TAU_ID].copy()

    def reset(self) -> None:
        """Back to the state at construction (estimates, filters, memory, flags)."""
        keep_sigma, keep_arm = self.state.psc[PS.TRUE].copy(), self.state.work[W.ARM_TRUE].copy()
        fresh = fresh_state(self.n, self._p, self.params.pvec[PV.SIG0], self.config.identification.p0)
        for v, a in zip(self.state, fresh):
            v[...] = a
        self.state.psc[PS.TRUE] = keep_sigma           # what the simulation's oracle sees
        self.state.work[W.ARM_TRUE] = keep_arm
        self._flags = 0
        self._t_projected, self._sigma_projected = -math.inf, None

    def reference(self, t: float) -> np.ndarray:
        """[θ_d, θ̇_d, θ̈_d] at time t [s], (3, n): what ``step`` tracks."""
        out = np.zeros((3, self.n))
        reference_into(self._rp, self._rtab, float(t), out)
        return out

    # ---- one sample
    def step(self, q_measured, t: float, out=None) -> np.ndarray:
        """One sample: the encoder angles θ [rad] at time t [s] in, the torque τ [N m] out.

        Returns a new array, or writes into ``out`` (n,) and returns it (no allocation on the
        paper's arm). A bad reading holds the previous torque and raises a flag.
        """
        q = q_measured
        if not (type(q) is np.ndarray and q.dtype is _F8 and q.shape == (self.n,) and q.flags.c_contiguous):
            q = np.ascontiguousarray(np.broadcast_to(np.asarray(q, dtype=float), (self.n,)))
        if out is None:
            buf = self._tau
        elif (type(out) is np.ndarray and out.dtype is _F8 and out.shape == (self.n,)
              and out.flags.c_contiguous and out.flags.writeable):
            buf = out
        else:
            raise ValueError(f"out must be a writeable, C-contiguous float64 array of shape ({self.n},)")
        t = float(t)
        if self._compiled:               # a URDF arm with generated model code (_lib) is always compiled
            fn = self._fn or self._entry()
            self._flags = int(fn(*self._entry_args, q, t, buf))
        else:
            ref = self.state.work[W.REF0:W.REF0 + 3]
            reference_into(self._rp, self._rtab, t, ref)
            self.step_with_reference(q, t, ref, buf)
        return buf.copy() if out is None else out

    def step_with_reference(self, q, t: float, ref, out) -> int:
        """One sample with a given reference (3, n) into ``out`` (n,); returns the flags as an
        int (``flags`` follows). On the paper's arm the compiled kernel, else the composition
        of :mod:`pidac.control.phases` around the model, from Python."""
        if self._lib is not None:
            self._flags = int(model_step(self.params, self.state, self._fa, self._cb, q, t, ref, out))
        elif self._compiled:
            self._flags = int(paper_step(self.params, self.state, q, t, ref, out))
        else:
            self._flags = self._compose(q, t, ref, out)
        return self._flags

    def _compose(self, q, t: float, ref, out) -> int:
        """The phases around the model's methods (module docstring)."""
        P, S = self.params, self.state
        svf_on = P.idc[I.SIGNALS] != 0.0
        wk = S.work
        self._t_now = t
        flags, ok, just_started = sense(P.cfg, svf_on, P.esds_v, P.esds_a, S.esds[0], S.esds[1], P.dif, S.dif,
                                        S.misc, wk, S.svf, q, ref, out)
        if not ok:
            return int(flags)
        if P.idc[I.ENABLED] != 0.0:
            flags |= self._identify(t, svf_on, just_started)
        have_ff = P.cfg[C.FEEDFORWARD] > 0.0
        if have_ff:
            self._feedforward(ref)
        if P.cfg[C.KIND] != 0.0:
            flags |= self._mass()
        return int(flags | act(P.cfg, P.pid, P.lpf, P.jvec[JV.TLIM], wk, S.M, ref, have_ff, out))

    def _identify(self, t: float, svf_on: bool, just_started: bool) -> int:
        """Step 5 around the model: Λ at the identification signals (static columns filtered as
        columns with ``filter_columns``), the identifier, the model's projection; fault bits."""
        P, S, model = self.params, self.state, self.model
        wk, Lam = S.work, S.regs[RG.LAM]
        A, B = self._svf_ab
        identification_signals(svf_on, A, B, P.jvec[JV.ARM], wk, S.svf, S.misc)
        qf, dqf, ddqf = self._signal_rows
        if svf_on and P.idc[I.FILTER_COLUMNS] != 0.0:
            S.regs[RG.YS] = model.static_regressor(wk[W.QM], wk[W.VEL])
            if self._dynamic is not None:      # Y - Ys at the filtered signals in one model call
                Lam[...] = self._dynamic(qf, dqf, ddqf)
                combine_static_columns(A, B, Lam, S.svf, S.regs[RG.YS], self._no_static)
            else:
                Lam[...] = model.regressor(qf, dqf, ddqf)
                S.regs[RG.YS_F] = model.static_regressor(qf, dqf)
                combine_static_columns(A, B, Lam, S.svf, S.regs[RG.YS], S.regs[RG.YS_F])
        else:
            Lam[...] = model.regressor(qf, dqf, ddqf)
        f, updated = online_update(P.idc, S.sigma, S.P, S.rls_w, Lam, wk[W.TAU_ID], S.id_ms,
                                   P.pvec[PV.SIG0], P.pvec[PV.PDIR], P.pvec[PV.FMASK], t,
                                   not just_started, S.misc[MISC.AMAX])
        if updated and P.idc[I.PROJECTION] != 0.0:
            Pc = S.P if P.idc[I.PROJECTION] >= 2.0 else None
            if self._cheap_projection:
                S.sigma[...] = model.project(S.sigma, Pc, jmin=P.idc[I.JMIN], margin=P.idc[I.MARGIN])
            elif self._projection_due(t) and not model.mass_is_pd(S.sigma, wk[W.QM]):
                S.sigma[...] = self._project_costly(S.sigma, Pc, t)
        return int(f)

    def _feedforward(self, ref) -> None:
        P, S = self.params, self.state
        at = S.work[W.QM] if P.cfg[C.FEEDFORWARD_AT] != 0.0 else ref[0]
        ff = np.asarray(self.model.gravity(at.copy(), S.sigma), dtype=float)
        if P.cfg[C.FEEDFORWARD] == 2.0:
            fv, fc = P.jvec[JV.FVISC].astype(int), P.jvec[JV.FCOUL].astype(int)
            v = ref[1]
            ff = ff + S.sigma[fv] * v + S.sigma[fc] * np.sign(v)
        S.work[W.FF] = ff

    def _mass(self) -> int:
        """M for the DAC term (the rule of :func:`pidac.control.paper_step._mass`), into state.M."""
        P, S, model = self.params, self.state, self.model
        src = int(P.cfg[C.MASS_MATRIX])
        qm = S.work[W.QM].copy()
        flags = 0
        arm, nom = P.jvec[JV.ARM], P.pvec[PV.NOM]
        if src == 3:
            S.M[...] = 0.0
            return 0
        if src == 0:
            sig = None                    # the model's nominal σ: its fastest M (crba on a URDF model)
        elif src == 1 and not self._cheap_projection:
            sig, flags = self._mhat_sigma_costly(qm, nom, arm)
        elif src == 1:
            sig = S.sigma.copy()
            if not np.all(np.isfinite(sig)):
                flags, sig = 4, nom
            elif not model.mass_is_pd(sig, qm):
                flags = 4
                fb = int(P.cfg[C.MHAT_FALLBACK])
                if fb == 1:
                    sig = model.project(sig, None, jmin=P.idc[I.JMIN], margin=P.idc[I.MARGIN])
                elif fb == 2:
                    sig = nom
        else:
            sig, arm = S.psc[PS.TRUE], S.work[W.ARM_TRUE]
        if src <= 1:                      # the known rotor inertia: its diagonal made once
            np.add(model.inertia(qm, sig), self._arm_diag, out=S.M)
            return flags
        M = np.asarray(model.inertia(qm, sig), dtype=float) + np.diag(arm)
        if src == 4:
            M = M * P.cfg[C.MASS_SCALE]
        S.M[...] = M
        return flags

    # ---- M̂ ≻ 0 on a model whose projection is costly (not the paper arm)
    # The paper arm's projection is a closed-form clamp, made at every call (as the compiled
    # step does). A URDF arm's is a convex program (pidac.models.consistent, about 0.1 s): it is
    # made only when M̂(σ̂) at the measured angle is not positive definite, at most once every
    # PROJECT_EVERY samples; in between M̂ comes from the last projected σ.
    PROJECT_EVERY = 250       # samples (0.5 s at T = 2 ms)

    def _projection_due(self, t: float) -> bool:
        return t - self._t_projected >= self.PROJECT_EVERY * self.dt - 1e-12

    def _project_costly(self, sigma, Pc, t: float) -> np.ndarray:
        """model.project(σ, P) (the model's own ε and margin), remembered with its time t [s]."""
        self._sigma_projected = np.asarray(self.model.project(sigma.copy(), Pc), dtype=float)
        self._t_projected = float(t)
        return self._sigma_projected

    def _mhat_sigma_costly(self, qm, nom, arm):
        """(σ for M̂, flags) for ``mass_matrix = "estimate"``: σ̂ if M̂(σ̂; θ_m) + diag(I_a) ≻ 0
        (one Cholesky), else by ``mhat_fallback`` (flag 4): σ̂ itself, a projection (new, or the
        last one), or the nominal σ."""
        P, S = self.params, self.state
        sig = S.sigma.copy()
        if not np.all(np.isfinite(sig)):
            return nom, 4
        try:
            np.linalg.cholesky(np.asarray(self.model.inertia(qm, sig), dtype=float) + np.diag(arm))
            return sig, 0
        except np.linalg.LinAlgError:
            pass
        fb = int(P.cfg[C.MHAT_FALLBACK])
        if fb == 2:
            return nom, 4
        if fb == 1:
            t = self._t_now
            if self._projection_due(t) or self._sigma_projected is None:
                return self._project_costly(sig, None, t), 4
            return self._sigma_projected, 4
        return sig, 4


def compiled_model_reason(config: ControllerConfig, model) -> str | None:
    """Why a controller on ``model`` (not the paper's ArmParams) cannot run the compiled
    sample of :mod:`pidac.control.model_step`, or None if it can: it needs numba's JIT, a
    URDF model, and no step that runs the model's projection (a convex program, Python only)."""
    from .._jit import JIT_DISABLED
    from ..codegen.library import unavailable_reason
    if JIT_DISABLED:
        return "numba's JIT is disabled"
    if not (hasattr(model, "base") and hasattr(model, "pinocchio_model")):
        return f"no generated model code for {type(model).__name__}"
    if config.identification.enabled and config.identification.projection:
        return "identification.projection runs the model's projection (Python only)"
    if config.mass_matrix == "estimate" and config.mhat_fallback == "projection":
        return "mhat_fallback = 'projection' runs the model's projection (Python only)"
    return unavailable_reason()


def _pack_any_reference(reference, n: int, dt: float):
    """(rp, table) for :func:`reference_into` from a ReferenceConfig, an array or a callable."""
    empty = np.zeros((0, 3, n))
    if reference is None:
        reference = ReferenceConfig()
    if isinstance(reference, ReferenceConfig):
        if reference.kind == "samples":
            raise ValueError("a 'samples' reference needs its table: build the controller with "
                             "Controller.from_scenario, or pass the array")
        return pack_reference(reference, n), empty
    if callable(reference):
        raise ValueError("a callable reference needs a horizon: pass an array (N, 3, n) of its "
                         "values at k·dt, or use pidac.simulate(..., reference=callable)")
    table = np.ascontiguousarray(np.asarray(reference, dtype=float))
    if table.ndim != 3 or table.shape[1:] != (3, n) or table.shape[0] < 1:
        raise ValueError(f"a reference array must have shape (N, 3, {n}) (θ_d, θ̇_d, θ̈_d per sample), "
                         f"got {table.shape}")
    if not np.all(np.isfinite(table)):
        raise ValueError("the reference array has non-finite values")
    rp = pack_reference(ReferenceConfig(kind="samples", file="(array)"), n, dt_table=dt)
    return rp, table
