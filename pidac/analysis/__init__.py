"""Know before running: the linearized sampled closed loop of a scenario, its margins, a tuner.

- :func:`analyze` (``pidac analyze``): the arm linearized about the reference at points
  along it (ZOH), the encoder as unit gain plus quantization noise, each ESDS in its linear
  region with the exact z-domain matrices of its discretization, the LPF, the DAC memory of
  each Eq. 1 reading, M̂, PID with its integral, d samples of actuator delay; MIMO over the
  joints (the coupling through M(q) is kept). Returns an :class:`AnalysisResult`.
- :func:`tune` (``pidac tune``): gains, LPF cut-off and ESDS parameters for the best predicted
  tracking under gain/phase/delay margins and a noise bound.
- :func:`validation_section`, :func:`tuned_section`, :func:`differentiator_section`: Markdown
  sections for the report (predicted vs simulated verdicts; tuned designs under the fault
  table; the differentiators under the 2π/4000 encoder).

What the analysis takes from a scenario is isolated in :func:`pidac.analysis.access.loop_spec`.
"""
from .analyze import analyze
from .result import AnalysisResult, ConfigResult


def tune(*args, **kwargs):
    """See :func:`pidac.analysis.tuner.tune`."""
    from .tuner import tune as _tune
    return _tune(*args, **kwargs)


def validation_section(*args, **kwargs) -> dict:
    """See :func:`pidac.analysis.validate.validation_section`."""
    from .validate import validation_section as _v
    return _v(*args, **kwargs)


def tuned_section(*args, **kwargs) -> dict:
    """See :func:`pidac.analysis.tuned_check.tuned_section`."""
    from .tuned_check import tuned_section as _t
    return _t(*args, **kwargs)


def differentiator_section(*args, **kwargs) -> str:
    """See :func:`pidac.analysis.differentiators.differentiator_section`."""
    from .differentiators import differentiator_section as _d
    return _d(*args, **kwargs)


__all__ = ["AnalysisResult", "ConfigResult", "analyze", "differentiator_section", "tune", "tuned_section",
           "validation_section"]
