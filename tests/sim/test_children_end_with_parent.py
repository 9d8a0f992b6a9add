"""Children pidac starts end with their parent, however it ends: a parent that has started a
plant server, a ``simulate_many`` pool (and, with the sweep extra, a Dask LocalCluster) is
killed with SIGKILL, and every process below it must be gone within a bounded time.

Judged on /proc (a zombie counts as gone: it runs nothing). Both mechanisms of
``pidac._lifetime`` are tried: the kernel's parent-death signal (prctl) and the fallback
watchdog thread (prctl disabled in the parent before it forks, so its children inherit that)."""
from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

_PARENT = textwrap.dedent("""
    import sys
    import pidac
    import pidac._lifetime as lt
    if sys.argv[1] == "watchdog":
        lt._prctl_pdeathsig = lambda sig: False         # as on a system without prctl
    from pidac.rt.local import LocalServer
    from pidac.rt.server import ServerOptions
    sc = pidac.load_scenario("fig8-pidac-si-vertical")
    pidac.simulate(sc, t_end=sc.simulation.dt)        # compiled (or loaded) before the clock starts
    srv = LocalServer(sc, ServerOptions(idle_exit=900.0)).start()   # would outlive its parent by 15 min
    if sys.argv[2] == "dask":
        from pidac.sweep.dask_backend import DaskBackend
        from pidac.sweep.worker import Job, warm_up
        warm_up(sc)
        b = DaskBackend(local_cluster=2, timeout=20).connect()
        b.prepare(Job(sc, ("rms_error",)))
    print("ready", flush=True)
    long = sc.with_(simulation={"t_end": 600.0})
    pidac.simulate_many([long] * 16, workers=2, progress=False)   # 10 s at least: killed long before
""")

# A child forked inside forking_children() that hangs before any code of its own runs (as one
# forked from a threaded parent may, on a lock another thread held): only the arming at the fork
# can end it. Outside the block, a fork is the user's own and is left alone.
_FORKER = textwrap.dedent("""
    import os, sys, time
    import pidac._lifetime as lt
    if sys.argv[1] == "inside":
        with lt.forking_children():
            pid = os.fork()
    else:
        pid = os.fork()
    if pid == 0:
        time.sleep(60)
        os._exit(0)
    print(pid, flush=True)
    time.sleep(60)
""")


def _state(pid: int) -> str | None:
    """The process's state letter from /proc (None: no such process)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return None


def _alive(pid: int) -> bool:
    return _state(pid) not in (None, "Z", "X")


def _describe(pid: int) -> str:
    """State, parent, command line and thread names of a process, for a failure message."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            ppid = f.read().rsplit(")", 1)[1].split()[1]
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            cmd = f.read().replace(b"\0", b" ").decode(errors="replace").strip()[:200]
        threads = []
        for t in sorted(os.listdir(f"/proc/{pid}/task")):
            with open(f"/proc/{pid}/task/{t}/comm") as f:
                threads.append(f.read().strip())
        with open(f"/proc/{pid}/wchan") as f:
            wchan = f.read().strip()
        fds = sorted({os.readlink(f"/proc/{pid}/fd/{d}").split(":")[0] for d in os.listdir(f"/proc/{pid}/fd")})
    except OSError:
        return "gone"
    return f"state {_state(pid)}, ppid {ppid}, waits in {wchan}, threads {threads}, fds {fds}, cmd {cmd[:60]!r}"


def _descendants(root: int) -> set[int]:
    kids: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d))
    out, todo = set(), [root]
    while todo:
        for c in kids.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


@pytest.mark.parametrize("backend", ["pool", "dask"])
@pytest.mark.parametrize("how", ["prctl", "watchdog"])
def test_children_end_when_parent_is_killed(how, backend, tmp_path):
    if backend == "dask":
        pytest.importorskip("distributed")
    want = 1 + 2 + (2 if backend == "dask" else 0)      # server, pool workers, Dask workers
    err = open(tmp_path / "parent.err", "w")
    parent = subprocess.Popen([sys.executable, "-c", _PARENT, how, backend],
                              stdout=subprocess.PIPE, stderr=err, text=True)
    seen: set[int] = set()
    try:
        ready, _, _ = select.select([parent.stdout], [], [], 600)   # a first compile takes minutes here
        assert ready and parent.stdout.readline().strip() == "ready"
        t0 = time.monotonic()
        while time.monotonic() - t0 < 300 and parent.poll() is None:   # slow on a loaded machine
            live_kids = {p for p in _descendants(parent.pid) if _alive(p)}   # one scan: seen ⊇ it
            seen |= live_kids
            if len(live_kids) >= want:
                break
            time.sleep(0.1)
        assert len(seen) >= want, (f"expected {want} children at least, saw {sorted(seen)}; parent exit code "
                                   f"{parent.poll()}; the parent's "
                                   f"stderr: {(tmp_path / 'parent.err').read_text()[-2000:]}")
        time.sleep(0.5)                   # the pool's workers are running their first runs
        seen |= _descendants(parent.pid)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(10)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 10 and any(_alive(p) for p in seen):
            time.sleep(0.05)
        left = {p: _describe(p) for p in seen if _alive(p)}
        assert not left, f"children still alive {time.monotonic() - t0:.1f} s after the parent's SIGKILL: {left}"
    finally:
        err.close()
        if parent.poll() is None:
            seen |= _descendants(parent.pid)
            parent.kill()
            parent.wait(10)
        for p in seen:
            if _alive(p):
                try:
                    os.kill(p, signal.SIGKILL)
                except ProcessLookupError:
                    pass


@pytest.mark.parametrize("where", ["inside", "outside"])
def test_a_child_is_armed_at_the_fork_only_inside_forking_children(where):
    parent = subprocess.Popen([sys.executable, "-c", _FORKER, where], stdout=subprocess.PIPE, text=True)
    child = None
    try:
        ready, _, _ = select.select([parent.stdout], [], [], 60)
        assert ready
        child = int(parent.stdout.readline())
        assert _alive(child)
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(10)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 5 and _alive(child):
            time.sleep(0.02)
        if where == "inside":
            assert not _alive(child), f"the child outlived its parent: {_describe(child)}"
        else:
            assert _alive(child), "a fork outside forking_children() was armed as well"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait(10)
        if child is not None and _alive(child):
            os.kill(child, signal.SIGKILL)
