"""The run figures' layout: a panel for every joint and parameter, gridded and paged (issue 20)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pidac.sim import plots
from pidac.sim.output import log_columns, write_log
from pidac.sim.result import SimResult


def _result(n, p, t_change=0.5):
    rng = np.random.default_rng(n * 100 + p)
    t = np.arange(200) * 5e-3
    sig = rng.normal(size=p)
    return SimResult(scenario="fake", t=t, theta=rng.normal(size=(t.size, n)), theta_d=rng.normal(size=(t.size, n)),
                     tau=rng.normal(size=(t.size, n)), flags=np.zeros(t.size, np.int64),
                     sigma_hat=rng.normal(size=(t.size, p)), sigma_true=sig, sigma_true_before=sig,
                     diverged=False, t_diverged=None, t_change=t_change,
                     meta={"param_names": tuple(f"Ixx.link{i}" for i in range(p))})


def _visible(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


@pytest.mark.parametrize("n", [1, 2, 4, 5, 7, 8, 9, 17])
def test_every_joint_has_one_panel_on_some_page(n):
    res = _result(n, 3)
    for make, label in ((plots.error_figures, "error joint {}"), (plots.torque_figures, "τ{}")):
        figs = make(res)
        labels = [ax.get_ylabel() for f in figs for ax in _visible(f)]
        assert [lab.split(" [")[0] for lab in labels] == [label.format(j) for j in range(1, n + 1)]
        assert len(figs) == (1 if n <= plots.JOINTS_ONE_COLUMN else math.ceil(n / plots.JOINTS_PER_PAGE))
        cols = len({round(ax.get_position().x0, 6) for ax in _visible(figs[0])})
        assert cols == (1 if n <= plots.JOINTS_ONE_COLUMN else 2)


@pytest.mark.parametrize("p", [1, 9, 16, 17, 62])
def test_every_parameter_has_one_panel_named_and_with_its_unit(p):
    res = _result(3, p)
    figs = plots.estimate_figures(res)
    assert len(figs) == math.ceil(p / plots.PARAMS_PER_PAGE)
    titles = [ax.get_title() for f in figs for ax in _visible(f)]
    assert [t.split(" [")[0] for t in titles] == [f"Ixx.link{i}" for i in range(p)]
    assert all("[kg m²]" in t for t in titles)


def test_paged_files_are_named_after_the_first(tmp_path):
    res = _result(10, 40)
    assert [p.name for p in plots.plot_error(res, tmp_path / "error.png")] == ["error.png", "error-2.png"]
    assert [p.name for p in plots.plot_estimates(res, tmp_path / "estimates.png")] == [
        "estimates.png", "estimates-2.png", "estimates-3.png"]
    assert all((tmp_path / f).stat().st_size > 1000 for f in ("error.png", "error-2.png", "estimates-3.png"))


def test_units_of_paper_and_urdf_parameter_names():
    assert [plots.param_unit(f"J{i}") for i in (1, 4, 5, 9)] == ["kg m²", "N m s", "N m", "N m"]
    assert [plots.param_unit(k + ".b") for k in ("m", "mx", "Iyz", "fv", "fc", "Ia")] == [
        "kg", "kg m", "kg m²", "N m s", "N m", "kg m²"]
    assert plots.param_unit("something") == ""


def test_log_names_every_column_and_reads_back(tmp_path):
    res = _result(5, 12)
    write_log(res, tmp_path / "log.csv")
    head = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    assert head == log_columns(res) and len(head) == 1 + 4 * 5 + 12 + 1
    data = np.loadtxt(tmp_path / "log.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(data[:, 1 + 4 * 5:-1], res.sigma_hat)      # %.17g: exact round trip
    np.testing.assert_array_equal(data[:, 1 + 3 * 5:1 + 4 * 5], res.tau)


def test_a_parameter_named_like_a_column_is_refused():
    res = _result(2, 2)
    res.meta["param_names"] = ("tau1", "x")
    with pytest.raises(ValueError, match="repeats a column name"):
        log_columns(res)


def test_a_true_zero_parameter_is_scaled_to_its_estimate():
    """A parameter the arm does not have (true 0, e.g. a URDF's Coulomb friction) used to get a
    ±1.5e-9 axis and its estimate 'off scale 90 % of the time'; the axis now spans the estimate."""
    res = _result(2, 2)
    res.sigma_true_before[:] = [0.0, 2.0]
    res.sigma_hat[:, 0] = np.linspace(-1e-3, 1e-3, res.t.size)
    ax0, ax1 = _visible(plots.estimate_figures(res)[0])[:2]
    lo, hi = ax0.get_ylim()
    assert lo <= -1e-3 * 0.9 and hi >= 1e-3 * 0.9 and hi <= 1e-2
    assert ax1.get_ylim() == (2.0 - 3.0, 2.0 + 3.0)       # a nonzero truth: as before
    assert not any("off scale" in t.get_text() for t in ax0.texts)
