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

The runs and the per-run measures (limit cycle, estimate errors, M̂ ratio, replay, batch
bound) are in :mod:`pidac.paper.study_runs` and re-exported here.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.flags import Flag
from ..sim.metrics import rms_norm, rms_window
from ..sim.scenario import load_scenario
from .studies_report import write_claim4, write_identification, write_mhat
from .study_runs import (  # noqa: F401  (the runs, constants and per-run measures, re-exported)
    _ID, ABLATION, DEFAULT_SCALES, EXCITING, GRAVITY, IMPROVED, IMPROVED_MHAT, INERTIA, J_NAMES, LC_BAND,
    LC_THRESHOLD, LC_WINDOW, NOMINAL, ORACLE, PAPER_SI, PERTURBATION, PID_FF, PID_H, PID_V, SCALED, ZERO,
    _agg, _col, _est_row, _inertia_worst, _mhat_ratio, _nanmax, _norm_mean, _resets, _task_t_end, _tc,
    _truth, batch_bound, estimate_errors, identification_data, limit_cycle, run_seeds)

__all__ = ["ABLATION", "DEFAULT_SCALES", "LC_BAND", "LC_THRESHOLD", "LC_WINDOW", "batch_bound",
           "claim4_verdict", "estimate_errors", "identification_data", "identification_study",
           "limit_cycle", "measure_claim4", "measure_identification", "measure_mhat", "mhat_study",
           "run_seeds"]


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
    return write_mhat(measure_mhat(seeds=seeds, t_end=t_end, scales=scales, edge_seeds=edge_seeds))


def identification_study(*, seeds: int = 5, t_end: float | None = None) -> dict:
    """Improved SI vs the paper's SI and the M choices, the identification targets, the exciting
    identification phase, the batch least-squares bound, gravity feedforward, the ablation and
    the claim-4 verdict. Measures: :func:`measure_identification`; tables and claims:
    :func:`pidac.paper.studies_report.write_identification`."""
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
    mhat = mhat if mhat is not None else mhat_study(seeds=seeds, t_end=t_end)
    return write_claim4(measure_claim4(seeds=seeds, t_end=t_end), mhat, include_mechanism=include_mechanism)
