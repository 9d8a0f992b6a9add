"""Plants: the simulated arm that a controller drives, sampled with zero-order hold.

Every plant offers ``reset(q0, dq0)``, ``step(tau) -> applied torque``, ``q``, ``dq``, ``t``,
``set_payload(mass)``, ``n`` and ``dt``.
"""
from __future__ import annotations

__all__ = ["make_plant"]


def make_plant(scenario):
    """The plant a scenario describes (``simulation.plant``), at rest at the initial angle."""
    from ..sim.scenario import Scenario, load_scenario
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    s = sc.simulation
    if s.plant == "native":
        from .native import NativePlant
        pl = NativePlant(sc.arm, dt=s.dt, substeps=s.substeps, friction=s.friction,
                         friction_eps=s.friction_eps)
    else:
        from .mujoco import MujocoPlant
        pl = MujocoPlant(sc.arm, dt=s.dt, substeps=s.substeps, friction=s.friction,
                         friction_eps=s.friction_eps, integrator=s.mujoco_integrator)
    pl.reset(s.initial_angle, (0.0, 0.0))
    return pl
