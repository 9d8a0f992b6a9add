"""User trajectories as reference tables: a CSV file, an array or a callable, on the sample grid.

A table holds [θ_d, θ̇_d, θ̈_d] for every controller sample k·T, shape (N, 3, n), and is read by
:func:`pidac.blocks.reference.reference_into` at the sample nearest t.

CSV files (``[reference] kind = "samples"``, ``file = "path.csv"`` relative to the scenario file):
a header row, then column ``t`` [s, increasing], then θ_d per joint [rad]; optionally θ̇_d per
joint [rad/s] and then θ̈_d per joint [rad/s²] (so 1 + n, 1 + 2n or 1 + 3n columns). Columns
that are not given come from a quintic interpolating spline through the θ_d samples
(``scipy.interpolate.make_interp_spline``, k = 5), whose first and second derivatives are
continuous; given columns are interpolated linearly. The samples must cover [0, t_end].
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

__all__ = ["load_samples", "table_from_samples", "table_from_callable", "check_table"]


class TrajectoryError(ValueError):
    """A trajectory that cannot be used (one-line message)."""


def table_from_samples(t, cols, n: int, dt: float, n_samples: int, label: str = "reference") -> np.ndarray:
    """(n_samples, 3, n) from sample times t (m,) and columns (m, n·k), k = 1, 2 or 3."""
    from scipy.interpolate import make_interp_spline
    t = np.asarray(t, dtype=float)
    cols = np.asarray(cols, dtype=float)
    if cols.ndim != 2 or cols.shape[0] != t.shape[0] or cols.shape[1] not in (n, 2 * n, 3 * n):
        raise TrajectoryError(f"{label}: needs t and then {n}, {2 * n} or {3 * n} columns "
                              f"(θ_d [, θ̇_d [, θ̈_d]] per joint), got {cols.shape[1] if cols.ndim == 2 else cols.shape}")
    if t.size < 6:
        raise TrajectoryError(f"{label}: needs at least 6 samples, got {t.size}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(cols))):
        raise TrajectoryError(f"{label}: non-finite values")
    if not np.all(np.diff(t) > 0):
        raise TrajectoryError(f"{label}: t must be strictly increasing")
    t_end = (n_samples - 1) * dt
    if t[0] > 1e-12 or t[-1] < t_end - 1e-9:
        raise TrajectoryError(f"{label}: samples cover [{t[0]:g}, {t[-1]:g}] s, the run needs [0, {t_end:g}] s")
    tk = np.arange(n_samples) * dt
    out = np.empty((n_samples, 3, n))
    spline = make_interp_spline(t, cols[:, :n], k=5)
    out[:, 0] = spline(tk)
    for d in (1, 2):
        if cols.shape[1] >= (d + 1) * n:
            for j in range(n):
                out[:, d, j] = np.interp(tk, t, cols[:, d * n + j])
        else:
            out[:, d] = spline(tk, d)
    return out


def load_samples(path: str | Path, n: int, dt: float, n_samples: int) -> np.ndarray:
    """The table of a CSV trajectory file (module docstring); TrajectoryError on bad input."""
    p = Path(path)
    if not p.is_file():
        raise TrajectoryError(f"reference file not found: {p}")
    try:
        with p.open(newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError) as e:
        raise TrajectoryError(f"{p}: cannot read: {e}") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise TrajectoryError(f"{p}: needs a header row and samples")
    head = [c.strip() for c in rows[0]]
    if head[0] != "t":
        raise TrajectoryError(f"{p}: the first column must be 't', got {head[0]!r}")
    try:
        data = np.array([[float(c) for c in r] for r in rows[1:]], dtype=float)
    except ValueError as e:
        raise TrajectoryError(f"{p}: not a number: {str(e).split(': ')[-1]}") from None
    if data.ndim != 2 or data.shape[1] != len(head):
        raise TrajectoryError(f"{p}: every row needs {len(head)} values")
    return table_from_samples(data[:, 0], data[:, 1:], n, dt, n_samples, label=str(p))


def table_from_callable(fn, n: int, dt: float, n_samples: int) -> np.ndarray:
    """The table of a callable t -> (3, n) [θ_d, θ̇_d, θ̈_d] evaluated at k·dt."""
    out = np.empty((n_samples, 3, n))
    for k in range(n_samples):
        v = np.asarray(fn(k * dt), dtype=float)
        if v.shape != (3, n):
            raise TrajectoryError(f"the reference callable must return shape (3, {n}), got {v.shape}")
        out[k] = v
    return check_table(out, n, n_samples)


def check_table(table, n: int, n_samples: int) -> np.ndarray:
    """A validated (≥ n_samples, 3, n) float table."""
    a = np.ascontiguousarray(np.asarray(table, dtype=float))
    if a.ndim != 3 or a.shape[1:] != (3, n):
        raise TrajectoryError(f"a reference array must have shape (N, 3, {n}), got {a.shape}")
    if a.shape[0] < n_samples:
        raise TrajectoryError(f"the reference array has {a.shape[0]} samples, the run needs {n_samples}")
    if not np.all(np.isfinite(a)):
        raise TrajectoryError("the reference array has non-finite values")
    if not math.isfinite(float(np.max(np.abs(a)))):
        raise TrajectoryError("the reference array overflows")
    return a
