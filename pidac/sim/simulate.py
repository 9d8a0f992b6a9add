"""``simulate(scenario, ...)``: one closed-loop run, returning a named :class:`SimResult`.

This is the code path behind ``pidac run`` and ``pidac reproduce``; :class:`Execution` runs a
set-up (:func:`pidac.sim.setup.setup_run`) through a compiled loop (the paper arm on the
native plant, :func:`pidac.sim.loop.run_compiled`; a URDF arm on the native plant with generated
model code, :func:`pidac.sim.loop_model.run_compiled_model`) or the Python loop (any other plant
or model, or ``compiled=False``), in one go or chunk by chunk.
"""
from __future__ import annotations

import math

import numpy as np

from ..control.layout import W
from ..models.paper_arm import ANGLE_SUM_CODES, FRICTION_CODES, ArmParams
from .faults import FP_JITTER
from .loop import new_logs, new_loop_state, run_compiled, run_python
from .monitor import new_monitor
from .result import SimResult
from .scenario import ScenarioError
from .setup import Run, make_plant, resolve, setup_run

__all__ = ["simulate", "SimResult", "Execution"]


class Execution:
    """A run in progress: ``advance(k1)`` runs up to sample k1; ``done``, ``diverged``, ``logs``."""

    def __init__(self, run: Run, *, stride: int, log_sigma: bool, monitor: bool = False, observers=()):
        sc, ctl = run.scenario, run.controller
        s = sc.simulation
        self.run, self.stride, self.observers = run, stride, tuple(observers)
        n, p = ctl.n, ctl.params.pvec.shape[1]
        self.logs = new_logs(run.n_samples, stride, n, p, log_sigma)
        self.loop = new_loop_state(n, run.x0[:n])
        self.monitor = new_monitor(n, p, monitor)
        self.compiled = (s.plant == "native" and isinstance(run.arms[0], ArmParams) and ctl._compiled
                         and not self.observers)
        self.model_loop = None
        if (s.plant == "native" and not self.compiled and not self.observers
                and getattr(ctl, "_lib", None) is not None):
            self.model_loop = self._model_loop_args(run, ctl, n)
        self.done, self.diverged = 0, False
        if self.model_loop is not None:
            self.x = run.x0.copy()
        elif self.compiled:
            self.x = run.x0.copy()
            self.ev_t = np.array([e[0] for e in run.events], dtype=float)
            self.ev_sigma = np.array([a.params() for a in run.arms])
            arm = run.arms[0]
            self.arm = arm.armature
            ctl.state.work[W.ARM_TRUE] = self.arm
            self.lim = np.full(n, np.inf) if arm.torque_limit is None else np.asarray(arm.torque_limit, float)
        else:
            if run.fp[FP_JITTER] > 0.0:
                raise ScenarioError("faults.jitter needs the compiled loop (the paper arm on the native "
                                    "plant, without observers)")
            self.plant = make_plant(sc, compiled=False)     # the Python loop: Pinocchio's plant, as before
            self.plant.reset(run.x0[:n], run.x0[n:])

    @staticmethod
    def _model_loop_args(run: Run, ctl, n: int):
        """The fixed arguments of :func:`pidac.sim.loop_model.run_compiled_model`, or None when
        the plant code cannot be built (then the Python loop on Pinocchio's plant runs)."""
        from ..codegen.library import plant_library_for
        arm = run.arms[0]
        lib = plant_library_for(arm)
        if lib is None:
            return None
        s = run.scenario.simulation
        std = arm.standard_params()
        fv, fc = np.array(std[10 * n:11 * n]), np.array(std[11 * n:12 * n])
        fmode = FRICTION_CODES[s.friction] if np.any(fc != 0.0) else 0
        from ..plants.compiled_urdf import plant_workspace
        return dict(ev_sigma=np.array([a.params() for a in run.arms]),
                    ev_mp=np.array([[a.payload_mass] for a in run.arms]),
                    ev_t=np.array([e[0] for e in run.events], dtype=float), arm_true=np.asarray(arm.armature, float),
                    fd=int(lib.addresses["fd"]), fv=fv, fc=fc, lim=np.asarray(arm.effort_limit, float),
                    fmode=fmode, pwk=plant_workspace(n))

    def advance(self, k1: int) -> None:
        """Run samples done..k1-1 (stops early on divergence)."""
        if self.diverged or k1 <= self.done:
            return
        run, ctl, s = self.run, self.run.controller, self.run.scenario.simulation
        if self.model_loop is not None:
            from .loop_model import run_compiled_model
            a = self.model_loop
            done, div = run_compiled_model(
                ctl.params, ctl.state, self.loop, ctl._rp, ctl._rtab, run.fp, run.rnd, a["ev_t"], a["ev_sigma"],
                a["ev_mp"], a["arm_true"], ctl._fa, ctl._cb, a["fd"], a["fv"], a["fc"], a["lim"], a["fmode"],
                s.friction_eps, s.dt, s.substeps, self.x, a["pwk"], self.done, k1, s.bound, self.stride, self.logs,
                self.monitor)
        elif self.compiled:
            done, div = run_compiled(*self.compiled_args(k1))
        else:
            done, div = run_python(self.plant, ctl, self.loop, run.fp, run.rnd, run.events, self.done, k1,
                                   s.dt, s.bound, self.stride, self.logs, self.observers)
        self.done, self.diverged = int(done), bool(div)

    def compiled_args(self, k1: int) -> tuple:
        """The arguments of :func:`pidac.sim.loop.run_compiled` for samples done..k1-1."""
        run, ctl, s = self.run, self.run.controller, self.run.scenario.simulation
        return (ctl.params, ctl.state, self.loop, ctl._rp, ctl._rtab, run.fp, run.rnd, self.ev_t, self.ev_sigma,
                self.arm, self.lim, FRICTION_CODES[s.friction], s.friction_eps, s.dt, s.substeps, self.x,
                self.done, k1, s.bound, self.stride, self.logs, self.monitor, ANGLE_SUM_CODES[s.angle_sum])

    def result(self) -> SimResult:
        """The logged samples so far as a :class:`SimResult` (stopped at divergence, if any)."""
        run, sc = self.run, self.run.scenario
        s, ctl, logs = sc.simulation, run.controller, self.logs
        done, n_samples = self.done, run.n_samples
        m = (done - 1) // self.stride + 1
        ident = sc.controller.identification.enabled
        t_ch = sc.t_change if (sc.t_change is not None and sc.t_change < n_samples * s.dt) else None
        n_after = sum(1 for e in run.events if e[0] < n_samples * s.dt - 1e-12)
        n_before = sum(1 for e in run.events if e[0] <= 1e-12)
        return SimResult(
            scenario=sc.name, t=logs.t[:m], theta=logs.q[:m], theta_d=logs.qd[:m], tau=logs.tau[:m],
            flags=logs.flags[:m], sigma_hat=logs.sigma[:m] if ident and logs.sigma.shape[0] else None,
            sigma_true=run.arms[n_after].params(), sigma_true_before=run.arms[n_before].params(),
            diverged=self.diverged, t_diverged=(done - 1) * s.dt if self.diverged else None, t_change=t_ch,
            meta={"controller": ctl.config.label(), "plane": getattr(run.arms[0], "plane", None),
                  "variant": sc.variant, "plant": s.plant, "figure": sc.figure, "dt": s.dt,
                  "scenario_obj": sc, "t_end": n_samples * s.dt, "t_simulated": done * s.dt,
                  "source": sc.source, "param_names": tuple(ctl.model.param_names),
                  "sigma_true_events": [(float(e[0]), a.params()) for e, a in zip(run.events, run.arms[1:])]})


def simulate(scenario, *, t_end: float | None = None, plant: str | None = None, seed: int | None = None,
             log_stride: int | None = None, reference=None, observers=(), compiled: bool | None = None) -> SimResult:
    """Run one scenario (a Scenario, a built-in name or a TOML path).

    ``reference``: an array (N, 3, n) of [θ_d, θ̇_d, θ̈_d] per sample, or a callable
    t -> (3, n), instead of the scenario's. ``observers``: callables
    ``obs(k, t, q_true, ref, tau, flags, controller)`` called every sample (the run then takes
    the Python loop). ``compiled``: the controller's choice (:class:`~pidac.control.controller.Controller`);
    False runs today's Python composition (and, on a URDF arm, Pinocchio's plant).
    """
    sc = resolve(scenario)
    over = {}
    if t_end is not None:
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
            raise ScenarioError(f"t_end must be a finite number > 0, got {t_end!r}")
        over["t_end"] = float(t_end)
    for key, v in (("plant", plant), ("seed", seed), ("log_stride", log_stride)):
        if v is not None:
            over[key] = v
    if over:
        sc = sc.with_(simulation=over)
    run = setup_run(sc, reference=reference, compiled=compiled)
    ex = Execution(run, stride=sc.simulation.log_stride, log_sigma=sc.controller.identification.enabled,
                   observers=observers)
    ex.advance(run.n_samples)
    return ex.result()
