"""``pidac reproduce``: every paper scenario, the claims table, the open readings, one report.

The report is written to ``DIR/report.md`` with one sub-folder per scenario (summary.json,
log.csv, figures). Every number in it is measured in this run; nothing is copied from the paper
except the column that says what the paper claims.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

from ..models.paper_arm import ArmParams
from ..sim.metrics import hf_rms, rms_norm, rms_window
from .fmt import mrad
from .html import write_report_html
from ..sim.output import atomic_dir, to_json, write_run
from ..sim.provenance import environment_markdown
from ..sim.scenario import load_scenario
from ..sim.simulate import simulate
from .experiment import EXPERIMENT, _experiment_available, _experiment_run, _section_experiment

__all__ = ["reproduce", "PAPER_FIGURES"]

PAPER_FIGURES = ["fig5-pid-horizontal", "fig6-pid-vertical", "fig7-pidac-vertical", "fig8-pidac-si-vertical"]


class _Progress:
    """One line per step on stderr (the report can take a minute)."""

    def __init__(self):
        self.t0 = time.perf_counter()
        self.n = 0

    def __call__(self, what: str):
        self.n += 1
        # one line per step; the parts in the pool print a line as each finishes
        print(f"[{time.perf_counter() - self.t0:6.1f} s] {what}", file=sys.stderr, flush=True)


_mrad = mrad


def _verdict(holds) -> str:
    return "n/a" if holds is None else ("yes" if holds else "no")


def _status(res) -> str:
    return f"diverged at {res.t_diverged:.3f} s" if res.diverged else "stable"


def _seeded(name, seeds, t_end, **sections):
    sc = load_scenario(name)
    out = []
    for s in range(seeds):
        sim = {"initial_perturbation": 1e-6, "seed": s}
        out.append(simulate(sc.with_(simulation=sim, **sections), t_end=t_end))
    return out


def _agg(vals):
    a = np.asarray(vals, dtype=float)
    if np.any(~np.isfinite(a)):
        return math.nan, math.nan
    return float(a.mean()), float(a.max())


# ----------------------------------------------------------------------------- sections

def _figure_rows(tmp, base, t_end, progress) -> list[str]:
    """The runs of one paper figure (working and printed), written to ``tmp``; their table rows."""
    rows = []
    for name in (base, base + "-printed"):
        progress(f"run {name}")
        r = simulate(name, t_end=t_end)
        write_run(r, tmp / name)
        s = r.summary()
        rows.append(f"| `{name}` | {r.meta['controller']} | {r.meta['plane']} | {r.meta['variant']} | "
                    f"{_status(r)} | {_mrad(s['rms_error'])} | {_mrad(s['max_error'])} | "
                    f"{_mrad(s['rms_error_after_change']) if s['rms_error_after_change'] else '—'} | "
                    f"[fig]({name}/error.png) |")
    return rows


def _section_figures(rows: list[str]) -> str:
    """Section 1 from the rows of :func:`_figure_rows`, in :data:`PAPER_FIGURES` order."""
    md = ["## 1. The paper's simulations (Figs. 5-8)", "",
          "Errors are θ_d − θ on the true angles, in mrad, joint 1 / joint 2. *working* = Table 1-2 plus "
          "5e-4 kg m² rotor inertia per joint (why: §4); *printed* = Table 1-2 exactly.", "",
          "| scenario | controller | plane | variant | result | RMS | max | RMS after change | figure |",
          "|---|---|---|---|---|---|---|---|---|", *rows, ""]
    for base in PAPER_FIGURES:
        md.append(f"![{base}]({base}/error.png)")
    md.append("")
    return "\n".join(md)


_ALT = {"arm": {"rotor_inertia": [0.0, 0.0]}, "controller": {"kd": [1.2, 1.2]}}


def _claims_rows(seeds, t_end, progress, label, **over):
    """The paper's claims 1-4 measured on one variant over several seeds."""
    progress(f"claims, {label}, {seeds} seeds")
    runs = {n: _seeded(n, seeds, t_end, **over) for n in PAPER_FIGURES}
    tc = runs["fig7-pidac-vertical"][0].t_change
    na = tc is None                       # the runs end before the payload change
    tc = math.inf if na else tc
    tot = {n: [rms_norm(rms_window(r)) for r in rs] for n, rs in runs.items()}
    aft = {n: [rms_norm(rms_window(r, tc)) for r in rs] for n, rs in runs.items()}
    bef = {n: [rms_norm(rms_window(r, 0.5, tc)) for r in rs] for n, rs in runs.items()}
    hf_b = [rms_norm(hf_rms(r, 1.0, tc)) for r in runs["fig7-pidac-vertical"]]
    hf_a = [rms_norm(hf_rms(r, tc + 0.5)) for r in runs["fig7-pidac-vertical"]]
    hf_si = [rms_norm(hf_rms(r, tc + 0.5)) for r in runs["fig8-pidac-si-vertical"]]

    def ratio(a, b):
        return float(np.mean(a) / np.mean(b)) if np.all(np.isfinite(a + b)) else math.nan

    r1 = ratio(tot["fig6-pid-vertical"], tot["fig5-pid-horizontal"])
    r2 = ratio(tot["fig6-pid-vertical"], tot["fig7-pidac-vertical"])
    r3 = ratio(hf_a, hf_b)
    si_tot, dac_tot = _agg(tot["fig8-pidac-si-vertical"]), _agg(tot["fig7-pidac-vertical"])
    si_aft, dac_aft = _agg(aft["fig8-pidac-si-vertical"]), _agg(aft["fig7-pidac-vertical"])
    si_bef, dac_bef = _agg(bef["fig8-pidac-si-vertical"]), _agg(bef["fig7-pidac-vertical"])
    c4 = si_aft[0] <= 0.95 * dac_aft[0] and si_tot[0] <= 0.95 * dac_tot[0]   # as pidac.studies
    m = 1e3
    rows = [
        ("1", label, "PID is much worse in the vertical plane than in the horizontal one (Figs. 5-6)",
         f"RMS ratio vertical / horizontal = {r1:.1f}x", r1 >= 3, "ratio ≥ 3"),
        ("2", label, "PID-DAC is much better than PID in the vertical plane (Figs. 6-7)",
         f"RMS ratio PID / PID-DAC = {r2:.1f}x", r2 >= 3, "ratio ≥ 3"),
        ("3", label, "PID-DAC shows high-frequency vibration after the payload change (Fig. 7)",
         f"PID-DAC error RMS above 3 Hz: {np.mean(hf_b) * m:.3f} mrad before, {np.mean(hf_a) * m:.3f} after "
         f"({r3:.2f}x); PID-DAC+SI after: {np.mean(hf_si) * m:.3f}", r3 >= 2, "after / before ≥ 2"),
        ("4", label, "PID-DAC with online identification is better than PID-DAC, also after the change (Figs. 7-8)",
         f"RMS mean/worst over seeds [mrad]: whole run SI {si_tot[0] * m:.2f}/{si_tot[1] * m:.2f} vs "
         f"DAC {dac_tot[0] * m:.2f}/{dac_tot[1] * m:.2f}; 0.5 s to the change SI {si_bef[0] * m:.2f} vs "
         f"DAC {dac_bef[0] * m:.2f}; after SI {si_aft[0] * m:.2f}/{si_aft[1] * m:.2f} vs "
         f"DAC {dac_aft[0] * m:.2f}/{dac_aft[1] * m:.2f}", c4,
         "SI mean RMS ≥ 5 % lower, whole run and after the change"),
    ]
    if na:      # claims 3 and 4 are about the payload change: not measurable without it
        rows = rows[:2] + [(a, v, b, "not measurable: the runs end before the payload change", None, e)
                           for a, v, b, _, _, e in rows[2:]]
    return rows


def _section_claims(seeds, t_end, progress):
    """Claims 1-4 on the working variant and on the alternative deviation (Kd = 1.2)."""
    rows = (_claims_rows(seeds, t_end, progress, "working (rotor inertia 5e-4)")
            + _claims_rows(seeds, t_end, progress, "alternative (Kd = 1.2, no rotor inertia)", **_ALT))
    rows.sort(key=lambda r: r[0])
    md = ["## 2. The paper's claims", "",
          f"Each controller run over {seeds} seeds (start perturbed by at most 1e-6 rad); RMS is "
          "sqrt(mean of the two joints' squared RMS). Each claim is measured on the working variant and on "
          "the alternative deviation; the criterion is stated beside each verdict.", "",
          "| # | variant | the paper says | measured here | holds | criterion |", "|---|---|---|---|---|---|"]
    md += [f"| {a} | {v} | {b} | {c} | **{_verdict(d)}** | {e} |" for a, v, b, c, d, e in rows]
    md.append("")
    claims = [{"claim": a, "variant": v, "paper": b, "measured": c, "holds": None if d is None else bool(d)}
              for a, v, b, c, d, _ in rows]
    return "\n".join(md), claims


def _section_readings(t_end, progress):
    """Eq. 1 readings (memory × LPF position) and the ESDS readings, on the working PID-DAC."""
    progress("Eq. 1 readings")
    rows = []
    for base in ("fig7-pidac-vertical", "fig8-pidac-si-vertical"):
        sc = load_scenario(base)
        for mem in ("applied", "prefilter", "dac"):
            for pos in ("dac-path", "whole", "none"):
                r = simulate(sc.with_(controller={"memory": mem, "lpf_position": pos}), t_end=t_end)
                mark = " (default)" if (mem, pos) == ("applied", "dac-path") else ""
                rows.append(f"| `{base}` | {mem} | {pos}{mark} | {_status(r)} | {_mrad(rms_window(r))} |")
    progress("ESDS readings")
    erows = []
    sc = load_scenario("fig7-pidac-vertical")
    for esds in ("stage", "joint"):
        for method, nsub in (("euler", 1), ("euler", 2), ("euler", 5), ("euler", 20), ("semi-implicit", 1)):
            r = simulate(sc.with_(controller={"esds": esds, "esds_method": method, "esds_substeps": nsub}),
                         t_end=t_end)
            mark = " (default)" if (esds, method, nsub) == ("stage", "euler", 1) else ""
            erows.append(f"| {esds} | {method} | {nsub}{mark} | {_status(r)} | {_mrad(rms_window(r))} |")
    md = ["## 3. What the paper leaves open, measured", "",
          "### Eq. 1: what τ(kT⁻) is and where the 4 Hz filter sits", "",
          "*memory*: `applied` = the whole torque sent in the previous sample, `prefilter` = the previous "
          "filter input, `dac` = only the previous DAC part. *LPF*: `dac-path` = LPF[memory + M(θ̈_d − θ̈_e)] "
          "+ PID, `whole` = LPF on the whole torque, `none`.", "",
          "| scenario | memory | LPF | result | RMS [mrad] |", "|---|---|---|---|---|", *rows, "",
          "### ESDS: Table 2 subscripts and the discretization", "",
          "*stage*: subscript 1 = angle→velocity stage, 2 = velocity→acceleration stage (both joints); "
          "*joint*: subscript = joint (both stages). PID-DAC, working variant.", "",
          "| subscripts | method | sub-steps per T | result | RMS [mrad] |", "|---|---|---|---|---|",
          *erows, ""]
    return "\n".join(md)


def _section_deviation(t_end, progress):
    """Why the printed numbers fail and which smallest deviation works."""
    progress("deviation sweep")
    T, kd = 2e-3, 1.5
    lam0 = ArmParams.paper().lambda_min()
    rows = []
    for n in ("fig6-pid-vertical", "fig7-pidac-vertical"):
        sc = load_scenario(n)
        for Ia in (0.0, 1e-4, 2e-4, 3e-4, 5e-4):
            arm = sc.arm.replace(rotor_inertia=(Ia, Ia))
            r = simulate(sc.with_(arm={"rotor_inertia": [Ia, Ia]}), t_end=t_end)
            rows.append(f"| {r.meta['controller']} | 1.5 | {Ia:g} | {T * kd / arm.lambda_min():.2f} | "
                        f"{_status(r)} | {_mrad(rms_window(r))} |")
        for k in (1.4, 1.3, 1.2, 1.0):
            arm = sc.arm.replace(rotor_inertia=(0.0, 0.0))
            r = simulate(sc.with_(arm={"rotor_inertia": [0.0, 0.0]}, controller={"kd": [k, k]}), t_end=t_end)
            rows.append(f"| {r.meta['controller']} | {k} | 0 | {T * k / arm.lambda_min():.2f} | "
                        f"{_status(r)} | {_mrad(rms_window(r))} |")
    md = ["## 4. The printed numbers, and the smallest deviation that works", "",
          f"With Table 1 (m_p = 0.1 kg), λ_min(M) over θ2 is {lam0:.3e} kg m², so T·Kd/λ_min = "
          f"{T * kd / lam0:.2f} > 2: the sampled derivative loop is unstable even with exact velocity, "
          "and every printed scenario diverges (§1). Two one-parameter deviations each give a working "
          "loop. The built-in *working* scenarios add 5e-4 kg m² rotor (armature) inertia per joint, "
          "which keeps Table 2 exactly and models what a geared motor adds; the controller's nominal M "
          "includes it (`model_rotor_inertia = \"plant\"`). Kd = 1.2 is the alternative.", "",
          "| controller | Kd | rotor inertia [kg m²] | T·Kd/λ_min | result | RMS [mrad] |",
          "|---|---|---|---|---|---|", *rows, ""]
    return "\n".join(md)


def _section_friction(t_end, progress):
    progress("friction treatment")
    rows = []
    sc = load_scenario("fig8-pidac-si-vertical")
    ref = None
    for fr, eps, nsub in (("tanh", 1e-3, 20), ("tanh", 1e-4, 100), ("tanh", 1e-2, 20), ("sign", 1e-3, 20)):
        r = simulate(sc.with_(simulation={"friction": fr, "friction_eps": eps, "substeps": nsub}), t_end=t_end)
        if ref is None:
            ref = r
        m = min(len(r.theta), len(ref.theta))
        d = math.nan if (r.diverged or ref.diverged) else np.max(np.abs(r.theta[:m] - ref.theta[:m]))
        rows.append(f"| {fr} | {eps:g} | {nsub} | {_status(r)} | {_mrad(rms_window(r))} | {d * 1e3:.3f} |")
    md = ["## 5. Coulomb friction treatment", "",
          "sign(θ̇) is discontinuous. The plant uses tanh(θ̇/ε), ε = 1e-3 rad/s, by default; the table "
          "shows the effect of ε and of the exact sign on the working PID-DAC+SI run.", "",
          "| friction | ε [rad/s] | sub-steps | result | RMS [mrad] | max |Δθ| vs default [mrad] |",
          "|---|---|---|---|---|---|", *rows, ""]
    return "\n".join(md)


def _section_timing(progress):
    """Claims 5-6 from the benchmark scripts (short runs; ``pidac bench`` has the full table)."""
    progress("timing (claims 5-6)")
    try:
        from ..bench import _load
        rls = _load("bench_rls").measure(quick=True)
        ctl = _load("bench_controller").measure(quick=True)
    except OSError as e:
        return f"## Timing (claims 5-6)\n\nNot measured here: {e}. Run `pidac bench`.\n", []
    us_rls, us_off = rls["rls_loop_us"], rls["offline_ls_500_us"]
    us_step = ctl["step_python_us"]
    r5 = us_off / us_rls
    md = ["## Timing (claims 5-6)", "",
          "Short benchmark runs on this machine (medians; `pidac bench` gives the full table with targets).", "",
          "| # | the paper says | measured here | holds |", "|---|---|---|---|",
          f"| 5 | online update 0.076 ms against 1.2 ms for offline least squares over 500 samples (16x) | "
          f"RLS update {us_rls:.2f} µs in the compiled loop, {rls['rls_python_us']:.2f} µs from Python; offline "
          f"lstsq over 500 samples {us_off:.0f} µs ({r5:.0f}x) | **{_verdict(r5 > 10)}** |",
          f"| 6 | the controller fits a 2 ms sample period | whole PID-DAC+SI step {us_step:.2f} µs from Python, "
          f"{ctl['step_loop_us']:.2f} µs in the loop ({us_step / 2000 * 100:.2f} % of T) | "
          f"**{_verdict(us_step < 200)}** |", ""]
    claims = [{"claim": "5", "paper": "online update much cheaper than offline LS over 500 samples",
               "measured": f"{us_rls:.2f} µs vs {us_off:.0f} µs", "holds": bool(r5 > 10)},
              {"claim": "6", "paper": "controller fits a 2 ms period",
               "measured": f"{us_step:.2f} µs per step", "holds": bool(us_step < 200)}]
    return "\n".join(md), claims


def _number_sections(parts: list[str]) -> list[str]:
    """Number the top-level sections 1, 2, ... in order (whatever module wrote them)."""
    out, k = [], 0
    for p in parts:
        lines = []
        for line in p.split("\n"):
            if line.startswith("## ") and not line.startswith("## Verdicts"):
                k += 1
                title = line[3:].lstrip("0123456789. ")
                line = f"## {k}. {title}"
            lines.append(line)
        out.append("\n".join(lines))
    return out


def _glance(claims) -> str:
    rows = [f"| {c['claim']} | {c.get('variant', '—')} | {c['paper']} | **{_verdict(c['holds'])}** |"
            for c in claims]
    return "\n".join(["## Verdicts at a glance", "", "Details and numbers in the sections below.", "",
                      "| claim | variant | the paper says | holds here |", "|---|---|---|---|", *rows, ""])


def _has_control() -> bool:
    try:
        import control  # noqa: F401  (the analysis extra)
    except ImportError:
        return False
    return True


def _no_analysis() -> str:
    return ("## Stability analysis\n\nNot run: the analysis needs python-control "
            "(`pip install 'pidac[analysis]'`).\n")


def _quiet(what: str) -> None:
    """The sections' own progress lines, silenced in the pool (it prints one line per part)."""


def _warm_up(mujoco: bool) -> None:
    """Compile (or load from numba's cache) the kernels the parts use, once, before the pool
    forks: one sample of the compiled loop, and of the MuJoCo loop's controller."""
    simulate("fig8-pidac-si-vertical", t_end=2e-3)
    if mujoco and _experiment_available() is None:
        simulate(EXPERIMENT[-1], t_end=2e-3)


def _analysis_sections(got: dict) -> list[str]:
    """The analysis sections in the report's order, from the pool's results (or the reason they are missing)."""
    if "analysis-differentiators" not in got:
        return [_no_analysis()]
    from .studies_parts import TUNED, tuned_markdown, validation_keys, validation_markdown
    val = validation_markdown({k: got[("validation", *k)] for k in validation_keys()})
    tuned = tuned_markdown([got[f"analysis-{k}"] for k in TUNED])
    return [val, tuned] + [got[f"analysis-{k}"] for k in ("differentiators", "closed-loop")]


def _parts(tmp, t_end, seeds, mujoco, analysis) -> list:
    """The report's independent parts, longest first (for :func:`pidac.paper.parallel.run_parts`)."""
    from ..paper.fault_table import fault_report
    from .parallel import Part
    from .studies_parts import TUNED, analysis_part, studies_part, validation_keys, validation_part
    parts = []
    if mujoco and _experiment_available() is None:
        parts += [Part(n, f"run {n} (MuJoCo)", _experiment_run, (tmp, n, t_end, _quiet))
                  for n in EXPERIMENT]
    parts.append(Part("studies", "M̂ and identification studies", studies_part, (seeds, t_end)))
    if analysis and _has_control():
        parts += [Part(("validation", *k), f"stability analysis against the simulation, {' '.join(map(str, k))}",
                       validation_part, (k, t_end, seeds)) for k in validation_keys()]
        parts += [Part(f"analysis-{k}", label, analysis_part, (k, tmp, t_end, seeds))
                  for k, label in ((TUNED[0], f"tuned design {TUNED[0]} under the fault table"),
                                   (TUNED[1], f"tuned design {TUNED[1]} under the fault table"),
                                   ("differentiators", "differentiators compared"),
                                   ("closed-loop", "differentiators in the closed loop"))]
    parts += [Part("faults", "fault table", fault_report, (), {"t_end": t_end}),
              *[Part(("figure", b), f"run {b} and {b}-printed, figures", _figure_rows, (tmp, b, t_end, _quiet))
                for b in PAPER_FIGURES],
              Part("claims", "claims 1-4, both variants", _section_claims, (seeds, t_end, _quiet)),
              Part("readings", "Eq. 1 and ESDS readings", _section_readings, (t_end, _quiet)),
              Part("deviation", "deviation sweep", _section_deviation, (t_end, _quiet)),
              Part("friction", "friction treatment", _section_friction, (t_end, _quiet))]
    return parts


def reproduce(*, out, t_end: float | None = None, seeds: int = 5, mujoco: bool = True,
              analysis: bool = True, workers: int | None = None) -> Path:
    """Run everything and write ``out/report.md``; returns its path. ``analysis``: also the
    stability analysis, the tuned designs and the differentiators (python-control). The independent
    parts run over ``workers`` processes (default: the cores available; 1: in this process);
    the timing of claims 5-6 runs afterwards, alone."""
    from .parallel import run_parts
    progress = _Progress()
    t_start = time.perf_counter()
    out = Path(out)
    with atomic_dir(out) as tmp:
        _warm_up(mujoco)
        progress("kernels compiled or loaded; the independent parts start")
        got = run_parts(_parts(tmp, t_end, seeds, mujoco, analysis), progress=progress, workers=workers)
        fig_md = _section_figures([row for b in PAPER_FIGURES for row in got[("figure", b)]])
        claims_md, claims = got["claims"]
        parts = [fig_md, claims_md, got["readings"], got["deviation"], got["friction"]]
        if mujoco:
            why = _experiment_available()
            if why is None:
                exp_md, exp_claims = _section_experiment(tmp, [got[n] for n in EXPERIMENT])
            else:
                exp_md, exp_claims = f"## 6. The experiment on MuJoCo (Figs. 9-11)\n\n{why}\n", []
            parts.append(exp_md)
            claims += exp_claims
        t_md, t_claims = _section_timing(progress)
        parts.append(t_md)
        claims += t_claims
        for r in [*got["studies"], got["faults"]]:
            parts.append(r["markdown"])
            claims += r.get("claims", [])
        if analysis:
            parts += _analysis_sections(got)
        parts.append(environment_markdown())
        head = ["# pidac: reproduction of 'Performance Improvement of PID-DAC-Nonlinear-Compensator by "
                "Applying Online System Identification'", "",
                f"Generated by `pidac reproduce` in {time.perf_counter() - t_start:.1f} s"
                + (f" with every run's t_end set to {t_end} s" if t_end else "") + ". All numbers measured in this run.",
                ""]
        text = "\n".join(head + [_glance(claims)] + _number_sections(parts)) + "\n"
        (tmp / "report.md").write_text(text)
        write_report_html(tmp / "report.md")
        (tmp / "claims.json").write_text(to_json(claims) + "\n")
    path = out / "report.md"
    progress(f"done: {path}")
    return path
