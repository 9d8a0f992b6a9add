"""Figures in the paper's style: angular error against time, torque, estimates against truth.

Every joint and every identified parameter gets a panel. Up to :data:`JOINTS_ONE_COLUMN`
joints stack in one column (the paper's Figs. 5-11); more are laid out on a grid of two
columns, :data:`JOINTS_PER_PAGE` panels per figure; the estimates take a near-square grid,
:data:`PARAMS_PER_PAGE` panels per figure. A quantity that needs more than one figure is paged:
``error.png``, ``error-2.png``, ... (:func:`page_paths`).
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["JOINTS_ONE_COLUMN", "JOINTS_PER_PAGE", "PARAMS_PER_PAGE", "error_figures", "estimate_figures", "joint_layout",
           "page_paths", "pages", "param_unit", "plot_error", "plot_estimates", "plot_overlay", "plot_torque",
           "torque_figures"]

JOINTS_ONE_COLUMN = 4      # up to this many joints: one column, as the paper's figures
JOINTS_PER_PAGE = 8        # more joints: a grid of two columns, this many panels per figure
PARAMS_PER_PAGE = 16       # estimates: a near-square grid, this many panels per figure

# the paper arm's J1..J9 (Eq. 4, 9); a URDF model's names are "<key>.<body or joint>"
_J_UNITS = dict(zip([f"J{i}" for i in range(1, 10)], ["kg m²"] * 3 + ["N m s", "N m", "N m s", "N m", "N m", "N m"]))
_KEY_UNITS = {"m": "kg", "mx": "kg m", "my": "kg m", "mz": "kg m", "fv": "N m s", "fc": "N m", "Ia": "kg m²"}


def param_unit(name: str) -> str:
    """The unit of a parameter named as the paper arm's (``J1``..``J9``) or a URDF model's
    (``Ixx.<body>``, ``fv.<joint>``, ...: a base parameter has its independent column's unit);
    '' if unknown."""
    if name in _J_UNITS:
        return _J_UNITS[name]
    key = name.split(".", 1)[0]
    return "kg m²" if key.startswith("I") and key != "Ia" and len(key) == 3 else _KEY_UNITS.get(key, "")


def pages(count: int, per_page: int) -> list[range]:
    """Indices 0..count-1 split into consecutive pages of at most ``per_page``."""
    return [range(i, min(i + per_page, count)) for i in range(0, count, per_page)] or [range(0)]


def page_paths(path, n_pages: int) -> list[Path]:
    """``path`` for the first page, then ``<stem>-2<suffix>``, ``<stem>-3<suffix>``, ..."""
    p = Path(path)
    return [p] + [p.with_name(f"{p.stem}-{k}{p.suffix}") for k in range(2, n_pages + 1)]


def _mark_change(ax, res):
    if res.t_change is not None:
        ax.axvline(res.t_change, color="0.5", ls="--", lw=0.8, label="payload change")


def _title(res, what, page=0, n_pages=1):
    fig = res.meta.get("figure")
    return (f"{res.scenario}: {what}" + (f" (paper Fig. {fig})" if fig else "")
            + (f", page {page + 1} of {n_pages}" if n_pages > 1 else ""))


def joint_layout(n: int) -> tuple[list[range], int, int]:
    """The panels of n joints: (pages of joint indices, rows, columns) per figure (module docstring)."""
    one_col = n <= JOINTS_ONE_COLUMN
    pp = pages(n, max(n, 1) if one_col else JOINTS_PER_PAGE)
    cols = 1 if one_col else 2
    return pp, max(1, math.ceil(max(len(p) for p in pp) / cols)), cols


def _joint_pages(res, what, draw, per_row_height=2.4):
    """One figure per page of joints; ``draw(ax, j)`` fills joint j's panel."""
    pp, rows, cols = joint_layout(res.n)
    figs = []
    for k, page in enumerate(pp):
        fig = Figure(figsize=(7 * cols, per_row_height * rows))
        axes = fig.subplots(rows, cols, sharex=True, squeeze=False).ravel()
        for ax, j in zip(axes, page):
            draw(ax, j)
            ax.grid(alpha=0.3)
        for ax in axes[len(page):]:
            ax.set_visible(False)
        shown = [ax for ax in axes if ax.get_visible()]
        if res.t_change is not None and shown:
            shown[0].legend(fontsize=7, loc="upper right")
        if res.diverged and shown:
            shown[0].set_title(f"DIVERGED at t = {res.t_diverged:.3f} s", color="red", fontsize=9)
        for ax in shown[-cols:]:
            ax.set_xlabel("time [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
        fig.suptitle(_title(res, what, k, len(pp)), fontsize=10)
        fig.tight_layout()
        figs.append(fig)
    return figs


def error_figures(res) -> list[Figure]:
    """The angular error θ_d - θ (true angles) of every joint against time [mrad], as Figs. 5-11."""
    def draw(ax, j):
        ax.plot(res.t, res.error[:, j] * 1e3, lw=0.7, label="θ_d − θ")
        _mark_change(ax, res)
        ax.set_ylabel(f"error joint {j + 1} [mrad]")
    return _joint_pages(res, "angular error", draw)


def torque_figures(res) -> list[Figure]:
    """The applied torque of every joint [N m] against time [s], the payload change marked."""
    def draw(ax, j):
        ax.plot(res.t, res.tau[:, j], lw=0.7)
        _mark_change(ax, res)
        ax.set_ylabel(f"τ{j + 1} [N m]")
    return _joint_pages(res, "applied torque", draw)


def estimate_figures(res) -> list[Figure]:
    """Every estimate σ̂_i against its true value (which steps at the payload change), one panel
    each, named by the model's ``param_names``."""
    names = res.param_names
    p = res.sigma_hat.shape[1]
    pp = pages(p, PARAMS_PER_PAGE)
    cols = math.ceil(math.sqrt(min(p, PARAMS_PER_PAGE)))
    rows = math.ceil(min(p, PARAMS_PER_PAGE) / cols)
    before = res.sigma_true_before
    events = res.meta.get("sigma_true_events", [])
    figs = []
    for k, page in enumerate(pp):
        fig = Figure(figsize=(3.4 * cols, 2.35 * rows))
        axes = fig.subplots(rows, cols, sharex=True, squeeze=False).ravel()
        for ax, i in zip(axes, page):
            ax.plot(res.t, res.sigma_hat[:, i], lw=0.8, label="estimate")
            truth = np.full(res.t.shape, before[i])
            for te, Je in events:
                truth[res.t >= te] = Je[i]
            ax.plot(res.t, truth, "k--", lw=0.8, label="true")
            est = res.sigma_hat[:, i]
            lo, hi = np.min(truth), np.max(truth)
            span = max(abs(hi), abs(lo))
            if span == 0.0:       # a parameter the arm does not have (true 0): scale to the estimate
                fin = np.abs(est[np.isfinite(est)])
                span = float(np.percentile(fin, 90)) if fin.size else 0.0
            span = max(span, 1e-9)
            ylo, yhi = lo - 1.5 * span, hi + 1.5 * span
            ax.set_ylim(ylo, yhi)
            off = np.mean((est < ylo) | (est > yhi))
            if off > 0:   # say so rather than let the curve vanish off the axes
                ax.text(0.02, 0.04, f"off scale {off * 100:.0f} % of the time", transform=ax.transAxes,
                        fontsize=7, color="C3")
            unit = param_unit(names[i])
            ax.set_title(f"{names[i]}{f' [{unit}]' if unit else ''}: final {est[-1]:.3g}, true {truth[-1]:.3g}",
                         fontsize=8)
            ax.grid(alpha=0.3)
        for ax in axes[len(page):]:
            ax.set_visible(False)
        axes[0].legend(fontsize=7, loc="upper right")
        for ax in [ax for ax in axes if ax.get_visible()][-cols:]:
            ax.set_xlabel("time [s]")
            ax.xaxis.set_tick_params(labelbottom=True)
        fig.suptitle(_title(res, "online estimates against truth", k, len(pp)), fontsize=10)
        fig.tight_layout()
        figs.append(fig)
    return figs


def _save(figs, path) -> list[Path]:
    paths = page_paths(path, len(figs))
    for fig, p in zip(figs, paths):
        fig.savefig(p, dpi=110)
    return paths


def plot_error(res, path) -> list[Path]:
    """Save :func:`error_figures` to ``path`` (paged: ``<stem>-2.png``, ...); the files written."""
    return _save(error_figures(res), path)


def plot_torque(res, path) -> list[Path]:
    """Save :func:`torque_figures` to ``path`` (paged as :func:`plot_error`); the files written."""
    return _save(torque_figures(res), path)


def plot_estimates(res, path) -> list[Path]:
    """Save :func:`estimate_figures` to ``path`` (paged as :func:`plot_error`); the files written."""
    return _save(estimate_figures(res), path)


def plot_overlay(results, labels, path, joint=1, title=""):
    """Error of one joint for several runs, one panel each with its own scale (as Figs. 9-11)."""
    fig = Figure(figsize=(7, 2.2 * len(results)))
    axes = fig.subplots(len(results), 1, sharex=True, squeeze=False)
    for ax, r, lab in zip(axes[:, 0], results, labels):
        ax.plot(r.t, r.error[:, joint] * 1e3, lw=0.7)
        _mark_change(ax, r)
        ax.set_ylabel(f"joint {joint + 1} [mrad]")
        ax.set_title(lab, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
