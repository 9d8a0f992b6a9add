"""pidac: PID + digital acceleration control (PID-DAC) with a sliding-mode differentiator (ESDS)
and online identification, for robot manipulators with any number of joints.

Python API (keyword-only options, named results)::

    import pidac
    res = pidac.simulate("fig8-pidac-si-vertical", t_end=15.0)
    res.summary()["rms_error"], res.t, res.theta, res.tau, res.sigma_hat

    ctl = pidac.Controller.from_scenario("fig8-pidac-si-vertical")   # for a real arm
    tau = ctl.step(q_measured, t)

    d = pidac.design("arm.urdf", payload_frame="tool0", out="arm-design")   # scenarios for your arm

The rooms: :mod:`pidac.models` (the robot-model interface and the paper's arm),
:mod:`pidac.blocks` (encoder, ESDS, filters, PID, DAC, RLS, online identification,
references), :mod:`pidac.control` (controllers composed of blocks, flags),
:mod:`pidac.plants` (native RK4, MuJoCo), :mod:`pidac.sim` (scenarios, faults, the closed loop,
``simulate``, batches), :mod:`pidac.paper` (the paper's reproduction, using only the above).

Names are imported on first use, so ``import pidac.control`` needs only NumPy and numba.
"""
from __future__ import annotations

import importlib
import os as _os

__version__ = "0.2.0"

if "PIDAC_DIE_WITH_PARENT" in _os.environ:      # a child started with pidac._lifetime.child_env
    from ._lifetime import from_environment as _from_environment
    _from_environment()

_NAMES = {
    "Scenario": "sim.scenario", "ScenarioError": "sim.scenario", "load_scenario": "sim.scenario",
    "builtin_names": "sim.scenario", "simulate": "sim.simulate", "SimResult": "sim.result",
    "simulate_many": "sim.batch", "Controller": "control.controller", "Flag": "flags",
    "ArmParams": "models.paper_arm", "design": "analysis.arm_design",
}
_MODULES = ("models", "blocks", "control", "plants", "sim", "paper", "bench")

__all__ = sorted(_NAMES) + ["__version__"]


def __getattr__(name: str):
    if name in _NAMES:
        value = getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _MODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'pidac' has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_NAMES) + list(_MODULES))
