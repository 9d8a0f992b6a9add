"""The whole PID-DAC+SI controller step (paper claim 6): encoder, ESDS twice per joint, PID,
DAC (Eq. 1), RLS (Eq. 10-11), 4 Hz low-pass, input and output checks.

Side by side in one run, on the angles of a real closed-loop run of ``fig8-pidac-si-vertical``
(so the RLS, the glitch checks and the ESDS see realistic signals):

- ``step_python``: :meth:`pidac.Controller.step` (the public API, reference inside, a new array);
- ``step_stepper``: ``Controller.step(q, t, out=buf)`` (no allocation: the 2 ms-loop use);
- ``step_loop``: :func:`pidac.control.paper_step.paper_step_arrays` inside a compiled loop, per sample,
  the reference θ_d, θ̇_d, θ̈_d evaluated each sample as in the closed loop.
- ``step_loop_no_stale``: the same with the stale-reading check off (``stale_detect = false``): the
  check's cost per sample is ``ratio_stale_check`` (with / without, same run, interleaved).
- ``one_array_call``: a numba function that takes one array and returns one element, called
  from Python (the dispatch floor of any compiled call); ``ratio_python_over_one_array_call`` is
  one ``Controller.step`` in such calls (issue 24's target: at most 4).
- where the loop's sample goes, phase by phase (issue 24): the same replay, interleaved, with
  the identification off (``step_loop_pidac``: sense with the ESDS, the DAC's M, PID and act) and
  as plain PID (``step_loop_pid``: sense with the ESDS, PID and act), and the reference alone
  (``reference_loop``). The differences are the DAC's model step and the identification phase
  (Λ, RLS, the identifier's checks); the RLS update alone is ``bench_rls``'s figure.

Run standalone: ``python -m pidac.bench.bench_controller [--quick] [--json FILE]``.
"""
from __future__ import annotations


import numpy as np

from pidac._jit import borrowed, njit
from pidac.bench._common import PAPER, interleaved, ratio, standalone
from pidac.blocks.reference import reference_into
from pidac.control.paper_step import paper_step_arrays

SCENARIO = "fig8-pidac-si-vertical"


@njit
def _replay(P, S, rp, rtab, q, dt):
    """The controller alone over recorded angles, as the closed loop calls it (borrowed arrays)."""
    P, S, rp, rtab, q = borrowed(P), borrowed(S), borrowed(rp), borrowed(rtab), borrowed(q)
    cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp = P
    esds, sigma, Pc, rls_w, svf, id_ms, ms, wk, regs, M, psc, dz = S
    ref = np.zeros((3, 2))
    qs = np.zeros(2)
    out = np.zeros(2)
    f = 0
    for k in range(q.shape[0]):
        t = k * dt
        reference_into(rp, rtab, t, ref)
        qs[0] = q[k, 0]
        qs[1] = q[k, 1]
        f |= paper_step_arrays(cfg, idc, pv, pa, pid, lpf, svfm, pvec, jvec, dp, esds, sigma, Pc, rls_w,
                               svf, id_ms, ms, wk, regs, M, psc, dz, qs, t, ref, out)
    return f


@njit
def _reference_only(rp, rtab, n, dt):
    """The reference θ_d, θ̇_d, θ̈_d alone, as the replay evaluates it each sample."""
    ref = np.zeros((3, 2))
    acc = 0.0
    for k in range(n):
        reference_into(rp, rtab, k * dt, ref)
        acc += ref[2, 1]
    return acc


@njit
def _one_array(a):
    """The least a compiled call from Python does: one array in, one element out."""
    return a[0]


def measure(quick: bool = False) -> dict:
    """Run this benchmark (shorter with ``quick``) and return its figures as a JSON-friendly dict; the keys
    name their units (``_s``, ``_us``)."""
    import pidac
    from pidac.sim.scenario import load_scenario
    reps = 7 if quick else 31
    sc = load_scenario(SCENARIO)
    t_end = 3.0 if quick else sc.simulation.t_end
    res = pidac.simulate(sc, t_end=t_end)
    q = np.ascontiguousarray(res.theta)
    n, dt = q.shape[0], sc.simulation.dt
    m = min(n, 500)
    samples = [(np.ascontiguousarray(q[k]), k * dt) for k in range(m)]

    # fresh controllers (restart at t = 0 each repetition), built before the timing
    pool_py = [pidac.Controller.from_scenario(sc) for _ in range(reps + 1)]
    pool_out = [pidac.Controller.from_scenario(sc) for _ in range(reps + 1)]
    sc_dac = sc.with_(controller={"identification": {"enabled": False}, "mass_matrix": "nominal"})
    variants = {"step_loop": sc, "step_loop_no_stale": sc.with_(controller={"stale_detect": False}),
                "step_loop_pidac": sc_dac, "step_loop_pid": sc_dac.with_(controller={"kind": "pid"})}
    pools = {k: [pidac.Controller.from_scenario(x) for _ in range(reps + 1)] for k, x in variants.items()}

    def py_steps():
        step = pool_py.pop().step
        for qk, t in samples:
            step(qk, t)

    def out_steps():
        step = pool_out.pop().step
        buf = np.zeros(2)
        for qk, t in samples:
            step(qk, t, buf)

    def replay_on(key):
        """A fresh controller of variant ``key`` replayed over the recorded angles in the loop."""
        def run():
            c = pools[key].pop()
            _replay(c.params, c.state, c._rp, c._rtab, q, dt)
        return run

    c0 = pools["step_loop"][0]
    _reference_only(c0._rp, c0._rtab, 10, dt)          # compiled before the timing
    _one_array(q[0])

    def one_array_calls():
        for qk, _ in samples:
            _one_array(qk)
    r = interleaved({"step_python": (py_steps, m), "step_stepper": (out_steps, m),
                     **{k: (replay_on(k), n) for k in variants},
                     "reference_loop": (lambda: _reference_only(c0._rp, c0._rtab, n, dt), n),
                     "one_array_call": (one_array_calls, m)}, reps)
    us = lambda s: s * 1e6  # noqa: E731
    out = {
        "step_python_us": us(r["step_python"]["median"]),
        "step_stepper_us": us(r["step_stepper"]["median"]),
        "step_loop_us": us(r["step_loop"]["median"]),
        "step_loop_p10_p90_us": [us(r["step_loop"]["p10"]), us(r["step_loop"]["p90"])],
        "step_loop_no_stale_us": us(r["step_loop_no_stale"]["median"]),
        "step_loop_pidac_us": us(r["step_loop_pidac"]["median"]),
        "step_loop_pid_us": us(r["step_loop_pid"]["median"]),
        "reference_loop_us": us(r["reference_loop"]["median"]),
        "one_array_call_us": us(r["one_array_call"]["median"]),
        "sample_period_us": PAPER["sample_period_us"], "samples": n, "repetitions": reps,
    }
    out["budget_fraction_python"] = out["step_python_us"] / PAPER["sample_period_us"]
    out["budget_fraction_loop"] = out["step_loop_us"] / PAPER["sample_period_us"]
    out["ratio_python_over_stepper"] = ratio(out["step_python_us"], out["step_stepper_us"])
    out["ratio_stale_check"] = ratio(out["step_loop_us"], out["step_loop_no_stale_us"])
    out["ratio_python_over_one_array_call"] = ratio(out["step_stepper_us"], out["one_array_call_us"])
    # the phases, as differences of the variants above (same angles, same run)
    out["phase_us"] = {"reference": out["reference_loop_us"],
                       "sense, ESDS, PID, act": out["step_loop_pid_us"] - out["reference_loop_us"],
                       "DAC model step (M, Eq. 1)": out["step_loop_pidac_us"] - out["step_loop_pid_us"],
                       "identification (Λ, RLS, checks)": out["step_loop_us"] - out["step_loop_pidac_us"]}
    out["ratio_period_over_stepper"] = ratio(PAPER["sample_period_us"], out["step_stepper_us"])
    return out


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
