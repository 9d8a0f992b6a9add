"""``tune(scenario, ...)``: gains, LPF cut-off and ESDS parameters for the best predicted tracking
subject to margins, a delay margin and a noise bound.

Objective: the predicted RMS of θ_d − θ after the payload change (:mod:`.tracking`, both
joints, sqrt of the mean square), without delay and with the encoder's quantization.
Constraints, each checked on the loops frozen at θ_d = 0 (smallest λ_min(M)) and at
θ_d = ±A, with the plant as printed, after the payload change and with the payload dropped
(m_p = 0), with ``delay`` samples of actuator delay (and M̂ = 0 and M̂ = M for an identified M̂):

- gain margin ≥ ``gain_margin_db``, phase margin ≥ ``phase_margin_deg`` (characteristic loci);
- delay margin ≥ ``min_delay_margin`` further samples (default 1) with ``delay`` in the loop;
- stable without the delay;
- torque noise: noise gain × sqrt(σ² + q²/12) ≤ ``max_torque_noise`` (N m RMS, worst joint) for
  sensor noise σ = ``noise`` before the encoder of step q;
- each ESDS stays linear under that noise and under a reading spike of ``spike`` rad:
  φ = max(σ_RMS / ``linear_fraction``, peak |σ| of the loop's response to the spike)
  (:mod:`.design`; a saturated ESDS is what the linear loop does not describe).

Objective ``"norm"``: sqrt of the mean square over joints; ``"relative"``: max_j RMS_j / ref_j
for reference RMS values ``reference_rms`` [rad] (e.g. a design to improve on).

Search: differential evolution (scipy) on the log parameters with a penalty for violated
constraints, seeded with the scenario's design, for each ESDS discretization (Euler,
semi-implicit); the feasible design of lowest predicted RMS wins. The parameters are, on the
paper arm, K_p, K_i, K_d per joint in the box :data:`BOUNDS`; on a URDF arm, one scale s_j per
joint of the gain rule's K_p, K_i, K_d (:func:`pidac.analysis.gain_rule.rule_gains` on the
scenario's task, s_j in :data:`URDF_SCALE`); then the LPF cut-off and the ESDS's K and S of each
stage.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .access import LoopSpec, loop_spec
from .describing import sigma_rows
from .design import Design, apply_design, design_of, from_vector, vector
from .loop import sampled_loop
from .margins import frequency_grid, loop_margins
from .tracking import _inputs

__all__ = ["Constraints", "Problem", "TuneResult", "evaluate", "tune"]


@dataclass(frozen=True)
class Constraints:
    """What a tuned design must satisfy (module docstring); noise in rad, torque in N m."""
    delay: int = 1
    noise: float = 2e-3
    gain_margin_db: float = 6.0
    phase_margin_deg: float = 45.0
    max_torque_noise: float = 0.1
    linear_fraction: float = 1.0 / 3.0
    spike: float = 0.0
    reference_rms: tuple | None = None
    min_delay_margin: float = 1.0

    def __post_init__(self):
        if not (isinstance(self.delay, int) and 0 <= self.delay <= 50):
            raise ValueError(f"--delay must be a whole number of samples in [0, 50], got {self.delay!r}")
        if self.reference_rms is not None and not all(math.isfinite(v) and v > 0 for v in self.reference_rms):
            raise ValueError(f"reference_rms must be numbers > 0 [rad], got {self.reference_rms!r}")
        for k in ("noise", "gain_margin_db", "phase_margin_deg", "max_torque_noise", "linear_fraction", "spike",
                  "min_delay_margin"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{k} must be a finite number >= 0, got {v!r}")
        if not 0 < self.linear_fraction <= 1:
            raise ValueError(f"linear_fraction must be in (0, 1], got {self.linear_fraction}")


@dataclass(frozen=True)
class Evaluation:
    """One design's predicted numbers (worst over the checked loops) and constraint violation;
    ``rms_after`` is the objective (norm [rad] or relative, :class:`Constraints`), the RMS per
    joint is ``rms_after_joints`` [rad]."""
    feasible: bool
    violation: float
    rms_after: float
    rms_after_joints: tuple
    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_samples: float
    torque_noise: float
    max_pole_modulus: float
    phi: tuple


class Problem:
    """The loops, inputs and constraints of one tuning, built once; :meth:`evaluate` a design."""

    def __init__(self, sc, cons: Constraints):
        self.sc, self.cons = sc, cons
        base = loop_spec(sc, delay=0)
        self.base = base
        variants = [(base, 0.0), (base, base.period / 4), (base, 3 * base.period / 4),
                    (loop_spec(sc, payload=0.0, delay=0), 0.0)]
        if sc.payload:
            variants.append((loop_spec(sc, payload=sc.payload[0].mp, delay=0), 0.0))
        if sc.controller.mass_matrix == "estimate":   # M̂ anywhere between 0 and the model's M
            from .access import loop_spec as _ls
            nominal = _ls(sc.with_(controller={"mass_matrix": "nominal", "identification": {"enabled": False}}))
            variants.append((dataclasses.replace(base, model_M=nominal.model_M), 0.0))
        self.variants = variants
        self.after = variants[4][0] if sc.payload else None
        self.w = frequency_grid(base.dt, points=300)
        self.U = _inputs(base, int(round(base.t_end / base.dt)))
        self.noise_rms = math.hypot(cons.noise, base.encoder_resolution / math.sqrt(12.0))

    def phi_for(self, spec: LoopSpec) -> tuple:
        """φ per stage that keeps each ESDS linear under the design noise (module docstring)."""
        lp = sampled_loop(spec, 0.0, 0)
        n = spec.n
        # σ/φ rows for φ = the spec's φ: σ RMS = r·φ
        r = lp.h2(sigma_rows(spec), slice(0, n)) * self.noise_rms
        if not np.all(np.isfinite(r)):
            return None
        phi0 = np.concatenate([spec.esds1.phi, spec.esds2.phi]) if spec.kind == "pidac" else np.asarray(spec.esds1.phi)
        sig = r * phi0
        if self.cons.spike > 0:
            sig = np.maximum(sig * 1.0, _impulse_peak(lp, sigma_rows(spec), n) * phi0 * self.cons.spike
                             * self.cons.linear_fraction)
        p1 = float(np.max(sig[:n])) / self.cons.linear_fraction
        p2 = float(np.max(sig[n:])) / self.cons.linear_fraction if spec.kind == "pidac" else spec.esds2.phi[0]
        return (max(p1, 1e-9), max(p2, 1e-9))

    def evaluate(self, d: Design) -> Evaluation:
        """The :class:`Evaluation` of design d over every checked loop: margins, noise gain, predicted RMS
        (rad) and the constraint violation (0 when feasible); a design without a stable ESDS φ gets
        violation ≥ 1e3."""
        c, n = self.cons, self.base.n
        bad = Evaluation(False, 1e3, math.inf, (math.inf,) * n, -math.inf, -math.inf, 0.0, math.inf, math.inf,
                         d.esds_phi)
        spec0 = apply_design(self.base, d)
        phi = self.phi_for(spec0)
        if phi is None:
            return dataclasses.replace(bad, violation=1e3 + float(np.max(np.abs(sampled_loop(spec0, 0.0, 0).poles))))
        d = dataclasses.replace(d, esds_phi=phi)
        viol, gms, pms, dms, pmax = 0.0, [], [], [], 0.0
        for spec, t in self.variants:
            s = apply_design(spec, d)
            lp = sampled_loop(s, t, c.delay)
            pm_ = float(np.max(np.abs(lp.poles)))
            pmax = max(pmax, pm_)
            if pm_ >= 1.0:
                viol += 10.0 + 100.0 * (pm_ - 1.0)
                continue
            m = loop_margins(-lp.loop_response(self.w), self.w, s.dt)
            gms.append(min(m.gain_margin_db, -m.gain_reduction_margin_db))
            pms.append(m.phase_margin_deg)
            dms.append(m.delay_margin_samples)
        lp0 = sampled_loop(apply_design(self.base, d), 0.0, 0)
        if np.max(np.abs(lp0.poles)) >= 1.0:
            viol += 10.0
        tn = float(np.max(sampled_loop(apply_design(self.base, d), 0.0, c.delay).h2(slice(0, n), slice(0, n))))
        tn *= self.noise_rms
        gm, pm, dm = (min(v) if v else -math.inf for v in (gms, pms, dms))
        if gms:
            viol += max(0.0, c.gain_margin_db - gm) / max(c.gain_margin_db, 1.0)
            viol += max(0.0, c.phase_margin_deg - pm) / max(c.phase_margin_deg, 1.0)
            viol += max(0.0, c.min_delay_margin - dm) / max(c.min_delay_margin, 1.0)
        viol += max(0.0, tn / c.max_torque_noise - 1.0) if c.max_torque_noise > 0 else 0.0
        rms = self._tracking(d) if viol < 10.0 else np.full(n, math.inf)
        ref = self.cons.reference_rms
        tot = float(np.max(rms / np.asarray(ref, float))) if ref is not None else float(np.sqrt(np.mean(rms ** 2)))
        return Evaluation(feasible=viol <= 1e-9 and math.isfinite(tot), violation=viol, rms_after=tot,
                          rms_after_joints=tuple(map(float, rms)), gain_margin_db=gm, phase_margin_deg=pm,
                          delay_margin_samples=dm, torque_noise=tn, max_pole_modulus=pmax, phi=phi)

    def _tracking(self, d: Design) -> np.ndarray:
        from .tracking import simulate_inputs
        spec = apply_design(self.base, d)
        after = apply_design(self.after, d) if self.after is not None else None
        out = simulate_inputs(spec, self.U, after)
        r = out["rms_after"] if out["rms_after"] is not None else out["rms"]
        return np.asarray(r, float)


def _impulse_peak(lp, rows: slice, n: int, samples: int = 60) -> np.ndarray:
    """Largest |output| over the first ``samples`` of the closed loop's response to a unit
    one-sample reading spike on each joint (worst joint per output row)."""
    A, B, C, D = (np.asarray(m, float) for m in (lp.cl.A, lp.cl.B, lp.cl.C, lp.cl.D))
    B, C, D = B[:, :n], C[rows], D[rows, :n]
    peak = np.max(np.abs(D), axis=1)
    x = B.copy()
    for _ in range(samples):
        peak = np.maximum(peak, np.max(np.abs(C @ x), axis=1))
        x = A @ x
    return peak


def evaluate(sc, d: Design, cons: Constraints = Constraints()) -> Evaluation:
    """The tuner's numbers for design ``d`` on scenario ``sc``."""
    return Problem(sc, cons).evaluate(d)


@dataclass(frozen=True)
class TuneResult:
    """The chosen design, its evaluation, the scenario's own design and its evaluation."""
    design: Design
    evaluation: Evaluation
    start: Design
    start_evaluation: Evaluation
    evaluations: int

    def scenario_dict(self, sc, name: str, description: str) -> dict:
        """The tuned scenario as a TOML-ready dict (only controller keys changed)."""
        data = sc.model_dump(mode="json")
        data["name"], data["description"], data["variant"] = name, description, "custom"
        data["controller"].update(self.design.controller_keys())
        return _drop_none(data)


def _drop_none(v):
    """TOML has no null: a key whose value is None (an optional left at its default) is left out."""
    if isinstance(v, dict):
        return {k: _drop_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [_drop_none(x) for x in v]
    return v


# search box of the log parameters: kp, ki, kd per joint, cut-off, K1, S1, K2, S2
BOUNDS = {"kp": (0.05, 30.0), "ki": (1e-3, 30.0), "kd": (0.01, 1.5), "lpf_cutoff_hz": (0.1, 30.0),
          "k1": (20.0, 950.0), "s1": (5.0, 500.0), "k2": (5.0, 950.0), "s2": (5.0, 500.0)}


def _objective(prob: Problem, par: _Params, phi, method: str, log: list):
    def f(x):
        d = par.design(x, phi, method)
        e = prob.evaluate(d)
        log.append((e, dataclasses.replace(d, esds_phi=e.phi)))
        if e.feasible:
            return math.log(e.rms_after)
        return 10.0 + min(e.violation, 1e3)
    return f


def tune(sc, cons: Constraints = Constraints(), *, maxiter: int = 20, popsize: int = 8,
         methods=("euler", "semi-implicit"), seed: int = 0, progress=None) -> TuneResult:
    """Search the design (module docstring) by differential evolution (scipy) over the box
    :data:`BOUNDS`, seeded with the scenario's own design, once per ESDS discretization;
    returns the feasible design of lowest predicted RMS found, or, if none is feasible, the one
    of smallest violation (``evaluation.feasible = False``)."""
    from scipy.optimize import differential_evolution

    from ..sim.batch import blas_threads_limited
    with blas_threads_limited(1):
        return _tune(sc, cons, maxiter, popsize, methods, seed, progress, differential_evolution)


#: range of the per-joint scale of the gain rule's gains on a URDF arm
URDF_SCALE = (0.02, 2.0)


class _Params:
    """The search vector of one arm: to and from a :class:`Design` (module docstring)."""

    def __init__(self, sc, own: Design):
        from ..models.paper_arm import ArmParams
        self.n = n = len(own.kd)
        self.rule = None
        if not isinstance(sc.arm.runtime(), ArmParams):
            from .gain_rule import rule_gains
            r = sc.reference
            self.rule = rule_gains(sc.arm.runtime(), q0=r.per_joint("offset", n), amplitude=r.per_joint("amplitude", n),
                                   period=float(max(r.per_joint("period", n))), dt=sc.simulation.dt)
            gains = [URDF_SCALE] * n
        else:
            gains = [BOUNDS["kp"]] * n + [BOUNDS["ki"]] * n + [BOUNDS["kd"]] * n
        b = gains + [BOUNDS["lpf_cutoff_hz"], BOUNDS["k1"], BOUNDS["s1"], BOUNDS["k2"], BOUNDS["s2"]]
        self.bounds = [(math.log(lo), math.log(hi)) for lo, hi in b]

    def vector(self, d: Design) -> np.ndarray:
        if self.rule is None:
            return vector(d)
        scale = np.asarray(d.kd, float) / np.asarray(self.rule.kd)
        return np.log(np.concatenate([scale, [d.lpf_cutoff_hz, d.esds_k[0], d.esds_s[0], d.esds_k[1], d.esds_s[1]]]))

    def design(self, x, phi, method: str) -> Design:
        if self.rule is None:
            return from_vector(x, self.n, phi, method)
        n, v = self.n, np.exp(np.asarray(x, float))
        sc = v[:n]
        g = lambda k: tuple(float(a) for a in sc * np.asarray(getattr(self.rule, k)))   # noqa: E731
        return Design(kp=g("kp"), ki=g("ki"), kd=g("kd"), lpf_cutoff_hz=float(v[n]),
                      esds_k=(float(v[n + 1]), float(v[n + 3])), esds_s=(float(v[n + 2]), float(v[n + 4])),
                      esds_phi=tuple(phi), esds_method=method)


def _tune(sc, cons, maxiter, popsize, methods, seed, progress, differential_evolution) -> TuneResult:
    prob = Problem(sc, cons)
    own = design_of(prob.base)
    par = _Params(sc, own)
    bounds = par.bounds
    log: list = []
    for method in methods:
        x0 = np.clip(par.vector(own), [b[0] for b in bounds], [b[1] for b in bounds])
        f = _objective(prob, par, own.esds_phi, method, log)
        cb = None if progress is None else (lambda xk, convergence=None: progress(method, len(log), log))
        differential_evolution(f, bounds, maxiter=maxiter, popsize=popsize, seed=seed, polish=False,
                               init="sobol", x0=x0, tol=1e-3, callback=cb)
    feas = [(e, d) for e, d in log if e.feasible]
    e, d = min(feas, key=lambda ed: ed[0].rms_after) if feas else min(log, key=lambda ed: ed[0].violation)
    return TuneResult(design=d, evaluation=e, start=own, start_evaluation=prob.evaluate(own), evaluations=len(log))
