"""What a real-time run measured: summary.json, the per-sample log, events and a jitter figure.

Definitions (times in s unless named otherwise):

- period of sample i: release_i - release_{i-1}; period error: |period - T|; its p50, p99 and
  maximum over the run;
- compute time: from the release of a sample to its command written (read, safe-stop checks,
  controller step, write);
- deadline miss: the command written after the sample's deadline D_i
  (:mod:`pidac.rt.loop`), or no fresh reading although the expected one was not lost on the
  link (it came late); slots skipped after an overrun count as misses too;
- lost: STATEs never received (gaps in a session's seqs) plus commands that never reached the
  server; late: STATEs that arrived after a newer one plus commands that arrived after the
  server's next tick;
- rms_error: per joint, sqrt(mean((θ_d(t) - θ)²)) over every STATE received, θ the plant's
  true angle the server reported at its time t, θ_d the scenario's reference.
"""
from __future__ import annotations

import csv
import math
from collections import Counter
from pathlib import Path

import numpy as np

__all__ = [
    "deadline_misses",
    "per_sample",
    "period_errors",
    "plot_jitter",
    "reference_angles",
    "rms_error",
    "summarize",
    "write_outputs",
]


def reference_angles(sc, t) -> np.ndarray:
    """θ_d at the times ``t`` (N,) for scenario ``sc``: (N, n) [rad] (the controller's reference)."""
    from ..control.controller import Controller
    ctl = Controller.from_scenario(sc)
    return np.array([ctl.reference(ti)[0] for ti in np.asarray(t, float)]).reshape(len(t), ctl.n)


def period_errors(release_ns: np.ndarray, T: float) -> np.ndarray:
    """Signed period errors (release_i - release_{i-1}) - T [s], (N-1,)."""
    return np.diff(np.asarray(release_ns, np.int64)).astype(float) * 1e-9 - T


def deadline_misses(arrays: dict, received: set) -> np.ndarray:
    """Per-sample miss flags (see the module docstring); ``received``: {(session, seq)} seen."""
    late_write = arrays["written"] > arrays["deadline"]
    stale_not_lost = np.zeros_like(late_write)
    for i in np.flatnonzero(~arrays["fresh"] & (arrays["expect"] >= 0)):
        stale_not_lost[i] = (int(arrays["session"][i]), int(arrays["expect"][i])) in received
    return late_write | stale_not_lost


def rms_error(sc, t: np.ndarray, q: np.ndarray) -> tuple[list, int]:
    """Per-joint RMS of θ_d(t) - θ over the finite rows; and how many rows were used."""
    if len(t) == 0:
        return [math.nan] * q.shape[1], 0
    e = reference_angles(sc, t) - q
    ok = np.all(np.isfinite(e), axis=1)
    if not ok.any():
        return [math.nan] * q.shape[1], 0
    return np.sqrt(np.mean(e[ok] ** 2, axis=0)).tolist(), int(ok.sum())


def per_sample(log, truth, T: float) -> dict:
    """Derived columns of the log: compute time and period [s] (the first period is T) and
    the deadline-miss flag of every sample."""
    a = log.arrays()
    rel = a["release"]
    period = np.full(rel.size, T)
    period[1:] = np.diff(rel) * 1e-9
    received = set(zip(truth[0].tolist(), truth[1].tolist()))
    return {"compute_s": (a["written"] - rel) * 1e-9, "period_s": period,
            "deadline_miss": deadline_misses(a, received)}


def _pct(x: np.ndarray, p: float) -> float:
    """The p-th percentile of ``x``, NaN if empty."""
    return float(np.percentile(x, p)) if x.size else math.nan


def summarize(sc, log, link: dict, truth, *, grant=None, load=None, lockstep=False) -> dict:
    """The summary.json dictionary of a run (keys in the module docstring and more)."""
    a = log.arrays()
    T = float(sc.simulation.dt)
    perr = np.abs(period_errors(a["release"], T))
    cols = per_sample(log, truth, T)
    comp, miss = cols["compute_s"], cols["deadline_miss"]
    rms, used = rms_error(sc, truth[2], truth[3])
    kinds = Counter(e[2] for e in log.events)
    actions = np.bincount(a["action"].astype(np.int64), minlength=4)
    out = {
        "scenario": sc.name, "samples": int(log.count), "seconds": log.count * T, "dt": T,
        "lockstep": bool(lockstep),
        "deadline_misses": int(miss.sum()) + int(log.skipped), "skipped": int(log.skipped),
        "deadline_miss_fraction": (int(miss.sum()) + log.skipped) / max(1, log.count + log.skipped),
        "period_error_p50": _pct(perr, 50), "period_error_p99": _pct(perr, 99),
        "period_error_max": float(perr.max()) if perr.size else math.nan,
        "compute_time_p50": _pct(comp, 50), "compute_time_p99": _pct(comp, 99),
        "compute_time_max": float(comp.max()) if comp.size else math.nan,
        "lost": int(link.get("states_lost", 0) + link.get("commands_lost", 0)),
        "late": int(link.get("states_late", 0) + link.get("commands_late", 0)),
        "duplicated": int(link.get("states_duplicated", 0) + link.get("commands_duplicated", 0)),
        "reordered": int(link.get("states_reordered", 0)),
        "malformed": int(sum(link.get("malformed", {}).values())),
        "stale_samples": int((~a["fresh"]).sum()),
        "safe_stops": int(log.safe_stops),
        "samples_by_action": {"step": int(actions[0]), "hold": int(actions[1]),
                              "zero": int(actions[2]), "brake": int(actions[3])},
        "rms_error": rms, "rms_error_states": used,
        "events": dict(kinds), "link": link,
        "realtime": grant.as_dict() if grant is not None else None,
        "loadavg": load,
        "config": sc.model_dump(mode="json"),
    }
    return out


def plot_jitter(path, log, T: float) -> None:
    """Histograms of the period error and the compute time [µs] (matplotlib Agg)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    a = log.arrays()
    perr = period_errors(a["release"], T) * 1e6
    comp = (a["written"] - a["release"]) * 1e-3
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
    if perr.size:
        lim = max(250.0, float(np.max(np.abs(perr))))
        ax1.hist(perr, bins=np.linspace(-lim, lim, 201), color="C0")
        ax1.axvspan(-200, 200, color="0.9", zorder=0, label="±0.2 ms (target p99)")
    ax1.set(yscale="log", xlabel="period − T [µs]", ylabel="samples",
            title=f"period error, T = {T * 1e3:g} ms, {log.count} samples")
    ax1.legend(loc="upper right", fontsize=8)
    if comp.size:
        ax2.hist(comp, bins=100, color="C1")
    ax2.set(yscale="log", xlabel="release → command written [µs]", title="compute time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(out, sc, log, truth, summary: dict, *, figure: bool = True, extra=None) -> Path:
    """summary.json, log.npz (the per-sample log and the true angles), events.csv, jitter.png,
    written all or nothing (:func:`pidac.sim.output.atomic_dir`)."""
    from ..sim.output import atomic_dir, to_json
    T = float(sc.simulation.dt)
    with atomic_dir(out) as tmp:
        (tmp / "summary.json").write_text(to_json(summary) + "\n")
        s, q, t, th = truth
        np.savez(tmp / "log.npz", **log.arrays(), **per_sample(log, truth, T),
                 truth_session=s, truth_seq=q, truth_t=t,
                 truth_q=th, skipped=np.int64(log.skipped), safe_stops=np.int64(log.safe_stops),
                 **(extra or {}))
        t0 = int(log.release[0]) if log.count else 0
        with open(tmp / "events.csv", "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["sample", "time_s", "kind", "detail"])
            for i, rel, kind, detail in log.events:
                w.writerow([i, f"{(rel - t0) * 1e-9:.6f}", kind, detail])
        if figure and log.count > 1:
            plot_jitter(tmp / "jitter.png", log, T)
    return Path(out)

