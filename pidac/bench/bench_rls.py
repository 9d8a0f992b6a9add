"""RLS update (9 parameters, 2 outputs) and offline least squares over 500 samples (paper claim 5).

Measured side by side in one run, on the same realistic data (the paper's trajectory
θ_d = 0.7 sin(2πt/5) on both joints, τ = Λσ of Table 1 plus seeded noise):

- ``rls_python``: :meth:`pidac.blocks.rls.RLS.update` called from Python (the public API);
- ``rls_loop``:   :func:`pidac.blocks.rls.rls_update` inside a compiled loop (per update);
- ``rls_numpy``:  a plain NumPy transcription of Eq. 10-11 (np.linalg.inv of the 2x2), from Python;
- ``offline_ls_500``: :func:`pidac.blocks.rls.offline_least_squares` over 500 samples
  (1000 x 9, ``numpy.linalg.lstsq``), the paper's offline comparison.

Run standalone: ``python -m pidac.bench.bench_rls [--quick] [--json FILE]``.
"""
from __future__ import annotations

import math

import numpy as np

from pidac.bench._common import PAPER, interleaved, ratio, standalone


def paper_data(n: int = 7500, dt: float = 2e-3, noise: float = 1e-3, seed: int = 0):
    """(Λ (n, 2, 9), τ (n, 2)) along the paper's trajectory, τ = Λ σ_true + noise."""
    from pidac.models.paper_arm import ArmParams, regressor_into
    J = ArmParams.paper().base_params()
    w = 2 * math.pi / 5.0
    t = np.arange(n) * dt
    q = 0.7 * np.sin(w * t)
    dq = 0.7 * w * np.cos(w * t)
    ddq = -0.7 * w * w * np.sin(w * t)
    Lams = np.zeros((n, 2, 9))
    for k in range(n):
        regressor_into(q[k], q[k], dq[k], dq[k], ddq[k], ddq[k], Lams[k])
    taus = Lams @ J + noise * np.random.default_rng(seed).standard_normal((n, 2))
    return Lams, np.ascontiguousarray(taus)


def rls_numpy(sigma, P, Lam, tau):
    """Eq. 10-11 in plain NumPy: P ← P - PΛᵀ(I + ΛPΛᵀ)⁻¹ΛP;  σ ← σ - PΛᵀ(Λσ - τ)."""
    PLt = P @ Lam.T
    P -= PLt @ np.linalg.inv(np.eye(Lam.shape[0]) + Lam @ PLt) @ PLt.T
    sigma -= P @ Lam.T @ (Lam @ sigma - tau)
    return sigma


def _loop_kernel():
    from pidac._jit import njit
    from pidac.blocks.rls import rls_update

    @njit
    def rls_loop(sigma, P, W, Lams, taus):
        e = 0.0
        for k in range(Lams.shape[0]):
            e += rls_update(1.0, math.inf, sigma, P, Lams[k], taus[k], W)
        return e
    return rls_loop


def measure(quick: bool = False) -> dict:
    """Run this benchmark (shorter with ``quick``) and return its figures as a JSON-friendly dict; the keys
    name their units (``_s``, ``_us``)."""
    from pidac.blocks.rls import RLS, offline_least_squares
    n = 1500 if quick else 7500
    reps = 7 if quick else 41
    Lams, taus = paper_data(n)
    rls_loop = _loop_kernel()

    rls = RLS(np.zeros(9), 100.0)
    pairs = [(np.ascontiguousarray(L), np.ascontiguousarray(t)) for L, t in zip(Lams[:500], taus[:500])]
    np_pairs = pairs[:100]

    def py_updates():              # 500 calls of the public API on realistic samples
        upd = rls.update
        for L, t in pairs:
            upd(L, t)

    def np_updates():
        s, P = np.zeros(9), 100.0 * np.eye(9)
        for L, t in np_pairs:
            rls_numpy(s, P, L, t)

    def loop_all():                # n updates from fresh σ0 = 0, P0 = 100 I, compiled loop
        rls_loop(np.zeros(9), 100.0 * np.eye(9), np.zeros((21, 2)), Lams, taus)

    L500, t500 = Lams[:500], taus[:500]

    def offline():
        offline_least_squares(L500, t500)

    r = interleaved({"rls_python": (py_updates, len(pairs)), "rls_numpy": (np_updates, len(np_pairs)),
                     "rls_loop": (loop_all, n), "offline_ls_500": (offline, 1)}, reps)
    us = lambda s: s * 1e6  # noqa: E731
    loop = r["rls_loop"]
    out = {
        "rls_python_us": us(r["rls_python"]["median"]),
        "rls_python_p10_p90_us": [us(r["rls_python"]["p10"]), us(r["rls_python"]["p90"])],
        "rls_loop_us": us(loop["median"]),
        "rls_loop_p10_p90_us": [us(loop["p10"]), us(loop["p90"])],
        "rls_numpy_us": us(r["rls_numpy"]["median"]),
        "offline_ls_500_us": us(r["offline_ls_500"]["median"]),
        "paper_rls_update_us": PAPER["rls_update_us"],
        "paper_offline_ls_500_us": PAPER["offline_ls_500_us"],
        "samples": n, "repetitions": reps,
    }
    out["ratio_numpy_over_python"] = ratio(out["rls_numpy_us"], out["rls_python_us"])
    out["ratio_numpy_over_loop"] = ratio(out["rls_numpy_us"], out["rls_loop_us"])
    out["ratio_paper_over_python"] = ratio(PAPER["rls_update_us"], out["rls_python_us"])
    out["ratio_paper_over_loop"] = ratio(PAPER["rls_update_us"], out["rls_loop_us"])
    out["ratio_offline_over_rls_loop"] = ratio(out["offline_ls_500_us"], out["rls_loop_us"])
    out["ratio_paper_offline_over_rls"] = ratio(PAPER["offline_ls_500_us"], PAPER["rls_update_us"])
    # the three RLS agree (same data, same start): compiled vs NumPy after 500 updates
    a = RLS(np.zeros(9), 100.0)
    s2, P2 = np.zeros(9), 100.0 * np.eye(9)
    for L, t in pairs:
        a.update(L, t)
        rls_numpy(s2, P2, L, t)
    out["compiled_vs_numpy_max_rel_diff"] = float(np.max(np.abs(a.sigma - s2)) / np.max(np.abs(s2)))
    return out


def main(argv=None):
    """Run this benchmark standalone (``--quick``, ``--json FILE``) and print its figures."""
    standalone(lambda quick: measure(quick), __doc__, argv)


if __name__ == "__main__":
    main()
