"""The ``pidac`` command line: a thin layer over the Python API.

Every user error (bad scenario, bad option, missing file, unwritable folder) prints one line
``pidac: error: ...`` on stderr and exits with status 2; nothing is half written.
"""
from __future__ import annotations

import argparse
import importlib
import math
import os
import sys

__all__ = ["main"]


class UserError(Exception):
    """A problem with the user's input, reported in one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise UserError(f"{message} (see `{self.prog} --help`)")


def _t_end(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--t-end must be a number of seconds, got {s!r}") from None
    if not (math.isfinite(v) and 0 < v <= 1e6):
        raise argparse.ArgumentTypeError(f"--t-end must be finite and in (0, 1e6] s, got {s!r}")
    return v


def positive_int(s: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {s!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {s!r}")
    return v


def _seed(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seed must be an integer, got {s!r}") from None
    if not 0 <= v < 2**63:
        raise argparse.ArgumentTypeError(f"--seed must be in [0, 2**63), got {s!r}")
    return v


def _freeze_start(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--freeze-start must be a number of seconds, got {s!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"--freeze-start must be finite and > 0 s, got {s!r}")
    return v


def _hours(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--hours must be a number, got {s!r}") from None
    if not (math.isfinite(v) and 0 < v <= 24):
        raise argparse.ArgumentTypeError(f"--hours must be in (0, 24], got {s!r}")
    return v


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="pidac", description="PID-DAC with ESDS and online identification for robot arms with "
                "any number of joints (the paper's arm, URDF arms): simulate, reproduce the "
                "paper, compare, sweep, run in real time, benchmark.")
    from . import __version__
    p.add_argument("--version", action="version", version=f"pidac {__version__}")
    sub = p.add_subparsers(dest="cmd", required=True, parser_class=_Parser)

    s = sub.add_parser("scenarios", help="list the built-in scenarios, or print one as TOML")
    s.add_argument("--show", metavar="NAME", help="print the TOML of a built-in scenario")

    r = sub.add_parser("run", help="run one scenario and write summary.json, log.csv and figures")
    r.add_argument("scenario", help="built-in scenario name or path to a TOML file")
    r.add_argument("--out", required=True, help="output folder")
    r.add_argument("--t-end", type=_t_end, help="override the duration [s]")
    r.add_argument("--plant", choices=["native", "mujoco"], help="override the plant")
    r.add_argument("--seed", type=_seed, help="override the seed (faults, start perturbation)")
    r.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    r.add_argument("--controller-from", metavar="DIR", help="step the plant with the C controller "
                   "exported into DIR (`pidac export c`) instead of the Python one")

    rp = sub.add_parser("reproduce", help="run every paper scenario and write DIR/report.md")
    rp.add_argument("--out", required=True, help="output folder")
    rp.add_argument("--t-end", type=_t_end, help="override the duration of every run [s]")
    rp.add_argument("--seeds", type=positive_int, default=5, help="seeds for the studies (default 5)")
    rp.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo experiment (Figs. 9-11)")
    rp.add_argument("--no-analysis", action="store_true",
                    help="skip the stability analysis, the tuned designs and the differentiators")
    rp.add_argument("--workers", type=positive_int,
                    help="processes for the report's independent parts (default: the cores available)")

    f = sub.add_parser("faults", help="run every fault under every controller; write DIR/faults.md")
    f.add_argument("--out", required=True, help="output folder")
    f.add_argument("--t-end", type=_t_end, default=15.0, help="duration of each run [s]")
    f.add_argument("--scenario", nargs="+", metavar="NAME", help="scenarios (names or TOML paths) instead of "
                   "the paper's three controllers")
    f.add_argument("--seeds", type=positive_int, default=3, help="seeds of the random faults (default 3)")
    f.add_argument("--freeze-start", type=_freeze_start, metavar="S",
                   help="when the encoder freezes start [s] (default min(5, 0.4·t_end))")

    sk = sub.add_parser("soak", help="long PID-DAC+SI run: finiteness, P ≻ 0, bounded error")
    sk.add_argument("--hours", type=_hours, default=1.0, help="simulated hours (default 1)")
    sk.add_argument("--json", metavar="FILE", help="write the result as JSON")

    b = sub.add_parser("bench", help="timing of the blocks, the controller step and whole runs")
    b.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    b.add_argument("--quick", action="store_true", help="fewer repetitions (a smoke run, about 30 s)")
    b.add_argument("--large", action="store_true",
                   help="also the scale figures: the 10,000-run sweep, the 60 s real-time run (minutes)")
    b.add_argument("--only", metavar="NAME", nargs="+", help="only these benchmarks (e.g. bench_rls bench_loop)")
    for mod in _EXTENSIONS:
        importlib.import_module(f".{mod}", __package__).add_parser(sub)
    return p


def _cmd_scenarios(a) -> int:
    from .sim.scenario import builtin_names, builtin_text, load_scenario
    if a.show:
        sys.stdout.write(builtin_text(a.show))
        return 0
    for n in builtin_names():
        print(f"{n:32s} {load_scenario(n).description}")
    return 0


def _cmd_run(a) -> int:
    from .sim.output import check_writable, write_run
    from .sim.simulate import simulate
    check_writable(a.out)
    if a.controller_from:
        from .export.loader import ExportError, load_for
        try:
            c = load_for(a.controller_from, a.scenario)
            from .export.loader import simulate_with
            res = simulate_with(a.scenario, c, t_end=a.t_end, plant=a.plant, seed=a.seed)
        except ExportError as e:
            raise UserError(str(e)) from None
    else:
        res = simulate(a.scenario, t_end=a.t_end, plant=a.plant, seed=a.seed)
    write_run(res, a.out, figures=not a.no_figures)
    s = res.summary()
    state = f"DIVERGED at t = {s['t_diverged']:.3f} s" if s["diverged"] else (
        "rms error " + ", ".join(f"{v * 1e3:.3f}" for v in s["rms_error"]) + " mrad")
    what = "summary.json, log.csv" + ("" if a.no_figures else ", figures")
    print(f"{s['scenario']}: {state}; wrote {what} to {a.out}")
    return 0


def _cmd_reproduce(a) -> int:
    from .sim.output import check_writable
    from .paper.report import reproduce
    check_writable(a.out)
    path = reproduce(out=a.out, t_end=a.t_end, seeds=a.seeds, mujoco=not a.no_mujoco, analysis=not a.no_analysis,
                     workers=a.workers)
    print(f"report: {path}")
    return 0


def _cmd_faults(a) -> int:
    from .paper.fault_table import fault_table
    from .sim.output import check_writable
    check_writable(a.out)
    if a.freeze_start is not None and a.freeze_start >= a.t_end:
        print(f"pidac: error: --freeze-start {a.freeze_start:g} s is not before --t-end {a.t_end:g} s",
              file=sys.stderr)
        return 2
    path = fault_table(out=a.out, t_end=a.t_end, seeds=a.seeds, scenarios=a.scenario,
                       freeze_start=a.freeze_start)
    print(f"fault table: {path}")
    return 0


def _cmd_soak(a) -> int:
    from .paper.soak import soak
    r = soak(hours=a.hours, json_path=a.json)
    print(r.text())
    return 0 if r.ok else 1


def _cmd_bench(a) -> int:
    from .bench import run_bench
    from .bench import MODULES
    bad = [m for m in (a.only or ()) if m not in MODULES]
    if bad:
        raise UserError(f"unknown benchmark {bad[0]!r}; choose from {', '.join(MODULES)}")
    run_bench(json_path=a.json, quick=a.quick, only=tuple(a.only) if a.only else None, large=a.large)
    return 0


# rooms that bring their own subcommands: each module has add_parser(subparsers) and run(args)
_EXTENSIONS = {"sweep.cli": ("sweep",), "rt.cli": ("plant-server", "control"),
               "analysis.cli": ("analyze", "tune", "design"), "paper.robots": ("robots",),
               "paper.compare_report": ("compare",), "export.cli": ("export",)}


def _dispatch(a) -> int:
    for mod, cmds in _EXTENSIONS.items():
        if a.cmd in cmds:
            return importlib.import_module(f".{mod}", __package__).run(a)
    return {"scenarios": _cmd_scenarios, "run": _cmd_run, "reproduce": _cmd_reproduce,
            "faults": _cmd_faults, "soak": _cmd_soak, "bench": _cmd_bench}[a.cmd](a)


def main(argv=None) -> int:
    """The ``pidac`` command line: parse argv, run the subcommand; returns the exit status (2 with one
    ``pidac: error:`` line on bad input)."""
    try:
        from pydantic import ValidationError

        from .sim.output import OutputError
        from .sim.scenario import ScenarioError, one_line
    except ImportError as e:       # installed without its dependencies (e.g. --no-deps)
        print(f"pidac: error: the command line needs {e.name}: pip install 'pidac[all]'", file=sys.stderr)
        return 2
    try:
        return _dispatch(_parser().parse_args(argv))
    except BrokenPipeError:        # e.g. `pidac scenarios | head -1`: stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (UserError, ScenarioError, OutputError) as e:
        msg = str(e)
    except ValidationError as e:
        msg = one_line(e, e.title)
    except MemoryError:
        msg = "out of memory (shorten the run or raise simulation.log_stride)"
    except ImportError as e:
        msg = f"{e}"
    except (ValueError, OSError) as e:
        msg = f"{type(e).__name__}: {e}".splitlines()[0]
    except KeyboardInterrupt:
        print("pidac: interrupted", file=sys.stderr)
        return 130
    print(f"pidac: error: {msg}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
