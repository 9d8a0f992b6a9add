"""Soak test: PID-DAC with online identification over a long simulated time.

``soak(hours=1.0)`` runs ``fig8-pidac-si-vertical`` (payload 0.100 → 0.250 kg at 7.5 s, then
the 0.7 rad, 5 s sine keeps running) for ``hours`` of simulated time: 1 hour is 1.8 million
samples of T = 2 ms. Nothing is logged per sample, so memory stays constant; instead every
sample is checked inside the compiled loop:

- finiteness: plant state, applied torque, σ̂ and every entry of P (counted, first sample kept)
- symmetry of P: max |P_ij - P_ji| (the RLS update writes both halves with the same value,
  so anything above 0 is a bug)
- positive definiteness of P: a Cholesky factorization of P at every sample must succeed;
  its smallest pivot² is tracked (a lower bound proxy, not the eigenvalue)
- tracking error on the true angles: max |e| and Σe² per joint

and every ``chunk`` seconds (default 5 s, one reference period) ``numpy.linalg.eigvalsh`` gives
the exact extreme eigenvalues of P, and the window's max |e| is stored, so growth of the error
over the hour can be seen (``windows``).

The loop is the one of :func:`pidac.runner.run_native` (``sample_io`` → ``clip_torque`` →
``rk4_advance``, payload events, jitter), with the checks in place of the logging; a test
checks that it reproduces ``simulate()`` bit for bit.

Verdict (``ok``): no divergence, no non-finite value, P exactly symmetric and Cholesky-PD at
every sample, and max |e| ≤ ``error_bound`` (default 0.1 rad) on both joints and, after the
first ``settle`` seconds, the window maxima do not grow: the largest window maximum in the last
quarter of the run is at most ``growth_factor`` (2) times the largest one between ``settle``
and the first quarter's end.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .._jit import njit
from ..models.paper_arm import FRICTION_CODES
from ..plants.native import clip_torque, rk4_advance
from ..sim.loop import sample_io
from ..sim.scenario import Scenario, ScenarioError, load_scenario
from ..sim.output import check_json_path, to_json, write_json_atomic
from ..sim.simulate import build_run

__all__ = ["soak", "SoakResult", "run_checked"]

SOAK_SCENARIO = "fig8-pidac-si-vertical"

# st (float stats) indices
(ST_NONFINITE, ST_FIRST_NONFINITE, ST_ASYM, ST_PDFAIL, ST_FIRST_PDFAIL, ST_MINPIV, ST_FLAGS,
 ST_NSAT, ST_NFAULT, ST_NMHAT, ST_N) = range(11)


@njit
def _chol_min_pivot(P, L):
    """Cholesky of the symmetric P into L; returns the smallest pivot² (<= 0: not PD)."""
    n = P.shape[0]
    piv = math.inf
    for i in range(n):
        for j in range(i + 1):
            acc = P[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if not acc > 0.0:          # also catches NaN
                    return acc if acc == acc else -math.inf
                piv = min(piv, acc)
                L[i, i] = math.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    return piv


@njit
def _chunk(cp, cs, rp, fp, rnd, ev_t, ev_J, ie_arr, arm, lim, fmode, eps, dt, nsub, x,
           k0, k1, bound, ref, qs, tau, hold, L, st, emax, esq, wmax):
    """Samples k0 .. k1-1 of the closed loop (as run_native), checking instead of logging.

    Returns (samples done in total, diverged). ie_arr[0]: index of the last payload event applied.
    """
    sigma = cs[4]
    P = cs[5]
    n_ev = ev_t.shape[0]
    for k in range(k0, k1):
        t = k * dt
        while ie_arr[0] < n_ev and t >= ev_t[ie_arr[0]] - 1e-12:
            ie_arr[0] += 1
        J = ev_J[ie_arr[0]]
        flags = sample_io(k, t, x, cp, cs, rp, fp, rnd, J, arm, ref, qs, hold, tau)
        clip_torque(tau, lim)
        # --- checks (in place of run_native's logging)
        st[ST_N] += 1.0
        st[ST_FLAGS] = float(int(st[ST_FLAGS]) | flags)
        if flags & 8:
            st[ST_NSAT] += 1.0
        if flags & 4:
            st[ST_NMHAT] += 1.0
        if flags & ~(8 | 32 | 4):
            st[ST_NFAULT] += 1.0
        for j in range(2):
            e = ref[0, j] - x[j]
            a = abs(e)
            if a > emax[j]:
                emax[j] = a
            if a > wmax[j]:
                wmax[j] = a
            esq[j] += e * e
        bad = not (math.isfinite(tau[0]) and math.isfinite(tau[1]))
        for i in range(9):
            if not math.isfinite(sigma[i]):
                bad = True
        asym = 0.0
        for i in range(9):
            for j in range(9):
                if not math.isfinite(P[i, j]):
                    bad = True
                d = abs(P[i, j] - P[j, i])
                if d > asym:
                    asym = d
        if asym > st[ST_ASYM] or asym != asym:
            st[ST_ASYM] = asym if asym == asym else math.inf
        piv = _chol_min_pivot(P, L)
        if not piv > 0.0:
            if st[ST_PDFAIL] == 0.0:
                st[ST_FIRST_PDFAIL] = k
            st[ST_PDFAIL] += 1.0
        elif piv < st[ST_MINPIV]:
            st[ST_MINPIV] = piv
        # --- plant
        h = dt
        if rnd.shape[0] > 0 and fp[6] > 0.0:
            h = dt * (1.0 + fp[6] * (2.0 * rnd[k, 6] - 1.0))
        rk4_advance(J, arm, fmode, eps, x, tau[0], tau[1], h / nsub, nsub)
        for i in range(4):
            if not math.isfinite(x[i]):
                bad = True
        if bad:
            if st[ST_NONFINITE] == 0.0:
                st[ST_FIRST_NONFINITE] = k
            st[ST_NONFINITE] += 1.0
        if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])
                and math.isfinite(x[3])) or abs(x[0]) > bound or abs(x[1]) > bound:
            return k + 1, True
    return k1, False


@dataclass
class SoakResult:
    """What a soak (or any checked run) found. Errors in rad, times in s."""
    scenario: str
    simulated_s: float
    samples: int
    wall_s: float
    diverged: bool
    t_diverged: float | None
    nonfinite_samples: int
    t_first_nonfinite: float | None
    p_max_asymmetry: float
    p_cholesky_failures: int
    t_first_p_failure: float | None
    p_min_pivot2: float
    p_min_eig: float                    # over the chunk boundaries (every ``chunk`` s)
    p_max_eig: float
    p_max_trace: float
    p_checked_every_sample: bool
    eig_checked_every_s: float
    max_error: list
    rms_error: list
    error_bound: float
    growth_factor: float
    settle: float
    window_s: float
    windows: list = field(repr=False, default_factory=list)   # per chunk: [t_end, max e1, max e2, min eig P, trace P]
    sigma_hat: list | None = None
    sigma_true: list | None = None
    faults: list = field(default_factory=list)
    saturated_samples: int = 0
    mhat_not_pd_samples: int = 0
    fault_samples: int = 0
    checks: dict = field(default_factory=dict)
    ok: bool = False

    def text(self) -> str:
        c = self.checks
        mark = {True: "ok  ", False: "FAIL"}
        lines = [
            f"soak {self.scenario}: {self.simulated_s / 3600:.3g} h simulated ({self.samples} samples) "
            f"in {self.wall_s:.1f} s wall",
            f"  [{mark[c['no_divergence']]}] diverged: "
            + (f"yes, at t = {self.t_diverged:.3f} s" if self.diverged else "no"),
            f"  [{mark[c['finite']]}] non-finite values (state, torque, σ̂, P; every sample): "
            f"{self.nonfinite_samples} samples",
            f"  [{mark[c['p_symmetric']]}] P symmetry, max |P - Pᵀ| over every sample: {self.p_max_asymmetry:.3g}",
            f"  [{mark[c['p_positive_definite']]}] P positive definite (Cholesky at every sample): "
            f"{self.p_cholesky_failures} failures; smallest pivot² {self.p_min_pivot2:.3g}",
            f"         eigenvalues of P every {self.eig_checked_every_s:g} s: min {self.p_min_eig:.3g}, "
            f"max {self.p_max_eig:.3g}, max trace {self.p_max_trace:.3g}",
            f"  [{mark[c['error_bounded']]}] max |e| = " + ", ".join(f"{v * 1e3:.2f}" for v in self.max_error)
            + f" mrad (bound {self.error_bound * 1e3:g} mrad); rms "
            + ", ".join(f"{v * 1e3:.3f}" for v in self.rms_error) + " mrad",
            f"  [{mark[c['error_not_growing']]}] window max |e| (windows of {self.window_s:g} s) after "
            f"{self.settle:g} s, first quarter: " + ", ".join(f"{v * 1e3:.2f}" for v in c["early_window_max"])
            + " mrad; last quarter: " + ", ".join(f"{v * 1e3:.2f}" for v in c["late_window_max"])
            + f" mrad (allowed growth x{self.growth_factor:g})",
            f"  flags: {', '.join(self.faults) or 'none'} (M̂ not PD in {self.mhat_not_pd_samples} samples, "
            f"saturated {self.saturated_samples})",
            f"  verdict: {'PASS' if self.ok else 'FAIL'}",
        ]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return asdict(self)


def run_checked(scenario: Scenario | str = SOAK_SCENARIO, *, t_end: float, chunk: float = 5.0,
                error_bound: float = 0.1, growth_factor: float = 2.0, settle: float = 15.0,
                seed: int | None = None, keep_state: bool = False) -> SoakResult:
    """Run ``scenario`` for ``t_end`` s on the native plant with the soak's per-sample checks.

    ``keep_state=True`` attaches the final controller state tuple as ``result.state`` (P is
    ``state[5]``, σ̂ ``state[4]``).
    """
    from ..control.controller import describe_flags
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    over = {"t_end": float(t_end), "log_stride": max(1, int(round(t_end / sc.simulation.dt)))}
    if seed is not None:
        over["seed"] = seed
    sc = sc.with_(simulation=over)      # validated; stride so the log-size check is moot
    s = sc.simulation
    if s.plant != "native":
        raise ScenarioError("the soak runs on the native plant only")
    if not (math.isfinite(chunk) and chunk > 0):
        raise ValueError(f"chunk must be > 0 s, got {chunk}")
    n = max(1, int(round(s.t_end / s.dt)))
    cparams, cp, cs, rp, fp, rnd, arms = build_run(sc, n)
    x = np.zeros(4)
    x[:2] = s.initial_angle
    if s.initial_perturbation > 0:
        x[:2] += np.random.default_rng([s.seed, 2]).uniform(-1, 1, 2) * s.initial_perturbation
    ev_t = np.array([p.t for p in sc.payload], dtype=float)
    ev_J = np.array([a.base_params() for a in arms])
    lim = np.full(2, np.inf) if sc.arm.torque_limit is None else np.asarray(sc.arm.torque_limit, float)
    ref, qs, tau, hold, L = np.zeros((3, 2)), np.zeros(2), np.zeros(2), np.zeros((3, 2)), np.zeros((9, 9))
    st = np.zeros(11)
    st[ST_MINPIV] = math.inf
    emax, esq, wmax = np.zeros(2), np.zeros(2), np.zeros(2)
    ie = np.zeros(1, dtype=np.int64)
    step = max(1, int(round(chunk / s.dt)))
    windows = []
    eig_min, eig_max, tr_max = math.inf, -math.inf, -math.inf
    done, div = 0, False
    wall0 = time.perf_counter()
    k = 0
    while k < n and not div:
        k1 = min(n, k + step)
        wmax[:] = 0.0
        done, div = _chunk(cp, cs, rp, fp, rnd, ev_t, ev_J, ie, sc.arm.armature(), lim,
                           FRICTION_CODES[s.friction], s.friction_eps, s.dt, s.substeps, x, k, k1,
                           s.bound, ref, qs, tau, hold, L, st, emax, esq, wmax)
        P = cs[5]
        if np.all(np.isfinite(P)):
            ev = np.linalg.eigvalsh(0.5 * (P + P.T))
            lo, hi, tr = float(ev[0]), float(ev[-1]), float(np.trace(P))
        else:
            lo = hi = tr = math.nan
        eig_min, eig_max, tr_max = min(eig_min, lo), max(eig_max, hi), max(tr_max, tr)
        windows.append([done * s.dt, float(wmax[0]), float(wmax[1]), lo, tr])
        k = done
    wall = time.perf_counter() - wall0
    nsamp = int(st[ST_N])
    rms = [math.sqrt(v / nsamp) if nsamp else math.nan for v in esq]
    # error growth: window maxima after `settle`, first vs last quarter of the run
    W = np.array(windows)
    t_w = W[:, 0]
    t_tot = done * s.dt
    early = W[(t_w > settle) & (t_w <= max(settle + chunk, 0.25 * t_tot) + 1e-9), 1:3]
    late = W[t_w > 0.75 * t_tot + 1e-9, 1:3]
    early_max = early.max(axis=0).tolist() if early.size else [math.nan, math.nan]
    late_max = late.max(axis=0).tolist() if late.size else [math.nan, math.nan]
    if early.size and late.size and t_tot >= 4 * settle:
        growing = not all(lv <= growth_factor * ev_ for lv, ev_ in zip(late_max, early_max))
    else:
        growing = False                 # too short to tell; reported as not growing
    checks = {
        "no_divergence": not div,
        "finite": st[ST_NONFINITE] == 0,
        "p_symmetric": st[ST_ASYM] == 0.0,
        "p_positive_definite": st[ST_PDFAIL] == 0 and eig_min > 0,
        "error_bounded": (not div) and all(v <= error_bound for v in emax),
        "error_not_growing": (not div) and not growing,
        "early_window_max": early_max, "late_window_max": late_max,
    }
    ok = all(v for k_, v in checks.items() if not k_.endswith("window_max"))
    t_div = (done - 1) * s.dt if div else None
    allflags = int(st[ST_FLAGS])
    res = SoakResult(
        scenario=sc.name, simulated_s=t_tot, samples=nsamp, wall_s=wall, diverged=bool(div),
        t_diverged=t_div, nonfinite_samples=int(st[ST_NONFINITE]),
        t_first_nonfinite=st[ST_FIRST_NONFINITE] * s.dt if st[ST_NONFINITE] else None,
        p_max_asymmetry=float(st[ST_ASYM]), p_cholesky_failures=int(st[ST_PDFAIL]),
        t_first_p_failure=st[ST_FIRST_PDFAIL] * s.dt if st[ST_PDFAIL] else None,
        p_min_pivot2=float(st[ST_MINPIV]), p_min_eig=eig_min, p_max_eig=eig_max, p_max_trace=tr_max,
        p_checked_every_sample=True, eig_checked_every_s=step * s.dt,
        max_error=emax.tolist(), rms_error=rms, error_bound=error_bound,
        growth_factor=growth_factor, settle=settle, window_s=step * s.dt, windows=windows,
        sigma_hat=cs[4].tolist() if cparams.ident.enabled else None,
        sigma_true=arms[int(ie[0])].base_params().tolist(),
        faults=describe_flags(allflags), saturated_samples=int(st[ST_NSAT]),
        mhat_not_pd_samples=int(st[ST_NMHAT]), fault_samples=int(st[ST_NFAULT]),
        checks=checks, ok=bool(ok))
    if keep_state:
        res.state = cs
        res.x = x
    return res


def soak(hours: float = 1.0, json_path: str | Path | None = None, *,
         scenario: Scenario | str = SOAK_SCENARIO, chunk: float = 5.0, error_bound: float = 0.1,
         growth_factor: float = 2.0, settle: float = 15.0) -> SoakResult:
    """PID-DAC+SI for ``hours`` of simulated time with per-sample checks (see the module doc).

    Writes the result as JSON to ``json_path`` (atomically; checked before the run starts).
    """
    if not (isinstance(hours, (int, float)) and math.isfinite(hours) and 0 < hours <= 24):
        raise ValueError(f"hours must be in (0, 24], got {hours!r}")
    p = check_json_path(json_path)
    res = run_checked(scenario, t_end=hours * 3600.0, chunk=chunk, error_bound=error_bound,
                      growth_factor=growth_factor, settle=settle)
    if p is not None:
        write_json_atomic(p, to_json(res.to_dict()) + "\n")
    return res
