"""Studies of the online identification: what the online identification reaches, where its estimates help, and
the paper's claim 4 ("PID-DAC with online identification is better than PID-DAC, also after
the change"), settled with numbers.

Pure functions: each runs its scenarios over ``seeds`` start perturbations (at most 1e-6 rad,
``simulation.initial_perturbation = 1e-6``, ``seed = 0 .. seeds-1``) and returns a dict with the
data, a ``markdown`` string (tables for ``pidac reproduce``) and a ``claims`` list of
``{claim, paper, measured, holds}``. Each study is a measure and a write: ``measure_mhat``,
``measure_identification`` and ``measure_claim4`` here run the scenarios and return plain
numbers (SI units: rad, s; relative errors as fractions); :mod:`pidac.paper.studies_report`
turns them into the Markdown tables and the claims.

- :func:`mhat_study`: the DAC with M̂ = s·M_true for s from 0 to 1.5, beside the paper's SI,
  the improved SI (its estimates as M̂, and as configured), the oracle (true M, switched at the
  change), the stale nominal M and M̂ = 0.
- :func:`identification_study`: improved SI against the paper's SI and the M choices, the
  identification targets, the exciting identification phase, the batch least-squares bound on the
  same data, gravity feedforward for PID and PID-DAC, the ablation of every option, and the
  claim-4 verdict.
- :func:`claim4_verdict`: the verdict on claim 4 (also part of :func:`identification_study`).

The improved configuration (``fig8-pidac-si-improved``) was chosen from these measurements:
consistent filtering with the columns filtered, a 0.3 s warm-up, σ0 nominal, change detection
with a 0.05 s blanking and a covariance reset along ∂σ/∂m_p, the P-consistent projection; its
gravity estimates as feedforward; the DAC keeps the nominal M, since the M̂ study finds that
no M̂ improves the DAC and an accurate one sits at the limit-cycle edge.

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

__all__ = [
    "ABLATION",
    "DEFAULT_SCALES",
    "LC_BAND",
    "LC_THRESHOLD",
    "LC_WINDOW",
    "batch_bound",
    "claim4_verdict",
    "estimate_errors",
    "identification_data",
    "identification_study",
    "limit_cycle",
    "measure_claim4",
    "measure_identification",
    "measure_mhat",
    "mhat_study",
    "run_seeds",
]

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


# ----------------------------------------------------------------------------- M̂ study (measures)

def _mhat_rows(seeds, t_end, scales):
    """The runs of the M̂ study: M̂ = s·M_true for each s, then the M choices, as row dicts
    ``{label, scale (None for the M choices), name, runs}``."""
    rows = []
    for s in scales:
        if float(s) == 1.0:
            runs = run_seeds(ORACLE, seeds, t_end)
            label = "s = 1.00 (= oracle)"
        else:
            runs = run_seeds(SCALED, seeds, t_end, controller={"mass_scale": float(s)})
            label = f"s = {s:.2f}"
        rows.append({"label": label, "scale": float(s), "name": SCALED, "runs": runs})
    others = [("paper SI (M̂ from Eq. 10-11 as printed)", PAPER_SI),
              ("improved SI, estimates as M̂", IMPROVED_MHAT),
              ("improved SI as configured (M nominal + gravity ff)", IMPROVED),
              ("oracle (true M, switched at the change)", ORACLE),
              ("stale nominal M (PID-DAC, Fig. 7)", NOMINAL),
              ("M̂ = 0", ZERO)]
    for label, name in others:
        rows.append({"label": label, "scale": None, "name": name, "runs": run_seeds(name, seeds, t_end)})
    return rows


def _mhat_edge(seeds, t_end, edge_seeds, tc):
    """Limit-cycle counts after the change (from +0.5 s) over ``edge_seeds`` seeds at the edge
    (true M, s = 1.05, the improved SI's M̂, stale nominal M, M̂ = 0); [] when skipped."""
    edge = []
    if edge_seeds and edge_seeds > seeds and tc is not None:
        for label, name, over in (("true M (oracle)", ORACLE, {}),
                                  ("s = 1.05", SCALED, {"controller": {"mass_scale": 1.05}}),
                                  ("improved SI, estimates as M̂", IMPROVED_MHAT, {}),
                                  ("stale nominal M", NOMINAL, {}), ("M̂ = 0", ZERO, {})):
            rs = run_seeds(name, edge_seeds, t_end, **over)
            lcs = [limit_cycle(r, tc + 0.5) for r in rs]
            edge.append({"label": label, "cycles": sum(1 for x in lcs if x["cycle"]), "n": len(rs)})
    return edge


def measure_mhat(*, seeds: int = 5, t_end: float | None = None, scales=DEFAULT_SCALES,
                 edge_seeds: int = 20) -> dict:
    """The measures of the M̂ study (:func:`mhat_study` writes them as its table and claim).

    Returns ``rows`` (per M̂: label, scale, name, the :func:`_agg` lists — RMS per joint [rad],
    limit cycles — and ``mhat_ratio``, the mean trace(M̂)/trace(M_true) after the change), the
    change time ``tc`` [s], the scan's findings without a limit cycle (``onset``: first s with a
    cycle; ``best_scale``; ``flat_spread``: relative spread of the both-joint RMS after the
    change; ``clean_range``: (min s, max s)), the both-joint RMS [rad] at s = 0 and s = 1
    (``s0``, ``s1``: ``{after, before}`` or None) and ``edge`` (see :func:`_mhat_edge`).
    """
    rows = _mhat_rows(seeds, t_end, scales)
    tc = _tc(rows[0]["runs"])
    for row in rows:
        runs = row.pop("runs")
        a = _agg(runs, tc)
        ratio = [_mhat_ratio(r, tc) for r in runs] if tc is not None else [math.nan]
        row.update(a, mhat_ratio=float(np.mean(ratio)))
    scan = [r for r in rows if r["scale"] is not None]
    onset = next((r["scale"] for r in scan if any(x["cycle"] for x in r["lc_after"])), None)
    clean = [r for r in scan if not any(x["cycle"] for x in r["lc_after"])]
    best = min(clean, key=lambda r: _norm_mean(r["rms_after"])) if clean else None
    spread = (max(_norm_mean(r["rms_after"]) for r in clean) / min(_norm_mean(r["rms_after"]) for r in clean)
              - 1) if clean else math.nan

    def at(s):
        r = next((r for r in scan if r["scale"] == s), None)
        return None if r is None else {"after": _norm_mean(r["rms_after"]), "before": _norm_mean(r["rms_before"])}

    return {"seeds": seeds, "tc": tc, "rows": rows, "onset": onset,
            "best_scale": best["scale"] if best else None, "flat_spread": spread,
            "clean_range": (min(r["scale"] for r in clean), max(r["scale"] for r in clean)) if clean else None,
            "s0": at(0.0), "s1": at(1.0), "edge_seeds": edge_seeds,
            "edge": _mhat_edge(seeds, t_end, edge_seeds, tc)}


# ----------------------------------------------------------------------------- identification (measures)

HEADLINE = [("paper SI (fig8, working)", PAPER_SI), ("improved SI", IMPROVED),
            ("improved SI, estimates as M̂, no ff", IMPROVED_MHAT), ("oracle M", ORACLE),
            ("stale nominal M (fig7)", NOMINAL), ("M̂ = 0", ZERO)]

FEEDFORWARD = [("PID, horizontal (Fig. 5)", PID_H, {}), ("PID, vertical (Fig. 6)", PID_V, {}),
               ("PID, vertical + identified gravity ff", PID_FF, {}),
               ("PID, vertical + identified gravity+friction ff", PID_FF,
                {"controller": {"feedforward": "gravity+friction"}}),
               ("PID, vertical + gravity ff at the measured θ", PID_FF,
                {"controller": {_ID: {"feedforward_at": "measured"}}}),
               ("PID, vertical + nominal-model gravity ff (σ̂ frozen: σ0 nominal, P0 = 1e-12)", PID_FF,
                {"controller": {_ID: {"p0": 1e-12, "detect": False}}}),
               ("PID-DAC (Fig. 7)", NOMINAL, {}),
               ("PID-DAC + identified gravity ff (= improved SI)", IMPROVED, {}),
               ("PID-DAC + nominal-model gravity ff (σ̂ frozen)", IMPROVED,
                {"controller": {_ID: {"p0": 1e-12, "detect": False}}})]


def _estimates(runs, tc, t3):
    """Estimate measures of a run list (None without identification): relative errors of Ĵ8,
    Ĵ9 and the worst of Ĵ1..Ĵ3 from ``t3`` (3 s after the change), Ĵ1..Ĵ3 over the 0.5 s
    before the change (None without a change), and the covariance resets (:func:`_resets`)."""
    if runs[0].sigma_hat is None:
        return None
    ea, eb = _est_row(runs, t3, tc - 0.5 if tc else None, tc)
    return {"J8": _col(ea, 7), "J9": _col(ea, 8), "J123_after": _inertia_worst(ea),
            "J123_before": _inertia_worst(eb) if eb else None, "resets": _resets(runs, tc)}


def _measure_headline(seeds, t_end):
    """The paper's trajectory (table "The paper's trajectory"): per controller of ``HEADLINE``
    the :func:`_agg` lists and :func:`_estimates`; the targets' numbers: worst Ĵ8, Ĵ9 errors of
    the improved SI from +3 s, and its RMS after the change over the oracle's (mean, worst; per joint)."""
    runs = {n: run_seeds(n, seeds, t_end) for _, n in HEADLINE}
    tc = _tc(runs[IMPROVED])
    t3 = tc + 3.0 if tc is not None else math.inf
    rows = [{"label": label, "name": n, "agg": _agg(runs[n], tc), "est": _estimates(runs[n], tc, t3)}
            for label, n in HEADLINE]
    agg = {r["name"]: r["agg"] for r in rows}
    ea_imp, _ = _est_row(runs[IMPROVED], t3)
    imp = np.array(agg[IMPROVED]["rms_after"])
    ora = np.array(agg[ORACLE]["rms_after"])
    return {"tc": tc, "t3": t3, "rows": rows, "agg": agg,
            "g_worst": _nanmax([max(e[7], e[8]) for e in ea_imp]),
            "J8_worst": _nanmax(_col(ea_imp, 7)), "J9_worst": _nanmax(_col(ea_imp, 8)),
            "ratio_mean": imp.mean(0) / ora.mean(0), "ratio_worst": imp.max(0) / ora.max(0)}


def _measure_exciting(seeds, t_end):
    """The exciting identification phase (``si-exciting``): relative errors of Ĵ1..Ĵ9 at the
    phase's end (last 20 ms), over the task before the change and from 3 s after it; RMS per
    joint [rad] during the phase and after the change; resets; the worst Ĵ1..Ĵ3 and Ĵ8, Ĵ9
    errors over the task (both windows)."""
    ex = run_seeds(EXCITING, seeds, _task_t_end(EXCITING, t_end))
    sc_ex = load_scenario(EXCITING)
    t_id = sc_ex.reference.identification_phase
    tc_ex = _tc(ex)
    end_id = [estimate_errors(r, t_id - 0.02, t_id) for r in ex]
    task_before = [estimate_errors(r, t_id, tc_ex) for r in ex] if tc_ex else end_id
    task_after = [estimate_errors(r, tc_ex + 3.0) for r in ex] if tc_ex else end_id
    task = [np.maximum(b, a) for b, a in zip(task_before, task_after)]
    return {"t_id": t_id, "tc": tc_ex, "amplitude": sc_ex.reference.multisine_amplitude,
            "end_id": end_id, "task_before": task_before, "task_after": task_after,
            "rms_id": [rms_window(r, 0.0, t_id) for r in ex],
            "rms_after": [rms_window(r, tc_ex) for r in ex] if tc_ex else [np.full(2, np.nan)],
            "resets": _resets(ex, tc_ex),
            "in_worst": _nanmax(_inertia_worst(task)),
            "gr_worst": _nanmax([max(e[i] for i in GRAVITY) for e in task]),
            "end_in_worst": _nanmax(_inertia_worst(end_id))}


def _measure_bounds(seeds, t_end, tc):
    """Batch least-squares bound (:func:`batch_bound`) for the paper's and the improved SI:
    per scenario, per run, per window (warm-up to the change; from the detected reset plus the
    blanking to the end) the relative errors of the batch and the RLS estimates, as lists."""
    bounds = {}
    for n in (PAPER_SI, IMPROVED):
        sc = load_scenario(n)
        w0 = sc.controller.identification.warmup
        blank = sc.controller.identification.blanking if sc.controller.identification.detect else 0.0
        res_b = []
        for r in run_seeds(n, seeds, t_end):
            if tc is None:
                res_b.append(batch_bound(r, [(w0, math.inf)]))
                continue
            tr_ = r.t[(r.flags & int(Flag.COVARIANCE_RESET)) > 0]
            t_after = (tr_[tr_ >= tc][0] + blank) if np.any(tr_ >= tc) else tc + 0.5
            res_b.append(batch_bound(r, [(w0, tc), (t_after, math.inf)]))
        bounds[n] = [[{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in w.items()} for w in b]
                     for b in res_b]
    return bounds


def _measure_ablation(seeds, t_end, tc, t3):
    """The ablation (each option of ``ABLATION``, then the paper's SI): per variant the
    relative errors of Ĵ8, Ĵ9, Ĵ1..Ĵ3 from +3 s and Ĵ1..Ĵ3 before the change (per run), RMS
    after the change per joint [rad], resets and whether a limit cycle follows the change."""
    ab = []
    base = run_seeds(IMPROVED, seeds, t_end)
    for label, over in ABLATION + [("the paper's SI (fig8-pidac-si-vertical)", None)]:
        rs = base if not over and over is not None else (
            run_seeds(PAPER_SI, seeds, t_end) if over is None else run_seeds(IMPROVED, seeds, t_end, **over))
        a = _agg(rs, tc)
        ea, eb = _est_row(rs, t3, tc - 0.5 if tc else None, tc)
        ab.append({"label": label, "J8": _col(ea, 7), "J9": _col(ea, 8), "J123_after": _inertia_worst(ea),
                   "J123_before": _inertia_worst(eb) if eb else [math.nan], "rms_after": a["rms_after"],
                   "resets": _resets(rs, tc), "lc": [x["cycle"] for x in a["lc_after"]]})
    return ab


def measure_identification(*, seeds: int = 5, t_end: float | None = None) -> dict:
    """The measures of the identification study (:func:`identification_study` writes them):
    ``headline`` (:func:`_measure_headline`), ``exciting`` (:func:`_measure_exciting`),
    ``bounds`` (:func:`_measure_bounds`), ``feedforward`` (per controller of ``FEEDFORWARD``:
    label and the :func:`_agg` lists, RMS in rad) and ``ablation`` (:func:`_measure_ablation`)."""
    head = _measure_headline(seeds, t_end)
    tc = head["tc"]
    return {"seeds": seeds, "headline": head, "exciting": _measure_exciting(seeds, t_end),
            "bounds": _measure_bounds(seeds, t_end, tc),
            "feedforward": [(label, _agg(run_seeds(n, seeds, t_end, **over), tc)) for label, n, over in FEEDFORWARD],
            "ablation": _measure_ablation(seeds, t_end, tc, head["t3"])}


# ----------------------------------------------------------------------------- claim 4 (measures)

CLAIM4 = (NOMINAL, PAPER_SI, IMPROVED_MHAT, IMPROVED, ZERO)


def measure_claim4(*, seeds: int = 5, t_end: float | None = None) -> dict:
    """The measures of claim 4 (:func:`claim4_verdict` writes them): for PID-DAC, the paper's SI,
    the improved SI as M̂ and as configured, and M̂ = 0, the both-joint RMS [rad] (mean over
    seeds) over the whole run (``all``), after the change (``after``; ``worst_after``: worst
    seed) and in the first second (``first_s``); NaN after the change without one (``tc``)."""
    runs = {n: run_seeds(n, seeds, t_end) for n in CLAIM4}
    tc = _tc(runs[NOMINAL])

    def nr(n, t0=0.0, t1=math.inf):
        if t0 is None:
            return math.nan
        return float(np.mean([rms_norm(rms_window(r, t0, t1)) for r in runs[n]]))

    def worst(n, t0=0.0):
        if t0 is None:
            return math.nan
        return float(np.max([rms_norm(rms_window(r, t0)) for r in runs[n]]))

    return {"seeds": seeds, "tc": tc,
            "rms": {n: {"all": nr(n), "after": nr(n, tc), "first_s": nr(n, 0.0, 1.0), "worst_after": worst(n, tc)}
                    for n in CLAIM4}}


# ----------------------------------------------------------------------------- the studies (measure → write)

def mhat_study(*, seeds: int = 5, t_end: float | None = None, scales=DEFAULT_SCALES,
               edge_seeds: int = 20) -> dict:
    """The DAC with M̂ = s·M_true (true M, switched at the change) for each s in ``scales``,
    beside the paper's SI, the improved SI (its estimates as M̂; and as configured, with M
    nominal and gravity feedforward), the oracle (s = 1), the stale nominal M and M̂ = 0.

    Per row, over the seeds: RMS error after the change and before it (mean / worst, mrad,
    per joint), the mean M̂/M_true ratio after the change (trace at the logged θ2), and the
    limit cycles after the change (runs with one; the largest band RMS in mrad). At the edge
    (the true M, s = 1.05, the improved SI's M̂, the stale nominal M, M̂ = 0) the limit-cycle
    count is repeated over ``edge_seeds`` seeds (0: skip), since it is rare there.
    Measures: :func:`measure_mhat`; table and claim "4 (mechanism)":
    :func:`pidac.paper.studies_report.write_mhat`.
    """
    from .studies_report import write_mhat  # the report module imports this one
    return write_mhat(measure_mhat(seeds=seeds, t_end=t_end, scales=scales, edge_seeds=edge_seeds))


def identification_study(*, seeds: int = 5, t_end: float | None = None) -> dict:
    """Improved SI vs the paper's SI and the M choices, the identification targets, the exciting
    identification phase, the batch least-squares bound, gravity feedforward, the ablation and
    the claim-4 verdict. Measures: :func:`measure_identification`; tables and claims:
    :func:`pidac.paper.studies_report.write_identification`."""
    from .studies_report import write_identification
    data = measure_identification(seeds=seeds, t_end=t_end)
    # claim 4's mechanism claim is carried by mhat_study's result
    c4 = claim4_verdict(mhat_study(seeds=seeds, t_end=t_end), seeds=seeds, t_end=t_end, include_mechanism=False)
    return write_identification(data, c4)


def claim4_verdict(mhat: dict | None = None, ident: dict | None = None, *, seeds: int = 5,
                   t_end: float | None = None, include_mechanism: bool = True) -> dict:
    """The verdict on the paper's claim 4: PID-DAC against the paper's SI, the improved SI used
    as M̂ and the improved SI as configured (gravity feedforward), with the M̂ study's finding
    (``mhat``, computed here if not given; ``ident`` is accepted for symmetry and not needed).
    "Better" means a mean RMS (both joints) at least 5 % lower over the whole run and after the
    change; the numbers are given either way. Measures: :func:`measure_claim4`; table, verdict
    and claims: :func:`pidac.paper.studies_report.write_claim4`.

    :func:`identification_study` already includes this section and its claims (without the
    mechanism claim, which :func:`mhat_study` returns), so a report that shows both studies
    need not call it again."""
    from .studies_report import write_claim4
    mhat = mhat if mhat is not None else mhat_study(seeds=seeds, t_end=t_end)
    return write_claim4(measure_claim4(seeds=seeds, t_end=t_end), mhat, include_mechanism=include_mechanism)
