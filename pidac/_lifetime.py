"""Child processes that end with their parent, however the parent ends (``kill -9`` included).

Every process pidac starts (a pool worker of :func:`pidac.simulate_many` or of ``pidac sweep``,
a plant server child, a Dask LocalCluster worker, a benchmark's child interpreter) calls
:func:`die_with_parent` first. On Linux it asks the kernel to send the child a signal when its
parent dies (``prctl(PR_SET_PDEATHSIG, sig)``, through ctypes on libc), then checks that the
parent it was given is still its parent (it may have died before the call: then the child ends
at once). Where prctl is not available, a daemon thread polls ``os.getppid()`` and ends the
process within ``period`` s of the parent's death.

Caveat (Linux semantics): the death signal is sent when the *thread* that started the child
ends. pidac starts its children from the calling thread of the public function, which lives
as long as the call.

A child interpreter started with ``subprocess`` gets the same through its environment:
:func:`child_env` sets ``PIDAC_DIE_WITH_PARENT=<parent pid>``; importing pidac in the child
reads it (and removes it, so that the child's own children do not inherit a wrong parent).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

__all__ = ["die_with_parent", "child_env", "ENV"]

ENV = "PIDAC_DIE_WITH_PARENT"
_PR_SET_PDEATHSIG = 1          # <linux/prctl.h>


def _prctl_pdeathsig(sig: int) -> bool:
    """``prctl(PR_SET_PDEATHSIG, sig)``; False where there is no such call or it failed."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        prctl = libc.prctl
    except (OSError, AttributeError):
        return False
    prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
    prctl.restype = ctypes.c_int
    return prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0


def _end(sig: int) -> None:
    """End this process as the death signal would (``os._exit`` if the signal is handled away)."""
    try:
        os.kill(os.getpid(), sig)
        time.sleep(1.0)                     # a handler (e.g. a server's SIGTERM) may need a moment
    finally:
        os._exit(1)


def _watch(parent_pid: int, sig: int, period: float) -> None:
    def watch():
        while True:
            time.sleep(period)
            if os.getppid() != parent_pid:  # re-parented: the parent is gone
                _end(sig)
    threading.Thread(target=watch, name="pidac-watch-parent", daemon=True).start()


def die_with_parent(parent_pid: int | None = None, *, sig: int = signal.SIGKILL,
                    period: float = 0.5) -> str:
    """Make this process end when ``parent_pid`` (default: the current parent) ends.

    ``sig`` is the signal this process gets then (SIGKILL by default: a worker has nothing to
    save; a plant server asks for SIGTERM to close its socket). Returns how: ``"prctl"`` or
    ``"watchdog"`` (a thread polling ``os.getppid()`` every ``period`` s).
    """
    if parent_pid is None:
        parent_pid = os.getppid()
    how = "prctl" if _prctl_pdeathsig(sig) else "watchdog"
    if os.getppid() != parent_pid:          # the parent died before the call above
        _end(sig)
    if how == "watchdog":
        _watch(parent_pid, sig, period)
    return how


def child_env(env: dict | None = None) -> dict:
    """``env`` (default: this process's environment) plus ``PIDAC_DIE_WITH_PARENT=<this pid>``,
    for a ``subprocess`` child that imports pidac."""
    out = dict(os.environ if env is None else env)
    out[ENV] = str(os.getpid())
    return out


def from_environment() -> None:
    """Called on ``import pidac``: :func:`die_with_parent` if :func:`child_env` asked for it."""
    v = os.environ.pop(ENV, None)
    if v is not None and v.strip().isdigit():
        die_with_parent(int(v))
