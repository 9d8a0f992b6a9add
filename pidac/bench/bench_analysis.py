"""``pidac analyze`` speed: the whole analysis of a 2-joint scenario, after import (target ≤ 1 s).

Measured: :func:`pidac.analysis.analyze` on the working PID-DAC (``fig7-pidac-vertical``:
stable everywhere, so no growth scan) and on the printed one (``fig7-pidac-vertical-printed``:
unstable near θ2 = 0, so the 100-point growth scan over the reference runs too), each after
one warm-up call (imports and numba's cache loads are not part of the figure), medians over
the repetitions, interleaved.

Run standalone: ``python -m pidac.bench.bench_analysis [--quick] [--json FILE]``.
"""
from __future__ import annotations

from pidac.bench._common import interleaved, standalone


def measure(quick: bool) -> dict:
    """Run this benchmark (shorter with ``quick``) and return its figures as a JSON-friendly dict; the keys
    name their units (``_s``, ``_us``)."""
    from pidac.analysis.analyze import analyze
    from pidac.sim.scenario import load_scenario
    working = load_scenario("fig7-pidac-vertical")
    printed = load_scenario("fig7-pidac-vertical-printed")
    reps = 2 if quick else 7
    r = interleaved({"working": (lambda: analyze(working), 1), "printed": (lambda: analyze(printed), 1)}, reps)
    out = {"analyze_working_s": r["working"]["median"], "analyze_printed_s": r["printed"]["median"],
           "analyze_working_p10_p90_s": [r["working"]["p10"], r["working"]["p90"]],
           "analyze_printed_p10_p90_s": [r["printed"]["p10"], r["printed"]["p90"]],
           "target_s": 1.0, "repetitions": reps}
    out["meets_target"] = bool(max(out["analyze_working_s"], out["analyze_printed_s"]) <= 1.0)
    return out


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
