"""``pidac compare``'s output: targets, verdicts, ``compare.md``, ``compare.json`` and two figures.

Targets and verdicts: :mod:`pidac.paper.compare_targets` (names kept here too).

Files (written into a temporary folder moved into place, :func:`pidac.sim.output.atomic_dir`):
``compare.md`` (the tables, targets and verdicts), ``compare.json`` (the rows, targets,
verdicts), ``error.png`` (|e| against time, seed 0, native, all controllers, one panel per
joint, laid out and paged as :func:`pidac.sim.plots.joint_layout`) and ``bars.png`` (the headline
numbers per controller).
"""
from __future__ import annotations

import argparse
import json
import math

import numpy as np

from .compare_targets import rms_over_joints, find_row, targets, verdicts

__all__ = ["add_parser", "error_figures", "markdown", "run", "targets", "verdicts", "write"]

REQUIRED = ("controller", "plant", "robot", "diverged", "rms_error", "rms_error_after_change", "max_error",
            "torque_rms", "torque_hf_rms", "step_us")


def _mrad(v) -> str:
    if v is None:
        return "—"
    a = np.asarray(v, float)
    return " / ".join("—" if not math.isfinite(x) else f"{x * 1e3:.3g}" for x in a)


def _num(v, fmt="{:.3g}") -> str:
    if v is None:
        return "—"
    a = np.atleast_1d(np.asarray(v, float))
    return " / ".join("—" if not math.isfinite(x) else fmt.format(x) for x in a)


def markdown(data: dict) -> str:
    """The comparison as Markdown: the table of every controller and plant, the targets and the verdict."""
    rows = data["rows"]
    md = [f"# PID-DAC among its peers ({data['robot']} arm)", "",
          (f"{data['seeds']} seeds, plants: {', '.join(data['plants'])}; errors in mrad per joint (joint 1 first), "
           "mean over seeds (max: the max over seeds); — = diverged. Gains of the baselines by the one rule "
           "(pidac.control.laws.gains)."), "",
          ("| controller | plant | diverged | RMS | RMS before change | RMS after change | max | max after | "
           "τ RMS [N m] | τ >20 Hz RMS [N m] | step [µs] | step, Python [µs] | loop [µs/sample] | limit cycles | "
           "worst fault (RMS, mrad) |"),
          "|" + "---|" * 15]
    for r in rows:
        wf = "—" if r["worst_fault_rms_error"] is None else f"{r['worst_fault_rms_error'] * 1e3:.3g}"
        md.append(f"| {r['controller']} | {r['plant']} | {r['diverged']}/{r['seeds']} | {_mrad(r['rms_error'])} | "
                  f"{_mrad(r.get('rms_error_before_change'))} | {_mrad(r['rms_error_after_change'])} | "
                  f"{_mrad(r['max_error'])} | {_mrad(r.get('max_error_after_change'))} | {_num(r['torque_rms'])} | "
                  f"{_num(r['torque_hf_rms'])} | {_num(r['step_us'], '{:.1f}')} | "
                  f"{_num(r['step_us_python'], '{:.1f}')} | {_num(r['loop_us'], '{:.1f}')} | {r['limit_cycles']} | "
                  f"{r['worst_fault']}: {wf} ({r['fault_diverged']} diverged) |")
    md += ["", "## Targets", "", "| target | measured | met |", "|---|---|---|"]
    md += [f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else 'no'} |" for t in data["targets"]]
    md += ["", "## Verdict: PID-DAC against each controller", ""]
    md += [f"- {v['plant']}, {v['baseline']}: {v['verdict']}" for v in data["verdicts"]]
    md += ["", ("Compute: step = the controller's step(q, t) from Python on recorded angles (the compiled "
                "kernel for PID / PID-DAC on the paper arm); step, Python = PID / PID-DAC composed from Python; "
                "loop = a whole pidac.simulate run over its samples (compiled loop for PID / PID-DAC on the "
                "native plant), plant included. Timings depend on the machine and its load."), ""]
    return "\n".join(md)


def _clean(x):
    """NaN / inf → None, arrays → lists (strict JSON)."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def error_figures(series: dict) -> list:
    """|e_j| against time of every controller in ``series`` (label -> {t, error}), a panel per
    joint, laid out and paged by :func:`pidac.sim.plots.joint_layout`; matplotlib Figures."""
    from matplotlib.figure import Figure

    from ..sim.plots import joint_layout
    n = next(iter(series.values()))["error"].shape[1] if series else 0
    pp, nr, nc = joint_layout(n)
    figs = []
    for k, page in enumerate(pp):
        fig = Figure(figsize=(10 * nc, 3 * nr))
        axes = fig.subplots(nr, nc, sharex=True, squeeze=False).ravel()
        for label, s in series.items():
            for ax, j in zip(axes, page):
                ax.semilogy(s["t"], np.abs(s["error"][:, j]) + 1e-7, lw=0.7, label=label)
        for ax, j in zip(axes, page):
            ax.set_ylabel(f"|e{j + 1}| [rad]")
            ax.grid(True, which="both", alpha=0.3)
        for ax in axes[len(page):]:
            ax.set_visible(False)
        for ax in axes[max(0, len(page) - nc):len(page)]:
            ax.set_xlabel("t [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
        if series:
            axes[0].legend(fontsize=7, ncol=4)
        fig.suptitle("tracking error, seed 0, native plant" + (f", page {k + 1} of {len(pp)}" if len(pp) > 1 else ""))
        fig.tight_layout()
        figs.append(fig)
    return figs


def _figures(data: dict, folder) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..sim.plots import page_paths
    figs = error_figures(data["series"])
    for fig, path in zip(figs, page_paths(folder / "error.png", len(figs))):
        fig.savefig(path, dpi=110)
    rows = data["rows"]
    labels = list(dict.fromkeys(r["controller"] for r in rows))
    heads = (("rms_error", "RMS [rad]"), ("rms_error_after_change", "RMS after change [rad]"),
             ("torque_hf_rms", "τ >20 Hz RMS [N m]"), ("worst_fault_rms_error", "worst fault RMS [rad]"))
    fig, axes = plt.subplots(2, 2, figsize=(12, 7))
    w = 0.8 / len(data["plants"])
    for ax, (key, title) in zip(axes.ravel(), heads):
        for i, plant in enumerate(data["plants"]):
            vals = [rms_over_joints((find_row(rows, c, plant) or {}).get(key)) for c in labels]
            vals = [v if math.isfinite(v) and v > 0 else np.nan for v in vals]
            ax.bar(np.arange(len(labels)) + i * w, vals, w, label=plant)
        ax.set_yscale("log")
        ax.set_title(title + " (RMS over the joints; missing = diverged)", fontsize=9)
        ax.set_xticks(np.arange(len(labels)) + w * (len(data["plants"]) - 1) / 2, labels, rotation=45,
                      ha="right", fontsize=8)
    axes[0, 0].legend()
    fig.tight_layout()
    fig.savefig(folder / "bars.png", dpi=110)
    plt.close(fig)


def write(data: dict, out) -> None:
    """compare.md, compare.json, error.png and bars.png into ``out`` (all or nothing)."""
    from ..sim.output import atomic_dir
    js = _clean({k: v for k, v in data.items() if k != "series"})
    with atomic_dir(out) as tmp:
        (tmp / "compare.md").write_text(markdown(data))
        (tmp / "compare.json").write_text(json.dumps(js, indent=1, allow_nan=False))
        _figures(data, tmp)


def _seeds(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds must be a whole number, got {s!r}") from None
    if not 1 <= v <= 100:
        raise argparse.ArgumentTypeError(f"--seeds must be in [1, 100], got {v}")
    return v


def _t_end(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--t-end must be a number of seconds, got {s!r}") from None
    if not (math.isfinite(v) and 0 < v <= 3600):
        raise argparse.ArgumentTypeError(f"--t-end must be in (0, 3600] s, got {s!r}")
    return v


def add_parser(sub) -> None:
    """Register ``compare`` on the ``pidac`` sub-command parser ``sub``."""
    c = sub.add_parser("compare", help="PID, PID-DAC, PID-DAC+SI and the baselines (CTC, PD+g, TDC, INDI, "
                                       "Slotine-Li) on one task: tables, JSON, figures")
    c.add_argument("--robot", default="paper", choices=("paper", "ur5", "panda"))
    c.add_argument("--out", required=True, metavar="DIR", help="folder for compare.md, compare.json, figures")
    c.add_argument("--seeds", type=_seeds, default=5)
    c.add_argument("--t-end", type=_t_end, default=None, help="run length [s] (default: the scenarios')")
    c.add_argument("--no-mujoco", action="store_true", help="the native plant only")
    c.add_argument("--workers", type=_seeds, default=None, help="processes (default: the cores available)")


def run(a) -> int:
    """Run the parsed ``compare`` command; bad input raises CompareError (CLI: one line, exit 2)."""
    from ..sim.output import check_writable
    from .compare import measure
    check_writable(a.out)
    data = measure(a.robot, seeds=a.seeds, t_end=a.t_end, mujoco=not a.no_mujoco, workers=a.workers)
    write(data, a.out)
    print(f"pidac compare: {len(data['rows'])} rows -> {a.out}/compare.md, compare.json, error.png, bars.png")
    for t in data["targets"]:
        print(f"  {'met' if t['met'] else 'NOT met'}: {t['target']}: {t['measured']}")
    return 0
