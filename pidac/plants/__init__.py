"""Plants: the simulated arm a controller drives, sampled with zero-order hold.

Every plant offers the same interface (:class:`pidac.plants.protocol.Plant`): ``reset(q0, dq0)``,
``step(tau) -> applied torque``, ``q``, ``dq``, ``t``, ``n``, ``dt``, ``set_payload(mass)`` and
``true_model`` (the arm as it is now). :func:`make_plant` builds the one a scenario describes.
"""
from __future__ import annotations

__all__ = ["make_plant"]


def make_plant(scenario, *, compiled: bool | None = None):
    """The plant a scenario (Scenario, built-in name or TOML path) describes, at its initial angle
    (``compiled``: see :func:`pidac.sim.setup.make_plant`)."""
    from ..sim.setup import make_plant as _make
    return _make(scenario, compiled=compiled)
