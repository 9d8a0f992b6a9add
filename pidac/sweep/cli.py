"""``pidac sweep``: the command line of :mod:`pidac.sweep` (registered by ``pidac.cli``).

    pidac sweep SWEEP.toml --out DIR [--workers N] [--scheduler tcp://HOST:PORT | --local-cluster N]
                [--chunk N] [--no-figures] [--no-progress]
    pidac sweep --plot DIR        # redraw the figures from DIR/results.parquet, run nothing
    pidac sweep --list            # the built-in sweeps

SWEEP is a sweep file or a built-in sweep's name. The same command again resumes: it runs
only the runs that DIR does not hold yet.
"""
from __future__ import annotations

import argparse
import sys

__all__ = ["add_parser", "run"]


def _count(s: str) -> int:
    from ..cli import positive_int
    return positive_int(s)


def add_parser(sub) -> argparse.ArgumentParser:
    """Add ``sweep`` to the ``pidac`` subcommands (called by ``pidac.cli``)."""
    p = sub.add_parser("sweep", help="many runs over grids, random draws and model errors, into Parquet")
    p.add_argument("sweep", nargs="?", help="sweep TOML file, or the name of a built-in sweep")
    p.add_argument("--out", metavar="DIR", help="output folder: results.parquet and figures (rerun to resume)")
    p.add_argument("--workers", type=_count, help="processes of the local pool (default: all cores)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask scheduler")
    g.add_argument("--local-cluster", type=_count, metavar="N",
                   help="run on a Dask LocalCluster of N worker processes on 127.0.0.1")
    p.add_argument("--chunk", type=_count, metavar="N",
                   help="runs per task (default: about 8 tasks per worker, at most 32)")
    p.add_argument("--plot", metavar="DIR", help="redraw the figures of DIR from its Parquet; runs nothing")
    p.add_argument("--list", action="store_true", help="list the built-in sweeps")
    p.add_argument("--no-figures", action="store_true", help="write no figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _usage_error(msg: str):
    from ..sim.scenario import ScenarioError
    return ScenarioError(f"sweep: {msg} (see `pidac sweep --help`)")


def _list() -> int:
    """Print each built-in sweep: its name, its number of runs, its description."""
    from .spec import builtin_sweeps, load_sweep
    for n in builtin_sweeps():
        sw = load_sweep(n)
        print(f"{n:28s} {sw.n_runs:6d} runs  {sw.spec.description}")
    return 0


def run(a) -> int:
    """Run the parsed ``pidac sweep`` command; returns the exit status."""
    if a.list:
        if a.sweep or a.out or a.plot:
            raise _usage_error("--list takes no other argument")
        return _list()
    if a.plot is not None:
        if a.sweep or a.out or a.scheduler or a.local_cluster or a.workers or a.chunk:
            raise _usage_error("--plot DIR takes no sweep file and no run option")
        from .plots import plot_dir
        names = plot_dir(a.plot)
        print(f"wrote {', '.join(names) or 'no figures'} to {a.plot}")
        return 0
    if not a.sweep or not a.out:
        raise _usage_error("give a sweep file (or built-in name) and --out DIR, or --plot DIR")
    from .run import run_sweep
    r = run_sweep(a.sweep, a.out, workers=a.workers, scheduler=a.scheduler,
                  local_cluster=a.local_cluster, chunk=a.chunk, progress=not a.no_progress,
                  figures=not a.no_figures, log=lambda s: print(f"pidac sweep: {s}", file=sys.stderr))
    before = f" ({r['done_before']} were already done)" if r["done_before"] else ""
    figs = f" and {', '.join(r['figures'])}" if r["figures"] else ""
    print(f"{r['name']}: ran {r['ran']} of {r['total']} runs{before}: {r['ok']} ok, {r['diverged']} "
          f"diverged, {r['errors']} errors, {r['wall_s']:.1f} s; wrote {r['results']}{figs}")
    return 0
