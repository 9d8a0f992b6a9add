"""Expansion of a sweep into runs: grid points × Monte Carlo samples × seeds.

Run ``r`` is numbered in a fixed order, the last factor fastest:

    r = (g · n_mc + m) · n_seeds + s

with ``g`` the grid point in row-major order over the grid axes (itertools.product), ``m`` the
Monte Carlo sample and ``s`` the seed's index. The draws are seeded by ``draw_seed``
(NumPy ``default_rng([draw_seed, 1, i])`` for random axis i, ``[draw_seed, 2]`` for perturb),
so the same file always gives the same runs with the same numbers; that is what makes a sweep
resumable (a run is known by ``r``) and lets ``--plot`` place a row from ``r`` alone.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from numbers import Real

import numpy as np

from . import paths
from .perturb import perturb_factors
from .spec import Sweep

__all__ = ["Plan", "Run", "decode", "expand"]


@dataclass(frozen=True)
class Run:
    """One run: its number, its row's key columns (swept values and ``seed``), and the
    sections to merge into the base scenario (``Scenario.with_(**updates)``)."""
    run: int
    columns: dict
    updates: dict


@dataclass(frozen=True)
class Plan:
    """The runs of a sweep in run order, the layout that numbers them, the key column stems."""
    runs: list[Run]
    layout: dict          # {"grid": [values per axis], "mc": samples, "seeds": count}
    stems: list[str]      # key column stems in order (a per-joint key spreads as stem_1, stem_2)


def _num(v) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool)


def _column_value(given, coerced):
    """What the row shows for a swept value: a number given for a per-joint key stays one
    number (it is the same on every joint); otherwise the value applied."""
    if _num(given) and isinstance(coerced, list):
        return coerced[0]
    return coerced


def _mc_samples(sw: Sweep, dump: dict) -> list[list[tuple[str, object, object]]]:
    """Per Monte Carlo sample: (key, value applied, value shown) of every random and perturbed key."""
    spec = sw.spec
    n = spec.n_mc()
    samples: list[list] = [[] for _ in range(n)]
    for i, a in enumerate(spec.random):
        base_v = paths.lookup(dump, a.key)
        draws = a.draw(np.random.default_rng([spec.draw_seed, 1, i]), n)
        for m, x in enumerate(draws.tolist()):
            c = paths.coerce(x, base_v)
            samples[m].append((a.key, c, _column_value(x, c)))
    if spec.perturb is not None:
        size = sum(k for _, k in sw.perturbed)
        f = perturb_factors(spec.perturb.percent, n, size, np.random.default_rng([spec.draw_seed, 2]))
        for m in range(n):
            j = 0
            for key, k in sw.perturbed:
                b = paths.lookup(dump, key)
                v: float | list[float] = ([float(x * y) for x, y in zip(b, f[m, j:j + k])]
                                          if isinstance(b, (list, tuple)) else float(b * f[m, j]))
                samples[m].append((key, v, v))
                j += k
    return samples


def expand(sw: Sweep) -> Plan:
    """Every run of the sweep, in run order."""
    spec, dump = sw.spec, sw.base.model_dump()
    grid_vals = []
    for a in spec.grid:
        bv = paths.lookup(dump, a.key)
        texts = a.texts()
        grid_vals.append([(a.key, paths.coerce(v, bv), t, v) for v, t in zip(a.values, texts)])
    mc = _mc_samples(sw, dump)
    seeds = sw.seeds
    runs, r = [], 0
    for point in itertools.product(*grid_vals):
        for sample in mc:
            for s in seeds:
                cols: dict = {}
                upd: dict = {}
                for key, applied, text, given in point:
                    paths.put(upd, dump, key, applied)
                    cols.update(paths.columns(key, _column_value(given, applied), text))
                for key, applied, shown in sample:
                    paths.put(upd, dump, key, applied)
                    cols.update(paths.columns(key, shown))
                paths.put(upd, dump, "simulation.seed", s)
                cols["seed"] = s
                runs.append(Run(r, cols, upd))
                r += 1
    stems = [a.key for a in spec.grid] + [a.key for a in spec.random] + [k for k, _ in sw.perturbed]
    layout = {"grid": [len(a.values) for a in spec.grid], "mc": len(mc), "seeds": len(seeds)}
    assert r == sw.n_runs == math.prod(layout["grid"]) * layout["mc"] * layout["seeds"]
    return Plan(runs=runs, layout=layout, stems=stems + ["seed"])


def decode(run: np.ndarray, layout: dict) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Inverse of the run numbering: (grid index per axis, Monte Carlo sample, seed index)."""
    run = np.asarray(run, dtype=np.int64)
    s = run % layout["seeds"]
    rest = run // layout["seeds"]
    m = rest % layout["mc"]
    g = rest // layout["mc"]
    idx = []
    for n in reversed(layout["grid"]):
        idx.append(g % n)
        g = g // n
    return idx[::-1], m, s
