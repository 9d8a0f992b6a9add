"""The 500 Hz loop over UDP on loopback (issue 15): deadlines, period error, tracking.

A plant server (:class:`pidac.rt.local.LocalServer`, a child process on 127.0.0.1, real time
at T = 2 ms) and the controller client (:func:`pidac.rt.client.run_control`, this process) run
``SCENARIO`` for ``seconds`` of samples, each asking for SCHED_FIFO where allowed (``fifo``)
and once without it (``other``, shorter); then :func:`pidac.simulate` runs the same scenario
over the same horizon offline. Reported per run: samples, deadline misses (and their fraction),
period error p50/p99/max [s], compute time p50/p99 [s], lost, late, safe stops, RMS tracking
error per joint on the true angles the server reported [rad] and its ratio to the offline
RMS, what the OS granted, and the load average (os.getloadavg) before and after, because
other processes share this 2-core machine and the figures depend on them.

Targets (judged on the ``fifo`` run, not in quick mode): 20 s (60 s with ``large``), at most 0.1 % missed deadlines,
p99 period error at most 0.2 ms, RMS within 10 % of the offline run on each joint.

With ``large`` and Pinocchio installed, the UR5 and the Panda (``URDF_SCENARIOS``: the compiled
URDF sample in the client, the generated plant in the server) also run 60 s with SCHED_FIFO
(issue 22): at most 0.1 % missed deadlines and no safe stop; their p99 period error is reported.

Run standalone: ``python -m pidac.bench.bench_rt [--quick] [--json FILE]``.
"""
from __future__ import annotations

import os

from pidac.bench import _missing
from pidac.bench._common import standalone

SCENARIO = "fig8-pidac-si-vertical"
URDF_SCENARIOS = ("ur5-pidac-si", "panda-pidac-si")
TARGET = {"deadline_miss_fraction": 0.001, "period_error_p99": 2e-4, "rms_rel": 0.10}
KEEP = ("samples", "deadline_misses", "deadline_miss_fraction", "skipped", "period_error_p50",
        "period_error_p99", "period_error_max", "compute_time_p50", "compute_time_p99", "lost",
        "late", "stale_samples", "safe_stops", "rms_error", "realtime", "loadavg")


def _run(sc, seconds: float, fifo: bool) -> dict:
    """One loopback run of ``seconds``: the client summary's figures and the server's session."""
    from pidac.rt.client import ClientOptions, run_control
    from pidac.rt.local import LocalServer
    from pidac.rt.server import ServerOptions
    opts = ClientOptions(seconds=seconds, fifo=fifo, figure=False, connect_timeout=30.0)
    with LocalServer(sc, ServerOptions(max_sessions=1, idle_exit=seconds + 60), fifo=fifo) as srv:
        run = run_control(sc, *srv.address, None, opts)
    s = run.summary
    out = {k: s[k] for k in KEEP}
    out["server"] = srv.sessions[0] if srv.sessions else None
    return out


def measure(quick: bool = False, large: bool = False) -> dict:
    """The figures of the module docstring (``quick``: 2 s runs, targets not judged; default:
    20 s with SCHED_FIFO and 5 s without; ``large``: 60 s and 20 s)."""
    import pidac
    sc = pidac.load_scenario(SCENARIO)
    seconds = 2.0 if quick else (60.0 if large else 20.0)
    other_s = 2.0 if quick else (20.0 if large else 5.0)
    load0 = os.getloadavg()
    fifo = _run(sc, seconds, True)
    other = _run(sc, other_s, False)
    offline = {h: pidac.simulate(sc, t_end=h).summary()["rms_error"] for h in {seconds, other_s}}
    for r, h in ((fifo, seconds), (other, other_s)):
        r["seconds"] = h
        r["rms_offline"] = offline[h]
        r["rms_ratio"] = [a / b for a, b in zip(r["rms_error"], offline[h])]
    ok = {
        "deadlines": fifo["deadline_miss_fraction"] <= TARGET["deadline_miss_fraction"],
        "period_p99": fifo["period_error_p99"] <= TARGET["period_error_p99"],
        "rms": all(abs(x - 1) <= TARGET["rms_rel"] for x in fifo["rms_ratio"]),
    }
    out = {"scenario": SCENARIO, "fifo": fifo, "other": other, "targets": TARGET,
           "met": None if quick else ok, "load_1_5_15_start": list(load0)}
    if large and not quick and _missing("bench_urdf") is None:
        out["urdf"] = {}
        for name in URDF_SCENARIOS:
            sc_u = pidac.load_scenario(name)
            r = _run(sc_u, seconds, True)
            # the client's sample: compiled (generated model code) or the Python composition
            r["compiled_sample"] = bool(pidac.Controller.from_scenario(sc_u).compiled)
            out["urdf"][name] = r
    out["load_1_5_15_end"] = list(os.getloadavg())
    return out


def main(argv=None):
    """Command line of the benchmark (``--quick``, ``--json FILE``)."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
