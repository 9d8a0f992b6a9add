"""Fault table: every fault under every controller ; ``pidac faults``.

Each fault is a set of scenario options (``[faults]``, ``[[payload]]``, torque limits) applied
to the working scenarios of Figs. 6-8, one per controller:

    pid       fig6-pid-vertical        PID
    pidac     fig7-pidac-vertical      PID-DAC, nominal M
    pidac-si  fig8-pidac-si-vertical   PID-DAC with online identification (M̂ from σ̂)

Random faults (noise, spikes, dropped samples, jitter) run under ``seeds`` seeds
(``simulation.seed`` = 0, 1, ...) and the table shows the worst case; deterministic ones run
once. For every run the table reports

- diverged: |θ| past ``simulation.bound`` or a non-finite state (n of the seeds)
- flags: the controller's fault flags raised (those beyond the no-fault run's own flags;
  ``mhat_not_pd`` is raised in every sample of the paper's PID-DAC+SI, see the identification study)
- rms and max |e| per joint on the true angles (worst seed), in mrad
- bound kept: not diverged and max |e| ≤ ``BOUND_FACTOR`` (2) × the no-fault run's max |e| on
  both joints, for every seed

Runs longer than 2000 s (10⁶ samples) log, and so measure the error on, every k-th sample only
(k = ⌈samples / 10⁶⌉); divergence is detected at every sample regardless.
Fault onsets scale with the run: the freezes start at ``freeze_start`` (default min(5 s,
0.4·t_end)), the payload is released at the base scenario's change time if it lies inside the
run, else at t_end/2.
On a URDF arm (``pidac faults --scenario FILE ...``, e.g. the files ``pidac design`` writes) the
table runs the same faults but the two torque-limit ones, which are set in N m for the paper's
arm: the URDF plant's actuator limit is its ``<limit effort>``, and the designs already saturate
there (``torque_limit = "effort"``); the report lists them as not run. Errors and bounds are per
joint.
A NaN sensor reading is not expressible as a scenario option (scenario numbers are finite);
the absurd-glitch fault (±100 rad spikes) stands in for it here, and ``tests/test_safety.py``
feeds NaN and inf to the controller step directly.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path


from ..sim.scenario import Scenario, load_scenario

__all__ = ["fault_table", "fault_rows", "fault_report", "markdown_table", "FAULTS", "CONTROLLERS", "BOUND_FACTOR",
           "fault_scenario"]

BOUND_FACTOR = 2.0

CONTROLLERS = {"pid": "fig6-pid-vertical", "pidac": "fig7-pidac-vertical",
               "pidac-si": "fig8-pidac-si-vertical"}

# N m: bites (the unlimited runs peak at ~2.3 / 1.6 N m, and the loop chatters) yet stays feasible:
# the gravity load with the 0.25 kg payload is at most J8 + J9 = 1.66 N m (joint 1), J9 = 0.48 N m
TORQUE_LIMIT = (1.8, 0.8)


@dataclass(frozen=True)
class Fault:
    name: str
    description: str
    expect: str | None          # the flag the controller should raise, or None: undetectable


FAULTS = [
    Fault("none", "no fault (reference run)", None),
    Fault("noise-0.5mrad", "sensor noise, σ = 0.5 mrad, before the encoder", None),
    Fault("noise-2mrad", "sensor noise, σ = 2 mrad (1.3 encoder counts)", None),
    Fault("spikes-0.5rad", "encoder spikes of ±0.5 rad, p = 1 % per sample", "glitch"),
    Fault("spikes-0.05rad", "encoder spikes of ±0.05 rad, p = 1 % (below the 0.2 rad glitch threshold)", None),
    Fault("glitch-100rad", "absurd encoder readings: spikes of ±100 rad, p = 0.2 %", "glitch"),
    Fault("frozen-3-samples", "encoder frozen for 3 samples (6 ms)", None),
    Fault("frozen-0.05s", "encoder frozen for 0.05 s", "stale"),
    Fault("frozen-0.1s", "encoder frozen for 0.1 s", "stale"),
    Fault("frozen-0.3s", "encoder frozen for 0.3 s (the default stale_limit)", "stale"),
    Fault("frozen-1s", "encoder frozen for 1 s (past stale_limit: the safe output)", "stale_limit"),
    Fault("repeated-frame-5%", "the previous reading again (a repeated frame), p = 5 % per sample", None),
    Fault("dropped-1%", "1 % of the controller samples dropped (actuator holds)", "dropped_sample"),
    Fault("dropped-5%", "5 % of the controller samples dropped", "dropped_sample"),
    Fault("jitter-20%", "sample-time jitter, uniform ±20 % of T", None),
    Fault("delay-1", "one-sample actuator delay", None),
    Fault("payload-dropped", "payload released (m_p → 0 kg) instead of increased", None),
    Fault("saturation", f"torque limit {TORQUE_LIMIT[0]}/{TORQUE_LIMIT[1]} N m in the actuator and the "
          "controller (anti-windup)", "saturated"),
    Fault("actuator-limit", f"torque limit {TORQUE_LIMIT[0]}/{TORQUE_LIMIT[1]} N m in the actuator only "
          "(the controller does not know)", None),
]
_BY_NAME = {f.name: f for f in FAULTS}
#: faults set in the paper arm's N m, not run on a URDF arm (module docstring)
PAPER_ARM_ONLY = ("saturation", "actuator-limit")


def _freeze(t_f: float, seconds: float, dt: float) -> dict:
    """A freeze of ``seconds`` from the sample at t_f (the window is centred between samples)."""
    return {"faults": {"freeze_start": t_f - 0.5 * dt, "freeze_end": t_f + seconds - 0.5 * dt}}


def fault_scenario(base: Scenario, fault: str, t_end: float, freeze_start: float | None = None) -> Scenario:
    """``base`` with ``fault`` applied (validated), for a run of ``t_end`` s; the freezes start at
    ``freeze_start`` [s] (default min(5 s, 0.4·t_end))."""
    dt = base.simulation.dt
    t_f = min(5.0, 0.4 * t_end) if freeze_start is None else float(freeze_start)
    if not (math.isfinite(t_f) and 0.5 * dt <= t_f < t_end):
        raise ValueError(f"freeze_start must be in [{0.5 * dt:g}, t_end = {t_end:g}) s, got {freeze_start!r}")
    t_ch = base.t_change if (base.t_change is not None and base.t_change < t_end) else 0.5 * t_end
    ov = {
        "none": {},
        "noise-0.5mrad": {"faults": {"noise_std": 5e-4}},
        "noise-2mrad": {"faults": {"noise_std": 2e-3}},
        "spikes-0.5rad": {"faults": {"spike_prob": 0.01, "spike_mag": 0.5}},
        "spikes-0.05rad": {"faults": {"spike_prob": 0.01, "spike_mag": 0.05}},
        "glitch-100rad": {"faults": {"spike_prob": 0.002, "spike_mag": 100.0}},
        "frozen-3-samples": {"faults": {"freeze_start": t_f - 0.5 * dt, "freeze_end": t_f + 2.5 * dt}},
        "frozen-0.05s": _freeze(t_f, 0.05, dt),
        "frozen-0.1s": _freeze(t_f, 0.1, dt),
        "frozen-0.3s": _freeze(t_f, 0.3, dt),
        "frozen-1s": _freeze(t_f, 1.0, dt),
        "repeated-frame-5%": {"faults": {"repeat_prob": 0.05}},
        "dropped-1%": {"faults": {"drop_prob": 0.01}},
        "dropped-5%": {"faults": {"drop_prob": 0.05}},
        "jitter-20%": {"faults": {"jitter": 0.2}},
        "delay-1": {"faults": {"delay": 1}},
        "payload-dropped": {"payload": [{"t": t_ch, "mp": 0.0}]},
        "saturation": {"arm": {"torque_limit": list(TORQUE_LIMIT)},
                       "controller": {"torque_limit": list(TORQUE_LIMIT)}},
        "actuator-limit": {"arm": {"torque_limit": list(TORQUE_LIMIT)}},
    }
    if fault not in ov:
        raise ValueError(f"unknown fault {fault!r}; known: {', '.join(ov)}")
    return base.with_(simulation={"t_end": float(t_end)}, **ov[fault])


_MAX_ROWS = 1_000_000


def _run(sc: Scenario, seed: int) -> dict:
    from ..sim.simulate import simulate
    n = int(round(sc.simulation.t_end / sc.simulation.dt))
    r = simulate(sc, seed=seed, log_stride=max(1, -(-n // _MAX_ROWS)))   # memory bound for long runs
    s = r.summary()
    return {"diverged": s["diverged"], "t_diverged": s["t_diverged"], "flags": set(s["faults"]),
            "rms": s["rms_error"], "max": s["max_error"], "saturated": s["saturated_samples"]}


def fault_rows(t_end: float = 15.0, seeds: int = 3, *, controllers=None, faults=None,
               scenarios=None, freeze_start: float | None = None) -> list[dict]:
    """One row per (controller, fault): see the module docstring for the columns.

    ``scenarios``: {label: scenario name or path} to run instead of the three paper controllers;
    ``freeze_start``: when the freezes start [s] (default min(5 s, 0.4·t_end))."""
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be a finite number > 0, got {t_end!r}")
    if not (isinstance(seeds, int) and seeds >= 1):
        raise ValueError(f"seeds must be an integer >= 1, got {seeds!r}")
    ctrls = CONTROLLERS if controllers is None else {c: CONTROLLERS[c] for c in controllers}
    if scenarios is not None:
        ctrls = dict(scenarios)
    names = [f.name for f in FAULTS] if faults is None else list(faults)
    if "none" not in names:
        names = ["none"] + names
    rows = []
    for ctrl, base_name in ctrls.items():
        base = base_name if isinstance(base_name, Scenario) else load_scenario(base_name)
        base_name = base.name if isinstance(base_name, Scenario) else base_name
        urdf = _is_urdf(base)
        ref = None
        for name in names:
            f = _BY_NAME[name]
            if urdf and name in PAPER_ARM_ONLY:
                continue
            sc = fault_scenario(base, name, t_end, freeze_start)
            random = sc.faults.any_random() or sc.simulation.initial_perturbation > 0
            seed_list = list(range(seeds)) if random else [0]
            runs = [_run(sc, s) for s in seed_list]
            if name == "none":
                ref = runs[0]
            ref_flags = ref["flags"]
            ndiv = sum(r["diverged"] for r in runs)
            alive = [r for r in runs if not r["diverged"]]
            nj = len(runs[0]["rms"])                     # every joint of the arm
            worst = lambda key: ([max(r[key][j] for r in alive) for j in range(nj)]   # noqa: E731
                                 if alive else [math.nan] * nj)
            rms, mx = worst("rms"), worst("max")
            bound = [BOUND_FACTOR * v for v in ref["max"]]
            kept = ndiv == 0 and not ref["diverged"] and all(mx[j] <= bound[j] for j in range(nj))
            flags = sorted(set().union(*(r["flags"] for r in runs)))
            new = [fl for fl in flags if fl not in ref_flags or name == "none"]
            rows.append({
                "controller": ctrl, "scenario": base_name, "fault": name, "description": f.description,
                "seeds": len(seed_list), "diverged": ndiv,
                "t_diverged": [r["t_diverged"] for r in runs if r["diverged"]],
                "flags": flags, "new_flags": new, "expected_flag": f.expect,
                "flagged": (f.expect in flags) if f.expect else None,
                "rms_error": rms, "max_error": mx, "error_bound": bound, "bound_kept": bool(kept),
                "saturated_samples": max(r["saturated"] for r in runs), "urdf": urdf,
            })
    return rows


def _is_urdf(sc: Scenario) -> bool:
    from ..sim.scenario import UrdfArm
    return isinstance(sc.arm, UrdfArm)


def _mrad(v) -> str:
    return "/".join("—" if not math.isfinite(x) else f"{x * 1e3:.1f}" for x in v)


def markdown_table(rows: list[dict]) -> str:
    """The rows as a markdown table, with a per-controller survival line."""
    es = "/".join(f"e{j + 1}" for j in range(len(rows[0]["rms_error"]) if rows else 2))   # every joint
    lines = [f"| controller | fault | diverged | flags raised (new) | expected flag | rms {es} [mrad] "
             f"| max {es} [mrad] | bound {es} [mrad] | bound kept |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        div = f"{r['diverged']}/{r['seeds']}" if r["diverged"] else f"no ({r['seeds']})"
        if r["expected_flag"]:
            exp = f"{r['expected_flag']}: " + ("yes" if r["flagged"] else "**no**")
        else:
            exp = "— (undetectable)" if r["fault"] != "none" else "—"
        lines.append(f"| {r['controller']} | {r['fault']} | {div} | {', '.join(r['new_flags']) or '—'} | {exp} "
                     f"| {_mrad(r['rms_error'])} | {_mrad(r['max_error'])} | {_mrad(r['error_bound'])} "
                     f"| {'yes' if r['bound_kept'] else '**no**'} |")
    lines.append("")
    by = {}
    for r in rows:
        if r["fault"] != "none":
            by.setdefault(r["controller"], ([], [], []))
            kept, div, deg = by[r["controller"]]
            (kept if r["bound_kept"] else div if r["diverged"] else deg).append(r["fault"])
    skipped = {r["controller"] for r in rows if r.get("urdf")}
    for c, (kept, div, deg) in by.items():
        lines.append(f"- **{c}** keeps the bound under: {', '.join(kept) or '—'}; degrades beyond it under: "
                     f"{', '.join(deg) or '—'}; diverges under: {', '.join(div) or '—'}"
                     + (f"; not run (a URDF arm's actuator limit is its effort limit): {', '.join(PAPER_ARM_ONLY)}."
                        if c in skipped else "."))
    return "\n".join(lines)


def _intro(t_end: float, seeds: int, scenarios=None, freeze_start: float | None = None) -> list[str]:
    which = CONTROLLERS if scenarios is None else scenarios
    t_f = min(5.0, 0.4 * t_end) if freeze_start is None else freeze_start
    return [
        f"Every fault under every controller; runs of {t_end:g} s on the scenarios "
        f"({', '.join(f'{c}: {s}' for c, s in which.items())}). Random faults: worst of "
        f"{seeds} seed(s) (simulation.seed = 0..{seeds - 1}); deterministic faults: one run. "
        f"The freezes start at {t_f:g} s.",
        "",
        f"*bound kept*: no divergence and max |e| (true angles) ≤ {BOUND_FACTOR:g} × the no-fault run's "
        "max |e| on every joint, in every seed. *flags raised (new)*: controller fault flags not "
        "already raised in the no-fault run. *diverged*: |θ| past simulation.bound (2π) or a "
        "non-finite state. Errors of diverged runs are left out (—).", ""]


def fault_report(t_end: float | None = None, seeds: int = 3) -> dict:
    """The fault table as a section of ``pidac reproduce``'s report: {"markdown", "rows", "claims"}."""
    t_end = 15.0 if t_end is None else t_end
    rows = fault_rows(t_end=t_end, seeds=seeds)
    md = ["## Faults", ""] + _intro(t_end, seeds) + [markdown_table(rows), "",
          "Fault definitions: " + "; ".join(f"`{f.name}`: {f.description}" for f in FAULTS) + ".", ""]
    return {"markdown": "\n".join(md), "rows": rows, "claims": []}


def fault_table(out: str | Path, t_end: float = 15.0, seeds: int = 3, scenarios=None,
                freeze_start: float | None = None) -> Path:
    """Run the table and write ``out/faults.md`` and ``out/faults.json`` (atomically);
    ``scenarios``, ``freeze_start`` as :func:`fault_rows`."""
    from ..sim.output import atomic_dir, check_writable, to_json
    out = check_writable(out)
    if scenarios is not None:
        for name in scenarios:           # each checked before anything runs
            load_scenario(name)
        scenarios = {str(name): str(name) for name in scenarios}
    rows = fault_rows(t_end=t_end, seeds=seeds, scenarios=scenarios, freeze_start=freeze_start)
    lines = ["# Fault table", ""] + _intro(t_end, seeds, scenarios, freeze_start) + [
        markdown_table(rows), "", "Fault definitions:", ""]
    lines += [f"- `{f.name}`: {f.description}" for f in FAULTS]
    with atomic_dir(out) as tmp:
        (tmp / "faults.md").write_text("\n".join(lines) + "\n")
        (tmp / "faults.json").write_text(to_json({"t_end": t_end, "seeds": seeds, "bound_factor": BOUND_FACTOR,
                                                  "freeze_start": freeze_start,
                                                  "controllers": CONTROLLERS, "rows": rows}) + "\n")
    return Path(out) / "faults.md"
