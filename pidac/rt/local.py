"""A plant server in a child process on this machine, for tests and benchmarks.

``with LocalServer(sc, options) as srv: ... srv.address ...`` forks a child that binds
``options.host`` (127.0.0.1 by default), reports its address and serves until
:meth:`LocalServer.stop` (SIGTERM), ``options.idle_exit`` (default here 60 s, so a child
whose parent died still ends) or ``max_sessions``; it gets SIGKILL when its parent ends,
however it ends (:func:`pidac._lifetime.forking_children`, then ``die_with_parent``): a
handled SIGTERM would not end a child blocked in a call, and with the parent gone nobody is
left to read its sessions (the kernel closes its socket). The child is forked from the caller, so the
compiled plant the caller already loaded is not loaded again. ``sessions`` holds the child's
session summaries once it has stopped.
"""
from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import signal

from .._lifetime import forking_children
from .server import PlantServer, ServerOptions

__all__ = ["LocalServer"]


def _child(sc, options, conn, fifo: bool, cpus, parent_pid: int) -> None:
    """The child process: bind, report the address (or the error), serve, report the sessions."""
    from .._lifetime import die_with_parent
    from .timing import request_realtime
    die_with_parent(parent_pid)
    try:
        srv = PlantServer(sc, options)
    except OSError as e:
        conn.send(("error", str(e)))
        return
    signal.signal(signal.SIGTERM, lambda *_: srv.stop())
    request_realtime(fifo, 10, cpus)
    conn.send(("ok", srv.address))
    try:
        srv.serve()
    finally:
        conn.send(("sessions", srv.sessions))
        srv.close()


class LocalServer:
    """A :class:`pidac.rt.server.PlantServer` in a forked child process (module docstring)."""

    def __init__(self, sc, options: ServerOptions = ServerOptions(), *, fifo: bool = False,
                 cpus=None, start_timeout: float = 30.0):
        if options.idle_exit is None:
            options = dataclasses.replace(options, idle_exit=60.0)
        self.sc, self.options, self.fifo, self.cpus = sc, options, fifo, cpus
        self.start_timeout = start_timeout
        self.address = None
        self.sessions: list = []
        self._p = self._conn = None

    def start(self) -> LocalServer:
        """Fork the child and wait for its address (``start_timeout``); returns self."""
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe(duplex=False)
        self._p = ctx.Process(target=_child, args=(self.sc, self.options, child, self.fifo, self.cpus, os.getpid()),
                              daemon=True)
        with forking_children():
            self._p.start()
        child.close()
        if not self._conn.poll(self.start_timeout):
            self.stop()
            raise TimeoutError(f"the plant server did not start within {self.start_timeout:g} s")
        kind, val = self._conn.recv()
        if kind == "error":
            self._p.join(5)
            raise OSError(val)
        self.address = val
        return self

    def stop(self, timeout: float = 5.0) -> list:
        """SIGTERM the child, wait for it (kill it after ``timeout``); its session summaries."""
        p = self._p
        if p is None:
            return self.sessions
        if p.is_alive():
            p.terminate()
        p.join(timeout)
        if p.is_alive():
            p.kill()
            p.join(timeout)
        try:
            while self._conn.poll(0):
                kind, val = self._conn.recv()
                if kind == "sessions":
                    self.sessions = val
        except (EOFError, OSError):
            pass
        self._conn.close()
        self._p = None
        return self.sessions

    def __enter__(self) -> LocalServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
