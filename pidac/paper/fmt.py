"""Number formats shared by the report's sections."""
from __future__ import annotations

import numpy as np

__all__ = ["mrad", "status"]


def mrad(v, nd=2) -> str:
    """Angles [rad] as mrad joined by ' / ' (an em dash for a non-finite value)."""
    v = np.asarray(v, dtype=float)
    if np.any(~np.isfinite(v)):
        return "—"
    return " / ".join(f"{x * 1e3:.{nd}f}" for x in v)


def status(res) -> str:
    """'stable' or when the run diverged."""
    return f"diverged at {res.t_diverged:.3f} s" if res.diverged else "stable"
