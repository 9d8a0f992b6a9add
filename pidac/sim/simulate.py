"""``simulate(scenario, ...)``: one closed-loop run, returning a named :class:`SimResult`.

This is the code path behind ``pidac run`` and ``pidac reproduce``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..models.paper_arm import FRICTION_CODES
from ..control.controller import FAULT_BITS, ControllerParams, IdentParams, describe_flags
from ..blocks.esds import ESDSParams
from ..blocks.encoder import EncoderParams
from ..blocks.filters import LowPassParams
from ..blocks.pid import PIDParams
from ..blocks.reference import default_multisine, pack_reference
from ..sim.loop import LoopBuffers, run_native, run_plant
from ..sim.scenario import Scenario, ScenarioError, load_scenario

__all__ = ["simulate", "SimResult", "controller_params", "build_run"]

def _esds(c, stage: int, dt: float) -> ESDSParams:
    """ESDS of ``stage`` (1: angle → velocity, 2: velocity → acceleration) from Table 2's
    subscripted values: read as the stage (default, same for every joint) or as the joint."""
    tab = (c.esds_ur2, c.esds_s, c.esds_phi)
    if c.esds == "stage":
        ur2, s, phi = (v[stage - 1] for v in tab)
    else:
        ur2, s, phi = (tuple(v) for v in tab)
    return ESDSParams(ur2=ur2, s=s, phi=phi, dt=dt, substeps=c.esds_substeps,
                      method=c.esds_method)


def controller_params(sc: Scenario) -> ControllerParams:
    """The controller a scenario describes (frozen blocks, validated)."""
    c, dt = sc.controller, sc.simulation.dt
    model = sc.arm if c.model_payload is None else sc.arm.replace(mp=c.model_payload)
    model = model.replace(rotor_inertia=(0.0, 0.0), torque_limit=None)
    if c.model_rotor_inertia == "plant":
        arm_model = tuple(sc.arm.rotor_inertia)
    elif c.model_rotor_inertia == "none":
        arm_model = (0.0, 0.0)
    else:
        arm_model = tuple(c.model_rotor_inertia)
    i = c.identification
    ident = IdentParams(
        enabled=i.enabled, signals=i.signals, svf_cutoff_hz=i.svf_cutoff_hz,
        filter_columns=i.filter_columns, warmup=i.warmup,
        sigma0=i.sigma0, p0=i.p0, forgetting=i.forgetting,
        trace_max=math.inf if i.trace_max is None else i.trace_max, detect=i.detect,
        detect_threshold=i.detect_threshold, detect_count=i.detect_count, blanking=i.blanking,
        refractory=i.refractory, reset_scope=i.reset_scope,
        p_reset=i.p_reset, projection=i.projection,
        projection_mode=i.projection_mode, jmin=i.jmin, margin=i.margin,
        excitation=i.excitation)
    e1, e2 = _esds(c, 1, dt), _esds(c, 2, dt)
    return ControllerParams(
        kind=c.kind, dt=dt, model=model, model_rotor_inertia=arm_model,
        pid=PIDParams(kp=c.kp, ki=c.ki, kd=c.kd, dt=dt, integral=c.integral,
                      integral_limit=math.inf if c.integral_limit is None else c.integral_limit),
        esds_velocity=e1, esds_acceleration=e2, lpf=LowPassParams(c.lpf_cutoff_hz, dt),
        memory=c.memory, lpf_position=c.lpf_position, mass_matrix=c.mass_matrix,
        mass_scale=c.mass_scale, mhat_fallback=c.mhat_fallback, ident=ident,
        feedforward=c.feedforward, feedforward_at=i.feedforward_at, torque_limit=c.torque_limit,
        glitch_threshold=c.glitch_threshold, angle_limit=c.angle_limit,
        encoder=EncoderParams(c.encoder_resolution, c.encoder_rounding))


@dataclass
class SimResult:
    """Named result of one run (python-control style). Angles in rad, torques in N m."""
    scenario: str
    t: np.ndarray              # (N,) sample times
    theta: np.ndarray          # (N, 2) true angles at t
    theta_d: np.ndarray        # (N, 2) reference
    tau: np.ndarray            # (N, 2) torque applied over [t, t + T)
    flags: np.ndarray          # (N,) fault bits per sample
    sigma_hat: np.ndarray | None  # (N, 9) estimates after each sample, or None
    sigma_true: np.ndarray     # (9,) true J1..J9 at the end
    sigma_true_before: np.ndarray  # (9,) true J1..J9 at the start
    diverged: bool
    t_diverged: float | None
    t_change: float | None
    meta: dict = field(default_factory=dict)

    @property
    def error(self) -> np.ndarray:
        """θ_d - θ on the true angles, (N, 2)."""
        return self.theta_d - self.theta

    def metrics(self, t_from: float = 0.0) -> dict:
        e = self.error[self.t >= t_from - 1e-12]
        if e.shape[0] == 0 or self.diverged:
            nan = [math.nan, math.nan]
            return {"rms": nan, "max": nan}
        return {"rms": np.sqrt(np.mean(e**2, axis=0)).tolist(), "max": np.max(np.abs(e), axis=0).tolist()}

    def summary(self) -> dict:
        m = self.metrics()
        ma = self.metrics(self.t_change) if self.t_change is not None else {"rms": None, "max": None}
        allflags = int(np.bitwise_or.reduce(self.flags)) if self.flags.size else 0
        return {
            "scenario": self.scenario,
            **{k: self.meta.get(k) for k in ("controller", "plane", "variant", "plant", "figure")},
            "diverged": bool(self.diverged),
            "t_diverged": self.t_diverged,
            "t_end": self.meta.get("t_end"),
            "t_simulated": self.meta.get("t_simulated"),
            "t_change": self.t_change,
            "rms_error": m["rms"], "max_error": m["max"],
            "rms_error_after_change": ma["rms"], "max_error_after_change": ma["max"],
            "sigma_hat": None if self.sigma_hat is None or not len(self.sigma_hat) else self.sigma_hat[-1].tolist(),
            "sigma_true": self.sigma_true.tolist(),
            "faults": describe_flags(allflags),
            "fault_samples": int(np.count_nonzero(self.flags & _INPUT_FAULTS)),
            "saturated_samples": int(np.count_nonzero(self.flags & 8)),
            "covariance_resets": int(np.count_nonzero(self.flags & 32)),
            "source": self.meta.get("source"),
            "config": self.meta["scenario_obj"].model_dump(mode="json") if "scenario_obj" in self.meta else None,
        }


# bits that mean a bad signal or a lost sample (not saturation, resets or the M̂ fallback)
_INPUT_FAULTS = sum(FAULT_BITS[k] for k in ("nonfinite_input", "glitch", "nonfinite_output",
                                              "dropped_sample", "resync"))


def _fault_pack(sc: Scenario, n: int):
    f = sc.faults
    fp = np.array([f.noise_std, f.spike_prob, f.spike_mag, f.freeze_start, f.freeze_end,
                   f.drop_prob, f.jitter, float(f.delay)])
    if f.any_random():
        if n * 7 * 8 > 2e9:
            raise ScenarioError(f"faults: {n} samples of seeded fault data would need {n * 56 / 1e9:.1f} GB; "
                                "shorten simulation.t_end")
        rng = np.random.default_rng([sc.simulation.seed, 1])
        rnd = rng.random((n, 7))
        rnd[:, 4:6] = rng.standard_normal((n, 2))
    else:
        rnd = np.zeros((0, 7))
    return fp, rnd


def build_run(sc: Scenario, n: int):
    """Everything the loop needs, packed (shared by the native and the MuJoCo paths)."""
    cparams = controller_params(sc)
    cp, cs = cparams.pack()
    r = sc.reference
    rp = pack_reference(r.amplitude, r.period, r.identification_phase,
                        multisine=default_multisine(r.multisine_amplitude))
    fp, rnd = _fault_pack(sc, n)
    arms = [sc.arm] + [sc.arm.replace(mp=p.mp) for p in sc.payload]
    return cparams, cp, cs, rp, fp, rnd, arms


def simulate(scenario: Scenario | str, *, t_end: float | None = None, plant: str | None = None,
             seed: int | None = None, log_stride: int | None = None) -> SimResult:
    """Run one scenario (a :class:`Scenario`, a built-in name or a TOML path)."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    source = sc.source
    sim_over = {}
    if t_end is not None:
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
            raise ScenarioError(f"t_end must be a finite number > 0, got {t_end!r}")
        sim_over["t_end"] = float(t_end)
    if plant is not None:
        sim_over["plant"] = plant
    if seed is not None:
        sim_over["seed"] = seed
    if log_stride is not None:
        sim_over["log_stride"] = log_stride
    if sim_over:
        sc = sc.with_(simulation=sim_over)
    s = sc.simulation
    n = max(1, int(round(s.t_end / s.dt)))
    cparams, cp, cs, rp, fp, rnd, arms = build_run(sc, n)
    if s.friction == "tanh":
        from ..plants.native import min_friction_eps
        need = max(min_friction_eps(a, s.dt / s.substeps) for a in arms)
        if s.friction_eps < need:
            raise ScenarioError(f"simulation.friction_eps: {s.friction_eps:g} rad/s is too stiff for RK4 "
                                f"sub-steps of {s.dt / s.substeps:g} s (needs >= {need:.2g}, or more substeps)")
    x = np.zeros(4)
    x[:2] = s.initial_angle
    if s.initial_perturbation > 0:
        x[:2] += np.random.default_rng([s.seed, 2]).uniform(-1, 1, 2) * s.initial_perturbation
    buf = LoopBuffers(n, s.log_stride, cparams.ident.enabled)
    ev_t = np.array([p.t for p in sc.payload], dtype=float)
    if s.plant == "native":
        ev_J = np.array([a.base_params() for a in arms])
        lim = np.full(2, np.inf) if sc.arm.torque_limit is None else np.asarray(sc.arm.torque_limit, float)
        done, div = run_native(cp, cs, rp, fp, rnd, ev_t, ev_J, sc.arm.armature(), lim,
                               FRICTION_CODES[s.friction], s.friction_eps, s.dt, s.substeps, x, n,
                               s.bound, s.log_stride, *buf.as_tuple())
    else:
        from ..plants.mujoco import MujocoPlant
        pl = MujocoPlant(sc.arm, dt=s.dt, substeps=s.substeps, friction=s.friction,
                         friction_eps=s.friction_eps, integrator=s.mujoco_integrator)
        pl.reset(x[:2], x[2:])
        done, div = run_plant(pl, cp, cs, rp, fp, rnd, list(zip(ev_t, arms[1:])), n, s.dt,
                              s.bound, s.log_stride, buf.as_tuple())
    m = (done - 1) // s.log_stride + 1
    sig = buf.sigma[:m] if cparams.ident.enabled else None
    t_ch = sc.t_change if (sc.t_change is not None and sc.t_change < n * s.dt) else None
    return SimResult(
        scenario=sc.name, t=buf.t[:m], theta=buf.q[:m], theta_d=buf.qd[:m], tau=buf.tau[:m],
        flags=buf.flags[:m], sigma_hat=sig,
        sigma_true=arms[sum(1 for p in sc.payload if p.t < n * s.dt - 1e-12)].base_params(),
        sigma_true_before=arms[sum(1 for p in sc.payload if p.t <= 1e-12)].base_params(),
        diverged=bool(div), t_diverged=(done - 1) * s.dt if div else None, t_change=t_ch,
        meta={"controller": _controller_label(sc), "plane": sc.arm.plane, "variant": sc.variant,
              "plant": s.plant, "figure": sc.figure, "dt": s.dt, "scenario_obj": sc,
              "t_end": n * s.dt, "t_simulated": done * s.dt, "source": source,
              "sigma_true_events": [(float(t), a.base_params()) for t, a in zip(ev_t, arms[1:])]})


def _controller_label(sc: Scenario) -> str:
    c = sc.controller
    if c.kind == "pid":
        return "pid" + ("+ff" if c.feedforward != "none" else "")
    lab = "pidac"
    if c.mass_matrix == "estimate":
        lab += "-si"
    elif c.mass_matrix != "nominal":
        lab += f"-{c.mass_matrix}"
    return lab
