"""Offline replay of a real-time run's log through the controller, compared bit for bit.

The loop logs, per sample, the reading (t, q) it gave the controller, whether it stepped the
controller, whether it reset it first, and the torque and flags the controller returned.
:func:`replay` rebuilds ``pidac.Controller.from_scenario`` from the run's scenario (the
``config`` stored in summary.json, or the one given), makes the same calls in the same order,
and compares every torque as IEEE-754 bit patterns (so -0.0 against 0.0, or one NaN payload
against another, counts as a difference) and every flag word.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["ReplayResult", "load_log", "replay"]


@dataclass(frozen=True)
class ReplayResult:
    """Outcome of a replay; ``identical`` when every torque and flag word matched."""
    samples: int
    steps: int
    resets: int
    torque_mismatches: int
    flag_mismatches: int
    first_mismatch: int | None
    max_abs_diff: float

    @property
    def identical(self) -> bool:
        """True when every torque and flag word matched."""
        return self.torque_mismatches == 0 and self.flag_mismatches == 0


def load_log(folder) -> tuple[dict, dict]:
    """(arrays of DIR/log.npz, DIR/summary.json) of a run folder."""
    folder = Path(folder)
    with np.load(folder / "log.npz") as z:
        arrays = {k: z[k] for k in z.files}
    summary = json.loads((folder / "summary.json").read_text())
    return arrays, summary


def _bits(x: np.ndarray) -> np.ndarray:
    """The IEEE-754 bit patterns of ``x`` as int64 (compares -0.0 and NaN payloads too)."""
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


def replay(source, scenario=None) -> ReplayResult:
    """Replay a run folder (or a dict of log arrays with ``scenario`` given) offline."""
    import pidac
    if isinstance(source, (str, Path)):
        arrays, summary = load_log(source)
        sc = scenario if scenario is not None else pidac.Scenario.model_validate(summary["config"])
    else:
        arrays, sc = source, scenario
        if sc is None:
            raise ValueError("replay of log arrays needs the scenario")
    if not isinstance(sc, pidac.Scenario):
        sc = pidac.load_scenario(sc)
    ctl = pidac.Controller.from_scenario(sc)
    t, q, stepped, reset = arrays["t"], arrays["q"], arrays["stepped"], arrays["reset"]
    want, wflags = arrays["tau_ctl"], arrays["flags"]
    n_tau = n_flag = 0
    first = None
    worst = 0.0
    for i in np.flatnonzero(stepped):
        if reset[i]:
            ctl.reset()
        tau = ctl.step(np.ascontiguousarray(q[i]), float(t[i]))
        bad_tau = not np.array_equal(_bits(tau), _bits(want[i]))
        bad_flag = int(ctl.flags) != int(wflags[i])
        if bad_tau or bad_flag:
            first = int(i) if first is None else first
            n_tau += bad_tau
            n_flag += bad_flag
            with np.errstate(invalid="ignore"):
                d = np.abs(tau - want[i])
            worst = max(worst, float(np.nanmax(d)) if np.any(np.isfinite(d)) else np.inf)
    return ReplayResult(samples=int(t.size), steps=int(stepped.sum()), resets=int(reset.sum()),
                        torque_mismatches=n_tau, flag_mismatches=n_flag, first_mismatch=first,
                        max_abs_diff=worst)
