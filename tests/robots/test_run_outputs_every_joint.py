"""`pidac run` on a 7-joint URDF arm keeps every joint and every parameter (issue 20, point 3).

The expected columns and panels come from the controller's model (``param_names``, ``n``), not
from the output code; the figures checked are the ones the CLI run itself saved (the plotting
module's save step is wrapped to keep them), so a dropped joint or parameter fails here.
"""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

import pidac
from pidac import cli
from pidac.sim import plots

NAME = "panda-pidac-si"


def _visible(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


@pytest.fixture(scope="module")
def panda_run(tmp_path_factory):
    """The CLI's `pidac run` in this process, with the figures it saves kept by file name."""
    out = tmp_path_factory.mktemp("panda") / "run"
    saved = {}
    real = plots._save

    def keep(figs, path):
        paths = real(figs, path)
        for f, p in zip(figs, paths):
            saved[p.name] = f
        return paths
    mp = pytest.MonkeyPatch()
    mp.setattr(plots, "_save", keep)
    try:
        assert cli.main(["run", NAME, "--out", str(out), "--t-end", "0.2"]) == 0
    finally:
        mp.undo()
    model = pidac.Controller.from_scenario(NAME).model
    return out, saved, model


def test_log_has_every_joint_and_every_parameter(panda_run):
    out, _, model = panda_run
    n, names = model.n, list(model.param_names)
    assert n == 7 and len(names) > 9
    with open(out / "log.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    head = rows[0]
    want = (["t"] + [f"{k}{j}" for k in ("theta", "theta_d", "e", "tau") for j in range(1, n + 1)]
            + names + ["fault_flags"])
    assert head == want
    data = np.array(rows[1:], float)
    assert data.shape == (100, len(want))
    col = {c: data[:, i] for i, c in enumerate(head)}
    for j in range(1, n + 1):      # e_j is θ_d,j - θ_j of the same row, on every joint
        np.testing.assert_allclose(col[f"e{j}"], col[f"theta_d{j}"] - col[f"theta{j}"], rtol=0, atol=1e-12)
        assert np.ptp(col[f"tau{j}"]) > 0          # a torque column that moves, per joint
    s = json.loads((out / "summary.json").read_text())
    assert len(s["rms_error"]) == n and len(s["sigma_hat"]) == len(names) == len(s["sigma_true"])
    np.testing.assert_array_equal(data[-1, 1 + 4 * n:1 + 4 * n + len(names)], s["sigma_hat"])
    for j in range(n):   # the summary's per-joint RMS is the log's own, joint by joint
        assert math.isclose(s["rms_error"][j], float(np.sqrt(np.mean(col[f"e{j + 1}"] ** 2))), rel_tol=1e-12)


def test_figures_have_a_panel_per_joint_and_per_parameter(panda_run):
    out, saved, model = panda_run
    n, names = model.n, list(model.param_names)
    for stem, what in (("error", "error joint"), ("torque", "τ")):
        assert (out / f"{stem}.png").stat().st_size > 1000
        axes = _visible(saved[f"{stem}.png"])
        assert len(axes) == n                                    # 7 joints, one figure (4 x 2 grid)
        labels = [ax.get_ylabel() for ax in axes]
        assert all(lab.startswith(f"{what}{'' if what == 'τ' else ' '}{j + 1}") for j, lab in enumerate(labels))
        assert all(len(ax.lines) >= 1 for ax in axes)
    pages = math.ceil(len(names) / plots.PARAMS_PER_PAGE)
    files = ["estimates.png"] + [f"estimates-{k}.png" for k in range(2, pages + 1)]
    assert sorted(p.name for p in out.glob("estimates*.png")) == sorted(files)
    titles = [ax.get_title() for f in files for ax in _visible(saved[f])]
    assert len(titles) == len(names)
    assert all(t.startswith(name) for t, name in zip(titles, names))
