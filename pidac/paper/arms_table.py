"""``pidac robots --arms``: the table of arms. Every serial manipulator example-robot-data ships with
>= 4 actuated joints, and the paper arm's URDF, through ``pidac design`` and 15 s runs.

Per arm (:data:`ARMS`: URDF, payload frame, locked joints): :func:`pidac.design` with one sample
of delay and no check run, then PID, PID-DAC and PID-DAC+SI for ``t_end`` (15 s) with the
payload change of the design (x3 at 7.5 s), each also with a one-sample actuator delay
(``faults.delay = 1``). Reported: RMS of θ_d − θ per joint over the whole run, the ratios of the
RMS over the joints (sqrt of the mean square) PID / PID-DAC and PID-DAC+SI / PID-DAC, the worst
joint of PID-DAC+SI, the smallest delay margin of the designs, whether every delayed run held
(did not diverge), and the seconds the design took. An arm the design cannot serve is listed
with the one-line reason. Nothing is tuned per arm: every arm gets the same procedure.
"""
from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

__all__ = ["ARMS", "arm_row", "arms_markdown", "arms_table"]

#: label -> (URDF relative to example-robot-data's robots folder, or "paper"; payload frame; locked joints)
ARMS = {
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0", ()),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0", ()),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0", ()),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link8", ("panda_finger_joint1", "panda_finger_joint2")),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", ()),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_eef", ()),
    "z1": ("z1_description/urdf/z1.urdf", "link06", ("jointGripper",)),
    "so101": ("so_arm_description/urdf/so101.urdf", "gripper_link", ("gripper",)),
    "so100": ("so_arm_description/urdf/so100.urdf", "wrist", ("gripper",)),
    "baxter": ("baxter_description/urdf/baxter.urdf", "left_hand", ()),
    "paper": ("paper", "payload", ()),
}
CONTROLLERS = ("pid", "pidac", "pidac-si")


def _path(rel: str) -> str:
    from ..models.robots import PAPER_ARM_URDF, robots_dir
    return PAPER_ARM_URDF if rel == "paper" else os.path.join(robots_dir(), rel)


def _rms(res) -> list:
    return [float(v) for v in res.summary()["rms_error"]]


def arm_row(label: str, out, t_end: float = 15.0) -> dict:
    """One arm's row (module docstring); ``out``: the folder for its design."""
    from ..analysis.arm_design import design
    from ..sim.scenario import load_scenario
    from ..sim.simulate import simulate
    rel, frame, lock = ARMS[label]
    t0 = time.perf_counter()
    try:
        d = design(_path(rel), payload_frame=frame, lock=lock, delay=1, t_check=0.0, out=Path(out) / label,
                   name=label)
    except (ValueError, RuntimeError) as e:
        return {"arm": label, "served": False, "reason": str(e).splitlines()[0] if str(e) else type(e).__name__}
    row = {"arm": label, "served": True, "n": d.n, "design_seconds": time.perf_counter() - t0,
           "min_delay_margin": d.min_delay_margin, "rms": {}, "diverged": {}, "delayed_held": {}}
    for c in CONTROLLERS:
        sc = load_scenario(d.designs[c].path)
        r = simulate(sc, t_end=t_end)
        row["rms"][c], row["diverged"][c] = _rms(r), bool(r.diverged)
        rd = simulate(sc.with_(faults={"delay": 1}), t_end=t_end)
        row["delayed_held"][c] = not bool(rd.diverged)
    norm = {c: float(np.sqrt(np.mean(np.square(v)))) for c, v in row["rms"].items()}
    row["pid_over_pidac"] = norm["pid"] / norm["pidac"]
    row["si_over_pidac"] = norm["pidac-si"] / norm["pidac"]
    row["si_worst"] = max(row["rms"]["pidac-si"])
    return row


def _v(v, scale=1e3, nd=3) -> str:
    return ", ".join("—" if not math.isfinite(x) else f"{x * scale:.{nd}g}" for x in v)


def arms_markdown(rows) -> str:
    """The table (and the arms not served, with the reason) as Markdown."""
    lines = ["| arm | n | RMS per joint PID / PID-DAC / PID-DAC+SI [mrad] | PID / PID-DAC | PID-DAC+SI / PID-DAC "
             "| PID-DAC+SI worst [mrad] | min delay margin [samples] | 1-sample delay holds | design [s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if not r["served"]:
            continue
        div = [c for c in CONTROLLERS if r["diverged"][c]]
        rms = " / ".join(f"[{_v(r['rms'][c])}]" for c in CONTROLLERS) + (f" (diverged: {', '.join(div)})" if div else "")
        held = "yes" if all(r["delayed_held"].values()) else "**no** (" + ", ".join(
            c for c, ok in r["delayed_held"].items() if not ok) + ")"
        lines.append(f"| {r['arm']} | {r['n']} | {rms} | {r['pid_over_pidac']:.3g} | {r['si_over_pidac']:.3g} | "
                     f"{r['si_worst'] * 1e3:.3g} | {r['min_delay_margin']:.2f} | {held} | {r['design_seconds']:.0f} |")
    no = [r for r in rows if not r["served"]]
    if no:
        lines += ["", "Not served by the design:", ""] + [f"- {r['arm']}: {r['reason']}" for r in no]
    return "\n".join(lines) + "\n"


def _job(args):
    label, out, t_end = args
    try:
        return arm_row(label, out, t_end)
    except Exception as e:      # a run that fails is a row with its reason, not a lost table
        return {"arm": label, "served": False, "reason": f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"}


def arms_table(out, *, arms=None, t_end: float = 15.0, workers: int = 2, progress=None) -> list:
    """The rows of ``arms`` (default: every arm of :data:`ARMS`), designs written under ``out``;
    ``workers`` processes (spawned, one BLAS thread each, ending with this process)."""
    import multiprocessing as mp

    from ..sim.batch import _worker_init, launching_workers
    labels = list(ARMS) if arms is None else list(arms)
    bad = [a for a in labels if a not in ARMS]
    if bad:
        raise ValueError(f"unknown arm {bad[0]!r}; choose from {', '.join(ARMS)}")
    jobs = [(a, str(out), float(t_end)) for a in labels]
    if workers <= 1:
        rows = []
        for j in jobs:
            rows.append(_job(j))
            if progress:
                progress(rows[-1])
        return rows
    with launching_workers(), mp.get_context("spawn").Pool(workers, initializer=_worker_init,
                                                          initargs=(os.getpid(),)) as pool:
        rows = []
        for r in pool.imap(_job, jobs):
            rows.append(r)
            if progress:
                progress(r)
    return rows
