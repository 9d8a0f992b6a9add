"""``pidac analyze`` and ``pidac tune``: the command-line layer over :mod:`pidac.analysis`.

    pidac analyze SCENARIO [--delay D] [--json FILE] [--out DIR]
    pidac tune SCENARIO --delay D --noise SIGMA [--gain-margin-db 6] [--phase-margin-deg 45]
               [--max-torque-noise 0.1] [--min-delay-margin 1] [--maxiter N] --out tuned.toml

``tune`` takes the paper arm's scenarios and URDF arms' (per-joint scales of the gain rule's
gains, :mod:`pidac.analysis.tuner`).

Errors are one line (``pidac: error: ...``, exit 2, by :func:`pidac.cli.main`); outputs are
written through a temporary file or folder and moved into place.
"""
from __future__ import annotations

import argparse
import math
import sys

__all__ = ["COMMANDS", "add_parser", "run"]

COMMANDS = ("analyze", "tune", "design")


def _delay(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--delay must be a whole number of samples, got {s!r}") from None
    if not 0 <= v <= 50:
        raise argparse.ArgumentTypeError(f"--delay must be in [0, 50] samples, got {s!r}")
    return v


def _nonneg(name):
    def parse(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {s!r}") from None
        if not (math.isfinite(v) and v >= 0):
            raise argparse.ArgumentTypeError(f"{name} must be finite and >= 0, got {s!r}")
        return v
    return parse


def add_parser(sub) -> None:
    """Register ``analyze`` and ``tune`` on the ``pidac`` sub-command parser ``sub``."""
    a = sub.add_parser("analyze", help="linearized sampled loop: poles, margins, noise gain, verdict")
    a.add_argument("scenario", help="built-in scenario name or path to a TOML file")
    a.add_argument("--delay", type=_delay, help="actuator delay [samples] (default: the scenario's faults.delay)")
    a.add_argument("--json", metavar="FILE", help="write the result as JSON")
    a.add_argument("--out", metavar="DIR", help="write bode.png, nyquist.png and analysis.json")
    t = sub.add_parser("tune", help="choose gains, LPF and ESDS for the best predicted tracking under margins")
    t.add_argument("scenario", help="built-in scenario name or path to a TOML file")
    t.add_argument("--delay", type=_delay, required=True, help="actuator delay to tolerate [samples]")
    t.add_argument("--noise", type=_nonneg("--noise"), required=True, help="sensor noise σ before the encoder [rad]")
    t.add_argument("--gain-margin-db", type=_nonneg("--gain-margin-db"), default=6.0)
    t.add_argument("--phase-margin-deg", type=_nonneg("--phase-margin-deg"), default=45.0)
    t.add_argument("--max-torque-noise", type=_nonneg("--max-torque-noise"), default=0.1,
                   help="bound on the RMS torque the noise causes [N m] (default 0.1)")
    t.add_argument("--min-delay-margin", type=_nonneg("--min-delay-margin"), default=1.0,
                   help="further delay margin to keep with --delay in the loop [samples] (default 1)")
    t.add_argument("--spike", type=_nonneg("--spike"), default=0.0,
                   help="reading spike [rad] each ESDS must take without leaving its linear region")
    t.add_argument("--reference-rms", metavar="R1,R2", help="minimize max_j RMS_j / R_j [mrad] (default: "
                   "the RMS over the joints)")
    t.add_argument("--maxiter", type=int, default=20, help="generations of the search (default 20)")
    t.add_argument("--popsize", type=int, default=8, help="population per parameter (default 8)")
    t.add_argument("--methods", default="euler,semi-implicit", help="ESDS discretizations to search "
                   "(comma-separated; default euler,semi-implicit)")
    t.add_argument("--out", required=True, metavar="FILE", help="tuned scenario TOML to write")
    d = sub.add_parser("design", help="working, margined PID / PID-DAC / PID-DAC+SI scenarios for a URDF arm")
    d.add_argument("urdf", help="the arm's URDF file")
    d.add_argument("--payload-frame", required=True, metavar="F", help="link carrying the payload")
    d.add_argument("--payload-mass", type=_nonneg("--payload-mass"), metavar="KG",
                   help="initial payload [kg] (default 5 %% of the arm's mass; it triples at 7.5 s)")
    d.add_argument("--lock", nargs="+", default=(), metavar="JOINT", help="joints fixed at 0")
    d.add_argument("--home", nargs="+", type=float, metavar="Q", help="home posture [rad], one per joint "
                   "(default: the middle of the joint limits)")
    d.add_argument("--amplitude", nargs="+", type=float, metavar="A", help="task amplitude [rad], one or "
                   "one per joint (default 0.3, cut to the limits)")
    d.add_argument("--encoder-bits", type=int, default=17, metavar="B", help="encoder resolution 2π/2^B (default 17)")
    d.add_argument("--delay", type=_delay, default=1, help="actuator delay the margins are taken with [samples] "
                   "(default 1)")
    d.add_argument("--check-seconds", type=_nonneg("--check-seconds"), default=3.0,
                   help="length of each check run [s] (default 3; 0: none)")
    d.add_argument("--out", required=True, metavar="DIR", help="output folder")


def _q(q, nd: int) -> str:
    """A posture as [q1, q2, ...] with nd decimals."""
    return "[" + ", ".join(f"{v:.{nd}f}" for v in q) + "]"


def _fmt(v, unit="", nd=2) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
    return f"{v:.{nd}f}{unit}"


def _analyze(a) -> int:
    from pathlib import Path

    from ..sim.output import (
        atomic_dir,
        check_json_path,
        check_writable,
        to_json,
        write_json_atomic,
    )
    from ..sim.scenario import load_scenario
    from .analyze import analyze
    jp = check_json_path(a.json)
    if a.out:
        check_writable(a.out)
    sc = load_scenario(a.scenario)
    r = analyze(sc, delay=a.delay)
    w = r.worst
    frozen = ("stable at every configuration" if r.frozen_stable else
              f"unstable near θ = {_q(w.q, 2)} rad, growth over the longest unstable stretch "
              f"{_fmt(r.pass_growth, nd=3)} (limit {r.growth_limit:g})")
    print(f"{sc.name}: {'STABLE' if r.stable else 'UNSTABLE'} with {r.delay} samples of delay (frozen-time: {frozen})")
    print(f"  max pole modulus {r.max_pole_modulus:.4f}; critical pole {r.critical_pole_hz:.2f} Hz, "
          f"|p| = {r.critical_pole_modulus:.4f} at θ = {_q(w.q, 3)} rad")
    print(f"  gain margin {_fmt(r.gain_margin_db, ' dB')}, phase margin {_fmt(r.phase_margin_deg, '°', 1)}, "
          f"delay margin {_fmt(r.delay_margin_samples, ' samples')}")
    print(f"  noise gain {_fmt(r.noise_gain, ' N m/rad', 0)} (torque RMS {_fmt(r.noise_gain * r.quantization_rms, ' N m', 3)} "
          f"from the encoder's quantization); ESDS linear under it: {_fmt(r.esds_linear)}")
    text = to_json(r.to_dict()) + "\n"
    if jp is not None:
        write_json_atomic(jp, text)
    if a.out:
        from .access import loop_spec
        from .loop import sampled_loop
        spec = loop_spec(sc, delay=a.delay)
        with atomic_dir(a.out) as tmp:
            from .plots import plot_loop
            plot_loop(sampled_loop(spec, w.t, r.delay), tmp, f"{sc.name}, delay {r.delay}, θ = {_q(w.q, 2)}",
                      w.stable)
            (tmp / "analysis.json").write_text(text)
        print(f"wrote bode.png, nyquist.png, analysis.json to {Path(a.out)}")
    return 0


def _tune(a) -> int:
    from pathlib import Path

    from ..sim.output import OutputError, write_json_atomic
    from ..sim.scenario import load_scenario, parse_scenario
    from .tuner import Constraints, tune
    try:
        import tomli_w
    except ImportError:
        raise ImportError("pidac tune needs tomli-w: pip install 'pidac[analysis]'") from None
    out = Path(a.out)
    if out.is_dir() or not out.parent.is_dir():
        raise OutputError(f"--out {out}: not a file in an existing folder")
    if a.maxiter < 1 or a.popsize < 1:
        raise ValueError(f"--maxiter and --popsize must be >= 1, got {a.maxiter}, {a.popsize}")
    methods = tuple(a.methods.split(","))
    from ..blocks.esds import ESDS_METHODS
    if not methods or any(m not in ESDS_METHODS for m in methods):
        raise ValueError(f"--methods must name ESDS discretizations from {sorted(ESDS_METHODS)}, got {a.methods!r}")
    ref = None
    if a.reference_rms:
        try:
            ref = tuple(float(v) * 1e-3 for v in a.reference_rms.split(","))
        except ValueError:
            raise ValueError(f"--reference-rms must be numbers in mrad separated by commas, got {a.reference_rms!r}") from None
    sc = load_scenario(a.scenario)
    cons = Constraints(delay=a.delay, noise=a.noise, gain_margin_db=a.gain_margin_db,
                       phase_margin_deg=a.phase_margin_deg, max_torque_noise=a.max_torque_noise,
                       spike=a.spike, reference_rms=ref, min_delay_margin=a.min_delay_margin)

    def progress(method, k, log):
        print(f"  [{method}] {k} designs evaluated", file=sys.stderr, flush=True)

    r = tune(sc, cons, maxiter=a.maxiter, popsize=a.popsize, methods=methods, progress=progress)
    e = r.evaluation
    name = out.stem
    desc = (f"{sc.name} tuned by pidac tune (delay {a.delay}, noise {a.noise:g} rad, GM {a.gain_margin_db:g} dB, "
            f"PM {a.phase_margin_deg:g}°, torque noise {a.max_torque_noise:g} N m, spike {a.spike:g} rad): "
            f"predicted RMS after the change {'/'.join(f'{v * 1e3:.2f}' for v in e.rms_after_joints)} mrad"
            + ("" if e.feasible else "; NO design met every constraint: least violation"))
    data = r.scenario_dict(sc, name, desc)
    parse_scenario(data, source=str(out))          # what is written is a valid scenario
    write_json_atomic(out, tomli_w.dumps(data))
    print(f"{'feasible' if e.feasible else 'INFEASIBLE (least violation)'}: predicted RMS after the change "
          f"{', '.join(f'{v * 1e3:.2f}' for v in e.rms_after_joints)} mrad; GM {_fmt(e.gain_margin_db, ' dB')}, "
          f"PM {_fmt(e.phase_margin_deg, '°', 1)}, delay margin {_fmt(e.delay_margin_samples)} samples with "
          f"{a.delay} in the loop; torque noise {_fmt(e.torque_noise, ' N m', 3)}")
    print(f"wrote {out}")
    return 0 if e.feasible else 1


def _design(a) -> int:
    from ..sim.output import check_writable
    from .arm_design import design
    check_writable(a.out)
    amp = None if a.amplitude is None else (a.amplitude[0] if len(a.amplitude) == 1 else a.amplitude)
    d = design(a.urdf, payload_frame=a.payload_frame, payload_mass=a.payload_mass, lock=a.lock, home=a.home,
               amplitude=amp, encoder_bits=a.encoder_bits, delay=a.delay, t_check=a.check_seconds, out=a.out,
               progress=lambda m: print(m, flush=True))
    for k, v in d.designs.items():
        rms = ", ".join(f"{x * 1e3:.3g}" for x in v.check_rms) if v.check_rms else "-"
        print(f"{d.name}-{k}: delay margin {_fmt(v.delay_margin_samples)} samples with {d.delay} of delay, "
              f"gain margin {_fmt(v.gain_margin_db, ' dB')}, phase margin {_fmt(v.phase_margin_deg, '°', 1)}; "
              f"check run RMS {rms} mrad{' DIVERGED' if v.check_diverged else ''}")
    print(f"wrote {len(d.designs)} scenarios, design.md and design.json to {a.out} in {d.seconds:.0f} s")
    return 0


def run(a) -> int:
    """Run the parsed ``analyze``, ``tune`` or ``design`` command (BLAS on one thread: small matrices)."""
    from ..sim.batch import blas_threads_limited
    with blas_threads_limited(1):
        return {"analyze": _analyze, "tune": _tune, "design": _design}[a.cmd](a)
