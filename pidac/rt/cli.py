"""The two real-time subcommands: ``pidac plant-server`` and ``pidac control``.

``add_parser(sub)`` adds them to the ``pidac`` parser; ``run(args)`` runs the one chosen. Bad
input (an option out of range, no server answering, a port in use) is one line and exit 2, and
nothing is written.
"""
from __future__ import annotations

import argparse
import math
import signal
import sys

__all__ = ["COMMANDS", "add_parser", "run"]

COMMANDS = ("plant-server", "control")


def _num(name: str, lo: float, hi: float, integer: bool = False, lo_open: bool = False):
    """An argparse type: a number (an integer if ``integer``) in [lo, hi] (lo open if ``lo_open``)."""
    def parse(s: str):
        """The value of ``s``, or an ArgumentTypeError naming the option and its range."""
        try:
            v = int(s) if integer else float(s)
        except ValueError:
            kind = "an integer" if integer else "a number"
            raise argparse.ArgumentTypeError(f"{name} must be {kind}, got {s!r}") from None
        ok = math.isfinite(v) and (v > lo if lo_open else v >= lo) and v <= hi
        if not ok:
            lb = "(" if lo_open else "["
            raise argparse.ArgumentTypeError(f"{name} must be in {lb}{lo:g}, {hi:g}], got {s!r}")
        return v
    return parse


def _hostport(s: str):
    """``HOST:PORT`` → (host, port), the port in [1, 65535] (IPv6 hosts may be in brackets)."""
    host, sep, port = s.rpartition(":")
    if not sep or not host:
        raise argparse.ArgumentTypeError(f"--connect must be HOST:PORT, got {s!r}")
    try:
        p = int(port)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--connect port must be an integer, got {port!r}") from None
    if not 1 <= p <= 65535:
        raise argparse.ArgumentTypeError(f"--connect port must be in [1, 65535], got {p}")
    return host.strip("[]"), p


def _timing_options(p) -> None:
    """The options both subcommands share: busy-wait tail, SCHED_FIFO and its priority, CPUs."""
    p.add_argument("--busy-wait", type=_num("--busy-wait", 0, 2000), default=200.0, metavar="US",
                   help="spin this long before each deadline [µs] (default 200)")
    p.add_argument("--fifo", action=argparse.BooleanOptionalAction, default=None,
                   help="ask for SCHED_FIFO (falls back with a notice); default: on for control, off for "
                        "plant-server")
    p.add_argument("--priority", type=_num("--priority", 1, 99, integer=True), default=10,
                   help="SCHED_FIFO priority (default 10)")
    p.add_argument("--cpu", type=_num("--cpu", 0, 4095, integer=True), action="append",
                   metavar="N", help="pin to this CPU (repeat for a set)")


def add_parser(sub) -> None:
    """Add ``plant-server`` and ``control`` to the subparsers ``sub``."""
    s = sub.add_parser("plant-server", help="serve a scenario's plant over UDP, in real time or lockstep")
    s.add_argument("--scenario", required=True, help="built-in scenario name or TOML path")
    s.add_argument("--port", required=True, type=_num("--port", 0, 65535, integer=True),
                   help="UDP port (0: any free port, printed)")
    s.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    s.add_argument("--lockstep", action="store_true", help="advance one sample per command")
    s.add_argument("--loss", type=_num("--loss", 0, 100), default=0.0, metavar="PCT",
                   help="link fault: drop this percentage of datagrams, each direction")
    s.add_argument("--delay", type=_num("--delay", 0, 10000), default=0.0, metavar="MS",
                   help="link fault: add this delay [ms], each direction")
    s.add_argument("--duplicate", type=_num("--duplicate", 0, 100), default=0.0, metavar="PCT")
    s.add_argument("--reorder", type=_num("--reorder", 0, 100), default=0.0, metavar="PCT")
    s.add_argument("--faults-from", type=_num("--faults-from", 0, 1e6), default=0.0, metavar="S",
                   help="link faults from this plant time [s]")
    s.add_argument("--faults-until", type=_num("--faults-until", 0, 1e6, lo_open=True),
                   default=math.inf, metavar="S", help="link faults until this plant time [s]")
    s.add_argument("--fault-seed", type=_num("--fault-seed", 0, 2**63 - 1, integer=True), default=0)
    s.add_argument("--watchdog", type=_num("--watchdog", 0, 60, lo_open=True), default=0.01, metavar="S",
                   help="brake after this long without a command applied [s] (default 0.01)")
    s.add_argument("--idle-exit", type=_num("--idle-exit", 0, 1e6, lo_open=True), metavar="S",
                   help="exit after this long without a client [s]")
    s.add_argument("--max-sessions", type=_num("--max-sessions", 1, 1e9, integer=True), metavar="N",
                   help="exit after N sessions")
    _timing_options(s)

    c = sub.add_parser("control", help="run a scenario's controller at T against a plant server")
    c.add_argument("--scenario", required=True, help="built-in scenario name or TOML path")
    c.add_argument("--connect", required=True, type=_hostport, metavar="HOST:PORT")
    c.add_argument("--out", required=True, help="output folder")
    c.add_argument("--seconds", type=_num("--seconds", 0, 1e6, lo_open=True), metavar="S",
                   help="run length [s] (default: the scenario's t_end)")
    c.add_argument("--window", type=_num("--window", 0, 10000, lo_open=True), default=400.0, metavar="US",
                   help="start watching for a sample's reading this long before its time [µs] (default 400)")
    c.add_argument("--lead", type=_num("--lead", 0, 10000), default=150.0, metavar="US",
                   help="lock the phase so readings arrive this long before the sample's time "
                        "[µs] (default 150)")
    for k, d in (("timeout", "brake"), ("loss", "brake"), ("fault", "brake"), ("stale", "brake")):
        c.add_argument(f"--on-{k}", choices=["hold", "zero", "brake"], default=d,
                       help=f"safe-stop action on {k} (default {d})")
    c.add_argument("--stale-resume", action="store_true",
                   help="resume after a stale-reading stop once readings come back (default: it holds "
                        "until the run ends, as the controller's stale_resume = \"latch\")")
    c.add_argument("--loss-limit", type=_num("--loss-limit", 0, 100), default=2.0, metavar="PCT",
                   help="stop safely when more than this percentage of 250 samples is lost (default 2)")
    c.add_argument("--connect-timeout", type=_num("--connect-timeout", 0, 600, lo_open=True),
                   default=10.0, metavar="S")
    c.add_argument("--no-figure", action="store_true", help="skip jitter.png")
    c.add_argument("--controller-from", metavar="DIR", help="run the C controller exported into DIR "
                   "(`pidac export c`) instead of the Python one")
    _timing_options(c)


def _user_error(msg: str):
    """A one-line user error for ``pidac.cli`` (printed as ``pidac: error: ...``, exit 2)."""
    from ..cli import UserError
    return UserError(msg)


def _server(a) -> int:
    """``pidac plant-server``: serve until SIGTERM/SIGINT, ``--idle-exit`` or ``--max-sessions``."""
    from .client import load_scenario_any
    from .link import LinkFaults
    from .server import PlantServer, ServerOptions, serve_forever_line
    from .timing import realtime
    if not a.faults_until > a.faults_from:
        raise _user_error("--faults-until must be after --faults-from")
    sc = load_scenario_any(a.scenario)
    faults = LinkFaults(loss=a.loss / 100, delay=a.delay / 1e3, duplicate=a.duplicate / 100,
                        reorder=a.reorder / 100, start=a.faults_from, end=a.faults_until,
                        seed=a.fault_seed)
    opts = ServerOptions(host=a.host, port=a.port, lockstep=a.lockstep, faults=faults,
                         busy_ns=int(a.busy_wait * 1e3), watchdog=a.watchdog,
                         idle_exit=a.idle_exit, max_sessions=a.max_sessions)
    try:
        srv = PlantServer(sc, opts)
    except OSError as e:
        raise _user_error(str(e)) from None
    srv.on_session_end = lambda s: print(serve_forever_line(s), flush=True)
    old = {sig: signal.signal(sig, lambda *_: srv.stop()) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        with realtime(bool(a.fifo), a.priority, a.cpu) as grant:
            mode = "lockstep" if a.lockstep else f"real time at T = {sc.simulation.dt * 1e3:g} ms"
            rt = "SCHED_FIFO" if grant.fifo_granted else "SCHED_OTHER"
            print(f"plant-server: {sc.name} ({sc.simulation.plant} plant) on {srv.address[0]}:{srv.address[1]}, "
                  f"{mode}, {rt}{'; ' + grant.note if grant.note else ''}", flush=True)
            srv.serve()
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        srv.close()
    return 0


def _control(a) -> int:
    """``pidac control``: one run, its files, and one line on stdout."""
    from .client import ClientOptions, run_control
    from .driver import SafeStopPolicy
    from .loop import LoopOptions
    from .udp import NoServer
    opts = ClientOptions(
        seconds=a.seconds, fifo=a.fifo is not False, priority=a.priority, cpus=tuple(a.cpu) if a.cpu else None,
        connect_timeout=a.connect_timeout, figure=not a.no_figure,
        loop=LoopOptions(busy_ns=int(a.busy_wait * 1e3), window_ns=int(a.window * 1e3),
                         lead_ns=int(a.lead * 1e3)),
        policy=SafeStopPolicy(on_timeout=a.on_timeout, on_loss=a.on_loss, on_fault=a.on_fault,
                              on_stale=a.on_stale, stale_latch=not a.stale_resume,
                              loss_limit=a.loss_limit / 100))
    ctl = None
    if a.controller_from:
        from ..export.loader import ExportError, load_for
        try:
            ctl = load_for(a.controller_from, a.scenario)
        except ExportError as e:
            raise _user_error(str(e)) from None
    try:
        r = run_control(a.scenario, a.connect[0], a.connect[1], a.out, opts, controller=ctl)
    except NoServer as e:
        raise _user_error(str(e)) from None
    except OSError as e:
        if e.__class__.__name__ == "OutputError":
            raise
        raise _user_error(f"--connect {a.connect[0]}:{a.connect[1]}: {e.strerror or e}") from None
    s = r.summary
    rms = ", ".join(f"{v * 1e3:.3f}" for v in s["rms_error"])
    print(f"{s['scenario']}: {s['samples']} samples, deadline misses {s['deadline_misses']}, period error "
          f"p99 {s['period_error_p99'] * 1e3:.3f} ms, lost {s['lost']}, late {s['late']}, safe stops "
          f"{s['safe_stops']}, rms error {rms} mrad; wrote summary.json, log.npz, events.csv"
          f"{'' if a.no_figure else ', jitter.png'} to {a.out}")
    return 0


def run(a) -> int:
    """Run the subcommand ``a.cmd`` (one of :data:`COMMANDS`)."""
    return {"plant-server": _server, "control": _control}[a.cmd](a)


if __name__ == "__main__":
    sys.exit("use `pidac plant-server` or `pidac control`")
