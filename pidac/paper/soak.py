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

The loop is the one of :func:`pidac.simulate` (:func:`pidac.sim.loop.run_compiled`), with the
checks of :mod:`pidac.sim.monitor` as its observer; a test checks that it reproduces
``simulate()`` bit for bit.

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

from ..control.flags import describe_flags
from ..sim.monitor import monitor_state
from ..sim.output import check_json_path, to_json, write_json_atomic
from ..sim.scenario import Scenario, ScenarioError, load_scenario
from ..sim.setup import setup_run
from ..sim.simulate import Execution

__all__ = ["soak", "SoakResult", "run_checked"]

SOAK_SCENARIO = "fig8-pidac-si-vertical"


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
        """The soak's verdict as text: one line per check, ok or FAIL."""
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
        """The result as a JSON-friendly dict."""
        return asdict(self)


def _verdict(windows, t_tot, chunk, settle, growth_factor, error_bound, nj, div, st, emax, eig_min) -> dict:
    """The soak's checks (module doc) from the monitor's state ``st``, the per-joint max |e|
    ``emax`` [rad], the smallest eigenvalue of P seen and the per-chunk ``windows`` ([t_end s,
    max |e| per joint rad, ...]); growth: the window maxima after ``settle`` [s] in the first
    quarter of the run ``t_tot`` [s] against the last quarter (only when t_tot >= 4 settle)."""
    W = np.array(windows)
    t_w = W[:, 0]
    early = W[(t_w > settle) & (t_w <= max(settle + chunk, 0.25 * t_tot) + 1e-9), 1:1 + nj]
    late = W[t_w > 0.75 * t_tot + 1e-9, 1:1 + nj]
    early_max = early.max(axis=0).tolist() if early.size else [math.nan] * nj
    late_max = late.max(axis=0).tolist() if late.size else [math.nan] * nj
    if early.size and late.size and t_tot >= 4 * settle:
        growing = not all(lv <= growth_factor * ev_ for lv, ev_ in zip(late_max, early_max))
    else:
        growing = False                 # too short to tell; reported as not growing
    return {
        "no_divergence": not div,
        "finite": st["nonfinite"] == 0,
        "p_symmetric": st["asym"] == 0.0,
        "p_positive_definite": st["pdfail"] == 0 and eig_min > 0,
        "error_bounded": (not div) and all(v <= error_bound for v in emax),
        "error_not_growing": (not div) and not growing,
        "early_window_max": early_max, "late_window_max": late_max,
    }


def run_checked(scenario: Scenario | str = SOAK_SCENARIO, *, t_end: float, chunk: float = 5.0,
                error_bound: float = 0.1, growth_factor: float = 2.0, settle: float = 15.0,
                seed: int | None = None, keep_state: bool = False) -> SoakResult:
    """Run ``scenario`` for ``t_end`` s on the native plant with the soak's per-sample checks.

    The loop is :func:`pidac.sim.loop.run_compiled` with the checks of :mod:`pidac.sim.monitor`
    as its observer, run chunk by chunk. ``keep_state=True`` attaches the final controller as
    ``result.controller`` (``.P``, ``.sigma``) and the plant state as ``result.x``.
    """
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
    run = setup_run(sc)
    n = run.n_samples
    ex = Execution(run, stride=s.log_stride, log_sigma=False, monitor=True)
    mon, ctl = ex.monitor, run.controller
    step = max(1, int(round(chunk / s.dt)))
    windows = []
    eig_min, eig_max, tr_max = math.inf, -math.inf, -math.inf
    wall0 = time.perf_counter()
    while ex.done < n and not ex.diverged:
        mon.wmax[:] = 0.0
        ex.advance(min(n, ex.done + step))
        P = ctl.state.P
        if np.all(np.isfinite(P)):
            ev = np.linalg.eigvalsh(0.5 * (P + P.T))
            lo, hi, tr = float(ev[0]), float(ev[-1]), float(np.trace(P))
        else:
            lo = hi = tr = math.nan
        eig_min, eig_max, tr_max = min(eig_min, lo), max(eig_max, hi), max(tr_max, tr)
        windows.append([ex.done * s.dt, *map(float, mon.wmax), lo, tr])
    wall = time.perf_counter() - wall0
    st = monitor_state(mon)
    done, div = ex.done, ex.diverged
    nsamp = int(st["n"])
    rms = [math.sqrt(v / nsamp) if nsamp else math.nan for v in mon.esq]
    t_tot = done * s.dt
    checks = _verdict(windows, t_tot, chunk, settle, growth_factor, error_bound, ctl.n, div, st,
                      mon.emax, eig_min)
    ok = all(v for k_, v in checks.items() if not k_.endswith("window_max"))
    n_ev = int(ex.loop.ipos[1])
    res = SoakResult(
        scenario=sc.name, simulated_s=t_tot, samples=nsamp, wall_s=wall, diverged=bool(div),
        t_diverged=(done - 1) * s.dt if div else None, nonfinite_samples=int(st["nonfinite"]),
        t_first_nonfinite=st["first_nonfinite"] * s.dt if st["nonfinite"] else None,
        p_max_asymmetry=st["asym"], p_cholesky_failures=int(st["pdfail"]),
        t_first_p_failure=st["first_pdfail"] * s.dt if st["pdfail"] else None,
        p_min_pivot2=st["minpiv"], p_min_eig=eig_min, p_max_eig=eig_max, p_max_trace=tr_max,
        p_checked_every_sample=True, eig_checked_every_s=step * s.dt,
        max_error=mon.emax.tolist(), rms_error=rms, error_bound=error_bound,
        growth_factor=growth_factor, settle=settle, window_s=step * s.dt, windows=windows,
        sigma_hat=ctl.sigma.tolist() if sc.controller.identification.enabled else None,
        sigma_true=run.arms[n_ev].params().tolist(),
        faults=describe_flags(int(st["flags"])), saturated_samples=int(st["nsat"]),
        mhat_not_pd_samples=int(st["nmhat"]), fault_samples=int(st["nfault"]),
        checks=checks, ok=bool(ok))
    if keep_state:
        res.controller = ctl
        res.x = ex.x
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
