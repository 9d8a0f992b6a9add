"""``pidac robots --out DIR``: the paper's tables for URDF arms (UR5, Panda), issue 11 item 8.

For each built-in URDF scenario (``pidac/scenarios``: PID, PID-DAC, PID-DAC+SI on the UR5
and the Panda, each with a payload change at the flange) one run; the section has

- the base parameters of each arm (pivoted QR, Gautier's numerical method): how many of the
  standard inertial parameters are identifiable, and the condition number;
- RMS and max |θ_d - θ| per joint before and after the payload change for each controller
  (paper Tables 3-4 style), and the ratios the issue's targets name (PID-DAC+SI with gravity
  feedforward / PID-DAC and / PID, after the change);
- the base-parameter errors of the identification: at the end of ``panda-pidac-si-exciting``'s
  exciting phase for the parameters carrying >= 1 % of the torque energy (target <= 5 %), and
  the gravity base parameters from 3 s after the payload change (target <= 2 %);
- figures per arm: error per joint against time for the three controllers.

:func:`robots_section` returns the Markdown and writes the figures; ``t_end`` shortens every
run (the exciting scenario keeps its 6 s phase). The metrics are :mod:`pidac.paper.robots_metrics`.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .robots_metrics import (
    energy_share,
    gravity_columns,
    phase_errors,
    reference_rows,
    relative_errors,
    timing_fit,
)

__all__ = ["ARMS", "CONTROLLERS", "add_parser", "robots_section", "run", "run_robot_scenarios"]

ARMS = ("ur5", "panda")
CONTROLLERS = ("pid", "pidac", "pidac-si")
EXCITING = "panda-pidac-si-exciting"


def _fmt(v, scale=1e3, d=3):
    return " / ".join("—" if not math.isfinite(x) else f"{x * scale:.{d}g}" for x in v)


def run_robot_scenarios(t_end: float | None = None, plant: str | None = None) -> dict:
    """{scenario name: SimResult} of the URDF built-ins (``t_end`` [s] past any exciting phase)."""
    import pidac
    out = {}
    for arm in ARMS:
        for c in CONTROLLERS:
            out[f"{arm}-{c}"] = pidac.simulate(f"{arm}-{c}", t_end=t_end, plant=plant)
    sc = pidac.load_scenario(EXCITING)
    t_id = sc.reference.identification_phase
    out[EXCITING] = pidac.simulate(sc, t_end=None if t_end is None else t_id + t_end, plant=plant)
    return out


def _tracking_table(results, arm) -> list[str]:
    lines = ["| controller | RMS before [mrad] | max before [mrad] | RMS after [mrad] | max after [mrad] |",
             "|---|---|---|---|---|"]
    for c in CONTROLLERS:
        r = results[f"{arm}-{c}"]
        tc = r.t_change if r.t_change is not None else math.inf
        b, a = phase_errors(r, 0.0, tc), phase_errors(r, tc, math.inf)
        tag = " (diverged)" if r.diverged else ""
        lines.append(f"| {c}{tag} | {_fmt(b['rms'])} | {_fmt(b['max'])} | {_fmt(a['rms'])} | {_fmt(a['max'])} |")
    return lines


def _ratio_lines(results, arm) -> list[str]:
    import pidac
    rms = {c: np.array(phase_errors(results[f"{arm}-{c}"], results[f"{arm}-{c}"].t_change or math.inf,
                                    math.inf)["rms"]) for c in CONTROLLERS}
    r_dac, r_pid = rms["pidac-si"] / rms["pidac"], rms["pidac-si"] / rms["pid"]
    ok = bool(np.all(r_dac <= 0.5) and np.all(r_pid <= 0.1))
    si = results[f"{arm}-pidac-si"]
    sc = si.meta["scenario_obj"]
    lines = [(f"RMS after the change, PID-DAC+SI (gravity feedforward) / PID-DAC per joint: "
              f"{_fmt(r_dac, 1, 2)}; / PID: {_fmt(r_pid, 1, 2)} (issue 11 target on the Panda: <= 0.5 and "
              f"<= 0.1 on every joint: {'met' if ok else 'not met'}).")]
    if si.t_change is not None:
        fit = timing_fit(si, pidac.Controller.from_scenario(sc), si.t_change)
        r = sc.reference
        floor = float(np.max(r.per_joint("amplitude", si.n))) * 2 * math.pi / float(np.max(r.per_joint(
            "period", si.n))) * sc.simulation.dt / math.sqrt(2.0)
        lines += ["", (f"Most of PID-DAC+SI's error after the change is a time shift: θ runs "
                       f"{_fmt(fit['lead'], 1e3, 2)} ms ahead of θ_d (one sample is {sc.simulation.dt * 1e3:g} ms; "
                       f"a one-sample shift alone is {floor * 1e3:.3g} mrad RMS on this task); without the shift "
                       f"{_fmt(fit['rms_rest'])} mrad remain. The shift stays with the identification: where "
                       "PID-DAC's own error is within twice the one-sample figure, halving it would take "
                       "removing the shift.")]
    return lines


def _identification_lines(results) -> list[str]:
    import pidac
    r = results[EXCITING]
    sc = r.meta["scenario_obj"]
    model = sc.arm.runtime()
    ctl = pidac.Controller.from_scenario(sc)
    t_id, dt = sc.reference.identification_phase, sc.simulation.dt
    sig0 = r.sigma_true_before
    k_id = min(round(t_id / dt) // sc.simulation.log_stride, r.sigma_hat.shape[0] - 1)
    share = energy_share(model, reference_rows(ctl, 0.0, t_id, dt), sig0)
    big = np.flatnonzero(share >= 0.01)
    e_id = relative_errors(r.sigma_hat[k_id], sig0, big)
    grav = gravity_columns(model)
    lines = [(f"`{EXCITING}` (Panda, {model.base.rank} base parameters): at the end of the {t_id:g} s "
              f"exciting phase, {len(big)} base parameters carry >= 1 % of the torque energy; their "
              f"relative errors: median {np.median(e_id):.3g}, max {np.max(e_id):.3g} "
              f"({int(np.sum(e_id <= 0.05))} of {len(big)} within 5 %; target: all)."), ""]
    lines += ["| parameter | energy share | relative error at t_id |", "|---|---|---|"]
    for i, e in sorted(zip(big, e_id), key=lambda x: -share[x[0]]):
        lines.append(f"| `{model.param_names[i][:60]}` | {share[i]:.3f} | {e:.3g} |")
    tc = r.t_change
    if tc is not None and r.t[-1] >= tc + 3.0:
        m = r.t >= tc + 3.0 - 1e-12
        gshare = energy_share(model, reference_rows(ctl, tc, r.t[-1], dt), r.sigma_true, gravity_only=True)
        gbig = np.array([i for i in grav if gshare[i] >= 0.01], int)
        eg = np.max(np.abs(r.sigma_hat[m][:, gbig] - r.sigma_true[gbig]) / np.abs(r.sigma_true[gbig]), axis=0)
        lines += ["", (f"Gravity base parameters: {len(grav)}, of which {len(gbig)} carry >= 1 % of the "
                       f"gravity torque energy after the change; from 3 s after the payload change to the end "
                       f"their worst relative errors: median {np.median(eg):.3g}, max {np.max(eg):.3g} "
                       f"({int(np.sum(eg <= 0.02))} of {len(gbig)} within 2 %; target: all).")]
    return lines


def _margin_lines() -> list[str]:
    """`pidac analyze` of the PID-DAC scenarios: the linear sampled loop's margins with these gains."""
    from ..analysis import analyze
    out = ["| scenario | linear loop (`pidac analyze`) | gain margin | phase margin | delay margin |",
           "|---|---|---|---|---|"]
    for arm in ARMS:
        r = analyze(f"{arm}-pidac", quasi_linear=False)
        out.append(f"| {arm}-pidac | {'stable' if r.stable else 'UNSTABLE'} | {r.gain_margin_db:.2f} dB | "
                   f"{r.phase_margin_deg:.1f}° | {r.delay_margin_samples:.2f} samples |")
    return out


def _base_lines() -> list[str]:
    from ..models.robots import robot
    lines = ["| arm | joints | standard parameters (inertial) | base parameters (inertial) | condition number |",
             "|---|---|---|---|---|"]
    for arm in ARMS:
        m = robot(arm)
        b = m.base
        ni = 10 * m.n
        lines.append(f"| {arm} | {m.n} | {len(b.standard_names)} ({ni}) | {b.rank} "
                     f"({b.group_ranks.get('inertial', '?')}) | {b.condition_number:.3g} |")
    return lines


def _figure(results, arm, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = results[f"{arm}-pid"].error.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 1.6 * n), sharex=True, squeeze=False)
    for c in CONTROLLERS:
        r = results[f"{arm}-{c}"]
        for j in range(n):
            axes[j, 0].plot(r.t, r.error[:, j] * 1e3, lw=0.6, label=c)
    for j in range(n):
        axes[j, 0].set_ylabel(f"e{j + 1} [mrad]")
        tc = results[f"{arm}-pid"].t_change
        if tc is not None:
            axes[j, 0].axvline(tc, color="0.5", ls="--", lw=0.8)
    axes[0, 0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{arm}: θ_d − θ per joint (payload change dashed)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def robots_section(out_dir, t_end: float | None = None, plant: str | None = None, results=None) -> str:
    """The Markdown section; figures ``robots_<arm>_error.png`` are written into ``out_dir``."""
    out_dir = Path(out_dir)
    results = run_robot_scenarios(t_end, plant) if results is None else results
    lines = ["## URDF arms: UR5 and Panda (issue 11)", "",
             (f"Pinocchio model (base parameters), plant `{results['ur5-pid'].meta['plant']}`; gains by "
              "the rule of `pidac/analysis/gain_rule.py` (K_d,j = λ_j/(T ρ*), λ_j joint j's effective "
              "inertia, ρ* the joints' coupling, so T·ρ(M⁻¹K_d) <= 1 on the task, half the sampled loop's "
              "bound; Kp = Kd·1/s, Ki = Kd/30 s⁻²); the controller saturates at the URDF's effort "
              "limits (`torque_limit = \"effort\"`); a 17-bit encoder (2π/2¹⁷, an assumption: a URDF has no "
              "sensor data). Errors per joint, joint 1 first."), "",
             ] + _margin_lines() + ["",
             "### Base parameters", ""] + _base_lines()
    for arm in ARMS:
        _figure(results, arm, out_dir / f"robots_{arm}_error.png")
        lines += ["", f"### {arm}: tracking before and after the payload change", ""]
        lines += _tracking_table(results, arm) + [""] + _ratio_lines(results, arm)
        lines += ["", f"![{arm} errors](robots_{arm}_error.png)"]
    lines += ["", "### Identification (base parameters)", ""] + _identification_lines(results)
    return "\n".join(lines) + "\n"


def add_parser(sub) -> None:
    """Register ``robots`` on the ``pidac`` sub-command parser."""
    p = sub.add_parser("robots", help="UR5 and Panda (URDF): tracking and identification tables, figures")
    p.add_argument("--out", metavar="DIR", required=True, help="folder for robots.md and the figures")
    p.add_argument("--t-end", type=float, default=None, help="shorter runs [s] (default: the scenarios' 15 s)")
    p.add_argument("--plant", choices=("native", "mujoco"), default=None, help="plant (default: the scenarios')")
    p.add_argument("--arms", nargs="*", metavar="ARM", help="the table of arms instead (pidac.paper.arms_table): "
                   "pidac design then PID, PID-DAC, PID-DAC+SI on every listed arm (none listed: all)")
    p.add_argument("--workers", type=int, default=2, help="processes for --arms (default 2)")


def run(a) -> int:
    """``pidac robots``: write robots.md and the figures into ``--out`` (atomically)."""
    from ..sim.output import atomic_dir
    from ..sim.scenario import ScenarioError
    if a.t_end is not None and not (math.isfinite(a.t_end) and a.t_end > 0):
        raise ScenarioError(f"--t-end must be a finite number > 0, got {a.t_end!r}")
    if a.arms is not None:
        return _run_arms(a)
    with atomic_dir(a.out) as tmp:
        text = robots_section(tmp, t_end=a.t_end, plant=a.plant)
        (tmp / "robots.md").write_text(text)
    print(f"wrote {Path(a.out) / 'robots.md'}")
    return 0


def _run_arms(a) -> int:
    from ..sim.output import atomic_dir, to_json
    from .arms_table import ARMS, arms_markdown, arms_table
    bad = [x for x in a.arms if x not in ARMS]
    if bad:
        raise ValueError(f"unknown arm {bad[0]!r}; choose from {', '.join(ARMS)}")
    if a.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {a.workers}")
    t_end = 15.0 if a.t_end is None else a.t_end
    with atomic_dir(a.out) as tmp:
        rows = arms_table(tmp / "designs", arms=a.arms or None, t_end=t_end, workers=a.workers,
                          progress=lambda r: print(f"  {r['arm']}: " + (to_json(r) if r["served"] else r["reason"]),
                                                   flush=True))
        (tmp / "arms.md").write_text(f"# Arms ({t_end:g} s runs)\n\n" + arms_markdown(rows))
        (tmp / "arms.json").write_text(to_json(rows) + "\n")
    print(f"wrote {Path(a.out) / 'arms.md'}")
    return 0
