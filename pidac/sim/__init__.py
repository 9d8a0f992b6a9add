"""Simulation: scenarios, faults, the closed loop, :func:`~pidac.sim.simulate.simulate` and batches.

:mod:`pidac.sim.scenario` (validated TOML scenarios), :mod:`pidac.sim.setup` (the run a scenario
describes), :mod:`pidac.sim.loop` (the compiled closed loop), :mod:`pidac.sim.simulate` and
:mod:`pidac.sim.result` (``simulate`` and :class:`~pidac.sim.result.SimResult`), :mod:`pidac.sim.batch`
(``simulate_many``), :mod:`pidac.sim.metrics`, :mod:`pidac.sim.plots` and :mod:`pidac.sim.output`
(error measures, figures, all-or-nothing output folders).
"""
