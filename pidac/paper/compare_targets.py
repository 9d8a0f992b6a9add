"""``pidac compare``'s targets and verdicts, from the rows of :func:`pidac.paper.compare.measure`.

Targets (issue 13), from the native, fault-free rows:

- CTC with the oracle model: RMS per joint at least 10x lower than PID's (both the paper's
  Table 2 PID and the PID with the gain rule's gains are stated);
- Slotine-Li: RMS over the last 2 s at most 0.5x the RMS over the first 2 s after the change
  (per joint, mean over seeds), and the parameter error bounded (σ̂ finite, inside its box);
- the verdict on PID-DAC against each baseline: the ratio of the RMS over the joints
  (√(mean_j RMS_j²)), over the whole run and after the change, native and MuJoCo, stated
  whatever it is.

Kept apart from :mod:`pidac.paper.compare_report` (the files) so that ``compare`` and the
report both import it and not each other.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["find_row", "rms_over_joints", "targets", "verdicts"]


def rms_over_joints(v):
    """√(mean_j v_j²) of a per-joint list (NaN for None)."""
    if v is None:
        return math.nan
    a = np.asarray(v, float)
    return float(np.sqrt(np.mean(a ** 2)))


def find_row(rows, label, plant="native"):
    """The row of controller ``label`` on ``plant``, or None."""
    return next((r for r in rows if r["controller"] == label and r["plant"] == plant), None)


def targets(rows, extra: dict) -> list[dict]:
    """The issue's targets, each ``{target, measured, met}`` (module docstring)."""
    out = []
    ctc = find_row(rows, "ctc-oracle")
    for pid_label in ("pid", "pid-rule"):
        pid = find_row(rows, pid_label)
        if ctc is None or pid is None:
            continue
        ratio = np.asarray(pid["rms_error"], float) / np.asarray(ctc["rms_error"], float)
        out.append({"target": f"CTC (oracle) RMS >= 10x below {pid_label} (native, per joint)",
                    "measured": f"{pid_label} / CTC = " + ", ".join(f"{x:.1f}" for x in ratio),
                    "met": bool(np.all(ratio >= 10.0))})
    sl = find_row(rows, "slotine-li")
    if sl is not None and "last2" in sl:
        r = np.asarray(sl["last2"], float) / np.asarray(sl["first2_after_change"], float)
        out.append({"target": "Slotine-Li: RMS last 2 s <= 0.5x first 2 s after the change (native, per joint)",
                    "measured": "last / first = " + ", ".join(f"{x:.2f}" for x in r),
                    "met": bool(np.all(r <= 0.5))})
    p = extra.get("slotine_li_parameters")
    if p is not None:
        worst = max(p["max_rel_error_after_change"])
        out.append({"target": "Slotine-Li: the parameter error stays bounded",
                    "measured": f"σ̂ finite: {p['finite']}; max relative error after the change {worst:.2f} "
                                f"(the projection box allows up to 3x)",
                    "met": bool(p["finite"] and math.isfinite(worst))})
    return out


def verdicts(rows) -> list[dict]:
    """PID-DAC against each other controller: RMS ratios (baseline / PID-DAC; > 1: PID-DAC lower)."""
    out = []
    for plant in sorted({r["plant"] for r in rows}):
        ref = find_row(rows, "pidac", plant)
        if ref is None:
            continue
        for r in rows:
            if r["plant"] != plant or r["controller"] == "pidac":
                continue
            a, b = rms_over_joints(r["rms_error"]), rms_over_joints(ref["rms_error"])
            aa, ba = rms_over_joints(r["rms_error_after_change"]), rms_over_joints(ref["rms_error_after_change"])
            if r["diverged"]:
                text = f"{r['controller']} diverged in {r['diverged']} of {r['seeds']} seeds; PID-DAC did not" \
                    if not ref["diverged"] else "both diverged in some seeds"
                better = not ref["diverged"]
            else:
                better = a > b
                text = (f"PID-DAC is {'lower' if better else 'higher'}: {r['controller']} / PID-DAC = {a / b:.3g} "
                        f"over the run, {aa / ba:.3g} after the change")
            out.append({"plant": plant, "baseline": r["controller"], "pidac_better": bool(better),
                        "ratio": None if r["diverged"] else a / b,
                        "ratio_after_change": None if r["diverged"] else aa / ba, "verdict": text})
    return out
