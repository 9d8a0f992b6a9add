"""The named result of one closed-loop run (python-control's ``TimeResponseData`` style)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..control.flags import INPUT_FAULTS, Flag, describe_flags

__all__ = ["SimResult"]


@dataclass
class SimResult:
    """One run. Angles in rad, torques in N m, times in s; n joints, p model parameters."""
    scenario: str
    t: np.ndarray              # (N,) sample times
    theta: np.ndarray          # (N, n) true angles at t
    theta_d: np.ndarray        # (N, n) reference
    tau: np.ndarray            # (N, n) torque applied over [t, t + T)
    flags: np.ndarray          # (N,) fault bits per sample (pidac.Flag)
    sigma_hat: np.ndarray | None  # (N, p) estimates after each sample, or None
    sigma_true: np.ndarray     # (p,) true parameters at the end
    sigma_true_before: np.ndarray  # (p,) true parameters at the start
    diverged: bool
    t_diverged: float | None
    t_change: float | None
    meta: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of joints n."""
        return self.theta.shape[1]

    @property
    def param_names(self) -> tuple[str, ...]:
        """Names of the p identified parameters (the controller model's ``param_names``;
        ``sigma1``.. if the run did not record them)."""
        p = self.sigma_true.shape[0] if self.sigma_hat is None else self.sigma_hat.shape[1]
        names = tuple(self.meta.get("param_names") or ())
        return names if len(names) == p else tuple(f"sigma{i + 1}" for i in range(p))

    @property
    def error(self) -> np.ndarray:
        """θ_d - θ on the true angles, (N, n)."""
        return self.theta_d - self.theta

    def metrics(self, t_from: float = 0.0) -> dict:
        """RMS and max |e| per joint from ``t_from`` on (NaN when diverged)."""
        e = self.error[self.t >= t_from - 1e-12]
        if e.shape[0] == 0 or self.diverged:
            nan = [math.nan] * self.n
            return {"rms": nan, "max": nan}
        return {"rms": np.sqrt(np.mean(e**2, axis=0)).tolist(), "max": np.max(np.abs(e), axis=0).tolist()}

    def summary(self) -> dict:
        """A JSON-friendly dict of the run's measures (the content of ``summary.json``)."""
        m = self.metrics()
        ma = self.metrics(self.t_change) if self.t_change is not None else {"rms": None, "max": None}
        allflags = int(np.bitwise_or.reduce(self.flags)) if self.flags.size else 0
        sc = self.meta.get("scenario_obj")
        return {
            "scenario": self.scenario,
            **{k: self.meta.get(k) for k in ("controller", "plane", "variant", "plant", "figure")},
            "diverged": bool(self.diverged),
            "t_diverged": self.t_diverged,
            "t_end": self.meta.get("t_end"),
            "t_simulated": self.meta.get("t_simulated"),
            "t_change": self.t_change,
            "rms_error": m["rms"], "max_error": m["max"],
            "rms_error_after_change": ma["rms"], "max_error_after_change": ma["max"],
            "sigma_hat": None if self.sigma_hat is None or not len(self.sigma_hat) else self.sigma_hat[-1].tolist(),
            "sigma_true": self.sigma_true.tolist(),
            "faults": describe_flags(allflags),
            "fault_samples": int(np.count_nonzero(self.flags & int(INPUT_FAULTS))),
            "saturated_samples": int(np.count_nonzero(self.flags & int(Flag.SATURATED))),
            "covariance_resets": int(np.count_nonzero(self.flags & int(Flag.COVARIANCE_RESET))),
            "source": self.meta.get("source"),
            "config": sc.model_dump(mode="json") if sc is not None else None,
        }
