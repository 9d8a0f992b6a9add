"""The files :func:`pidac.analysis.arm_design.design` writes: four scenarios, design.md, design.json.

Each scenario starts with comment lines giving every choice made from the URDF and its reason,
and the margins ``pidac analyze FILE --delay D`` gives it; design.json holds the same numbers
(:class:`~pidac.analysis.arm_design.ArmDesign` as JSON), design.md a readable summary.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Options", "Task", "fmt_vec", "options_from_urdf", "scenario", "write_reports", "write_scenario"]

T_END, T_CHANGE = 15.0, 7.5          # s: the task, and the payload change half-way
MULTISINE = (0.12, 0.06, 0.03)       # rad: exciting multi-sine peaks tried in turn (the first inside the limits)

#: the improved identification of the built-in URDF scenarios (pidac/scenarios/*-pidac-si.toml)
IDENTIFICATION = {"enabled": True, "signals": "svf", "svf_cutoff_hz": 8.0, "filter_columns": True, "warmup": 0.3,
                  "sigma0": "nominal", "p0": 100.0, "forgetting": 1.0, "detect": True, "detect_threshold": 0.5,
                  "detect_count": 10, "blanking": 0.05, "refractory": 1.0, "reset_scope": "tip-mass",
                  "p_reset": 1.0}


@dataclass(frozen=True)
class Task:
    """The arm and the task of a design: URDF path, name, payload frame, locked joints, home [rad],
    amplitude [rad] per joint, initial payload ``mp`` [kg], joints ``n``."""
    urdf: str
    name: str
    payload_frame: str
    lock: tuple
    home: tuple
    amplitude: tuple
    mp: float
    n: int


@dataclass(frozen=True)
class Options:
    """Controller options read from the URDF, with the reasons (``choices``)."""
    torque_limit: str | None
    friction: bool
    encoder_resolution: float
    choices: tuple


def fmt_vec(v, nd: int = 4) -> str:
    """[a, b, ...] with ``nd`` significant digits."""
    return "[" + ", ".join(f"{float(x):.{nd}g}" for x in v) + "]"


def options_from_urdf(model, encoder_bits: int) -> Options:
    """torque_limit, friction feedforward and the encoder from what the URDF says (module docstring)."""
    eff = model.effort_limit
    has_eff = bool(np.any(np.isfinite(eff)))
    sig, fi = model.params(), model.friction_index
    fv, fc = sig[fi[:, 0]], sig[fi[:, 1]]
    fric = bool(np.any(fv != 0) or np.any(fc != 0))
    res = 2 * math.pi / 2 ** encoder_bits
    ch = [("torque_limit", "effort" if has_eff else "none",
           f"the URDF gives effort limits {fmt_vec(eff)} N m: the controller saturates there, as the actuator "
           "does, so the torque it remembers is the one applied" if has_eff else "the URDF gives no effort limits"),
          ("feedforward", "gravity+friction" if fric else "PID-DAC: none; PID-DAC+SI: gravity",
           (f"the URDF's <dynamics> give viscous {fmt_vec(fv)} N m s/rad and Coulomb {fmt_vec(fc)} N m friction: "
            "PID-DAC feeds forward g(θ_d) + c_v θ̇_d + c_c sgn θ̇_d from the URDF's nominal values "
            "(feedforward_source = 'nominal'), PID-DAC+SI from the identified σ̂") if fric else
           "the URDF has no <dynamics> friction or damping: PID-DAC as the paper, PID-DAC+SI with identified gravity"),
          ("encoder_resolution", f"2π/2^{encoder_bits} = {res:.4g} rad",
           f"a {encoder_bits}-bit encoder (--encoder-bits; a URDF has no sensor data)")]
    return Options(torque_limit="effort" if has_eff else None, friction=fric, encoder_resolution=res,
                   choices=tuple(ch))


def _r(v) -> list:
    return [float(f"{float(x):.6g}") for x in v]


def scenario(task: Task, opts: Options, rule, kind: str, c: float, f: float, kr: float = 1.0) -> dict:
    """The scenario data of design ``kind`` (pid, pidac, pidac-si, pidac-si-exciting) with the rule's
    gains times ``c`` (K_p and K_i also times ``kr``) and LPF cut-off ``f`` [Hz]."""
    exciting = kind.endswith("exciting")
    shift = 6.0 if exciting else 0.0
    arm = {"urdf": task.urdf, "payload_frame": task.payload_frame, "mp": task.mp}
    if task.lock:
        arm["locked_joints"] = list(task.lock)
    ctl = {"kind": "pid" if kind == "pid" else "pidac", "memory": "applied", "lpf_position": "dac-path",
           "lpf_cutoff_hz": float(f), "kp": _r(np.multiply(rule.kp, c * kr)), "ki": _r(np.multiply(rule.ki, c * kr)),
           "kd": _r(np.multiply(rule.kd, c)), "encoder_resolution": opts.encoder_resolution, "esds": "stage"}
    if opts.torque_limit:
        ctl["torque_limit"] = opts.torque_limit
    if kind != "pid":
        ctl["mass_matrix"] = "nominal"
    if kind == "pidac" and opts.friction:
        ctl.update(feedforward="gravity+friction", feedforward_source="nominal")
    if kind.startswith("pidac-si"):
        ctl.update(feedforward="gravity+friction" if opts.friction else "gravity", identification=dict(IDENTIFICATION))
    label = {"pid": "PID", "pidac": "PID-DAC (Eq. 1)", "pidac-si": "PID-DAC with online identification",
             "pidac-si-exciting": "PID-DAC with online identification after a 6 s exciting multi-sine"}[kind]
    data = {"name": f"{task.name}-{kind}",
            "description": f"{task.name}: {label}; payload {task.mp:g} -> {3 * task.mp:g} kg at "
                           f"{task.payload_frame} at {T_CHANGE + shift:g} s (written by pidac design)",
            "variant": "custom",
            "simulation": {"t_end": T_END + shift, "dt": 2e-3, "substeps": 20, "plant": "native", "friction": "tanh",
                           "friction_eps": 1e-3, "initial_angle": list(task.home)},
            "arm": arm, "payload": [{"t": T_CHANGE + shift, "mp": 3 * task.mp}],
            "reference": {"amplitude": list(task.amplitude), "period": 5.0, "offset": list(task.home)},
            "controller": ctl}
    if exciting:
        from ..sim.scenario import ScenarioError, parse_scenario
        for a in MULTISINE:
            data["reference"].update(identification_phase=shift, multisine_amplitude=a)
            try:
                parse_scenario(data, source=data["name"])
                break
            except ScenarioError:
                continue
    return data


def write_scenario(folder: Path, fname: str, data: dict, choices, delay: int) -> Path:
    """``folder/fname``: comment lines with the choices, then the TOML; checked by loading it."""
    import tomli_w

    from ..sim.scenario import load_scenario
    head = [f"# {data['name']}: written by pidac design. Choices made from the URDF, and why:"]
    head += [f"#   {k} = {v}: {why}" for k, v, why in choices]
    c = data["controller"]
    head.append(f"#   gains: the gain rule (pidac.analysis.gain_rule) times a common scale, LPF cut-off "
                f"{c['lpf_cutoff_hz']:g} Hz, chosen for a delay margin >= 1.5 samples with {delay} sample(s) "
                "of actuator delay (see design.md)")
    p = Path(folder) / fname
    p.write_text("\n".join(head) + "\n\n" + tomli_w.dumps(data))
    load_scenario(p)
    return p


def write_reports(folder: Path, d) -> None:
    """design.json and design.md for the :class:`~pidac.analysis.arm_design.ArmDesign` ``d``."""
    from ..sim.output import to_json
    data = dataclasses.asdict(d)
    for v in data["designs"].values():
        v["path"] = Path(v["path"]).name
    (Path(folder) / "design.json").write_text(to_json(data) + "\n")
    dm, gm, pm = d.floors
    lines = [f"# Design of {d.name} ({d.n} joints: {', '.join(d.joint_names)})", "",
             f"URDF `{Path(d.urdf).name}`, payload at `{d.payload_frame}`, {d.payload[0]:g} kg then "
             f"{d.payload[1]:g} kg at 7.5 s. Margins with {d.delay} sample(s) of actuator delay, as "
             f"`pidac analyze FILE --delay {d.delay}` gives them. Took {d.seconds:.1f} s.", "",
             "## Choices", "", "| option | value | why |", "|---|---|---|"]
    lines += [f"| {k} | {v} | {why} |" for k, v, why in d.choices]
    lines += ["", "## Gains", "",
              f"The gain rule (`pidac.analysis.gain_rule`): K_d,j = λ_j / (T ρ*) with λ = {fmt_vec(d.rule['lam'])} "
              f"kg m² and ρ* = {d.rule['rho']:.4g}; K_p = K_d · 1 s⁻¹, K_i = K_d / 30 s⁻². Each design takes "
              "these times the largest common scale c (and the LPF cut-off for PID-DAC; for PID K_p and K_i "
              "also times a ratio r, as an upright arm's gravity stiffness needs) that keeps the "
              f"delay margin >= {dm:g} samples, the gain margin >= {gm:g} dB and the phase margin >= {pm:g}° in "
              "the MIMO analysis at two postures of the task, and of those the largest scale, then the highest "
              "cut-off (PID: ratio). The table gives the full analysis along the task, which can find less; "
              "a design is searched again below its scale where the delay margin falls short there; a gain "
              "or phase margin below its floor there is marked BELOW and not searched again (on the Panda's "
              "PID baseline a smaller scale made the loop unstable).",
              "",
              "| design | c | K_p ratio | LPF [Hz] | K_d [N m s/rad] | gain margin [dB] | phase margin [°] | delay margin "
              "[samples] | torque noise [N m] | check run RMS [mrad] |", "|---|---|---|---|---|---|---|---|---|---|"]
    for k, v in d.designs.items():
        rms = fmt_vec(np.multiply(v.check_rms, 1e3), 3) + (" DIVERGED" if v.check_diverged else "") if v.check_rms else "—"
        gm_s = f"{v.gain_margin_db:.2f}" + ("" if v.gain_margin_db >= gm else " BELOW")     # NaN too
        pm_s = f"{v.phase_margin_deg:.1f}" + ("" if v.phase_margin_deg >= pm else " BELOW")
        dm_s = f"{v.delay_margin_samples:.2f}" + ("" if v.delay_margin_samples >= dm else " BELOW")
        lines.append(f"| `{Path(v.path).name}` | {v.scale:g} | {v.kp_ratio:g} | {v.lpf_cutoff_hz:g} | {fmt_vec(v.kd)} | "
                     f"{gm_s} | {pm_s} | {dm_s} | {v.torque_noise:.3g} | {rms} |")
    (Path(folder) / "design.md").write_text("\n".join(lines) + "\n")
