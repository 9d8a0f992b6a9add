"""What a scenario gives its controller: the scenario itself (from a name or path), the number
of samples and the reference as the controller takes it.

Shared by :meth:`pidac.control.controller.Controller.from_scenario` and
:mod:`pidac.sim.setup`; it imports neither, so the imports go one way (setup → controller →
controller_inputs → scenario, trajectory).
"""
from __future__ import annotations

from pathlib import Path

from .scenario import Scenario, ScenarioError, load_scenario
from .trajectory import TrajectoryError, check_table, load_samples, table_from_callable

__all__ = ["controller_arguments", "n_samples", "reference_table", "resolve"]


def resolve(scenario) -> Scenario:
    """A Scenario from a Scenario, a built-in name or a TOML path."""
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def n_samples(sc: Scenario) -> int:
    """Samples of a run: round(t_end / T), at least 1."""
    s = sc.simulation
    return max(1, int(round(s.t_end / s.dt)))


def reference_table(sc: Scenario, reference, n: int):
    """The reference as the controller takes it over ``n`` samples: the scenario's config, a
    samples file's table, or ``reference`` (an array (N, 3, n_joints) or a callable t -> (3, n_joints))."""
    nj, dt = sc.arm.n, sc.simulation.dt
    try:
        if reference is not None:
            if callable(reference):
                return table_from_callable(reference, nj, dt, n)
            return check_table(reference, nj, n)
        r = sc.reference
        if r.kind == "samples":
            return load_samples(Path(r.file), nj, dt, n)
    except TrajectoryError as e:
        raise ScenarioError(str(e)) from None
    return r.runtime()


def controller_arguments(scenario, reference=None) -> tuple[Scenario, dict]:
    """The scenario and the keyword arguments of its controller's constructor: ``config``,
    ``model`` (the arm the controller believes, ``[model]`` applied), ``dt``, ``reference``."""
    sc = resolve(scenario)
    return sc, {"config": sc.controller.runtime(), "model": sc.controller_arm.runtime(), "dt": sc.simulation.dt,
                "reference": reference_table(sc, reference, n_samples(sc))}
