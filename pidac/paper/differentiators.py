"""The differentiators in the closed loop: each in place of the ESDS, on the paper's task and
under the fault table (a section of ``pidac reproduce``'s report).

For the working PID-DAC scenario (Table 2 gains) and the tuned design of the printed arm, every
``controller.differentiator`` (the ESDS twice, Levant's implicit second-order differentiator,
a backward difference with a second-order low-pass, a constant-acceleration Kalman filter; the
linear ones matched to the ESDS's phase at 5 Hz) is run without faults and under every fault
of :mod:`pidac.paper.fault_table`; the open-loop comparison (noise, lag) is
:func:`pidac.analysis.differentiator_section`.
"""
from __future__ import annotations

from ..sim.scenario import load_scenario
from .fault_table import fault_rows

__all__ = ["closed_loop_rows", "closed_loop_section", "BASES", "KINDS"]

BASES = ("fig7-pidac-vertical", "fig7-pidac-vertical-tuned")
KINDS = ("esds", "levant", "backward-difference", "kalman")


def closed_loop_rows(t_end: float | None = None, seeds: int = 3) -> list[dict]:
    """Per (base scenario, differentiator): the no-fault run's divergence and RMS after the change
    [rad, per joint], and how many faults of the table keep the bound."""
    t_end = 15.0 if t_end is None else t_end
    out = []
    for base in BASES:
        for kind in KINDS:
            sc = load_scenario(base).with_(controller={"differentiator": kind})
            rows = fault_rows(t_end=t_end, seeds=seeds, scenarios={kind: sc})
            none = next(r for r in rows if r["fault"] == "none")
            faults = [r for r in rows if r["fault"] != "none"]
            out.append({"base": base, "differentiator": kind, "diverged": none["diverged"] > 0,
                        "rms_error": none["rms_error"],
                        "kept": sum(1 for r in faults if r["bound_kept"]), "faults": len(faults),
                        "lost": [r["fault"] for r in faults if not r["bound_kept"]]})
    return out


def closed_loop_section(t_end: float | None = None, seeds: int = 3) -> dict:
    """{"markdown", "rows"}: the table of :func:`closed_loop_rows`."""
    rows = closed_loop_rows(t_end, seeds)
    md = ["## Differentiators in the closed loop", "",
          f"Each differentiator in place of the ESDS (`controller.differentiator`), everything else as in "
          f"the scenario; runs of {15.0 if t_end is None else t_end:g} s, random faults worst of {seeds} seeds. "
          "RMS over the whole run, mrad; *faults kept*: faults of the fault table under which the "
          "bound is kept.", "",
          "| scenario | differentiator | diverged | RMS e1/e2 [mrad] | faults kept | faults lost |",
          "|---|---|---|---|---|---|"]
    for r in rows:
        rms = "—" if r["diverged"] else "/".join(f"{v * 1e3:.2f}" for v in r["rms_error"])
        md.append(f"| {r['base']} | {r['differentiator']} | {'**yes**' if r['diverged'] else 'no'} | {rms} | "
                  f"{r['kept']}/{r['faults']} | {', '.join(r['lost']) or '—'} |")
    for base in BASES:
        div = [r["differentiator"] for r in rows if r["base"] == base and r["diverged"]]
        md.append(f"- {base}: " + (f"diverges with {', '.join(div)}." if div else "no differentiator diverges."))
    md += ["", "The linear differentiators were matched to the ESDS only in their phase at 5 Hz "
           "(`pidac.analysis.differentiators`); the sampled loop's margin with each is what "
           "`pidac analyze` does not model yet (it assumes the ESDS).", ""]
    return {"markdown": "\n".join(md), "rows": rows}
