"""``pidac.design(urdf, ...)``: working, margined PID, PID-DAC and PID-DAC+SI scenarios for a URDF arm.

Steps (each choice is written, with its reason, in the files; :mod:`.arm_design_files`):

1. the arm: :func:`pidac.models.urdf.from_urdf` with the payload frame and locked joints (every
   check of a user's URDF applies: a one-line error on bad input);
2. the task θ_d = home + A sin(2π t / P), P = 5 s: ``home`` inside the joint limits (default:
   the middle of each joint's limits, 0 where a joint has none); A (default 0.3 rad) cut per joint
   to keep θ_d at least ``LIMIT_GAP`` inside the position limits and |θ̇_d| = 2π A / P below
   ``SPEED_SHARE`` of the velocity limit;
3. options from the URDF: ``torque_limit = "effort"`` where it has effort limits; where it has
   ``<dynamics>`` friction or damping, friction feedforward (PID-DAC: from the URDF's nominal
   values, ``feedforward_source = "nominal"``; PID-DAC+SI: from the identified σ̂);
4. gains: the gain rule (:func:`pidac.analysis.gain_rule.rule_gains`, K_d = λ/(T ρ*)) times a
   common scale c, and for PID-DAC the LPF cut-off f, chosen under the MIMO analysis with
   ``delay`` samples of actuator delay (:func:`pidac.analysis.analyze_spec`): for each f in
   ``CUTOFFS`` the largest c in ``SCALES`` whose loop is stable with delay margin >= ``MIN_DM``
   (plus ``SEARCH_SLACK`` in the two-configuration search), gain margin >= ``MIN_GM_DB`` and
   phase margin >= ``MIN_PM_DEG``; among those the largest c, then the highest cut-off (the
   stiffest loop that keeps the margins). For PID the second axis is r in ``KP_RATIOS`` (K_p, K_i times r) instead
   of the cut-off, which PID does not use. The written files are analysed again as ``pidac analyze FILE --delay D``
   does (six configurations); a design below ``MIN_DM`` there is searched again below its scale;
5. a check run of each design (``t_check`` seconds) gives RMS per joint.

Per-joint scales (rather than one c) are what ``pidac tune`` searches, at a larger cost.
"""
from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CUTOFFS", "ArmDesign", "DesignedController", "SCALES", "design"]

SCALES = (1.0, 0.7, 0.5, 0.35, 0.25, 0.18, 0.125, 0.09, 0.06, 0.04)   # common scale c of the rule's gains
CUTOFFS = (4.0, 2.0, 1.0, 0.5)     # Hz, LPF of the DAC path (4 Hz: the built-ins')
KP_RATIOS = (1.0, 2.0, 4.0, 8.0, 16.0, 32.0)   # PID: K_p and K_i times r (the rule's K_p = K_d · 1 s⁻¹ can be below
                                   # the gravity stiffness of an upright arm, which PID-DAC's DAC takes)
MIN_DM, SEARCH_SLACK = 1.5, 0.15   # samples: delay margin with ``delay`` in the loop (issue 21 target)
MIN_GM_DB, MIN_PM_DEG = 3.0, 15.0   # floors only: the delay margin is the design target
LIMIT_GAP, SPEED_SHARE = 0.05, 0.8   # rad from the position limits; share of the velocity limit
PERIOD, DT = 5.0, 2e-3
EXCITE = 6.0                       # s of exciting multi-sine before the task (the -exciting design)
KINDS = ("pid", "pidac", "pidac-si", "pidac-si-exciting")


@dataclass(frozen=True)
class DesignedController:
    """One written design: its file, gains [N m/rad, N m/(rad s), N m s/rad], LPF cut-off [Hz],
    the scale c of the rule's gains, the margins ``pidac analyze FILE --delay D`` gives (gain
    [dB], phase [deg], delay [samples], torque noise [N m RMS]), and the check run's RMS [rad];
    ``kp_ratio`` r multiplies the rule's K_p and K_i (PID only; 1 for PID-DAC)."""
    kind: str
    path: str
    scale: float
    kp_ratio: float
    kp: tuple
    ki: tuple
    kd: tuple
    lpf_cutoff_hz: float
    stable: bool
    gain_margin_db: float
    phase_margin_deg: float
    delay_margin_samples: float
    torque_noise: float
    check_rms: tuple = ()
    check_diverged: bool = False


@dataclass(frozen=True)
class ArmDesign:
    """What :func:`design` wrote: the arm, the task, the choices (option, value, reason), the rule,
    each design, the folder, and the seconds it took."""
    name: str
    urdf: str
    n: int
    joint_names: tuple
    delay: int
    home: tuple
    amplitude: tuple
    payload_frame: str
    payload: tuple            # (initial, after the change) [kg]
    choices: tuple            # ((key, value, reason), ...)
    rule: dict
    designs: dict = field(default_factory=dict)
    out: str = ""
    seconds: float = 0.0
    floors: tuple = (MIN_DM, MIN_GM_DB, MIN_PM_DEG)   # (delay [samples], gain [dB], phase [°]) margins asked

    @property
    def min_delay_margin(self) -> float:
        """The smallest delay margin [samples] over the written designs."""
        return min(d.delay_margin_samples for d in self.designs.values())


def _home(model, home):
    from ..models.urdf_config import check_posture
    lim = model.position_limits
    if home is None:
        bounded = np.isfinite(lim).all(axis=1)      # a continuous joint's limits are ±inf
        mid = np.clip(0.0, lim[:, 0], lim[:, 1])      # 0, or the finite bound of a one-sided limit
        mid[bounded] = lim[bounded].mean(axis=1)
        return mid, "the middle of each joint's URDF limits (0 where a joint has none, within a one-sided one)"
    q = np.asarray(home, float).reshape(-1)
    if q.shape != (model.n,) or not np.all(np.isfinite(q)):
        raise ValueError(f"--home needs {model.n} finite values (one per joint: {', '.join(model.joint_names)}), "
                         f"got {list(np.atleast_1d(home))}")
    check_posture(model, q, "--home")
    return q, "given (--home)"


def _amplitude(model, home, amplitude):
    lim, vel = model.position_limits, model.velocity_limit
    room = np.minimum(home - lim[:, 0], lim[:, 1] - home) - LIMIT_GAP
    vmax = SPEED_SHARE * vel * PERIOD / (2 * math.pi)
    if amplitude is not None:
        a = np.broadcast_to(np.asarray(amplitude, float), (model.n,)).copy()
        bad = np.flatnonzero((a > room) | (a > vmax) | ~np.isfinite(a) | (a < 0))
        if bad.size:
            j = int(bad[0])
            raise ValueError(f"--amplitude {a[j]:g} rad takes joint {j + 1} ({model.joint_names[j]}) within "
                             f"{LIMIT_GAP:g} rad of its limits or past {SPEED_SHARE:g} of its velocity limit "
                             f"(at most {max(min(room[j], vmax[j]), 0.0):.3g} rad here)")
        return a, "given (--amplitude)"
    a = np.minimum(0.3, np.minimum(room, vmax))
    if np.any(a <= 0.01):
        j = int(np.argmin(a))
        raise ValueError(f"joint {j + 1} ({model.joint_names[j]}) has no room for a task about the home "
                         f"posture: give --home further from its limits")
    why = (f"0.3 rad, cut per joint to stay {LIMIT_GAP:g} rad inside the position limits and below "
           f"{SPEED_SHARE:g} of the velocity limit (|dθ_d/dt| = 2π A / {PERIOD:g} s)")
    return a, why


def _payload(model, urdf_root, payload_mass):
    if payload_mass is not None:
        if not (math.isfinite(payload_mass) and payload_mass >= 0):
            raise ValueError(f"--payload-mass must be finite and >= 0 [kg], got {payload_mass!r}")
        return float(payload_mass), "given (--payload-mass)"
    total = sum(float(m.get("value", 0)) for m in urdf_root.iter("mass"))
    mp = float(f"{0.05 * total:.2g}")
    return mp, f"5 % of the URDF's total mass ({total:.3g} kg), rounded"


def design(urdf, *, payload_frame: str, out, payload_mass: float | None = None, lock=(), home=None,
           amplitude=None, encoder_bits: int = 17, delay: int = 1, name: str | None = None,
           t_check: float = 3.0, progress=None) -> ArmDesign:
    """Design and write PID, PID-DAC and PID-DAC+SI scenarios for the arm of ``urdf`` (module
    docstring) into the folder ``out``: NAME-pid.toml, NAME-pidac.toml, NAME-pidac-si.toml,
    NAME-pidac-si-exciting.toml, design.md and design.json. ``payload_frame``: the link carrying
    the payload, ``payload_mass`` [kg] its initial mass (default 5 % of the arm's; it triples at
    7.5 s), ``lock``: joints fixed at 0, ``home`` [rad] (n,), ``amplitude`` [rad] (one or n),
    ``encoder_bits``: the encoder's resolution 2π/2^bits, ``delay`` [samples] of actuator delay the
    margins are taken with, ``t_check`` [s] of each check run (0: none). Returns an :class:`ArmDesign`;
    ValueError (one line) on bad input, and then nothing is written."""
    from ..models.urdf import _read, from_urdf
    from ..sim.batch import blas_threads_limited
    from . import arm_design_files as files
    t0 = time.perf_counter()
    say = progress or (lambda msg: None)
    if not (isinstance(delay, int) and 0 <= delay <= 50):
        raise ValueError(f"--delay must be a whole number of samples in [0, 50], got {delay!r}")
    if not (isinstance(encoder_bits, int) and 8 <= encoder_bits <= 32):
        raise ValueError(f"--encoder-bits must be a whole number in [8, 32], got {encoder_bits!r}")
    if not (isinstance(t_check, (int, float)) and 0 <= t_check <= 60):
        raise ValueError(f"t_check must be in [0, 60] s, got {t_check!r}")
    path = os.path.abspath(os.fspath(urdf))
    _, root = _read(path)
    lock = tuple(lock or ())
    model = from_urdf(path, payload_frame=payload_frame, locked_joints=lock)
    q0, home_why = _home(model, home)
    amp, amp_why = _amplitude(model, q0, amplitude)
    mp, mp_why = _payload(model, root, payload_mass)
    name = name or (root.get("name") or os.path.splitext(os.path.basename(path))[0])
    from .gain_rule import rule_gains
    rule = rule_gains(model.with_payload(mp), q0=q0, amplitude=amp, period=PERIOD, dt=DT)
    opts = files.options_from_urdf(model, encoder_bits)
    task = files.Task(urdf=path, name=name, payload_frame=payload_frame, lock=lock, home=tuple(map(float, q0)),
                      amplitude=tuple(map(float, amp)), mp=mp, n=model.n)
    choices = [("home", files.fmt_vec(q0), home_why), ("amplitude", files.fmt_vec(amp), amp_why),
               ("payload", f"{mp:g} kg -> {3 * mp:g} kg at 7.5 s", mp_why), *opts.choices]
    say(f"{name}: {model.n} joints; rule ρ* = {rule.rho:.3f}; searching the designs with {delay} sample(s) of delay")
    result = {}
    with blas_threads_limited(1):
        chosen = {}
        for kind in ("pid", "pidac"):
            chosen[kind] = _search(files.scenario(task, opts, rule, kind, 1.0, 4.0, 1.0), rule, kind, delay, say)
    from ..sim.output import atomic_dir
    with atomic_dir(out) as staged, blas_threads_limited(1):
        for kind in KINDS:
            base = "pid" if kind == "pid" else "pidac"
            c, f, kr = chosen[base]
            for _ in range(4):            # the full analysis may find less than the search: step down
                data = files.scenario(task, opts, rule, kind, c, f, kr)
                p = files.write_scenario(staged, f"{name}-{kind}.toml", data, choices, delay)
                r = _full_analysis(p, delay)
                if (r.stable and r.delay_margin_samples >= MIN_DM) or kind.startswith("pidac-si"):
                    break
                c = _below(c)
                chosen[base] = (c, f, kr)
            result[kind] = _designed(kind, p, c, kr, data, r)
            say(f"  {kind}: c = {c:g}, cut-off {f:g} Hz: delay margin {r.delay_margin_samples:.2f} samples, "
                f"gain margin {r.gain_margin_db:.2f} dB, phase margin {r.phase_margin_deg:.1f}°")
        if t_check > 0:
            result = {k: _check(v, t_check, say) for k, v in result.items()}
        d = ArmDesign(name=name, urdf=path, n=model.n, joint_names=tuple(model.joint_names), delay=delay,
                      home=task.home, amplitude=task.amplitude, payload_frame=payload_frame, payload=(mp, 3 * mp),
                      choices=tuple(choices), rule={"lam": rule.lam, "rho": rule.rho, "kd": rule.kd},
                      designs=result, out=os.path.abspath(os.fspath(out)))
        d = dataclasses.replace(d, seconds=time.perf_counter() - t0)
        files.write_reports(staged, d)
    return dataclasses.replace(d, designs={k: dataclasses.replace(v, path=os.path.join(d.out, os.path.basename(v.path)))
                                           for k, v in d.designs.items()})


def _below(c: float) -> float:
    smaller = [s for s in SCALES if s < c - 1e-12]
    return smaller[0] if smaller else c * 0.7


def _ok(r, slack: float) -> bool:
    return bool(r.frozen_stable and r.delay_margin_samples >= MIN_DM + slack and r.gain_margin_db >= MIN_GM_DB
                and r.phase_margin_deg >= MIN_PM_DEG)


def _search(data: dict, rule, kind: str, delay: int, say) -> tuple:
    """(c, f, r): for each cut-off (PID: each K_p ratio) the largest feasible scale; of those the
    largest scale, then the highest cut-off (PID: ratio)."""
    from ..sim.scenario import parse_scenario
    from .access import loop_spec
    from .analyze import analyze_spec
    sc = parse_scenario(data, source=data["name"])
    spec = loop_spec(sc, delay=delay)
    best = None
    axis = [(f, 1.0) for f in CUTOFFS] if kind == "pidac" else [(CUTOFFS[0], r) for r in KP_RATIOS]
    for f, kr in axis:
        for c in SCALES:
            if best is not None and c < best[0]:
                break                     # a smaller scale cannot win
            g = {k: tuple(c * (kr if k != "kd" else 1.0) * v for v in getattr(rule, k)) for k in ("kp", "ki", "kd")}
            s = dataclasses.replace(spec, lpf_cutoff_hz=f, **g)
            if not _ok(analyze_spec(s, delay=delay, configs=2, quasi_linear=False), SEARCH_SLACK):
                continue
            say(f"  {kind}: cut-off {f:g} Hz, K_p ratio {kr:g}: largest scale {c:g}")
            if best is None or (c, f if kind == "pidac" else kr) > (best[0], best[1] if kind == "pidac" else best[2]):
                best = (c, f, kr)
            break
    if best is None:
        raise ValueError(f"{data['name']}: no scale of the gain rule down to {SCALES[-1]:g} meets the margins "
                         f"(delay margin >= {MIN_DM:g} samples with {delay} of delay, gain margin >= {MIN_GM_DB:g} dB, "
                         f"phase margin >= {MIN_PM_DEG:g}°): this arm is not served by the design")
    return best


def _full_analysis(path, delay: int):
    from .analyze import analyze
    return analyze(str(path), delay=delay)


def _designed(kind, path, c, kr, data, r) -> DesignedController:
    ctl = data["controller"]
    return DesignedController(kind=kind, path=str(path), scale=float(c), kp_ratio=float(kr), kp=tuple(ctl["kp"]), ki=tuple(ctl["ki"]),
                              kd=tuple(ctl["kd"]), lpf_cutoff_hz=float(ctl["lpf_cutoff_hz"]), stable=bool(r.stable),
                              gain_margin_db=float(r.gain_margin_db), phase_margin_deg=float(r.phase_margin_deg),
                              delay_margin_samples=float(r.delay_margin_samples),
                              torque_noise=float(r.noise_gain * r.quantization_rms))


def _check(d: DesignedController, t_check: float, say) -> DesignedController:
    from ..sim.simulate import simulate
    res = simulate(d.path, t_end=t_check + (EXCITE if d.kind.endswith("exciting") else 0.0))
    rms = tuple(float(v) for v in res.summary()["rms_error"])
    say(f"  check run {d.kind}: RMS " + ", ".join(f"{v * 1e3:.3g}" for v in rms) + " mrad"
        + (" (DIVERGED)" if res.diverged else ""))
    return dataclasses.replace(d, check_rms=rms, check_diverged=bool(res.diverged))
