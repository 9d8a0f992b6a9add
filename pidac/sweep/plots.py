"""Figures of a sweep, drawn from its Parquet alone (``pidac sweep --plot DIR``).

- two or more grid axes: ``heatmap.png``, the first two grid axes as rows and columns, one
  panel per value of the further grid axes; colour: the first kept metric averaged over the
  cell's ok runs (seeds, Monte Carlo samples); a cell with diverged runs is marked ×
  (``×k/n`` when only k of its n runs diverged), one with errors !, one with no ok run grey;
- one grid axis: ``line.png``, the mean against the axis, the band (categories: bars) from
  min to max, × where runs diverged;
- Monte Carlo (random or perturb axes) or seeds alone: ``histograms.png``, one histogram per
  grid point, for up to four kept metrics.

Per-joint metrics are combined over the joints: the RMS over joints, sqrt(mean_j x_j²), for
RMS-type metrics (as the README's RMS "over both joints"), the maximum for ``max_*``. Angles
(metrics named ``*error*``, rad) are drawn in mrad. A row is placed from its ``run`` number
and the layout in the file's metadata (:func:`pidac.sweep.points.decode`).
"""
from __future__ import annotations

import itertools
import json
import math
import warnings
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure

from .points import decode

__all__ = ["combined", "draw", "heatmap_figure", "plot_dir"]

MAX_PANELS = 12


def _column(table, name) -> np.ndarray | None:
    import pyarrow as pa
    col = table[name]
    if not (pa.types.is_floating(col.type) or pa.types.is_integer(col.type) or pa.types.is_null(col.type)):
        return None
    return np.array(col.to_pylist(), dtype=float)


def combined(table, name: str) -> np.ndarray | None:
    """One value per row of a kept metric: the column itself, or its per-joint columns
    combined (RMS over joints; maximum for ``max_*``); None if it is not numeric."""
    cols = [n for n in table.column_names
            if n == name or (n.startswith(name + "_") and n[len(name) + 1:].isdigit())]
    arrs = [_column(table, c) for c in cols]
    if not arrs or any(a is None for a in arrs):
        return None
    x = np.column_stack(arrs)
    if x.shape[1] == 1:
        return x[:, 0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)      # rows of NaN (diverged) stay NaN
        return np.nanmax(x, axis=1) if name.startswith("max") else np.sqrt(np.nanmean(x**2, axis=1))


def _label(name: str, joints: bool) -> tuple[str, float]:
    """Axis text and scale of a metric (rad → mrad for errors)."""
    scale, unit = (1e3, " [mrad]") if "error" in name else (1.0, "")
    how = (" (max over joints)" if name.startswith("max") else " (RMS over joints)") if joints else ""
    return f"{name}{unit}{how}", scale


class _Rows:
    """The table as arrays: grid index per axis, status, and the kept metrics."""

    def __init__(self, table, info):
        self.info = info
        self.grid, self.mc, self.seed = decode(table["run"].to_numpy(), info["layout"])
        self.status = np.array(table["status"].to_pylist(), dtype=object)
        self.metrics = {}
        for m in info["metrics"]:
            v = combined(table, m)
            if v is not None:
                joints = sum(1 for n in table.column_names if n.startswith(m + "_")
                             and n[len(m) + 1:].isdigit()) > 1
                text, scale = _label(m, joints)
                self.metrics[m] = (v * scale, text)

    def first(self):
        return next(iter(self.metrics.items())) if self.metrics else (None, (None, None))

    def cell(self, mask, values):
        """(mean of ok values, diverged, errors, runs) of the rows in ``mask``."""
        ok = mask & (self.status == "ok")
        v = values[ok]
        v = v[np.isfinite(v)]
        return (float(v.mean()) if v.size else math.nan, int(np.sum(mask & (self.status == "diverged"))),
                int(np.sum(mask & (self.status == "error"))), int(mask.sum()))


def _norm(values):
    """Colour scale of the heatmap: logarithmic when the values span more than a decade."""
    v = np.asarray([x for x in values if np.isfinite(x)])
    if v.size == 0:
        return Normalize(0, 1)
    if v.min() > 0 and v.max() / v.min() > 10:
        return LogNorm(v.min(), v.max())
    return Normalize(v.min(), v.max() if v.max() > v.min() else v.min() + 1e-12)


def _ticks(ax, axis: str, labels: list[str]):
    n = len(labels)
    step = max(1, math.ceil(n / 16))
    pos = list(range(0, n, step))
    getattr(ax, f"set_{axis}ticks")(pos, [labels[i] for i in pos], fontsize=7,
                                   rotation=45 if axis == "x" and max(map(len, labels)) > 4 else 0)


def heatmap_figure(rows: _Rows, title: str) -> Figure:
    """The heatmap (see the module's doc) as a matplotlib Figure."""
    info = rows.info
    keys, labels, sizes = info["grid_keys"], info["grid_labels"], info["layout"]["grid"]
    _, (values, text) = rows.first()
    if values is None:
        values, text = np.full(rows.status.size, math.nan), "(no numeric metric)"
    facets = list(itertools.product(*[range(n) for n in sizes[2:]]))[:MAX_PANELS]
    cells = {}
    for f in facets:
        fmask = np.all([rows.grid[2 + k] == i for k, i in enumerate(f)], axis=0) if f else True
        for i in range(sizes[0]):
            for j in range(sizes[1]):
                cells[f, i, j] = rows.cell(fmask & (rows.grid[0] == i) & (rows.grid[1] == j), values)
    norm = _norm([c[0] for c in cells.values()])
    cmap = colormaps["viridis"].with_extremes(bad="0.82")
    nc = min(3, len(facets))
    nr = math.ceil(len(facets) / nc)
    fig = Figure(figsize=(0.9 + 4.2 * nc, 0.8 + 3.4 * nr), layout="constrained")
    axes = fig.subplots(nr, nc, squeeze=False).ravel()
    im = None
    for ax, f in zip(axes, facets):
        z = np.array([[cells[f, i, j][0] for j in range(sizes[1])] for i in range(sizes[0])])
        im = ax.imshow(np.ma.masked_invalid(z), origin="lower", aspect="auto", cmap=cmap, norm=norm)
        for i, j in itertools.product(range(sizes[0]), range(sizes[1])):
            _, d, e, n = cells[f, i, j]
            mark = ("×" if d == n else f"×{d}/{n}") if d else ""
            mark += "!" if e else ""
            if mark:
                ax.text(j, i, mark, ha="center", va="center", fontsize=8 if len(mark) < 3 else 6,
                        color="red", fontweight="bold")
        _ticks(ax, "x", labels[1])
        _ticks(ax, "y", labels[0])
        ax.set_xlabel(keys[1], fontsize=8)
        ax.set_ylabel(keys[0], fontsize=8)
        if f:
            ax.set_title(", ".join(f"{keys[2 + k]} = {labels[2 + k][i]}" for k, i in enumerate(f)), fontsize=8)
    for ax in axes[len(facets):]:
        ax.set_visible(False)
    fig.colorbar(im, ax=axes[:len(facets)].tolist(), label=f"mean {text}", shrink=0.9)
    fig.suptitle(f"{title}: × diverged, ! error, grey: no ok run", fontsize=9)
    return fig


def _xvalues(info) -> tuple[np.ndarray, bool]:
    """x of the line plot: the grid values if they are numbers (or the same number on every
    joint), else the positions 0, 1, ... of categories; and whether they are numbers."""
    vals = info["spec"]["grid"][0]["values"]

    def num(v):
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return float(v)
        if isinstance(v, list) and v and all(isinstance(x, (int, float)) for x in v) and len(set(v)) == 1:
            return float(v[0])
        return None
    xs = [num(v) for v in vals]
    if all(x is not None for x in xs):
        return np.array(xs), True
    return np.arange(len(vals), dtype=float), False


def _line(rows: _Rows, path: Path, title: str) -> None:
    """``line.png``: the first kept metric against the one grid axis (see the module's doc)."""
    info = rows.info
    x, numeric = _xvalues(info)
    _, (values, text) = rows.first()
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    if values is not None:
        stats = []
        for i in range(len(x)):
            m = rows.grid[0] == i
            ok = m & (rows.status == "ok") & np.isfinite(values)
            v = values[ok]
            stats.append((v.mean(), v.min(), v.max()) if v.size else (math.nan,) * 3)
        mean, lo, hi = np.array(stats).T
        if numeric:
            ax.plot(x, mean, "o-", ms=4, label=f"mean {text}")
            ax.fill_between(x, lo, hi, alpha=0.25, label="min to max")
        else:                       # categories: no line between them
            ax.errorbar(x, mean, yerr=[mean - lo, hi - mean], fmt="o", capsize=4,
                        label=f"mean {text}, bar: min to max")
        fin = mean[np.isfinite(mean)]
        if fin.size and fin.min() > 0 and fin.max() / fin.min() > 20:
            ax.set_yscale("log")
        ax.set_ylabel(text, fontsize=8)
    for i in range(len(x)):
        m = rows.grid[0] == i
        d, e = int(np.sum(m & (rows.status == "diverged"))), int(np.sum(m & (rows.status == "error")))
        if d or e:
            ax.plot([x[i]], [0.95], "x", color="red", transform=ax.get_xaxis_transform())
            ax.text(x[i], 0.89, (f"{d}/{int(m.sum())}" if d else "") + ("!" if e else ""), color="red",
                    fontsize=7, ha="center", transform=ax.get_xaxis_transform())
    if not numeric:
        ax.set_xticks(x, info["grid_labels"][0], fontsize=7)
        ax.set_xlim(-0.5, len(x) - 0.5)
    ax.set_xlabel(info["grid_keys"][0], fontsize=8)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    ax.set_title(f"{title}: × runs that diverged (k/n), ! errors", fontsize=9)
    fig.savefig(path, dpi=110)


def _histograms(rows: _Rows, path: Path, title: str) -> None:
    """``histograms.png``: per kept metric, one histogram per grid point (see the module's doc)."""
    info = rows.info
    sizes, labels = info["layout"]["grid"], info["grid_labels"]
    points = list(itertools.product(*[range(n) for n in sizes]))
    metrics = [(k, v) for k, v in rows.metrics.items()
               if np.any((rows.status == "ok") & np.isfinite(v[0]))][:4] or [(None, (np.full(rows.status.size, math.nan), "(none)"))]
    fig = Figure(figsize=(5.5 * min(2, len(metrics)), 3.6 * math.ceil(len(metrics) / 2)), layout="constrained")
    axes = fig.subplots(math.ceil(len(metrics) / 2), min(2, len(metrics)), squeeze=False).ravel()
    for ax, (name, (values, text)) in zip(axes, metrics):
        ok = (rows.status == "ok") & np.isfinite(values)
        allv = values[ok]
        if allv.size and allv.min() > 0 and allv.max() / allv.min() > 20:
            edges = np.geomspace(allv.min(), allv.max(), 31)
            ax.set_xscale("log")
        else:
            edges = np.histogram_bin_edges(allv if allv.size else [0.0, 1.0], bins=30)
        for p in points:
            m = np.all([rows.grid[k] == i for k, i in enumerate(p)], axis=0) if p else np.ones_like(ok)
            v = values[m & ok]
            d = int(np.sum(m & (rows.status == "diverged")))
            lab = ", ".join(labels[k][i] for k, i in enumerate(p)) or "all runs"
            ax.hist(v, bins=edges, histtype="step", lw=1.2, label=f"{lab} (diverged {d}/{int(np.sum(m))})")
        ax.set_xlabel(text, fontsize=8)
        ax.set_ylabel("runs", fontsize=8)
        ax.grid(alpha=0.3)
        if len(points) <= 10:
            ax.legend(fontsize=6)
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    mc = ", ".join(info["mc_keys"][:4]) + (" ..." if len(info["mc_keys"]) > 4 else "")
    fig.suptitle(f"{title}: {info['layout']['mc']} samples of {mc or 'the seeds'} × "
                 f"{info['layout']['seeds']} seeds per grid point", fontsize=9)
    fig.savefig(path, dpi=110)


def draw(table, info: dict, folder: Path) -> list[str]:
    """Write the sweep's figures into ``folder``; returns their file names."""
    rows = _Rows(table, info)
    title = info["name"]
    names = []
    ngrid = len(info["layout"]["grid"])
    if ngrid >= 2:
        heatmap_figure(rows, title).savefig(folder / "heatmap.png", dpi=110)
        names.append("heatmap.png")
    elif ngrid == 1:
        _line(rows, folder / "line.png", title)
        names.append("line.png")
    if info["layout"]["mc"] > 1 or ngrid == 0:
        _histograms(rows, folder / "histograms.png", title)
        names.append("histograms.png")
    return names


def plot_dir(out: str | Path) -> list[str]:
    """Redraw the figures of a sweep folder from its Parquet (all or nothing); their names."""
    from ..sim.output import atomic_dir
    from .store import read_results
    table, meta = read_results(out)
    info = json.loads(meta["pidac.sweep"])
    with atomic_dir(out) as tmp:
        names = draw(table, info, Path(tmp))
    return names
