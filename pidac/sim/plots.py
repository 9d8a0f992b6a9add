"""Figures in the paper's style: angular error against time, torque, estimates against truth."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_error", "plot_torque", "plot_estimates", "plot_overlay"]

_J_UNITS = ["kg m²"] * 3 + ["N m s", "N m", "N m s", "N m", "N m", "N m"]


def _mark_change(ax, res):
    if res.t_change is not None:
        ax.axvline(res.t_change, color="0.5", ls="--", lw=0.8, label="payload change")


def _title(res, what):
    fig = res.meta.get("figure")
    return f"{res.scenario}: {what}" + (f" (paper Fig. {fig})" if fig else "")


def plot_error(res, path, joints=(0, 1)):
    """Angular error θ_d - θ (true angles) per joint against time, as Fig. 5-11."""
    fig, axes = plt.subplots(len(joints), 1, figsize=(7, 2.4 * len(joints)), sharex=True, squeeze=False)
    for ax, j in zip(axes[:, 0], joints):
        ax.plot(res.t, res.error[:, j] * 1e3, lw=0.7, label="θ_d − θ")
        _mark_change(ax, res)
        ax.set_ylabel(f"error joint {j + 1} [mrad]")
        ax.grid(alpha=0.3)
    if res.t_change is not None:
        axes[0, 0].legend(fontsize=7, loc="upper right")
    if res.diverged:
        axes[0, 0].set_title(f"DIVERGED at t = {res.t_diverged:.3f} s", color="red", fontsize=9)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(_title(res, "angular error"), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_torque(res, path):
    """Figure: the torque of each joint (N·m) against time (s), the payload change marked; saved to ``path``."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 4.8), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(res.t, res.tau[:, j], lw=0.7)
        _mark_change(ax, res)
        ax.set_ylabel(f"τ{j + 1} [N m]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(_title(res, "applied torque"), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_estimates(res, path):
    """Ĵ1..Ĵ9 against the true values (which step at the payload change)."""
    fig, axes = plt.subplots(3, 3, figsize=(10, 7), sharex=True)
    before = res.sigma_true_before
    events = res.meta.get("sigma_true_events", [])
    for i, ax in enumerate(axes.ravel()):
        ax.plot(res.t, res.sigma_hat[:, i], lw=0.8, label="estimate")
        truth = np.full(res.t.shape, before[i])
        for te, Je in events:
            truth[res.t >= te] = Je[i]
        ax.plot(res.t, truth, "k--", lw=0.8, label="true")
        lo, hi = np.min(truth), np.max(truth)
        span = max(abs(hi), abs(lo), 1e-9)
        ylo, yhi = lo - 1.5 * span, hi + 1.5 * span
        ax.set_ylim(ylo, yhi)
        est = res.sigma_hat[:, i]
        off = np.mean((est < ylo) | (est > yhi))
        if off > 0:   # say so rather than let the curve vanish off the axes
            ax.text(0.02, 0.04, f"off scale {off * 100:.0f} % of the time", transform=ax.transAxes,
                    fontsize=7, color="C3")
        ax.set_title(f"J{i + 1} [{_J_UNITS[i]}]: final {est[-1]:.3g}, true {truth[-1]:.3g}", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(_title(res, "online estimates against truth"), fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_overlay(results, labels, path, joint=1, title=""):
    """Error of one joint for several runs, one panel each with its own scale (as Figs. 9-11)."""
    fig, axes = plt.subplots(len(results), 1, figsize=(7, 2.2 * len(results)), sharex=True, squeeze=False)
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
    plt.close(fig)
