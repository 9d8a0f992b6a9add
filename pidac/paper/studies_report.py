"""The Markdown sections and the claims of the studies in :mod:`pidac.paper.studies`.

Pure functions of the measured data (``measure_mhat``, ``measure_identification``,
``measure_claim4`` there): no run is made here. Each ``write_*`` returns the dict its study
returns, with ``markdown`` (the tables for ``pidac reproduce``) and ``claims`` (a list of
``{claim, paper, measured, holds}``). Numbers come in SI units (rad, s) and are printed in
mrad (tracking errors) and % (relative estimate errors).
"""
from __future__ import annotations

import math

import numpy as np

from ..sim.metrics import rms_norm
from .study_runs import (
    IMPROVED,
    IMPROVED_MHAT,
    LC_THRESHOLD,
    NOMINAL,
    PAPER_SI,
    PERTURBATION,
    ZERO,
    _col,
)

__all__ = ["write_claim4", "write_identification", "write_mhat"]


# ----------------------------------------------------------------------------- formatting

def _mw(vals, scale=1e3, nd=2) -> str:
    """'mean / worst' of a list of numbers (worst = max), scaled; '—' if any is not finite."""
    a = np.asarray(vals, dtype=float) * scale
    if a.size == 0 or np.any(~np.isfinite(a)):
        return "—"
    return f"{a.mean():.{nd}f} / {a.max():.{nd}f}"


def _pct(vals, nd=1) -> str:
    """'mean / worst' of relative errors, in %."""
    return _mw(vals, scale=100.0, nd=nd)


def _joint(vals, j):
    """Joint ``j``'s entry of each per-run vector."""
    return [v[j] for v in vals]


def _rms_cells(a, *keys) -> str:
    """'mean / worst' RMS [mrad] of joints 1 and 2 for each of ``keys`` of an ``_agg`` dict, as cells."""
    return " | ".join(f"{_mw(_joint(a[k], 0))} | {_mw(_joint(a[k], 1))}" for k in keys)


def _lc_text(lcs) -> str:
    """Limit cycles of a run list: 'count/runs at f Hz (max band RMS in mrad)', n/a count."""
    n = sum(1 for x in lcs if x["cycle"])
    bad = sum(1 for x in lcs if x["cycle"] is None)
    top = max((x["band_rms"] for x in lcs if np.isfinite(x["band_rms"])), default=math.nan)
    freqs = [x["freq"] for x in lcs if x["cycle"]]
    f = f" at {np.mean(freqs):.1f} Hz" if freqs else ""
    s = f"{n}/{len(lcs)}{f} (max {top * 1e3:.2f})" if np.isfinite(top) else "—"
    return s + (f", {bad} n/a" if bad else "")


def _reset_text(rs) -> str:
    """Covariance resets of a run list (tuples of ``study_runs._resets``) in words."""
    at = [a for a, _, _ in rs]
    return (f"{sum(1 for a in at if a == 1)}/{len(rs)} once at the change; false alarms before: "
            f"{sum(b for _, b, _ in rs)}; later: {sum(c for _, _, c in rs)}")


def _met(value, limit):
    """True/False for value <= limit; None when the value could not be measured (NaN)."""
    v = float(np.max(value)) if np.size(value) else math.nan
    return None if not math.isfinite(v) else bool(v <= limit)


def _mark(ok) -> str:
    """A verdict cell: '—' (not measured), **yes**, **no**."""
    return '—' if ok is None else ('**yes**' if ok else '**no**')


# ----------------------------------------------------------------------------- M̂ study

def _mhat_findings(d) -> list:
    """The paragraphs under the M̂ table: the error before the change against s, the flat scan
    after it, the limit-cycle onset; the edge counts over ``edge_seeds`` seeds."""
    md = []
    s0, s1 = d["s0"], d["s1"]
    if d["clean_range"] is not None:
        if s0 is not None and s1 is not None:
            md.append(f"Before the change the error grows with s: RMS (both joints) from 0.5 s to the change "
                      f"{s0['before'] * 1e3:.2f} mrad at s = 0, {s1['before'] * 1e3:.2f} at s = 1 (the true M).")
        onset = d["onset"]
        md.append(f"After the change, without a limit cycle, the scan is flat: the RMS (both joints) varies by "
                  f"{d['flat_spread'] * 100:.1f} % over s ∈ [{d['clean_range'][0]:g}, "
                  f"{d['clean_range'][1]:g}]; the best is s = {d['best_scale']:g}. "
                  + (f"The first s with a limit cycle in some seed is {onset:g}." if onset is not None
                     else "No s tried gave a limit cycle.")
                  + " M̂ acts as acceleration feedback through the ESDS lag: more of it does not reduce the "
                    "error (it adds to it before the change), and near or above the true M it tips the loop "
                    "into the limit cycle. Which of the two states a run settles in depends on the start: "
                    "the seeds differ only by up to 1e-6 rad.")
        md.append("")
    if d["edge"]:
        md += [f"Limit cycles after the change over {d['edge_seeds']} seeds, at the edge: "
               + "; ".join(f"{e['label']} {e['cycles']}/{e['n']}" for e in d["edge"]) + ".", ""]
    return md


def _mhat_claims(d) -> list:
    """Claim "4 (mechanism)": the true M as M̂ gives at least 5 % lower RMS after the change
    than M̂ = 0 (needs s = 0 and s = 1 in the scan)."""
    s0, s1, edge = d["s0"], d["s1"], d["edge"]
    if s0 is None or s1 is None:
        return []
    r0, r1 = s0["after"], s1["after"]
    return [{
        "claim": "4 (mechanism)",
        "paper": "PID-DAC cannot compensate inertia errors; identifying M (M̂ in Eq. 1) fixes that (Sec. 3.2)",
        "measured": f"after-change RMS with M̂ = 0: {r0 * 1e3:.2f} mrad, with the true M: {r1 * 1e3:.2f} mrad "
                    f"(flat within {d['flat_spread'] * 100:.1f} % without limit cycle); before the change "
                    f"{s0['before'] * 1e3:.2f} vs {s1['before'] * 1e3:.2f}; limit cycle from s = "
                    f"{d['onset'] if d['onset'] is not None else '—'}"
                    + (f" ({d['seeds']} seeds); with the true M in {edge[0]['cycles']}/{edge[0]['n']} seeds"
                       if edge else ""),
        "holds": bool(r1 < 0.95 * r0)}]


def write_mhat(d: dict) -> dict:
    """Table "M̂ study: the DAC term with M̂ = s·M_true" (RMS in mrad, M̂/M ratio, limit cycles),
    its findings and claim "4 (mechanism)" from :func:`pidac.paper.studies.measure_mhat`'s data.
    Returns ``mhat_study``'s dict: rows, onset, edge, best_scale, flat_spread, markdown, claims."""
    table = []
    for row in d["rows"]:
        table.append(f"| {row['label']} | {_rms_cells(row, 'rms_after', 'rms_before')} | "
                     f"{row['mhat_ratio']:.2f} | {_lc_text(row['lc_after'])} | {_lc_text(row['lc_before'])}"
                     + (f"; {row['diverged']} diverged |" if row["diverged"] else " |"))
    md = ["## M̂ study: the DAC term with M̂ = s·M_true", "",
          f"PID-DAC (working variant), M̂ in Eq. 1 replaced by s times the plant's true M (rotor inertia "
          f"included; switched at the payload change), {d['seeds']} seeds, start perturbed by at most "
          f"{PERTURBATION:g} rad. RMS of θ_d − θ in mrad, *mean / worst* over seeds. M̂/M is the mean "
          "ratio trace(M̂)/trace(M_true) after the change (the loop gain of the acceleration feedback "
          "relative to the true M). *Limit cycle*: runs whose 3-8 Hz error band RMS over some 1 s "
          f"window exceeds {LC_THRESHOLD * 1e3:g} mrad (normal tracking: below 0.6); in brackets the "
          "largest band RMS seen, mrad.", "",
          "| M̂ | RMS after, joint 1 | joint 2 | RMS 0.5 s to change, joint 1 | joint 2 | M̂/M after | "
          "limit cycle after | before |", "|---|---|---|---|---|---|---|---|", *table, ""]
    md += _mhat_findings(d)
    return {"rows": d["rows"], "onset": d["onset"], "edge": d["edge"], "best_scale": d["best_scale"],
            "flat_spread": d["flat_spread"], "markdown": "\n".join(md), "claims": _mhat_claims(d)}


# ----------------------------------------------------------------------------- identification

def _headline_md(h, seeds) -> list:
    """Table "The paper's trajectory": RMS [mrad] after and before the change, limit cycles,
    estimate errors [%] and resets per controller."""
    rows = []
    for r in h["rows"]:
        a, e = r["agg"], r["est"]
        if e is not None:
            est = (f"{_pct(e['J8'])} | {_pct(e['J9'])} | {_pct(e['J123_after'])} | "
                   f"{_pct(e['J123_before']) if e['J123_before'] is not None else '—'} | "
                   f"{_reset_text(e['resets'])}")
        else:
            est = "— | — | — | — | —"
        rows.append(f"| {r['label']} (`{r['name']}`) | {_rms_cells(a, 'rms_after', 'rms_before')} | "
                    f"{_lc_text(a['lc_after'])} | {est} |")
    return ["### The paper's trajectory", "",
            f"{seeds} seeds, RMS of θ_d − θ in mrad (*mean / worst*); estimate errors in % (*mean / worst* over "
            "seeds of the worst over the window): Ĵ8, Ĵ9 and the worst of Ĵ1..Ĵ3 from 3 s after the payload "
            "change to the end; Ĵ1..Ĵ3 also over the 0.5 s before the change. Resets: covariance resets by "
            "the change detection.", "",
            "| controller | RMS after, j1 | j2 | RMS 0.5 s to change, j1 | j2 | limit cycle after | "
            "Ĵ8 from +3 s | Ĵ9 from +3 s | Ĵ1..Ĵ3 from +3 s | Ĵ1..Ĵ3 before | resets |",
            "|---|---|---|---|---|---|---|---|---|---|---|", *rows, ""]


def _targets(h, x) -> list:
    """The issue's targets as (target, measured, met): Ĵ8, Ĵ9 within 3 % and tracking within
    10 % of the oracle's on the paper's trajectory; Ĵ1..Ĵ3 within 10 %, Ĵ8, Ĵ9 within 3 % with
    the exciting phase; the batch bound (reported only)."""
    rm, rw = h["ratio_mean"], h["ratio_worst"]
    return [("fig8-pidac-si-improved: Ĵ8, Ĵ9 within 3 % of the truth from 3 s after the change",
             f"worst over seeds: Ĵ8 {h['J8_worst'] * 100:.2f} %, Ĵ9 {h['J9_worst'] * 100:.2f} %",
             _met(h["g_worst"], 0.03)),
            ("fig8-pidac-si-improved: tracking after the change within 10 % of pidac-oracle's",
             f"RMS after / oracle's, joint 1, 2: mean {rm[0]:.2f}, {rm[1]:.2f}; worst {rw[0]:.2f}, {rw[1]:.2f}",
             _met(np.concatenate([rm, rw]), 1.10)),
            ("si-exciting: Ĵ1..Ĵ3 within 10 % (over the task, except the 3 s after the change)",
             f"worst over seeds and Ĵ1..Ĵ3: {x['in_worst'] * 100:.2f} % (end of the phase: "
             f"{x['end_in_worst'] * 100:.2f} %)", _met(x["in_worst"], 0.10)),
            ("si-exciting: Ĵ8, Ĵ9 within 3 % (same windows)",
             f"worst over seeds: {x['gr_worst'] * 100:.2f} %", _met(x["gr_worst"], 0.03)),
            ("paper trajectory: Ĵ1..Ĵ3 error reached beside the batch least-squares bound (reported)",
             "see the bound table", None)]


def _exciting_md(x) -> list:
    """Table of the exciting phase (``si-exciting``): Ĵ1..Ĵ3, Ĵ8, Ĵ9 errors [%] per window; RMS [mrad]."""
    rows = [f"| {lab} | " + " | ".join(_pct(_col(errs, i), 2) for i in (0, 1, 2, 7, 8)) + " |"
            for lab, errs in (("end of the identification phase", x["end_id"]),
                              ("task, before the change", x["task_before"]),
                              ("task, from 3 s after the change", x["task_after"]))]
    tc = x["tc"]
    return ["### An identification phase with a persistently exciting reference (`si-exciting`)", "",
            f"{x['t_id']:g} s of a distinct multi-sine per joint (0.3-2.1 Hz, peak about "
            f"{x['amplitude']:g} rad) before the paper's task, the payload change 7.5 s "
            f"into the task (t = {tc if tc is not None else math.nan:g} s); the improved identification "
            "and use. Estimate errors in % (*mean / worst* over seeds of the worst over the window).", "",
            "| window | Ĵ1 | Ĵ2 | Ĵ3 | Ĵ8 | Ĵ9 |", "|---|---|---|---|---|---|", *rows, "",
            f"Tracking RMS during the multi-sine: joint 1 {_mw(_joint(x['rms_id'], 0))}, joint 2 "
            f"{_mw(_joint(x['rms_id'], 1))} mrad; after the change: joint 1 {_mw(_joint(x['rms_after'], 0))}, "
            f"joint 2 {_mw(_joint(x['rms_after'], 1))} mrad. Resets: {_reset_text(x['resets'])}.", ""]


def _bounds_md(bounds, tc) -> list:
    """Table of the RLS against the batch least-squares bound: Ĵ1..Ĵ3, Ĵ8, Ĵ9 errors [%] per window."""
    rows = []
    for label, n in (("paper SI", PAPER_SI), ("improved SI", IMPROVED)):
        for w, wlab in enumerate(("start to change", "after the change")):
            if tc is None and w == 1:
                continue
            rl = [b[w]["rls"] for b in bounds[n]]
            ba = [b[w]["batch"] for b in bounds[n]]
            rows.append(f"| {label} | {wlab} | " + " | ".join(
                f"{_pct(_col(rl, i))} ‖ {_pct(_col(ba, i))}" for i in (0, 1, 2, 7, 8)) + " |")
    return ["### Ĵ1..Ĵ3 on the paper's trajectory against the batch least-squares bound on the same data", "",
            "The run is replayed through the controller to recover the exact (Λ, τ) samples its RLS used "
            "(the replay reproduces every torque); batch least squares without prior over the same samples "
            "is the best any estimator of this regression can do with them. Cells: RLS at the window's end "
            "‖ batch, relative error in % (*mean / worst* over seeds). After the change the batch uses only "
            "post-change samples (from the detected reset plus the blanking) while the improved RLS also "
            "keeps what it knew before (its reset adds covariance only along ∂σ/∂m_p), so it can beat "
            "this 'bound' there.", "",
            "| identification | window | Ĵ1 | Ĵ2 | Ĵ3 | Ĵ8 | Ĵ9 |", "|---|---|---|---|---|---|---|", *rows, "",
            "On this trajectory the same slow sine drives both joints (θ̈1 = θ̈2): the inertial torque is "
            "a few 10 mN m beside about 1 N m of gravity, so J1..J3 are weakly determined even by the "
            "batch fit of clean, consistently filtered data; with the exciting phase above they come "
            "within about 1 %.", ""]


def _feedforward_md(ff) -> list:
    """Table "Identified gravity (and friction) as feedforward": RMS [mrad] whole run, before, after."""
    rows = [f"| {label} | {_rms_cells(a, 'rms_all', 'rms_before', 'rms_after')}"
            + (f"; {a['diverged']} diverged |" if a["diverged"] else " |") for label, a in ff]
    return ["### Identified gravity (and friction) as feedforward", "",
            "Feedforward = the gravity part of Λ(θ_d, θ̇_d, θ̈_d)·σ̂, [Ĵ8 cos θ_d1 + Ĵ9 cos(θ_d1 + θ_d2), "
            "Ĵ9 cos(θ_d1 + θ_d2)] (+ Ĵ4 θ̇_d + Ĵ5 sgn θ̇_d per joint with friction), from the improved "
            "identification. PID adds it to its output; PID-DAC adds it outside the DAC memory "
            "(τ = LPF[τ(k−1) − ff(k−1) + M(θ̈_d − θ̈_e)] + PID + ff), since the memory would otherwise "
            "integrate it and the PID cancel it. RMS in mrad (*mean / worst*).", "",
            "| controller | RMS whole run, j1 | j2 | 0.5 s to change, j1 | j2 | after change, j1 | j2 |",
            "|---|---|---|---|---|---|---|", *rows, ""]


def _ablation_md(ab, seeds) -> list:
    """Table of the ablation: Ĵ errors [%], RMS after the change [mrad], resets, limit cycles."""
    rows = []
    for v in ab:
        rs_ = v["resets"]
        rows.append(f"| {v['label']} | {_pct(v['J8'], 2)} | {_pct(v['J9'], 2)} | {_pct(v['J123_after'])} | "
                    f"{_pct(v['J123_before'])} | {_mw(_joint(v['rms_after'], 0))} | {_mw(_joint(v['rms_after'], 1))} | "
                    f"{sum(1 for x, _, _ in rs_ if x == 1)}/{len(rs_)}, {sum(b for _, b, _ in rs_)}, "
                    f"{sum(c for _, _, c in rs_)} | {sum(1 for c in v['lc'] if c)}/{len(v['lc'])} |")
    return ["### Ablation: each option of the improved identification off (or changed), one at a time", "",
            f"From `{IMPROVED}` (paper's trajectory), {seeds} seeds; *mean / worst* over seeds. Ĵ errors in % "
            "(worst over the window: Ĵ8, Ĵ9, Ĵ1..Ĵ3 from 3 s after the change; Ĵ1..Ĵ3 before: over the 0.5 s "
            "before it); RMS after the change in mrad; resets: runs with exactly one reset within 0.5 s of "
            "the change, false alarms before it, resets later; limit cycle after the change.", "",
            "| variant | Ĵ8 | Ĵ9 | Ĵ1..Ĵ3 after | Ĵ1..Ĵ3 before | RMS after, j1 | j2 | resets | limit cycle |",
            "|---|---|---|---|---|---|---|---|---|", *rows, ""]


def _ff_claim(ff) -> dict:
    """Claim: identified gravity feedforward brings vertical PID's whole-run RMS below 20 % of
    plain vertical PID's (both-joint RMS, mean over seeds)."""
    d = {label: a for label, a in ff}
    pid_v, pid_h, pid_ff = (np.mean([rms_norm(v) for v in d[k]["rms_all"]]) for k in
                            ("PID, vertical (Fig. 6)", "PID, horizontal (Fig. 5)",
                             "PID, vertical + identified gravity ff"))
    return {"claim": "identified gravity feedforward (PID)",
            "paper": "PID is limited by the gravity term in the vertical plane (Figs. 5-6)",
            "measured": f"whole-run RMS: PID vertical {pid_v * 1e3:.1f}, with identified gravity ff "
                        f"{pid_ff * 1e3:.1f}, horizontal {pid_h * 1e3:.1f} mrad",
            "holds": bool(pid_ff < 0.2 * pid_v)}


def write_identification(d: dict, c4: dict) -> dict:
    """The identification study's section from :func:`pidac.paper.studies.measure_identification`'s
    data and the claim-4 result ``c4`` (``claim4_verdict``): the targets table, the paper's
    trajectory, the exciting phase, the batch bound, gravity feedforward, the ablation, claim 4.
    Returns ``identification_study``'s dict: targets, ablation, bounds, exciting, agg, markdown, claims."""
    h, x, seeds = d["headline"], d["exciting"], d["seeds"]
    targets = _targets(h, x)
    tmd = ["### Targets of the improved identification", "", "| target | measured | met |", "|---|---|---|"]
    tmd += [f"| {t} | {m} | {_mark(ok)} |" for t, m, ok in targets]
    md = (["## Identification: what the data allow, where the estimates help", "", *tmd, ""]
          + _headline_md(h, seeds) + _exciting_md(x) + _bounds_md(d["bounds"], h["tc"])
          + _feedforward_md(d["feedforward"]) + _ablation_md(d["ablation"], seeds)
          + [c4["markdown"].replace("## Claim 4", "### Claim 4", 1)])
    claims = c4["claims"] + [_ff_claim(d["feedforward"])]
    agg = h["agg"]
    return {"targets": [{"target": t, "measured": m, "met": ok} for t, m, ok in targets],
            "ablation": d["ablation"], "bounds": d["bounds"],
            "exciting": {k: x[k] for k in ("end_id", "task_before", "task_after")},
            "agg": {n: {k: agg[n][k] for k in ("rms_after", "rms_before", "rms_all")} for n in agg},
            "markdown": "\n".join(md), "claims": claims}


# ----------------------------------------------------------------------------- claim 4

C4_VARIANTS = (("paper SI, as printed (M̂ in Eq. 1)", PAPER_SI),
               ("improved SI, estimates as M̂", IMPROVED_MHAT),
               ("improved SI as configured (gravity ff, M nominal)", IMPROVED))


def _claim4_rows(d):
    """Table rows and claims "4" per variant: both-joint RMS [mrad] and its ratio to PID-DAC's;
    *better* = ratios over the whole run and after the change both at most 0.95."""
    rms, base = d["rms"], d["rms"][NOMINAL]
    rows, claims = [], []
    for label, n in C4_VARIANTS:
        a, af, st, w = rms[n]["all"], rms[n]["after"], rms[n]["first_s"], rms[n]["worst_after"]
        ra, rf = a / base["all"], af / base["after"]
        holds = _met([ra, rf], 0.95)
        rows.append(f"| {label} | {a * 1e3:.2f} ({ra:.2f}x) | {af * 1e3:.2f} / {w * 1e3:.2f} "
                    f"({rf:.2f}x) | {st * 1e3:.2f} | **{'—' if holds is None else ('yes' if holds else 'no')}** |")
        claims.append({"claim": "4", "variant": label,
                       "paper": "PID-DAC with online identification is better than PID-DAC, also after the change (Figs. 7-8)",
                       "measured": f"mean RMS whole run {a * 1e3:.2f} vs PID-DAC {base['all'] * 1e3:.2f} mrad ({ra:.2f}x); "
                                   f"after the change {af * 1e3:.2f} vs {base['after'] * 1e3:.2f} ({rf:.2f}x)",
                       "holds": holds})
    return rows, claims


def _claim4_verdict_text(claims, mech) -> str:
    """The verdict paragraph on claim 4, with the M̂ study's mechanism claim if given."""
    paper_holds, mhat_holds, ff_holds = (c["holds"] for c in claims)
    verdict = ("**Verdict.** As the paper states it — identifying M and using it as M̂ in Eq. 1 makes "
               f"PID-DAC better — claim 4 **does not hold** here: the paper's SI is "
               f"{'better' if paper_holds else 'not better'} and the improved identification used as M̂ is "
               f"{'better' if mhat_holds else 'not better'} than PID-DAC")
    if mech is not None:
        verdict += (f"; the M̂ study shows why: {mech['measured']}. A correct M̂ is the limit-cycle edge, "
                    "not an improvement")
    verdict += (". What the paper's SI gains over the whole run comes from its M̂ collapsing to about 0 "
                "(Ĵ1..Ĵ3 never converge; the projected M̂ is a few % of M), which PID-DAC with M̂ = 0 and no "
                "identification reproduces (row above). The identification does help through another use: its "
                f"gravity estimates as feedforward make PID-DAC {'better' if ff_holds else 'not better'} "
                f"({claims[2]['measured']}).")
    return verdict


def write_claim4(d: dict, mhat: dict, *, include_mechanism: bool = True) -> dict:
    """Table "Claim 4: PID-DAC with online identification against PID-DAC" (RMS in mrad and
    ratios), the verdict and claims "4" from :func:`pidac.paper.studies.measure_claim4`'s data;
    the mechanism claim of ``mhat`` (``mhat_study``'s result) is quoted and, with
    ``include_mechanism``, appended. Returns ``claim4_verdict``'s dict: markdown, claims, holds."""
    rms, tc = d["rms"], d["tc"]
    base, z = rms[NOMINAL], rms[ZERO]
    rows, claims = _claim4_rows(d)
    mech = next((c for c in mhat.get("claims", []) if c["claim"] == "4 (mechanism)"), None)
    md = ["## Claim 4: PID-DAC with online identification against PID-DAC", "",
          f"Working variant, {d['seeds']} seeds; RMS = sqrt(mean of the joints' squared RMS), mrad, mean over seeds "
          f"(ratio to PID-DAC {base['all'] * 1e3:.2f} whole run, {base['after'] * 1e3:.2f} after the change); after the "
          "change also the worst seed; first second (start-up with the initial estimate). *Better* = at least "
          "5 % lower mean RMS over the whole run and after the change.", "",
          "| controller | RMS whole run | RMS after change, mean / worst | RMS first 1 s | better |",
          "|---|---|---|---|---|",
          f"| PID-DAC (Fig. 7, nominal M) | {base['all'] * 1e3:.2f} | {base['after'] * 1e3:.2f} / "
          f"{base['worst_after'] * 1e3:.2f} | {base['first_s'] * 1e3:.2f} | — |", *rows,
          f"| for context: PID-DAC with M̂ = 0, no identification | {z['all'] * 1e3:.2f} ({z['all'] / base['all']:.2f}x) | "
          f"{z['after'] * 1e3:.2f} / {z['worst_after'] * 1e3:.2f} ({z['after'] / base['after']:.2f}x) | "
          f"{z['first_s'] * 1e3:.2f} | — |", ""]
    holds = {"paper_si": claims[0]["holds"], "improved_mhat": claims[1]["holds"], "improved_ff": claims[2]["holds"]}
    if tc is None:
        md += ["No payload change within the runs (t_end too short): no verdict on claim 4.", ""]
        return {"markdown": "\n".join(md), "claims": claims, "holds": holds}
    md += [_claim4_verdict_text(claims, mech), ""]
    if mech is not None and include_mechanism:
        claims.append(mech)
    return {"markdown": "\n".join(md), "claims": claims, "holds": holds}
