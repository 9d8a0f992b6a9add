"""Section 6 of ``pidac reproduce``: the experiment of Figs. 9-11 on MuJoCo, one run per
controller (each a part of the report's pool, :mod:`pidac.paper.parallel`), then its table,
overlay figure and claim."""
from __future__ import annotations

import math

import numpy as np

from ..sim.metrics import rms_window
from ..sim.output import write_run
from ..sim.simulate import simulate
from .fmt import mrad

__all__ = ["EXPERIMENT"]

EXPERIMENT = ["fig9-exp-pid", "fig10-exp-pidac", "fig11-exp-pidac-si"]


_mrad = mrad


def _status(res) -> str:
    return f"diverged at {res.t_diverged:.3f} s" if res.diverged else "stable"


def _experiment_available() -> str | None:
    """None if the MuJoCo experiment can run, else the report's reason why not."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return "MuJoCo is not installed: skipped."
    from ..sim.scenario import builtin_names
    if not all(n in builtin_names() for n in EXPERIMENT):
        return "Experiment scenarios not available."
    return None


def _experiment_run(tmp, name, t_end, progress):
    """One run of the experiment, written to ``tmp/name``; returns its result."""
    progress(f"run {name} (MuJoCo)")
    r = simulate(name, t_end=t_end)
    write_run(r, tmp / name)
    return r


def _section_experiment(tmp, res):
    """The experiment's section from its runs ``res`` (in :data:`EXPERIMENT` order)."""
    from ..sim.plots import plot_overlay
    plot_overlay(res, [f"{r.scenario} ({r.meta['controller']})" for r in res], tmp / "experiment-joint2.png", joint=1,
                 title="MuJoCo arm, vertical plane, joint 2 (Figs. 9-11)")
    tc = res[0].t_change
    rows = []
    for r in res:
        a = rms_window(r, tc) if tc is not None else [math.nan] * 2
        rows.append(f"| `{r.scenario}` | {r.meta['controller']} | {_status(r)} | {_mrad(rms_window(r)[1:])} | "
                    f"{_mrad(np.asarray(a)[1:])} | {', '.join(r.summary()['faults']) or '—'} |")
    order = sorted(res, key=lambda r: rms_window(r)[1] if not r.diverged else math.inf)
    rank = " < ".join(r.meta["controller"] for r in order)
    j2 = {r.meta["controller"]: rms_window(r)[1] for r in res}
    r_si, r_dac = j2["pidac-si"] / j2["pidac"], j2["pidac"] / j2["pid"]
    holds = bool(r_si <= 0.95 and r_dac <= 0.95)       # each at least 5 % better, as in §2
    md = ["## 6. The experiment on MuJoCo (Figs. 9-11)", "",
          "The real arm of Sec. 5 is stood in for by MuJoCo with effects the controller's model does not "
          "know (see each scenario's TOML): rotor inertia, MuJoCo's frictionloss, a torque limit. "
          "Payload +0.150 kg at 10 s; joint 2 as in the paper.", "",
          "| scenario | controller | result | RMS joint 2 [mrad] | after change | flags |",
          "|---|---|---|---|---|---|", *rows, "",
          f"Ranking by joint-2 RMS (best first): {rank}; PID-DAC+SI / PID-DAC = {r_si:.2f}, PID-DAC / PID = "
          f"{r_dac:.3f}. The paper: PID-DAC+SI best, then PID-DAC, then PID; with the criterion 'each at "
          f"least 5 % lower' this **{'holds' if holds else 'does not hold'}** here.", "",
          "![experiment](experiment-joint2.png)", ""]
    claims = [{"claim": "exp", "paper": "PID-DAC+SI outperforms PID and PID-DAC on the arm (Figs. 9-11)",
               "measured": f"{rank} (SI/DAC {r_si:.2f}, DAC/PID {r_dac:.3f})", "holds": holds}]
    return "\n".join(md), claims
