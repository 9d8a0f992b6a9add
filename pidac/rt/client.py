"""The controller client: ``pidac.Controller.from_scenario(sc)`` at T over UDP to a plant server.

:func:`run_control` connects (:class:`pidac.rt.udp.UdpDriver`), runs the real-time loop
(:func:`pidac.rt.loop.run_loop`) for ``seconds`` of samples with the safe-stop policy, and
writes DIR/summary.json, DIR/log.npz, DIR/events.csv and DIR/jitter.png
(:mod:`pidac.rt.report`). Cyclic garbage collection is off during the loop; SCHED_FIFO and a
CPU set are used when asked for and granted (what was granted is in the summary, with the
load average before and after).
"""
from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .driver import SafeStopPolicy
from .loop import LoopOptions, RunLog, run_loop
from .report import summarize, write_outputs
from .timing import gc_paused, realtime
from .udp import UdpDriver

__all__ = ["ClientOptions", "ControlRun", "load_scenario_any", "run_control"]


@dataclass(frozen=True)
class ClientOptions:
    """How the client runs; ``seconds`` None: the scenario's ``simulation.t_end``."""
    seconds: float | None = None
    loop: LoopOptions = LoopOptions()
    policy: SafeStopPolicy = SafeStopPolicy()
    fifo: bool = True            # asked for by default; refused: one notice line, SCHED_OTHER
    priority: int = 10
    cpus: tuple | None = None
    connect_timeout: float = 10.0
    lockstep_timeout: float = 2.0   # lockstep: the longest wait for a reply (the plant waits too)
    figure: bool = True


@dataclass
class ControlRun:
    """A finished run: its summary dict, the per-sample log and the true angles received."""
    summary: dict
    log: RunLog
    truth: tuple = field(repr=False)


def load_scenario_any(scenario):
    """A :class:`pidac.Scenario` from itself, a built-in name or a TOML path."""
    import pidac
    return scenario if isinstance(scenario, pidac.Scenario) else pidac.load_scenario(scenario)


def _controller(sc):
    """The scenario's controller, its compiled step loaded (a first step, then reset)."""
    import pidac
    ctl = pidac.Controller.from_scenario(sc)
    ctl.step(np.asarray(sc.simulation.initial_angle, float), 0.0)
    ctl.reset()
    return ctl


def run_control(scenario, host: str, port: int, out=None,
                options: ClientOptions = ClientOptions(), controller=None) -> ControlRun:
    """Run the scenario's controller against the plant server at host:port (module docstring).

    ``controller``: another object with the Controller interface (``step(q, t)``, ``reset()``,
    ``flags``, ``n``) to run instead, e.g. the exported C (:func:`pidac.export.load`)."""
    from ..sim.output import check_writable
    sc = load_scenario_any(scenario)
    if out is not None:
        check_writable(out)
    T = float(sc.simulation.dt)
    seconds = sc.simulation.t_end if options.seconds is None else float(options.seconds)
    if not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be finite and > 0, got {seconds}")
    samples = max(1, round(seconds / T))
    ctl = _controller(sc) if controller is None else controller
    if controller is not None:
        ctl.reset()
    drv = UdpDriver(host, port, ctl.n, capacity=2 * samples + 1000,
                    lockstep_timeout=options.lockstep_timeout)
    load = [os.getloadavg()]
    try:
        with realtime(options.fifo, options.priority, options.cpus) as grant, gc_paused():
            if options.fifo and not grant.fifo_granted:
                print(f"pidac: notice: {grant.note or 'SCHED_FIFO refused'}; running SCHED_OTHER", file=sys.stderr)
            t0 = drv.connect(options.connect_timeout)
            log = run_loop(drv, ctl, samples, T, options.policy, options.loop, start_ns=t0)
    finally:
        drv.close()
    load.append(os.getloadavg())
    truth = drv.true_angles()
    summary = summarize(sc, log, drv.stats(), truth, grant=grant,
                        load={"before": list(load[0]), "after": list(load[1])},
                        lockstep=drv.lockstep)
    stamp, arrival, missing = drv.arrivals()
    if out is not None:
        write_outputs(Path(out), sc, log, truth, summary, figure=options.figure,
                      extra={"truth_stamp": stamp, "truth_arrival": arrival, "truth_missing": missing})
    return ControlRun(summary, log, truth)
