"""Child processes that end with their parent, however the parent ends (``kill -9`` included).

Every process pidac starts (a pool worker of :func:`pidac.simulate_many` or of ``pidac sweep``,
a plant server child, a Dask LocalCluster worker, a benchmark's child interpreter) calls
:func:`die_with_parent` first. On Linux it asks the kernel to send the child a signal when its
parent dies (``prctl(PR_SET_PDEATHSIG, sig)``, through ctypes on libc), then checks that the
parent it was given is still its parent (it may have died before the call: then the child ends
at once). Where prctl is not available, a daemon thread polls ``os.getppid()`` and ends the
process within ``period`` s of the parent's death.

A forked child is armed sooner still: pidac forks its children inside :func:`forking_children`,
and an ``os.register_at_fork`` hook arms the death signal (SIGKILL) in the child right after
``fork``, before it runs any Python code of its own. A child forked from a process with
threads (a Dask client's, say) can hang before its initializer, on a lock another thread held
at the fork (a module's import lock); armed at the fork, it still ends with its parent.

Caveat (Linux semantics): the death signal is sent when the *thread* that started the child
ends. pidac starts its children from the calling thread of the public function, which lives
as long as the call.

A child interpreter started with ``subprocess`` gets the same through its environment:
:func:`child_env` sets ``PIDAC_DIE_WITH_PARENT=<parent pid>``; importing pidac in the child
reads it (and removes it, so that the child's own children do not inherit a wrong parent).
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time

__all__ = ["die_with_parent", "child_env", "forking_children", "ENV"]

ENV = "PIDAC_DIE_WITH_PARENT"
_PR_SET_PDEATHSIG = 1          # <linux/prctl.h>


def _load_prctl():
    """libc's ``prctl`` (None where there is none). Looked up in the symbols this process has
    loaded already: no ``ctypes.util.find_library``, which runs ``ldconfig`` in a subprocess."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None
    prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
    prctl.restype = ctypes.c_int
    return prctl


_PRCTL = _load_prctl()


def _prctl_pdeathsig(sig: int) -> bool:
    """``prctl(PR_SET_PDEATHSIG, sig)``; False where there is no such call or it failed."""
    return _PRCTL is not None and _PRCTL(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0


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

    ``sig`` is the signal this process gets then (SIGKILL by default: a worker or a plant server
    has nothing to save for a parent that is gone; the kernel closes its sockets). Returns how: ``"prctl"`` or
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


_forking = 0                  # > 0 inside forking_children(): fork() arms the child
_forker = 0                   # the pid that forked (set just before each fork)


def _before_fork() -> None:
    global _forker
    _forker = os.getpid()


def _after_fork_in_child() -> None:
    """Right after fork, in the child (nothing of the child's own has run yet)."""
    global _forking
    if _forking > 0:
        _forking = 0                        # the child's own forks are not pidac's children
        if _prctl_pdeathsig(signal.SIGKILL) and os.getppid() != _forker:
            os._exit(1)                     # the parent died during the fork


if hasattr(os, "register_at_fork"):
    os.register_at_fork(before=_before_fork, after_in_child=_after_fork_in_child)


@contextlib.contextmanager
def forking_children():
    """Every process forked while this block runs gets SIGKILL when its parent ends, armed right
    after the fork (the module docstring says why); nested use is fine. The flag is the
    process's, not the thread's: Dask forks its workers from a thread of its own while
    ``LocalCluster()`` waits in this block, so a fork by another thread during the block is armed
    too. Outside any block, a fork by the user's own code is left alone. The watchdog fallback
    is :func:`die_with_parent`'s."""
    global _forking
    _forking += 1
    try:
        yield
    finally:
        _forking = max(0, _forking - 1)     # a child forked inside leaves the block at 0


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
