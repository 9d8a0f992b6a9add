"""Helpers of the real-time tests (imported by the test modules; fixtures are in conftest.py)."""
from __future__ import annotations

import numpy as np

import pidac
from pidac.rt.client import ClientOptions, run_control
from pidac.rt.local import LocalServer
from pidac.rt.server import ServerOptions


class DirectDriver:
    """A Driver around a plant in this process: read() is θ(kT), write() advances the plant one
    sample, as the loop of pidac.simulate does (payload changes at their times)."""

    def __init__(self, sc):
        self.plant = pidac.plants.make_plant(sc)
        self.dt = sc.simulation.dt
        self._payload = [(p.t, p.mp) for p in sc.payload]
        self.k = 0
        self.written = []

    def _events(self):
        while self._payload and self.k * self.dt >= self._payload[0][0] - 1e-12:
            self.plant.set_payload(self._payload.pop(0)[1])

    def read(self):
        self._events()
        return self.k * self.dt, self.plant.q

    def write(self, tau):
        self._events()
        self.written.append(np.array(tau))
        self.plant.step(tau)
        self.k += 1

    def close(self):
        pass


def rt_run(sc, seconds, faults=None, lockstep=False, policy=None, loop=None, fifo=True):
    """A client run against a LocalServer; returns (ControlRun, the server's session summaries).

    SCHED_FIFO is asked for where allowed (the assertions of the tests do not depend on it; it
    only keeps the machine's load from adding stalls to the events under test).
    """
    opts = ClientOptions(seconds=seconds, fifo=fifo, figure=False, connect_timeout=20.0,
                         **({"policy": policy} if policy is not None else {}),
                         **({"loop": loop} if loop is not None else {}))
    with LocalServer(sc, ServerOptions(faults=faults, lockstep=lockstep, max_sessions=1,
                                       idle_exit=30.0), fifo=fifo) as srv:
        run = run_control(sc, *srv.address, None, opts)
    return run, srv.sessions
