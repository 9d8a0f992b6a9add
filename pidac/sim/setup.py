"""One set-up for every run of a scenario: model, controller, plant, reference, faults, events.

:func:`setup_run` is what :func:`pidac.simulate`, the soak and the studies' replays start from;
:func:`controller_from_scenario` and :func:`make_plant` give the controller or the plant alone
(``pidac.Controller.from_scenario``, ``pidac.plants.make_plant``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..control.controller import Controller
from ..models.paper_arm import ArmParams
from .controller_inputs import n_samples as _n_samples
from .controller_inputs import reference_table, resolve
from .faults import fault_pack
from .scenario import Scenario, ScenarioError

__all__ = ["Run", "controller_from_scenario", "make_plant", "reference_table", "resolve", "setup_run"]


def controller_from_scenario(scenario, *, reference=None, compiled: bool | None = None,
                             prepare: bool = True) -> Controller:
    """The controller a scenario describes, with its reference inside
    (:meth:`pidac.control.controller.Controller.from_scenario`; ``compiled`` as there)."""
    return Controller.from_scenario(scenario, reference=reference, compiled=compiled, prepare=prepare)


def make_plant(scenario, *, compiled: bool | None = None):
    """The plant a scenario describes (``simulation.plant``), at rest at the initial angle: for the
    paper arm the native RK4 plant or MuJoCo; for a URDF arm ``"native"`` is the generated ABA
    with RK4 sub-steps (:class:`~pidac.plants.compiled_urdf.CompiledUrdfPlant`; ``compiled=False``
    or no generated code: Pinocchio's ABA, the same equations) or MuJoCo from the same URDF
    (:func:`pidac.plants.urdf.make_urdf_plant`)."""
    sc = resolve(scenario)
    s, arm = sc.simulation, sc.arm.runtime()
    if not isinstance(arm, ArmParams):
        from ..plants.urdf import make_urdf_plant
        extra = {"integrator": s.mujoco_integrator} if s.plant == "mujoco" else {}
        kind = s.plant
        if kind == "native" and compiled is not False:
            from ..codegen.library import plant_library_for, unavailable_reason
            if unavailable_reason() is None and plant_library_for(arm) is not None:
                kind = "compiled"
        try:
            pl = make_urdf_plant(arm, kind, dt=s.dt, substeps=s.substeps, friction=s.friction,
                                 friction_eps=s.friction_eps, **extra)
        except ValueError as e:
            raise ScenarioError(f"{sc.name}: simulation: {e}") from None
    elif s.plant == "native":
        from ..plants.native import NativePlant
        pl = NativePlant(arm, dt=s.dt, substeps=s.substeps, friction=s.friction, friction_eps=s.friction_eps,
                         angle_sum=s.angle_sum)
    else:
        from ..plants.mujoco import MujocoPlant
        pl = MujocoPlant(arm, dt=s.dt, substeps=s.substeps, friction=s.friction,
                         friction_eps=s.friction_eps, integrator=s.mujoco_integrator)
    pl.reset(s.initial_angle, np.zeros(arm.n))
    return pl


@dataclass
class Run:
    """Everything one run needs, built and validated (no loop has started)."""
    scenario: Scenario
    n_samples: int
    controller: Controller
    arms: list                    # the true arm before the first payload event and after each
    events: list                  # [(t, payload mass)]
    fp: np.ndarray                # fault pack
    rnd: np.ndarray               # seeded fault draws
    x0: np.ndarray                # [θ(0), θ̇(0)]
    meta: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of joints n."""
        return self.controller.n


def _check_friction_step(sc: Scenario, arms) -> None:
    s = sc.simulation
    if s.plant == "native" and s.friction == "tanh" and isinstance(arms[0], ArmParams):
        from ..plants.native import min_friction_eps
        h = s.dt / s.substeps
        need = max(min_friction_eps(a, h) for a in arms)
        if s.friction_eps < need:
            raise ScenarioError(f"simulation.friction_eps: {s.friction_eps:g} rad/s is too stiff for RK4 "
                                f"sub-steps of {h:g} s (needs >= {need:.2g}, or more substeps)")


def setup_run(scenario, *, reference=None, compiled: bool | None = None) -> Run:
    """A validated, packed run of ``scenario`` (a Scenario, name or path); ``compiled`` as in
    :class:`~pidac.control.controller.Controller`."""
    sc = resolve(scenario)
    s = sc.simulation
    n_samples = _n_samples(sc)
    # the loop runs the sample inside its own compiled kernel: step()'s entry only if it is called
    ctl = controller_from_scenario(sc, reference=reference, compiled=compiled, prepare=False)
    arm = sc.arm.runtime()
    arms = [arm] + [arm.with_payload(p.mp) for p in sc.payload]
    _check_friction_step(sc, arms)
    f = sc.faults.runtime()
    if f.any_random() and n_samples * (3 + 2 * arm.n) * 8 > 2e9:
        raise ScenarioError(f"faults: {n_samples} samples of seeded fault data would need "
                            f"{n_samples * (3 + 2 * arm.n) * 8 / 1e9:.1f} GB; shorten simulation.t_end")
    fp, rnd = fault_pack(f, n_samples, arm.n, s.seed)
    x0 = np.zeros(2 * arm.n)
    x0[:arm.n] = s.initial_angle
    if s.initial_perturbation > 0:
        x0[:arm.n] += np.random.default_rng([s.seed, 2]).uniform(-1, 1, arm.n) * s.initial_perturbation
    return Run(scenario=sc, n_samples=n_samples, controller=ctl, arms=arms,
               events=[(p.t, p.mp) for p in sc.payload], fp=fp, rnd=rnd, x0=x0)
