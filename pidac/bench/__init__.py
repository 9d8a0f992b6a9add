"""``pidac bench``: the timing figures beside the paper's numbers and the targets.

The measurements are the modules ``pidac.bench.bench_*`` (each runnable on its own with
``python -m pidac.bench.bench_rls``); this module runs them, one after the other, and prints one table:

- ``bench_rls``:        RLS update from Python / in the compiled loop / plain NumPy; offline LS
- ``bench_controller``: the whole PID-DAC+SI controller step from Python and in the loop
- ``bench_loop``:       a 15 s paper scenario end to end, the loop alone, MuJoCo over the same arm
- ``bench_alloc``:      allocations per sample inside the loop (counted)
- ``bench_many``:       ``simulate_many`` over N runs and over the horizon
- ``bench_compile``:    ``pidac run`` with an empty numba cache, then from the cache
- ``bench_export``:     the exported C step (``pidac export c``) of the paper arm and the Panda

Every comparison is measured side by side in one run (interleaved repetitions) and reported
as a ratio; the figures are medians after a warm-up. Three sizes:

- ``quick=True`` (``pidac bench --quick``, meant to take at most 30 s): a smoke run for CI,
  short horizons and few repetitions, no cold compile; its figures are indicative only and the
  target column is not judged;
- the default (meant to take at most 3 min): every figure with its target, the pools and
  sweeps at a few hundred to 1,000 runs, a 20 s real-time run;
- ``large=True`` (``--large``): the scale figures as well, the 10,000-run sweep, the 1,000-run
  Panda sweep and the 60 s real-time runs of the paper arm, the UR5 and the Panda (several minutes).

The targets are the latest issues' (issue 24 for the paper arm's sample and run, 22 for the URDF
arms, 23 for the exported C).

Each figure is printed (on stderr) with its target as soon as its benchmark finishes; the
whole table follows at the end.
"""
from __future__ import annotations

import importlib
import inspect
import json
import math
import sys
import time

from ..sim.output import check_json_path, write_json_atomic

__all__ = ["run_bench", "format_table"]

MODULES = ("bench_rls", "bench_controller", "bench_loop", "bench_alloc", "bench_many", "bench_compile",
           "bench_analysis", "bench_urdf", "bench_robots", "bench_codegen", "bench_sweep", "bench_rt",
           "bench_export")

#: benchmarks of the extras: (extra, distributions it installs); skipped, and said so, without them
NEEDS = {"bench_urdf": ("urdf", ("pin", "example-robot-data")),
         "bench_robots": ("urdf", ("pin", "example-robot-data")),
         "bench_codegen": ("codegen", ("pin", "example-robot-data", "casadi", "cffi")),
         "bench_sweep": ("sweep", ("dask", "pyarrow")),
         "bench_export": ("codegen", ("cffi",))}


def _missing(name: str) -> str | None:
    """The extra a benchmark needs when one of its distributions is not installed, else None."""
    from importlib import metadata
    extra, dists = NEEDS.get(name, ("", ()))
    for d in dists:
        try:
            metadata.distribution(d)
        except metadata.PackageNotFoundError:
            return extra
    return None


def _load(name: str):
    """One benchmark module of this package (``pidac.bench.bench_*``)."""
    return importlib.import_module(f"{__name__}.{name}")


def _f(v, unit="", digits=3):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, int):
        return f"{v}{unit}"
    a = abs(v)
    s = f"{v:.{digits}g}" if a < 1e4 else f"{v:,.0f}"
    return f"{s}{unit}"


def _row(name, value, unit, target=None, ok=None, paper=None, ratio=None, note=""):
    return {"figure": name, "value": value, "unit": unit, "target": target, "ok": ok,
            "paper": paper, "ratio": ratio, "note": note}


def _rows(r: dict, quick: bool) -> list[dict]:
    rows = []

    def judge(cond):
        return None if quick else bool(cond)

    if "bench_rls" in r:
        b = r["bench_rls"]
        rows += [
            _row("RLS update, from Python (RLS.update)", b["rls_python_us"], "µs", "<= 1 µs",
                 judge(b["rls_python_us"] <= 1.0), "76 µs", f"paper/this {b['ratio_paper_over_python']:.0f}x"),
            _row("RLS update, inside the compiled loop", b["rls_loop_us"], "µs", "<= 0.3 µs",
                 judge(b["rls_loop_us"] <= 0.3), "76 µs", f"paper/this {b['ratio_paper_over_loop']:.0f}x"),
            _row("RLS update, plain NumPy (same run)", b["rls_numpy_us"], "µs", None, None, None,
                 f"NumPy/API {b['ratio_numpy_over_python']:.1f}x, NumPy/loop {b['ratio_numpy_over_loop']:.0f}x"),
            _row("offline LS, 500 samples (lstsq 1000x9)", b["offline_ls_500_us"], "µs", None, None,
                 "1.2 ms", f"offline/RLS {b['ratio_offline_over_rls_loop']:.0f}x (paper 16x)"),
        ]
    if "bench_controller" in r:
        b = r["bench_controller"]
        rows += [
            _row("controller step, Controller.step (copy)", b["step_python_us"], "µs", "<= 1.5 µs",
                 judge(b["step_python_us"] <= 1.5), "fits 2 ms", f"{b['budget_fraction_python'] * 100:.2f} % of T"),
            _row("controller step, Controller.step(out=)", b["step_stepper_us"], "µs", "<= 1.5 µs",
                 judge(b["step_stepper_us"] <= 1.5), "fits 2 ms",
                 f"copy/out= {b['ratio_python_over_stepper']:.2f}x"),
            _row("  in calls of a one-array numba function", b["ratio_python_over_one_array_call"], "x", "<= 4x",
                 judge(b["ratio_python_over_one_array_call"] <= 4.0), None,
                 f"one such call {b['one_array_call_us']:.2f} µs"),
            _row("controller step, inside the loop (+ref)", b["step_loop_us"], "µs", "<= 0.6 µs",
                 judge(b["step_loop_us"] <= 0.6), "fits 2 ms", f"{b['budget_fraction_loop'] * 100:.3f} % of T"),
            _row("controller step in the loop, stale check off", b["step_loop_no_stale_us"], "µs", None, None,
                 None, f"with/without the check {b['ratio_stale_check']:.3f}x"),
        ]
        rows += [_row(f"  phase: {k}", v, "µs", None, None, None,
                      "measured alone" if k == "reference" else "difference of two variants, same run")
                 for k, v in b.get("phase_us", {}).items()]
    if "bench_loop" in r:
        b = r["bench_loop"]
        h = b["t_end_s"]
        lab = f"{h:g} s PID-DAC+SI run"
        full = h == 15.0
        rows += [
            _row(f"{lab}, simulate() wall", b["simulate_ms"], "ms", "<= 18 ms (15 s)",
                 judge(full and b["simulate_ms"] <= 18.0), None,
                 f"{b['realtime_factor_simulate']:.0f}x real time"),
            _row("  same, OpenBLAS limited to 1 thread", b["simulate_blas1_ms"], "ms", "<= 18 ms (15 s)",
                 judge(full and b["simulate_blas1_ms"] <= 18.0), None,
                 f"{b['realtime_factor_simulate_blas1']:.0f}x real time"),
            _row("  the compiled loop alone", b["loop_ms"], "ms", None, None, None,
                 f"{b['realtime_factor_loop']:.0f}x real time, {b['loop_per_sample_us']:.2f} µs/sample"),
            _row("MuJoCo, same arm/horizon/0.1 ms, RK4", b["mujoco_rk4_ms"], "ms", ">= 10x pidac",
                 judge(b["ratio_mujoco_rk4_over_simulate"] >= 10.0), None,
                 f"MuJoCo/simulate {b['ratio_mujoco_rk4_over_simulate']:.1f}x, /loop {b['ratio_mujoco_rk4_over_loop']:.1f}x"),
            _row("MuJoCo, same, Euler", b["mujoco_euler_ms"], "ms", ">= 25x pidac",
                 judge(full and b["ratio_mujoco_euler_over_simulate"] >= 25.0), None,
                 f"MuJoCo/simulate {b['ratio_mujoco_euler_over_simulate']:.1f}x"),
            _row("tanh shortcut exact on this libm", b["tanh_shortcut_exact"], "", "yes",
                 bool(b["tanh_shortcut_exact"]), None, ""),
        ]
    if "bench_alloc" in r:
        b = r["bench_alloc"]
        rows.append(_row("allocations, 7,500 minus 100 samples", b["nrt_alloc_long_minus_short"], "",
                         "0", b["nrt_alloc_long_minus_short"] == 0
                         and b["tracemalloc_peak_long_minus_short_bytes"] == 0, None,
                         f"NRT {b['nrt_alloc_per_call_long']} per call; tracemalloc "
                         f"{b['tracemalloc_peak_long_minus_short_bytes']} B"))
    if "bench_compile" in r:
        b = r["bench_compile"]
        rows += [
            _row("pidac run after install (compiles)", b["first_run_s"], "s", "<= 20 s",
                 judge(b["first_run_s"] <= 20.0), None, f"compile ≈ {b['compile_s_estimate']:.1f} s"),
            _row("pidac run, from numba's cache", b["cached_run_s"], "s", None, None, None,
                 f"{b['cached_run_no_figures_s']:.2f} s without figures"),
        ]
    if "bench_many" in r:
        b = r["bench_many"]
        big = b["n_scaling"][-1]
        rows.append(_row(f"simulate_many, {big['n']} runs x {big['t_end_s']:g} s, {b['workers']} workers",
                         big["wall_s"], "s", "1000 runs <= 60 s",
                         judge(big["n"] >= 1000 and big["wall_s"] <= 60.0), None,
                         f"{big['ms_per_run']:.1f} ms/run, pool/serial {b['pool_speedup']:.2f}x "
                         f"(2 processes: {b['hardware_scaling']['throughput_scaling']:.2f}x)"))
    return rows


def format_table(rows: list[dict], r: dict | None = None) -> str:
    """The bench rows as a fixed-width text table: figure, median, target, met, the paper's number, ratio or
    note."""
    head = ("figure", "median", "target", "met", "paper", "ratio / note")
    lines = [[row["figure"], _f(row["value"], " " + row["unit"] if row["unit"] else ""),
              row["target"] or "", "" if row["ok"] is None else ("yes" if row["ok"] else "NO"),
              row["paper"] or "", row["ratio"] or row["note"]] for row in rows]
    w = [max(len(head[i]), *(len(x[i]) for x in lines)) if lines else len(head[i]) for i in range(5)]
    fmt = "  ".join(f"{{:{n}}}" for n in w) + "  {}"
    out = [fmt.format(*head), fmt.format(*("-" * n for n in w), "-" * 12)]
    out += [fmt.format(*x) for x in lines]
    if r and "bench_many" in r:
        b = r["bench_many"]
        out.append("")
        out.append("simulate_many scaling (wall s; ms per run):")
        out.append("  N:       " + "   ".join(f"{x['n']}: {x['wall_s']:.2f} s; {x['ms_per_run']:.1f}"
                                            for x in b["n_scaling"]))
        out.append("  horizon: " + "   ".join(f"{x['t_end_s']:g} s: {x['wall_s']:.2f} s; {x['ms_per_run']:.1f}"
                                            for x in b["horizon_scaling"]))
    return "\n".join(out)


def _rows_codegen(b: dict, judge) -> list[dict]:
    """Rows of bench_codegen (generated model code on the Panda, issue 22)."""
    us = "µs"
    pin = f"Pinocchio regressor from Python {b['pin_regressor_us']:.1f} µs"
    return [
        _row("Panda: generate + compile the model code", b["generate_s"] + b["compile_s"], "s", None, None, None,
             f"symbolic {b['symbolic_s']:.2f} s, C {b['c_kbytes']:.0f} kB, gcc {b['compile_s']:.1f} s"),
        _row("Panda regressor, generated, compiled code", b["Y_us"], us, "<= 2 µs", judge(b["Y_us"] <= 2.0), None, pin),
        _row("Panda M(q; σ), generated, compiled code", b["M_us"], us, "<= 1 µs", judge(b["M_us"] <= 1.0), None,
             f"g {b['g_us']:.2f} µs, plant ABA {b['fd_us']:.2f} µs"),
        _row("RLS update p = 62, m = 7, compiled", b["rls_62x7_us"], us, "<= 5 µs", judge(b["rls_62x7_us"] <= 5.0),
             None, f"wide vs core order {b['rls_wide_vs_core_rel']:.1e}"),
        _row("Panda PID-DAC+SI sample, compiled loop", b["sample_loop_us"], us, "<= 10 µs",
             judge(b["sample_loop_us"] <= 10.0), None, ""),
        _row("Panda PID-DAC+SI Controller.step, from Python", b["step_compiled_us"], us,
             "<= 15 µs, <= 5 regressor calls",
             judge(b["step_compiled_us"] <= 15.0 and b["step_over_pin_regressor"] <= 5.0), None,
             f"{b['step_over_pin_regressor']:.1f} regressor calls; Python path {b['step_python_us']:.0f} µs"),
        _row(f"{b['t_end_s']:g} s Panda PID-DAC+SI run, compiled loop", b["run_native_s"], "s",
             "<= 1.2 s, >= 1.8x faster than MuJoCo",
             judge(b["t_end_s"] == 15.0 and b["run_native_s"] <= 1.2 and b["ratio_mujoco_over_native"] >= 1.8),
             None, f"MuJoCo {b['run_mujoco_s']:.2f} s ({b['ratio_mujoco_over_native']:.1f}x); Python path "
                   f"{b['run_python_s']:.1f} s for {b['python_t_end_s']:g} s"),
        _row(f"{b['sweep_runs']} Panda runs of {b['sweep_t_end_s']:g} s, pool", b["sweep_wall_s"], "s", None, None,
             None, f"{b['sweep_runs_per_s']:.2f} runs/s; Python path "
                   f"{b.get('sweep_python_runs_per_s', float('nan')):.3f} runs/s"),
    ]


def _rows_rooms(r: dict, quick: bool) -> list[dict]:
    """Rows of the analysis, URDF, sweep and real-time benchmarks."""
    rows = []

    def judge(cond):
        return None if quick else bool(cond)

    if "bench_analysis" in r:
        b = r["bench_analysis"]
        worst = max(b["analyze_working_s"], b["analyze_printed_s"])
        rows.append(_row("pidac analyze, 2-joint scenario", worst, "s", "<= 1 s", judge(worst <= 1.0), None,
                         f"working {b['analyze_working_s']:.2f} s, printed {b['analyze_printed_s']:.2f} s"))
    if "bench_urdf" in r:
        b = r["bench_urdf"]
        h = b.get("t_end_s", 15.0)
        full = h == 15.0
        for name, tgt in (("pinocchio", 5.0), ("mujoco", 3.0)):
            if f"run_{name}_s" in b:
                rows.append(_row(f"{h:g} s Panda PD run, {name} plant", b[f"run_{name}_s"], "s",
                                 f"<= {tgt:g} s (15 s)", judge(full and b[f"run_{name}_s"] <= tgt), None,
                                 f"CPU {b[f'run_{name}_cpu_s']:.2f} s"))
    if "bench_robots" in r:
        b = r["bench_robots"]
        if "step_panda_pidac_si_us" in b:
            rows.append(_row("Panda PID-DAC+SI step, Controller.step", b["step_panda_pidac_si_us"], "µs",
                             "<= 25 µs", judge(b["step_panda_pidac_si_us"] <= 25.0), None,
                             f"PID-DAC {b.get('step_panda_pidac_us', float('nan')):.0f} µs"))
        h = b.get("t_end_s", 15.0)
        for plant, tgt in (("native", 5.0), ("mujoco", 3.0)):
            if f"run_{plant}_s" in b:
                rows.append(_row(f"{h:g} s Panda PID-DAC+SI run, {plant}", b[f"run_{plant}_s"], "s",
                                 f"<= {tgt:g} s (15 s)", judge(h == 15.0 and b[f"run_{plant}_s"] <= tgt), None,
                                 f"CPU {b[f'run_{plant}_cpu_s']:.2f} s"))
    if "bench_codegen" in r:
        rows += _rows_codegen(r["bench_codegen"], judge)
    if "bench_sweep" in r:
        b = r["bench_sweep"]
        if "scale" in b:
            rows.append(_row(f"sweep, {b['scale']['n']:,} runs of 15 s, pool", b["scale"]["wall_s"], "s",
                             "<= 240 s", judge(b["scale"]["wall_s"] <= 240.0), None,
                             f"{b['scale']['ms_per_run']:.1f} ms/run"))
        if "dask" in b:
            d = b["dask"]
            rows.append(_row(f"sweep, {d['n']} runs, Dask LocalCluster/pool", d["ratio_dask_over_pool"], "x",
                             "<= 1.3x, rows identical", judge(d["ratio_dask_over_pool"] <= 1.3 and d["identical_rows"]),
                             None, f"identical rows: {d['identical_rows']}"))
    if "bench_export" in r:
        for key, lab in (("paper", "paper arm"), ("panda", "Panda")):
            b = r["bench_export"].get(key)
            if not b:
                continue
            rows += [
                _row(f"exported C step, {lab} PID-DAC+SI", b["c_step_us"], "µs", f"<= {b['target_us']:g} µs",
                     judge(b["c_step_us"] <= b["target_us"]), None,
                     f"Controller.step/C {b['ratio_python_over_c']:.0f}x; via cffi {b['cffi_step_us']:.2f} µs"),
                _row(f"  its state, code ({lab})", b["state_bytes"], " B", "<= 4096 B" if key == "paper" else None,
                     judge(b["state_bytes"] <= 4096) if key == "paper" else None, None,
                     f"code {b['code_bytes']} B (size: text+data+bss)"),
            ]
    if "bench_rt" in r and r["bench_rt"].get("fifo"):
        f = r["bench_rt"]["fifo"]
        rows += [
            _row("500 Hz over UDP, missed deadlines", f["deadline_miss_fraction"] * 100, "%", "<= 0.1 %",
                 judge(f["deadline_miss_fraction"] <= 1e-3), None, f"{f.get('deadline_misses', '?')} of {f.get('samples', '?')} samples"),
            _row("500 Hz over UDP, p99 period error", f["period_error_p99"] * 1e3, "ms", "<= 0.2 ms",
                 judge(f["period_error_p99"] <= 2e-4), None, ""),
        ]
        for name, u in r["bench_rt"].get("urdf", {}).items():
            path = "" if u.get("compiled_sample", True) else " (Python sample)"
            rows.append(_row(f"500 Hz over UDP, {name}{path}, missed", u["deadline_miss_fraction"] * 100, "%",
                             "<= 0.1 %, no safe stop",
                             judge(u["deadline_miss_fraction"] <= 1e-3 and u["safe_stops"] == 0), None,
                             f"{u['deadline_misses']} of {u['samples']}, p99 period error "
                             f"{u['period_error_p99'] * 1e3:.3f} ms, {u['safe_stops']} safe stops"))
    return rows


def _print_rows(rows: list[dict]) -> None:
    """Each figure of a benchmark that just finished, with its target, on stderr."""
    for row in rows:
        unit = " " + row["unit"] if row["unit"] else ""
        met = "" if row["ok"] is None else ("  met" if row["ok"] else "  NOT MET")
        tgt = f"  (target {row['target']}{met})" if row["target"] else ""
        print(f"  {row['figure']}: {_f(row['value'], unit)}{tgt}", file=sys.stderr, flush=True)


def _measure(mod, quick: bool, large: bool):
    """``mod.measure`` at the asked size (``large`` only to the benchmarks that have it)."""
    if large and "large" in inspect.signature(mod.measure).parameters:
        return mod.measure(quick=quick, large=True)
    return mod.measure(quick=quick)


def run_bench(json_path: str | None = None, quick: bool = False, only: tuple | None = None,
              large: bool = False) -> dict:
    """Run the benchmarks, print each figure as it finishes and then the table, optionally
    write everything as JSON; returns it. ``quick``/``large``: the sizes of the module docstring."""
    from .. import __version__
    p = check_json_path(json_path)
    names = [m for m in MODULES if only is None or m in only]
    if quick:
        names = [m for m in names if m != "bench_compile"]
    _common = _load("_common")
    results, took, skipped = {}, {}, {}
    for name in names:
        extra = _missing(name)
        if extra:
            skipped[name] = f"needs pidac[{extra}]"
            print(f"pidac bench: {name} skipped: it needs pip install 'pidac[{extra}]'", file=sys.stderr, flush=True)
            continue
        print(f"pidac bench: {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        results[name] = _measure(_load(name), quick, large and not quick)
        took[name] = time.perf_counter() - t0
        one = {name: results[name]}
        print(f"pidac bench: {name} took {took[name]:.1f} s", file=sys.stderr, flush=True)
        _print_rows(_rows(one, quick) + _rows_rooms(one, quick))
    rows = _rows(results, quick) + _rows_rooms(results, quick)
    table = format_table(rows, results)
    m = _common.machine()
    print(f"pidac {__version__} bench{' (quick: indicative only)' if quick else ''}: "
          f"{m['cores']} cores, load {m['load_1min']:.2f}, numba {m['numba']}, Python {m['python']}")
    print(table)
    if skipped:
        print("skipped: " + ", ".join(f"{k} ({v})" for k, v in skipped.items()))
    doc = {"pidac": __version__, "quick": quick, "large": large, "machine": m, "rows": rows, "results": results,
           "seconds": took, "skipped": skipped}
    if p is not None:
        write_json_atomic(p, json.dumps(doc, indent=2, default=float))
        print(f"wrote {p}")
    return doc
