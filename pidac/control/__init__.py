"""Controllers composed of the blocks: PID, PID-DAC and PID-DAC+SI (the paper's Fig. 2 and Fig. 4).

:class:`pidac.control.controller.Controller` is the one a user drives (``step(q, t)`` → τ in N·m);
:mod:`pidac.control.config` holds its options, :mod:`pidac.control.flags` the fault bits,
:mod:`pidac.control.layout` and :mod:`pidac.control.phases` the compiled kernel's packing and phases,
:mod:`pidac.control.laws` the baseline control laws (CTC, PD+gravity, TDC, INDI, Slotine-Li).
"""

# the baseline kinds register with Controller.from_scenario when their class is defined; importing
# it here makes them known whichever of pidac's modules is imported first
from . import law_controller as _law_controller  # noqa: E402, F401
