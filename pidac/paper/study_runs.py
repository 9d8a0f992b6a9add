"""The runs of the studies (:mod:`pidac.paper.studies`) and what is measured on them.

:func:`run_seeds` runs a built-in scenario over ``seeds`` start perturbations (at most 1e-6 rad,
``simulation.initial_perturbation = 1e-6``, ``seed = 0 .. seeds-1``), memoized. Per run:
:func:`limit_cycle`, :func:`estimate_errors`, the M̂ ratio (:func:`_mhat_ratio`),
:func:`identification_data` (the RLS's exact samples, by replay) and :func:`batch_bound`; per
run list: :func:`_agg` (RMS and limit cycles per seed), the change time, resets. Numbers in SI
units (rad, s, Hz); relative errors as fractions.

Limit cycle (:func:`limit_cycle`): the loop can settle into a 5.4 Hz oscillation beside normal
tracking. The detector band-passes the tracking error θ_d − θ (true angles) to 3-8 Hz
(4th-order Butterworth, zero phase), takes its RMS over 1 s windows every 0.5 s, and calls a
limit cycle when the largest window RMS of either joint exceeds ``LC_THRESHOLD`` = 2 mrad.
Measured on the working PID-DAC (fig7 and the M̂ scan, 20 seeds): normal tracking gives
0.13-0.7 mrad in this band, a developed cycle 14-57 mrad, so the threshold sits a factor 3
above the one and 7 below the other. The window of the largest RMS also gives the cycle's
frequency (peak of its zero-padded periodogram).

Estimate errors are relative, |Ĵ_i − J_i| / |J_i|, against the truth at each sample (before
or after the payload change); "from t" means the worst over [t, end].
"""
from __future__ import annotations

import json
import math

import numpy as np
from scipy import signal

from ..blocks.rls import batch_least_squares
from ..control.flags import Flag
from ..models.paper_arm import inertia, inertia_is_pd, project_inertia
from ..sim.metrics import rms_norm, rms_window
from ..sim.scenario import load_scenario
from ..sim.simulate import simulate

__all__ = ["ABLATION", "DEFAULT_SCALES", "LC_BAND", "LC_THRESHOLD", "LC_WINDOW", "batch_bound",
           "estimate_errors", "identification_data", "limit_cycle", "run_seeds"]

LC_BAND = (3.0, 8.0)        # Hz
LC_WINDOW = 1.0             # s
LC_THRESHOLD = 2e-3         # rad: 3x above normal tracking in the band, 7x below a cycle
DEFAULT_SCALES = (0.0, 0.5, 0.75, 0.9, 1.0, 1.05, 1.1, 1.25, 1.5)
PERTURBATION = 1e-6         # rad, the largest start offset

IMPROVED = "fig8-pidac-si-improved"
PAPER_SI = "fig8-pidac-si-vertical"
IMPROVED_MHAT = "pidac-si-improved-mhat"
ORACLE = "pidac-oracle"
NOMINAL = "fig7-pidac-vertical"
ZERO = "pidac-mhat-zero"
SCALED = "pidac-mhat-scaled"
EXCITING = "si-exciting"
PID_FF = "pid-gravity-ff-vertical"
PID_V = "fig6-pid-vertical"
PID_H = "fig5-pid-horizontal"

J_NAMES = [f"J{i}" for i in range(1, 10)]
INERTIA = [0, 1, 2]
GRAVITY = [7, 8]

# ablation of the improved configuration: label, what is changed (scenario sections)
_ID = "identification"
ABLATION = [
    ("improved (as in the scenario)", {}),
    ("signals: esds (the paper's Λ, τ) instead of svf", {"controller": {_ID: {"signals": "esds"}}}),
    ("filter_columns off (cos, sgn of filtered signals)", {"controller": {_ID: {"filter_columns": False}}}),
    ("warm-up off", {"controller": {_ID: {"warmup": 0.0}}}),
    ("σ0 = 0 instead of nominal", {"controller": {_ID: {"sigma0": "zero"}}}),
    ("change detection off (no forgetting either)", {"controller": {_ID: {"detect": False}}}),
    ("detection off, forgetting λ = 0.999", {"controller": {_ID: {"detect": False, "forgetting": 0.999}}}),
    ("detection off, forgetting λ = 0.995", {"controller": {_ID: {"detect": False, "forgetting": 0.995}}}),
    ("reset scope: all (P ← I)", {"controller": {_ID: {"reset_scope": "all"}}}),
    ("reset scope: payload rows (J1-J3, J8, J9)", {"controller": {_ID: {"reset_scope": "payload"}}}),
    ("blanking 0 (updates right after the jump)", {"controller": {_ID: {"blanking": 0.0}}}),
    ("projection off", {"controller": {_ID: {"projection": False}}}),
    ("projection: bare clamp of J1-J3", {"controller": {_ID: {"projection_mode": "clamp"}}}),
    ("excitation gating on (max|θ̈_f| > 0.5 rad/s²)", {"controller": {_ID: {"excitation": 0.5}}}),
    ("use: no gravity feedforward", {"controller": {"feedforward": "none"}}),
    ("use: gravity+friction feedforward", {"controller": {"feedforward": "gravity+friction"}}),
    ("use: estimates as M̂ in the DAC", {"controller": {"mass_matrix": "estimate"}}),
    ("use: M̂ = 0 (no DAC acceleration term)", {"controller": {"mass_matrix": "zero"}}),
]


# ----------------------------------------------------------------------------- runs

_CACHE: dict = {}


def run_seeds(name: str, seeds: int, t_end: float | None = None, **sections) -> list:
    """``seeds`` runs of a built-in scenario with the start perturbed (seed 0 .. seeds-1).

    ``sections`` override scenario sections as in :meth:`Scenario.with_`. Runs are memoized
    for the life of the process (the studies share several).
    """
    sec = json.dumps(sections, sort_keys=True)
    sc = None
    out = []
    for s in range(int(seeds)):
        key = (name, s, t_end, sec)
        if key not in _CACHE:
            if sc is None:
                sc = load_scenario(name)
            sim = {"initial_perturbation": PERTURBATION, "seed": s}
            _CACHE[key] = simulate(sc.with_(simulation=sim, **sections), t_end=t_end)
        out.append(_CACHE[key])
    return out


def _task_t_end(name: str, t_end: float | None) -> float | None:
    """``t_end`` counts from the start of the paper's task (after an identification phase)."""
    if t_end is None:
        return None
    return load_scenario(name).reference.identification_phase + t_end


# ----------------------------------------------------------------------------- measures

def limit_cycle(res, t0: float, t1: float = math.inf) -> dict:
    """Band RMS of the error in ``LC_BAND`` over ``LC_WINDOW`` windows in [t0, t1) (module doc).

    Returns ``{"band_rms": largest window RMS [rad], "cycle": bool, "freq": Hz of the peak}``;
    NaN and ``cycle = None`` for a diverged run or a window too short.
    """
    nan = {"band_rms": math.nan, "cycle": None, "freq": math.nan}
    if res.diverged or res.t.size < 256:
        return nan
    dt = float(res.t[1] - res.t[0])
    sos = signal.butter(4, LC_BAND, btype="band", fs=1.0 / dt, output="sos")
    e = signal.sosfiltfilt(sos, res.error, axis=0)
    t1 = min(t1, float(res.t[-1]) + dt)
    best, at = -1.0, None
    a = t0
    while a + LC_WINDOW <= t1 + 1e-9:
        m = (res.t >= a - 1e-12) & (res.t < a + LC_WINDOW - 1e-12)
        v = float(np.sqrt(np.mean(e[m] ** 2, axis=0)).max())
        if v > best:
            best, at = v, a
        a += 0.5 * LC_WINDOW
    if at is None:
        return nan
    m = (res.t >= at - 1e-12) & (res.t < at + LC_WINDOW - 1e-12)
    j = int(np.argmax(np.sqrt(np.mean(e[m] ** 2, axis=0))))
    f, p = signal.periodogram(e[m, j], fs=1.0 / dt, window="hann", nfft=16384)   # zero-padded peak
    k = (f >= LC_BAND[0]) & (f <= LC_BAND[1])
    return {"band_rms": best, "cycle": bool(best > LC_THRESHOLD), "freq": float(f[k][np.argmax(p[k])])}


def _truth(res) -> np.ndarray:
    """(N, 9) true J at each logged sample (the first payload change switches it)."""
    tr = np.tile(res.sigma_true_before, (res.t.size, 1))
    for t_ev, J in res.meta.get("sigma_true_events", []):
        tr[res.t >= t_ev - 1e-12] = J
    return tr


def estimate_errors(res, t0: float, t1: float = math.inf) -> np.ndarray:
    """Worst relative error of each Ĵ1..Ĵ9 over [t0, t1) (9,); NaN if no estimate or window."""
    if res.sigma_hat is None or res.diverged:
        return np.full(9, np.nan)
    m = (res.t >= t0 - 1e-12) & (res.t < t1 - 1e-12)
    if not np.any(m):
        return np.full(9, np.nan)
    tr = _truth(res)[m]
    return np.max(np.abs(res.sigma_hat[m] - tr) / np.abs(tr), axis=0)


def _mhat_ratio(res, t0: float) -> float:
    """Mean over [t0, end] of trace(M̂ + Ia)/trace(M_true + Ia) at the logged θ2: the loop gain
    of the DAC's acceleration feedback relative to the true M (M̂ as the controller uses it)."""
    sc = res.meta["scenario_obj"]
    c = sc.controller
    m = res.t >= t0 - 1e-12
    if res.diverged or not np.any(m):
        return math.nan
    Ia = np.asarray(sc.arm.rotor_inertia, float)
    Ia_model = Ia if c.model_rotor_inertia == "plant" else (
        np.zeros(2) if c.model_rotor_inertia == "none" else np.asarray(c.model_rotor_inertia, float))
    tr = _truth(res)
    idx = np.flatnonzero(m)[::25]
    model = (sc.arm if c.model_payload is None else sc.arm.replace(mp=c.model_payload)).base_params()
    out = []
    for k in idx:
        q2 = res.theta[k, 1]
        Mt = np.trace(inertia(tr[k], [0.0, q2])) + Ia.sum()
        if c.mass_matrix == "nominal":
            Mh = np.trace(inertia(model, [0.0, q2])) + Ia_model.sum()
        elif c.mass_matrix == "zero":
            Mh = 0.0
        elif c.mass_matrix == "oracle":
            Mh = Mt
        elif c.mass_matrix == "scaled-true":
            Mh = c.mass_scale * Mt
        else:
            s = res.sigma_hat[k].copy()
            if not inertia_is_pd(s):
                if c.mhat_fallback == "projection":
                    project_inertia(s, c.identification.jmin, c.identification.margin)
                elif c.mhat_fallback == "nominal":
                    s = model.copy()
            Mh = np.trace(inertia(s, [0.0, q2])) + Ia_model.sum()
        out.append(Mh / Mt)
    return float(np.mean(out))


def identification_data(res):
    """The exact regressor data the controller's RLS used in a run, by running it again observed.

    The run is deterministic: the same scenario run through the Python loop with an observer
    (:func:`pidac.simulate` with ``observers``) makes the same torques and the same updates.
    Returns ``(t, Lams (n, 2, 9), taus (n, 2), updated (n,) bool, sigma (n, 9))`` over every
    sample, ``updated`` marking the samples that entered the RLS. Raises if the observed run
    does not reproduce the logged torque (so the data are the run's, not an approximation).
    """
    from ..sim.simulate import simulate
    sc = res.meta["scenario_obj"]
    if sc.faults.any_random() or sc.simulation.log_stride != 1 or sc.simulation.plant != "native":
        raise ValueError("identification_data replays fault-free native runs logged every sample")
    n = res.t.size
    Lams, taus = np.zeros((n, 2, 9)), np.zeros((n, 2))
    upd, sig = np.zeros(n, bool), np.zeros((n, 9))
    last = [0]

    def observe(k, t, q, ref, tau, flags, ctl):
        if k >= n:
            return
        Lams[k] = ctl.regressor
        taus[k] = ctl.tau_identified
        upd[k] = ctl.n_updates > last[0]
        last[0] = ctl.n_updates
        sig[k] = ctl.state.sigma

    again = simulate(sc, t_end=n * sc.simulation.dt, observers=[observe])
    if again.tau.shape != res.tau.shape or not np.allclose(again.tau, res.tau, rtol=0, atol=1e-9):
        raise RuntimeError("the observed run did not reproduce the logged torques")
    return res.t.copy(), Lams, taus, upd, sig


def batch_bound(res, windows) -> list[dict]:
    """Batch least squares (no prior) on the samples the RLS used, per window [t0, t1).

    For each window: the batch estimate's relative errors, the RLS estimate's at the window's
    end, and the sample count; errors against the truth in that window.
    """
    t, L, T, upd, sig = identification_data(res)
    tr = _truth(res)
    out = []
    for t0, t1 in windows:
        m = upd & (t >= t0 - 1e-12) & (t < t1 - 1e-12)
        if np.count_nonzero(m) < 20:
            out.append({"window": (t0, t1), "n": int(np.count_nonzero(m)), "batch": np.full(9, np.nan),
                        "rls": np.full(9, np.nan)})
            continue
        k_end = int(np.flatnonzero(m)[-1])
        J = tr[k_end]
        b = batch_least_squares(L[m], T[m])
        out.append({"window": (t0, t1), "n": int(np.count_nonzero(m)),
                    "batch": np.abs(b - J) / np.abs(J), "rls": np.abs(sig[k_end] - J) / np.abs(J)})
    return out


# ----------------------------------------------------------------------------- run-list measures

def _agg(runs, t_change):
    """Per-run measures of a list of runs, as lists (one entry per seed): RMS of θ_d − θ per
    joint [rad] over the whole run, from 0.5 s to the change and after it; the limit-cycle
    measures of :func:`limit_cycle` after the change (from +0.5 s) and before it; divergences."""
    tc = t_change
    d = {"rms_after": [], "rms_before": [], "rms_all": [], "lc_after": [], "lc_before": [],
         "lc_freq": [], "diverged": 0}
    for r in runs:
        d["diverged"] += int(r.diverged)
        d["rms_all"].append(rms_window(r))
        d["rms_before"].append(rms_window(r, 0.5, tc) if tc is not None else np.full(2, np.nan))
        d["rms_after"].append(rms_window(r, tc) if tc is not None else np.full(2, np.nan))
        la = limit_cycle(r, tc + 0.5) if tc is not None else limit_cycle(r, 1.0)
        lb = limit_cycle(r, 1.0, tc) if tc is not None else {"band_rms": math.nan, "cycle": None}
        d["lc_after"].append(la)
        d["lc_before"].append(lb)
        d["lc_freq"].append(la["freq"])
    return d


def _tc(runs):
    """The payload change time [s] of the first run that has one, else None."""
    for r in runs:
        if r.t_change is not None:
            return r.t_change
    return None


def _est_row(runs, t0_after, t0_before=None, t1_before=None):
    """Estimate errors per run: worst from t0_after (and over [t0_before, t1_before))."""
    after = [estimate_errors(r, t0_after) for r in runs]
    before = [estimate_errors(r, t0_before, t1_before) for r in runs] if t0_before is not None else None
    return after, before


def _resets(runs, tc):
    """(resets within 0.5 s after the change, false alarms before it, later resets) per run."""
    out = []
    for r in runs:
        tr = r.t[(r.flags & int(Flag.COVARIANCE_RESET)) > 0]
        if tc is None:
            out.append((0, len(tr), 0))
            continue
        out.append((int(np.sum((tr >= tc) & (tr < tc + 0.5))), int(np.sum(tr < tc)), int(np.sum(tr >= tc + 0.5))))
    return out


def _col(errs, i):
    """Entry ``i`` of each per-run vector (e.g. Ĵ_{i+1}'s error in every seed)."""
    return [e[i] for e in errs]


def _inertia_worst(errs):
    """Per run, the worst relative error of Ĵ1..Ĵ3."""
    return [max(e[i] for i in INERTIA) for e in errs]


def _nanmax(vals) -> float:
    """Largest value; NaN when empty or when any is not finite."""
    a = np.asarray(vals, dtype=float)
    return float(np.max(a)) if a.size and np.all(np.isfinite(a)) else math.nan


def _norm_mean(rms_list) -> float:
    """Mean over runs of the RMS of both joints, sqrt(mean of the joints' squared RMS) [rad]."""
    return float(np.mean([rms_norm(v) for v in rms_list]))
