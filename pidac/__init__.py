"""pidac: PID + digital acceleration control (PID-DAC) with a sliding-mode differentiator (ESDS)
and online identification, for robot manipulators.

Python API (keyword-only options, named results)::

    import pidac
    res = pidac.simulate("fig8-pidac-si-vertical", t_end=15.0)
    res.summary()["rms_error"], res.t, res.theta, res.tau, res.sigma_hat

Blocks: :mod:`pidac.arm` (model, regressor), :mod:`pidac.differentiator` (ESDS),
:mod:`pidac.filters` (LPF, SVF), :mod:`pidac.pid`, :mod:`pidac.dac`,
:mod:`pidac.identification` (RLS), :mod:`pidac.encoder`; :mod:`pidac.controller` composes them.
"""
__version__ = "0.1.0"

from .models.paper_arm import ArmParams, bias, inertia, regressor  # noqa: E402
from .sim.scenario import Scenario, ScenarioError, builtin_names, load_scenario  # noqa: E402
from .sim.simulate import SimResult, simulate  # noqa: E402
from .control.flags import Flag  # noqa: E402
from .control.controller import Controller  # noqa: E402
from . import plants  # noqa: E402

__all__ = ["ArmParams", "inertia", "bias", "regressor", "Scenario", "ScenarioError", "load_scenario",
           "builtin_names", "simulate", "SimResult", "simulate_many", "Controller", "Flag", "plants",
           "__version__"]


def simulate_many(scenarios, **kw):
    """Run many scenarios in a process pool (see :func:`pidac.batch.simulate_many`)."""
    from .sim.batch import simulate_many as _sm
    return _sm(scenarios, **kw)
