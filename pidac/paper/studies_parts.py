"""Parts of ``pidac reproduce`` that run as one task each in its pool
(:mod:`pidac.paper.parallel`): the M̂ and identification studies, the analysis sections, and
the pieces of the stability analysis against the simulation (its longest section: its rows in
``VALIDATION_CHUNKS`` interleaved chunks, each predicted limit, each limit-cycle prediction and
measurement), put together by :func:`validation_markdown` exactly as
:func:`pidac.analysis.validate.validation_section` would.

The M̂ and identification studies are one part because they share runs (memoized per process
by :func:`pidac.paper.study_runs.run_seeds`): the identification study's claim-4 verdict reruns
the M̂ study, which then costs no run.
"""
from __future__ import annotations

__all__ = ["TUNED", "VALIDATION_CHUNKS", "analysis_part", "tuned_markdown", "studies_part", "validation_keys", "validation_markdown",
           "validation_part"]

VALIDATION_CHUNKS = 4
#: the tuned designs of the report's section "Tuned designs against the fault table", in order
TUNED = ("fig7-pidac-vertical-tuned", "fig8-pidac-si-vertical-tuned")


def studies_part(seeds: int, t_end: float | None) -> list[dict]:
    """[M̂ study, identification study] (each a dict with ``markdown`` and ``claims``)."""
    from .studies import identification_study, mhat_study
    return [mhat_study(seeds=seeds, t_end=t_end), identification_study(seeds=seeds, t_end=t_end)]


def analysis_part(kind: str, tmp, t_end: float | None, seeds: int) -> str:
    """One analysis section's Markdown: a name of :data:`TUNED` (that tuned design under the
    fault table; :func:`tuned_markdown` joins them), ``differentiators``
    (compared, figures in ``tmp``) or ``closed-loop`` (the differentiators in the closed loop)."""
    from ..analysis import differentiator_section, tuned_section
    from .differentiators import closed_loop_section
    if kind in TUNED:        # one tuned design; tuned_markdown joins them
        return tuned_section([kind], seeds=seeds)["markdown"]
    if kind == "differentiators":
        return differentiator_section(tmp)
    if kind == "closed-loop":
        return closed_loop_section(t_end, seeds=min(seeds, 3))["markdown"]
    raise ValueError(f"unknown analysis part {kind!r}")


def tuned_markdown(mds: list[str]) -> str:
    """The section of ``tuned_section(TUNED)`` from the sections of each design alone: the
    first whole, the others without their (identical) header, which ends where the first
    design's heading ``### `` starts."""
    out = mds[0]
    for md in mds[1:]:
        out += md[md.index("\n### `"):]
    return out


def validation_keys() -> list[tuple]:
    """The pieces of the stability analysis against the simulation, as :func:`validation_part` keys."""
    from ..analysis.validate import CYCLE_SCALES, LIMITS
    return ([("rows", i) for i in range(VALIDATION_CHUNKS)] + [("limit", *lim) for lim in LIMITS]
            + [("cycle", s) for s in CYCLE_SCALES] + [("measured", s) for s in CYCLE_SCALES])


def validation_part(key: tuple, t_end: float | None, seeds: int):
    """One piece of :func:`pidac.analysis.validate.validation_section` (``key`` from
    :func:`validation_keys`), with one BLAS thread as there."""
    from ..analysis import validate as v
    from ..sim.batch import blas_threads_limited
    with blas_threads_limited(1):
        if key[0] == "rows":
            return v.validation_rows(t_end, part=key[1], parts=VALIDATION_CHUNKS)
        if key[0] == "limit":
            return v.predicted_limit(*key[1:])
        if key[0] == "cycle":
            return v.limit_cycle_prediction(key[1])
        if key[0] == "measured":
            return v.measured_cycles(key[1], min(seeds, 3))
    raise ValueError(f"unknown validation part {key!r}")


def validation_markdown(got: dict) -> str:
    """The section from the pieces ``got`` ({key: result} for every :func:`validation_keys` key)."""
    from ..analysis.validate import CYCLE_SCALES, LIMITS, interleave
    from ..analysis.validate_md import markdown
    rows = interleave([got[("rows", i)] for i in range(VALIDATION_CHUNKS)])
    limits = {(b, var): got[("limit", b, var, lo, hi)] for b, var, lo, hi in LIMITS}
    lc = {s: got[("cycle", s)] for s in CYCLE_SCALES}
    meas = {s: got[("measured", s)] for s in CYCLE_SCALES}
    return markdown(rows, limits, lc, meas)["markdown"]
