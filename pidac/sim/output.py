"""Writing a run's results: summary.json, log.csv, figures; all or nothing.

Files are written into a temporary folder beside the target and moved into place only when
everything succeeded, so a failure never leaves a half-written output folder behind.
"""
from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["write_run", "write_log", "log_columns", "atomic_dir", "OutputError", "check_writable", "to_json",
           "check_json_path", "write_json_atomic"]


MANIFEST = ".pidac-files"


class OutputError(OSError):
    """The output folder cannot be written."""


def check_writable(out: str | Path) -> Path:
    """Fail early, with one line, if ``out`` cannot become a writable folder."""
    out = Path(out)
    if str(out).strip() == "":
        raise OutputError("--out: empty path")
    if out.exists() and not out.is_dir():
        raise OutputError(f"--out {out}: exists and is not a folder")
    parent = out if out.exists() else out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"--out {out}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"--out {out}: folder {parent} is not writable")
    return out


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m


@contextlib.contextmanager
def atomic_dir(out: str | Path):
    """Yield a temporary folder; on success its files are moved into ``out``.

    ``out/.pidac-files`` lists what was written, so a later run into the same folder removes
    the earlier run's files it does not write again (and nothing else).
    """
    out = check_writable(out)
    base = out.parent if not out.exists() else out
    created = []                      # parents made here, removed again if the block fails
    p = base
    while not p.exists():
        created.append(p)
        p = p.parent
    ok = False
    try:
        base.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".pidac-tmp-", dir=base))
        tmp.chmod(0o777 & ~_umask())          # mkdtemp makes it 0700; give it the usual mode
        try:
            yield tmp
            new = sorted(f.name for f in tmp.iterdir())
            (tmp / MANIFEST).write_text("\n".join(new) + "\n")
            if out.exists():
                # what an earlier pidac run wrote here and this one does not: remove (no stale
                # figures beside a new summary); the user's own files are left alone
                old = out / MANIFEST
                stale = set(old.read_text().split()) - set(new) if old.is_file() else set()
                for name in stale:
                    p = out / name
                    if p.is_dir() and not p.is_symlink():
                        shutil.rmtree(p, ignore_errors=True)
                    elif p.exists() or p.is_symlink():
                        p.unlink()
                for f in tmp.iterdir():
                    dest = out / f.name
                    if dest.is_dir():
                        shutil.rmtree(dest)
                    os.replace(f, dest)
                tmp.rmdir()
            else:
                os.replace(tmp, out)
            ok = True
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    except OSError as e:
        if isinstance(e, OutputError):
            raise
        raise OutputError(f"--out {out}: cannot write: {e.strerror or e}") from None
    finally:
        if not ok:
            for d in created:          # innermost first
                with contextlib.suppress(OSError):
                    d.rmdir()


def check_json_path(json_path) -> Path | None:
    """Fail early, with one line, if ``--json FILE`` cannot be written (None passes)."""
    if json_path is None:
        return None
    p = Path(json_path)
    if p.is_dir():
        raise OutputError(f"--json {p}: is a folder")
    parent = p.parent
    if not parent.is_dir():
        raise OutputError(f"--json {p}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"--json {p}: folder {parent} is not writable")
    return p


def write_json_atomic(p: Path, text: str) -> None:
    """Write ``text`` to ``p`` through a temporary file in the same folder, then rename."""
    fd, tmp = tempfile.mkstemp(prefix=".pidac-tmp-", suffix=".json", dir=p.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def to_json(obj) -> str:
    """``obj`` as indented JSON, with NaN and ±inf written as null."""
    def clean(o):
        if isinstance(o, float):
            return o if math.isfinite(o) else None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        if isinstance(o, np.generic):
            return clean(o.item())
        return o
    return json.dumps(clean(obj), indent=2)


def log_columns(res) -> list[str]:
    """The header of ``log.csv``: t; θ_j, θ_d,j, e_j, τ_j for every joint j = 1..n (``theta1``..,
    ``theta_d1``.., ``e1``.., ``tau1``..); σ̂ of every identified parameter, named by the model's
    ``param_names`` (runs with identification); ``fault_flags``."""
    n = res.n
    names = ["t"] + [f"{k}{j + 1}" for k in ("theta", "theta_d", "e", "tau") for j in range(n)]
    if res.sigma_hat is not None:
        names += list(res.param_names)
    names.append("fault_flags")
    if len(set(names)) != len(names):
        raise ValueError(f"log.csv: a parameter name repeats a column name: {sorted(res.param_names)}")
    return names


def write_log(res, path: Path) -> None:
    """``log.csv`` of :func:`log_columns`, one row per logged sample (full double precision)."""
    cols = [res.t[:, None], res.theta, res.theta_d, res.error, res.tau]
    if res.sigma_hat is not None:
        cols.append(res.sigma_hat)
    cols.append(res.flags.astype(float)[:, None])
    data = np.hstack(cols)
    names = log_columns(res)
    fmt = ["%.6f"] + ["%.17g"] * (len(names) - 2) + ["%d"]
    with open(path, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerow(names)   # quotes a name only if it needs it (a comma)
        np.savetxt(fh, data, delimiter=",", fmt=fmt)


def write_run(res, out: str | Path, *, figures: bool = True) -> Path:
    """summary.json, log.csv and PNG figures of one run into ``out``: ``error.png`` and
    ``torque.png`` (a panel per joint) and, with identification, ``estimates.png`` (a panel per
    parameter); a figure with more panels than fit is paged (``error-2.png``, ...;
    :mod:`pidac.sim.plots`)."""
    from ..sim.plots import plot_error, plot_estimates, plot_torque
    out = Path(out)
    with atomic_dir(out) as tmp:
        (tmp / "summary.json").write_text(to_json(res.summary()) + "\n")
        write_log(res, tmp / "log.csv")
        if figures and res.t.size > 1:
            plot_error(res, tmp / "error.png")
            plot_torque(res, tmp / "torque.png")
            if res.sigma_hat is not None:
                plot_estimates(res, tmp / "estimates.png")
    return out
