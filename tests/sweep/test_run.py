"""A sweep end to end on the local pool: rows equal direct pidac.simulate runs of the same points,
error rows, metadata, resume of missing runs, figures and --plot (no timing here)."""
from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pyarrow.parquet as pq
import pytest

import pidac
from pidac.cli import main
from pidac.sweep import expand, load_sweep, read_results, run_sweep
from pidac.sweep.store import PARTS, RESULTS

from .conftest import rows_of, write_sweep


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """The small sweep run once on 2 workers, in chunks of 2 runs."""
    from .conftest import SMALL
    d = tmp_path_factory.mktemp("run")
    f = write_sweep(d, SMALL)
    r = run_sweep(f, d / "out", workers=2, chunk=2, progress=False)
    table, meta = read_results(d / "out")
    return f, d / "out", r, table, meta


def test_rows_equal_direct_simulate_of_each_point(done):
    f, _, r, table, _ = done
    assert r["total"] == r["ran"] == table.num_rows == 12 and r["done_before"] == 0
    sw = load_sweep(f)
    runs = {x.run: x for x in expand(sw).runs}
    base = pidac.load_scenario("fig7-pidac-vertical")
    for row in table.to_pylist():
        # the point built independently of the sweep's update machinery
        c = {"kd": [row["controller.kd"]] * 2}
        c.update({"kind": "pid", "lpf_position": "none"} if row["controller"] == "pid" else {"kind": "pidac"})
        sc = base.with_(controller=c, simulation={"t_end": 0.6, "initial_perturbation": 1e-5, "seed": row["seed"]})
        assert sc == sw.base.with_(**runs[row["run"]].updates)
        s = pidac.simulate(sc).summary()
        for j in (0, 1):
            for m in ("rms_error", "max_error"):
                a, b = row[f"{m}_{j + 1}"], s[m][j]
                assert (math.isnan(a) and math.isnan(b)) or a == b
        assert row["diverged"] == s["diverged"]
        assert row["status"] == ("diverged" if s["diverged"] else "ok") and row["error"] is None
        assert row["faults"] == ",".join(s["faults"]) and row["wall_s"] > 0
    st = table["status"].to_pylist()
    assert "ok" in st and "diverged" in st      # Kd = 3 diverges, the others do not


def test_columns_and_metadata(done):
    f, out, _, table, _ = done
    assert table.column_names == [
        "run", "controller.kd", "controller", "seed", "rms_error_1", "rms_error_2", "max_error_1",
        "max_error_2", "rms_error_after_change", "diverged", "status", "error", "faults", "wall_s"]
    md = pq.read_schema(out / RESULTS).metadata
    assert md[b"pidac.version"].decode() == pidac.__version__
    assert md[b"pidac.sweep_toml"].decode() == f.read_text()
    assert tomllib.loads(md[b"pidac.sweep_toml"].decode())["grid"][0]["values"] == [1.0, 1.5, 3.0]
    info = json.loads(md[b"pidac.sweep"])
    assert info["layout"] == {"grid": [3, 2], "mc": 1, "seeds": 2}
    assert json.loads(md[b"pidac.base_scenario"])["simulation"]["t_end"] == 0.6
    assert not (out / PARTS).exists()           # merged at the end


def test_rerun_runs_only_missing_points(done, tmp_path):
    f, out, _, table, _ = done
    again = run_sweep(f, out, workers=2, progress=False, figures=False)
    assert again["ran"] == 0 and again["done_before"] == 12
    # drop 5 rows from a copy of the results: exactly those are run again, same values
    import shutil
    d = tmp_path / "partial"
    shutil.copytree(out, d)
    keep = table.filter(np.isin(table["run"].to_numpy(), [0, 1, 4, 6, 7, 8, 11]))
    pq.write_table(keep.replace_schema_metadata(table.schema.metadata), d / RESULTS)
    r = run_sweep(f, d, workers=2, progress=False, figures=False)
    assert r["ran"] == 5 and r["done_before"] == 7
    assert rows_of(read_results(d)[0]) == rows_of(table)


def test_changed_sweep_in_the_same_folder_is_refused(done, tmp_path):
    f, out, _, _, _ = done
    g = write_sweep(tmp_path, f.read_text().replace("values = [1.0, 1.5, 3.0]", "values = [1.0, 1.5]"))
    before = (out / RESULTS).read_bytes()
    rc = main(["sweep", str(g), "--out", str(out), "--no-progress"])
    assert rc == 2 and (out / RESULTS).read_bytes() == before


def test_one_sweep_at_a_time_per_folder(done, tmp_path):
    from pidac.sweep import SweepError
    from pidac.sweep.store import Store
    a = Store(tmp_path / "o", {"pidac.version": "x"}).open()
    try:
        with pytest.raises(SweepError, match="another pidac sweep"):
            Store(tmp_path / "o", {"pidac.version": "x"}).open()
    finally:
        a.close()
    Store(tmp_path / "o", {"pidac.version": "x"}).open().close()     # free again


def test_a_point_that_raises_is_an_error_row_and_the_sweep_goes_on(tmp_path, capsys):
    f = write_sweep(tmp_path, """
        base = "fig7-pidac-vertical"
        metrics = ["rms_error"]
        [set.simulation]
        t_end = 0.2
        [[grid]]
        key = "simulation.friction_eps"      # valid as a key, rejected by simulate()'s RK4 check
        values = [1e-3, 1e-9]
        [[random]]
        key = "arm.mp"                        # normal draws: some negative masses (invalid)
        distribution = "normal"
        mean = 0.05
        std = 0.1
        count = 6
    """)
    r = run_sweep(f, tmp_path / "o", workers=1, progress=True, figures=False)
    bar = capsys.readouterr().err
    assert "pidac sweep" in bar and "12/12" in bar and "<" in bar     # progress, elapsed<remaining
    t = read_results(tmp_path / "o")[0]
    rows = t.to_pylist()
    assert r["ran"] == len(rows) == 12
    for row in rows:
        bad_eps = row["simulation.friction_eps"] == 1e-9
        bad_mass = row["arm.mp"] < 0
        assert (row["status"] == "error") == (bad_eps or bad_mass), row
        if row["status"] == "error":
            assert row["error"] and "\n" not in row["error"] and row["diverged"] is None
            assert ("mp" in row["error"]) if bad_mass else ("friction_eps" in row["error"])
            assert row["rms_error_1"] is None
    assert 0 < r["errors"] < 12 and r["ok"] > 0


def test_figures_and_plot_redraws_without_running(done, tmp_path, capsys):
    _, out, r, _, _ = done
    assert r["figures"] == ["heatmap.png"] and (out / "heatmap.png").stat().st_size > 5000
    before = (out / RESULTS).stat().st_mtime_ns
    (out / "heatmap.png").unlink()
    assert main(["sweep", "--plot", str(out)]) == 0
    assert (out / "heatmap.png").stat().st_size > 5000 and (out / RESULTS).stat().st_mtime_ns == before
    assert "heatmap.png" in capsys.readouterr().out


def test_heatmap_marks_the_diverged_cells(done):
    from pidac.sweep.plots import _Rows, heatmap_figure
    _, _, _, table, meta = done
    info = json.loads(meta["pidac.sweep"])
    fig = heatmap_figure(_Rows(table, info), "t")
    (ax,) = [a for a in fig.axes if a.get_images()]
    marks = {(round(t.get_position()[1]), round(t.get_position()[0])): t.get_text() for t in ax.texts}
    # rows: Kd index (3.0 is index 2, diverges for both controllers), columns: controller
    assert marks == {(2, 0): "×", (2, 1): "×"}
    z = ax.get_images()[0].get_array()
    assert z.mask[2].all() and not z.mask[:2].any()     # no ok run: grey


def test_line_plot_and_histograms(tmp_path):
    f = write_sweep(tmp_path, """
        base = "fig7-pidac-vertical"
        seeds = 2
        [set.simulation]
        t_end = 0.3
        initial_perturbation = 1e-5
        [[grid]]
        key = "controller.kd"
        values = [1.0, 1.5]
        [perturb]
        percent = 10
        count = 3
    """)
    r = run_sweep(f, tmp_path / "o", workers=2, progress=False)
    assert r["total"] == 12 and r["figures"] == ["line.png", "histograms.png"]
    t = read_results(tmp_path / "o")[0]
    assert "arm.m1" in t.column_names and "arm.rotor_inertia_2" in t.column_names
