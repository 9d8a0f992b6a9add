"""Tuned designs checked by simulation: the fault table over several seeds, and the tracking.

For each scenario: every fault of :data:`pidac.paper.fault_table.FAULTS` applied with
:func:`pidac.paper.fault_table.fault_scenario`, each over ``seeds`` runs (random faults by
``simulation.seed``; the others with the start perturbed by up to 1e-6 rad, seed by seed).
*Bound kept*: no run diverged and the worst max |θ_d − θ| of every joint ≤ BOUND_FACTOR (2) ×
the no-fault run's (seed 0), as the fault table defines it. Beside it, the analysis's
prediction where it has one: the loop's verdict with one sample of delay and with the payload
dropped, and the frozen encoder in the linear loop (:func:`.lin_faults.freeze_check`).
Tracking: RMS after the payload change without faults, worst of the seeds, against the
baseline scenario's (seed 0). Angles in rad (shown in mrad).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["fault_check", "tuned_section"]


def fault_check(sc, seeds: int = 5, t_end: float = 15.0) -> dict:
    """Rows per fault: worst max error per joint, runs diverged, bound, kept."""
    from ..paper.fault_table import BOUND_FACTOR, FAULTS, fault_scenario
    from ..sim.simulate import simulate
    ref = simulate(fault_scenario(sc, "none", t_end)).summary()
    bound = [BOUND_FACTOR * v for v in ref["max_error"]]
    rows = []
    for f in FAULTS:
        s = fault_scenario(sc, f.name, t_end)
        rnd = s.faults.any_random()
        worst, div, rms_after = [0.0] * len(bound), 0, []
        for k in range(seeds):
            run = s.with_(simulation={"seed": k} if rnd else {"seed": k, "initial_perturbation": 1e-6})
            r = simulate(run).summary()
            if r["diverged"]:
                div += 1
                continue
            worst = [max(a, b) for a, b in zip(worst, r["max_error"])]
            if r["rms_error_after_change"] is not None:
                rms_after.append(r["rms_error_after_change"])
        kept = div == 0 and all(w <= b for w, b in zip(worst, bound))
        rows.append({"fault": f.name, "diverged": div, "runs": seeds, "max_error": worst, "bound": bound,
                     "kept": bool(kept), "rms_after_worst": (np.max(rms_after, axis=0).tolist() if rms_after else None)})
    return {"reference": ref, "rows": rows}


def _predictions(sc) -> dict:
    from .access import loop_spec
    from .analyze import analyze
    from .lin_faults import freeze_check
    t_f = min(5.0, 0.4 * sc.simulation.t_end)
    fz = freeze_check(loop_spec(sc), t0=t_f, duration=0.1)
    return {"delay-1": analyze(sc, delay=1, quasi_linear=False).stable,
            "payload-dropped": analyze(sc, payload=0.0, quasi_linear=False).stable,
            "frozen-0.1s": fz}


_KEYS = ("kp", "ki", "kd", "lpf_cutoff_hz", "esds_ur2", "esds_s", "esds_phi", "esds_method")


def _params_table(sc, name) -> list[str]:
    """The tuned controller keys beside the printed scenario's (the paper's Table 2)."""
    from ..sim.scenario import load_scenario
    printed = sc.name.replace("-tuned", "-printed")
    try:
        base = load_scenario(printed)
    except ValueError:
        return []
    rows = [f"| `{k}` | {_v(getattr(base.controller, k))} | {_v(getattr(sc.controller, k))} |" for k in _KEYS]
    return [f"| key | `{printed}` (Table 2) | tuned |", "|---|---|---|", *rows]


def _v(x) -> str:
    if isinstance(x, (tuple, list)):
        return ", ".join(f"{v:.4g}" for v in x)
    return f"{x:.4g}" if isinstance(x, float) else str(x)


def _mrad(v) -> str:
    return "/".join("—" if not math.isfinite(x) else f"{x * 1e3:.1f}" for x in v)


def tuned_section(names, baseline: str = "fig7-pidac-vertical", seeds: int = 5) -> dict:
    """The Markdown section and its rows for the tuned scenarios ``names`` (built-in names or
    TOML paths) against ``baseline``'s RMS after the change (module docstring)."""
    from ..sim.batch import blas_threads_limited
    from ..sim.scenario import load_scenario
    from ..sim.simulate import simulate
    base = simulate(baseline).summary()["rms_error_after_change"]
    md = ["## Tuned designs against the fault table", "",
          f"Each fault over {seeds} runs; *bound kept* as the fault table (no divergence, max |e| ≤ 2 × the "
          f"no-fault run's); errors in mrad, joint 1/2. Tracking target: RMS after the change ≤ 1.5 × "
          f"`{baseline}`'s {_mrad(base)} mrad.", ""]
    out = {}
    for name in names:
        sc = load_scenario(name)
        with blas_threads_limited(1):
            pred = _predictions(sc)
        chk = fault_check(sc, seeds)
        none = next(r for r in chk["rows"] if r["fault"] == "none")
        ratio = [a / b for a, b in zip(none["rms_after_worst"], base)] if none["rms_after_worst"] else [math.nan] * 2
        kept = [r["fault"] for r in chk["rows"] if r["kept"] and r["fault"] != "none"]
        lost = [r["fault"] for r in chk["rows"] if not r["kept"]]
        md += [f"### `{sc.name}`", "", *_params_table(sc, name), "", f"RMS after the change without faults, worst of {seeds} seeds: "
               f"{_mrad(none['rms_after_worst'] or [math.nan] * 2)} mrad = {ratio[0]:.2f}x / {ratio[1]:.2f}x "
               f"the baseline (target ≤ 1.5x: {'met' if max(ratio) <= 1.5 else 'not met'}).", "",
               "| fault | runs diverged | worst max e1/e2 | bound | kept | predicted |", "|---|---|---|---|---|---|"]
        for r in chk["rows"]:
            p = pred.get(r["fault"])
            if isinstance(p, dict):
                p = (("linear (no identification or feedforward in it): " if sc.controller.identification.enabled
                      else "linear: ") + f"max {_mrad(p['max_error_frozen'])} vs bound {_mrad(p['bound'])}, thaw jump "
                     f"{_mrad(p['thaw_jump'])} (glitch threshold 200)")
            elif p is not None:
                p = "stable" if p else "diverges"
            md.append(f"| {r['fault']} | {r['diverged']}/{r['runs']} | {_mrad(r['max_error'])} | {_mrad(r['bound'])} | "
                      f"{'yes' if r['kept'] else '**no**'} | {p or '—'} |")
        md += ["", f"Kept under: {', '.join(kept) or '—'}. Not kept: {', '.join(lost) or '—'}.", ""]
        out[sc.name] = {"rows": chk["rows"], "ratio": ratio, "predictions": pred}
    return {"markdown": "\n".join(md), "results": out}
