"""``pidac compare``: PID-DAC among its peers, measured on one task (issue 13).

Every controller runs the same task over ``seeds`` starts (θ(0) perturbed by at most 1e-6 rad,
``simulation.seed = 0 .. seeds-1``, as :mod:`pidac.paper.studies`), on the native plant and on
MuJoCo: for the paper's arm the vertical task (θ_d = 0.7 sin(2πt/5), payload 0.1 → 0.25 kg at
7.5 s). Controllers: PID (Table 2, ``fig6-pid-vertical``), PID with the gain rule's gains,
PID-DAC (``fig7``), PID-DAC + SI (``fig8``), and the baselines (``compare-*`` scenarios, gains
by the one rule of :mod:`pidac.control.laws.gains`).

Measures (errors on the true angles, e = θ_d - θ [rad]; torques applied [N m]):

- per joint RMS and max |e| over the run, before the change and after it;
- torque RMS, and the RMS of its content above 20 Hz (the FFT of τ - mean(τ) with the bins
  at or below 20 Hz zeroed: chatter);
- compute: ``step_us``, the controller's ``step(q, t)`` called from Python on the run's
  recorded angles (best of 3 repeats; the compiled kernel for PID / PID-DAC on the paper arm,
  the Python-composed sample for the baselines), ``step_us_python`` the same for PID / PID-DAC
  composed from Python (``compiled=False``), and ``loop_us``, the wall time of a whole
  ``pidac.simulate`` run over its samples (the compiled loop where there is one);
- limit cycles: seeds in which :func:`pidac.paper.studies.limit_cycle` finds one (before the
  change from 1 s, or from 0.5 s after it);
- faults: the worst seed and fault of delay-1 (``delay = 1``), noise-0.5mrad
  (``noise_std = 5e-4``) and dropped-1 % (``drop_prob = 0.01``), by the RMS over the joints.

Aggregation over seeds: RMS values are the mean over seeds, max values the max; a diverged
seed makes the row's error measures NaN (null in JSON) and counts in ``diverged``.
The runs are independent and go through :func:`pidac.simulate_many`.
"""
from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np

from .compare_targets import targets, verdicts

__all__ = ["FAULTS", "CompareError", "controllers", "measure", "run_metrics", "torque_hf_rms"]

FAULTS = {"delay-1": {"delay": 1}, "noise-0.5mrad": {"noise_std": 5e-4}, "dropped-1%": {"drop_prob": 0.01}}
PERTURBATION = 1e-6                 # rad, as pidac.paper.studies
HF_CUT = 20.0                       # Hz
PAPER = (("pid", "fig6-pid-vertical"), ("pid-rule", "fig6-pid-vertical"), ("pidac", "fig7-pidac-vertical"),
         ("pidac-si", "fig8-pidac-si-vertical"), ("ctc-oracle", "compare-ctc-oracle"),
         ("ctc-nominal", "compare-ctc-nominal"), ("pd-gravity", "compare-pd-gravity"), ("tdc", "compare-tdc"),
         ("indi", "compare-indi"), ("indi-columns", "compare-indi-columns"),
         ("slotine-li", "compare-slotine-li"))
ROBOTS = ("paper", "ur5", "panda")


def _scenario_error():
    from ..sim.scenario import ScenarioError
    return ScenarioError


class CompareError(_scenario_error()):  # type: ignore[misc]
    """Bad input to ``pidac compare`` (one-line message; the CLI prints it, exit 2)."""


def _rule_pid(sc) -> dict:
    """The PID's gains by the gain rule (the CTC's error polynomial times λ_j), as a [controller] dict."""
    from ..sim.setup import controller_from_scenario
    probe = controller_from_scenario(sc.with_(controller={"kind": "ctc", "lpf_position": "none"}))
    p = probe.law.gains.pid()
    return {"kind": "pid", "lpf_position": "none", "kp": list(p.kp), "ki": list(p.ki), "kd": list(p.kd)}


def controllers(robot: str = "paper") -> list:
    """(label, Scenario) of every controller on ``robot``'s task; CompareError if it has none."""
    from ..sim.scenario import builtin_names, load_scenario
    if robot not in ROBOTS:
        raise CompareError(f"--robot must be one of {list(ROBOTS)}, got {robot!r}")
    if robot == "paper":
        out = []
        for label, name in PAPER:
            sc = load_scenario(name)
            if label == "pid-rule":
                sc = sc.with_(controller=_rule_pid(sc))
            out.append((label, sc))
        return out
    names = sorted(n for n in builtin_names() if n.startswith(robot + "-"))
    if not names:
        raise CompareError(f"--robot {robot}: pidac has no built-in {robot}-* scenarios on this branch "
                           f"(the URDF scenarios are not merged yet)")
    base = load_scenario(next((n for n in names if "pidac" in n), names[0]))
    kinds = (("pid", {"kind": "pid", "lpf_position": "none"}), ("pidac", {"kind": "pidac"}),
             ("ctc-oracle", {"kind": "ctc", "mass_matrix": "oracle"}), ("ctc-nominal", {"kind": "ctc"}),
             ("pd-gravity", {"kind": "pd-gravity"}), ("tdc", {"kind": "tdc"}), ("indi", {"kind": "indi"}),
             ("indi-columns", {"kind": "indi", "law": {"indi_estimate": "columns"}}),
             ("slotine-li", {"kind": "slotine-li"}))
    from ..sim.setup import controller_from_scenario
    out = []
    for label, c in kinds:
        try:
            sc = base.with_(controller={"mass_matrix": "nominal", **c, "identification": {"enabled": False}})
            controller_from_scenario(sc)      # built once: a kind the model cannot run is left out
        except ValueError:
            continue                # e.g. no Slotine-Li regressor for a URDF model
        out.append((label, sc))
    return out


def torque_hf_rms(tau, dt: float, f_cut: float = HF_CUT) -> np.ndarray:
    """RMS per joint of the content of τ (N, n) above ``f_cut`` [Hz] (module docstring) [N m]."""
    x = np.asarray(tau, float)
    X = np.fft.rfft(x - x.mean(axis=0), axis=0)
    X[np.fft.rfftfreq(x.shape[0], dt) <= f_cut] = 0.0
    return np.sqrt(np.mean(np.fft.irfft(X, n=x.shape[0], axis=0) ** 2, axis=0))


def _window(t, e, t0, t1):
    m = (t >= t0 - 1e-12) & (t < t1 - 1e-12)
    if not np.any(m):
        return np.full(e.shape[1], np.nan), np.full(e.shape[1], np.nan)
    return np.sqrt(np.mean(e[m] ** 2, axis=0)), np.max(np.abs(e[m]), axis=0)


def run_metrics(summary: dict, t_change: float | None) -> dict:
    """The measures of one run from ``simulate_many(..., arrays=True)``'s dict (module docstring)."""
    from .studies import limit_cycle
    a = summary["arrays"]
    t, e, tau = a["t"], a["theta_d"] - a["theta"], a["tau"]
    n = e.shape[1]
    nan = np.full(n, np.nan)
    div = bool(summary["diverged"])
    tc = t_change if t_change is not None else math.inf
    dt = float(t[1] - t[0]) if t.size > 1 else math.nan
    out = {"diverged": div, "t_diverged": summary["t_diverged"]}
    if div:
        for k in ("rms_error", "max_error", "rms_error_before_change", "max_error_before_change",
                  "rms_error_after_change", "max_error_after_change", "torque_rms", "torque_hf_rms"):
            out[k] = nan
        out["limit_cycle"] = None
        return out
    out["rms_error"], out["max_error"] = _window(t, e, 0.0, math.inf)
    out["rms_error_before_change"], out["max_error_before_change"] = _window(t, e, 0.0, tc)
    out["rms_error_after_change"], out["max_error_after_change"] = _window(t, e, tc, math.inf)
    if t_change is not None:
        end = float(t[-1]) + dt
        out["first2_after_change"] = _window(t, e, tc, tc + 2.0)[0]
        out["last2"] = _window(t, e, end - 2.0, end)[0]
    out["torque_rms"] = np.sqrt(np.mean(tau ** 2, axis=0))
    out["torque_hf_rms"] = torque_hf_rms(tau, dt)
    res = SimpleNamespace(t=t, error=e, diverged=div)
    lcs = [limit_cycle(res, tc + 0.5) if t_change is not None else None, limit_cycle(res, 1.0, tc)]
    out["limit_cycle"] = bool(any(lc and lc["cycle"] for lc in lcs))
    return out


def _runs(items, seeds: int, plants, t_end, workers):
    """simulate_many over every (label, plant, fault, seed); returns {key: metrics}."""
    from ..sim.batch import simulate_many
    keys, scs = [], []
    for label, sc in items:
        for plant in plants:
            for fault, fk in (("none", {}), *FAULTS.items()):
                for s in range(seeds):
                    sim = {"plant": plant, "seed": s, "initial_perturbation": PERTURBATION}
                    if t_end is not None:
                        sim["t_end"] = float(t_end)
                    keys.append((label, plant, fault, s))
                    scs.append(sc.with_(simulation=sim, faults=fk))
    out, arrays = {}, {}
    step = 24                        # a few runs' arrays at a time: memory stays small
    for i in range(0, len(scs), step):
        res = simulate_many(scs[i:i + step], workers=workers, arrays=True, progress=False)
        for k, sc, r in zip(keys[i:i + step], scs[i:i + step], res):
            out[k] = run_metrics(r, sc.t_change)
            if k[1] == plants[0] and k[2] == "none" and k[3] == 0:
                arrays[k[0]] = {"t": r["arrays"]["t"], "error": r["arrays"]["theta_d"] - r["arrays"]["theta"],
                                "theta": r["arrays"]["theta"]}
    return out, arrays


def _step_us(sc, theta, compiled: bool | None, k: int = 1500, repeats: int = 3) -> float:
    """µs per controller step called from Python on recorded angles (best of ``repeats``)."""
    from ..control.controller import Controller
    from ..sim.setup import controller_from_scenario
    ctl = controller_from_scenario(sc)
    if compiled is False and type(ctl) is Controller:
        ctl = Controller(sc.controller.runtime(), sc.controller_arm.runtime(), dt=sc.simulation.dt,
                         reference=sc.reference.runtime(), compiled=False)
    q = np.ascontiguousarray(theta[:k])
    dt, out = sc.simulation.dt, np.zeros(ctl.n)
    best = math.inf
    for _ in range(repeats):
        ctl.reset()
        t0 = time.perf_counter()
        for i in range(q.shape[0]):
            ctl.step(q[i], i * dt, out=out)
        best = min(best, (time.perf_counter() - t0) / q.shape[0])
    return best * 1e6


def _loop_us(sc, t_end) -> float:
    from ..sim.simulate import simulate
    r = simulate(sc, t_end=min(t_end or 3.0, 3.0))           # warm (compiled) already
    t0 = time.perf_counter()
    r = simulate(sc, t_end=min(t_end or 3.0, 3.0))
    return (time.perf_counter() - t0) / r.t.size * 1e6


def _slotine_li_params(sc, t_end) -> dict:
    """σ̂ of Slotine-Li along one run (native, seed 0) against the truth: relative errors."""
    from ..sim.simulate import simulate
    rec = []

    def obs(k, t, q, ref, tau, flags, ctl):
        if k % 10 == 0:
            rec.append(ctl.sigma)
    r = simulate(sc, t_end=t_end, observers=[obs])
    sig = np.array(rec)
    truth = np.array(r.sigma_true)
    rel = np.abs(sig - truth) / np.maximum(np.abs(truth), 1e-12)
    return {"final_rel_error": rel[-1].tolist(), "max_rel_error_after_change": rel[len(rel) // 2:].max(axis=0).tolist(),
            "finite": bool(np.all(np.isfinite(sig))), "sigma_final": sig[-1].tolist(), "sigma_true": truth.tolist()}


def _agg(ms: list[dict], n: int) -> dict:
    """Mean of the RMS measures and max of the max measures over seeds (NaN if any diverged)."""
    out = {"seeds": len(ms), "diverged": sum(m["diverged"] for m in ms)}
    for k in ms[0]:
        if k in ("diverged", "t_diverged", "limit_cycle"):
            continue
        v = np.array([m[k] for m in ms], float)
        out[k] = (np.max(v, axis=0) if k.startswith("max") else np.mean(v, axis=0)).tolist()
    out["limit_cycles"] = sum(1 for m in ms if m["limit_cycle"])
    return out


def _norm(v) -> float:
    return float(np.sqrt(np.mean(np.square(v))))


def measure(robot: str = "paper", *, seeds: int = 5, t_end: float | None = None, mujoco: bool = True,
            workers: int | None = None) -> dict:
    """Every controller on ``robot``'s task (module docstring); a dict with ``rows`` (one per
    controller and plant), ``targets``, ``verdicts`` and the seed-0 native error series ``series``."""
    if not (isinstance(seeds, int) and seeds >= 1):
        raise CompareError(f"--seeds must be a whole number >= 1, got {seeds!r}")
    if t_end is not None and not (math.isfinite(t_end) and t_end > 0):
        raise CompareError(f"--t-end must be finite and > 0, got {t_end!r}")
    items = controllers(robot)
    plants = ("native", "mujoco") if mujoco else ("native",)
    runs, series = _runs(items, seeds, plants, t_end, workers)
    rows = []
    for label, sc in items:
        n = sc.arm.n
        for plant in plants:
            clean = [runs[(label, plant, "none", s)] for s in range(seeds)]
            row = {"controller": label, "plant": plant, "robot": robot, "scenario": sc.name, **_agg(clean, n)}
            worst, wname = -1.0, None
            for f in FAULTS:
                for s in range(seeds):
                    m = runs[(label, plant, f, s)]
                    v = math.inf if m["diverged"] else _norm(m["rms_error"])
                    if v > worst:
                        worst, wname = v, f
            row["worst_fault"], row["worst_fault_rms_error"] = wname, (None if math.isinf(worst) else worst)
            row["fault_diverged"] = sum(runs[(label, plant, f, s)]["diverged"] for f in FAULTS for s in range(seeds))
            row["step_us"] = row["step_us_python"] = row["loop_us"] = None
            rows.append(row)
    for label, sc in items:                    # compute, measured once per controller (native)
        th = series.get(label, {}).get("theta")
        if th is None:
            continue
        compiled = _step_us(sc, th, None)
        python = _step_us(sc, th, False)
        loop = _loop_us(sc, t_end)
        for row in rows:
            if row["controller"] == label:
                row["step_us"], row["step_us_python"] = compiled, python
                row["loop_us"] = loop if row["plant"] == "native" else None
    extra = {}
    sl = dict(items).get("slotine-li")
    if sl is not None:
        extra["slotine_li_parameters"] = _slotine_li_params(sl, t_end)
    return {"robot": robot, "seeds": seeds, "plants": list(plants), "t_end": t_end, "faults": FAULTS,
            "rows": rows, "series": series, "targets": targets(rows, extra), "verdicts": verdicts(rows),
            **extra}
