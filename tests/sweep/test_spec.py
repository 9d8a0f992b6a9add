"""The sweep file: what it accepts, and bad input as one line naming the key, exit 2, nothing written."""
from __future__ import annotations

import socket

import pytest

from pidac.cli import main
from pidac.sweep import SweepError, builtin_sweeps, load_sweep, parse_sweep

from .conftest import write_sweep

BASE = {"base": "fig7-pidac-vertical"}


def err(data) -> str:
    with pytest.raises(SweepError) as e:
        parse_sweep({**BASE, **data}, source="s.toml")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("s.toml")
    return msg


@pytest.mark.parametrize("key, named", [
    ("controller.kdd", "'kdd'"), ("arm.rotor_inertia.2", "index 2"), ("faults.noise_std.x", "is a value"),
    ("payload.1.mp", "index 1"), ("nosuch", "'nosuch'"),
])
def test_unknown_key_path_is_named(key, named):
    msg = err({"grid": [{"key": key, "values": [1.0]}]})
    assert key in msg and named in msg and "unknown key path" in msg


def test_unknown_path_suggests_the_near_key():
    assert "did you mean 'kd'" in err({"grid": [{"key": "controller.kdd", "values": [1.0]}]})


def test_empty_axis():
    assert "no values" in err({"grid": [{"key": "controller.kd", "values": []}]})


@pytest.mark.parametrize("axis, what", [
    ({"distribution": "gamma", "count": 3}, "distribution"),
    ({"distribution": "uniform", "low": 0.3, "count": 3}, "needs low and high"),
    ({"distribution": "uniform", "low": 0.3, "high": 0.1, "count": 3}, "low < high"),
    ({"distribution": "normal", "mean": 0.1, "std": 0.0, "count": 3}, "std > 0"),
    ({"distribution": "lognormal", "mu": -2.0, "sigma": -1.0, "count": 3}, "sigma > 0"),
    ({"distribution": "uniform", "low": 0.1, "high": 0.3, "mean": 1.0, "count": 3}, "not mean"),
    ({"distribution": "uniform", "low": 0.1, "high": 0.3, "count": 0}, "count"),
])
def test_bad_distribution(axis, what):
    assert what in err({"random": [{"key": "arm.mp", **axis}]})


def test_random_axis_needs_a_number_and_a_valid_typical_draw():
    assert "numeric" in err({"random": [{"key": "controller.kind", "distribution": "uniform",
                                         "low": 0.0, "high": 1.0, "count": 2}]})
    assert "arm.mp" in err({"random": [{"key": "arm.mp", "distribution": "normal", "mean": -5.0,
                                        "std": 0.1, "count": 2}]})


def test_grid_value_the_scenario_rejects_names_key_and_value():
    msg = err({"grid": [{"key": "controller.kd", "values": [1.0, -2.0]}]})
    assert "controller.kd = -2" in msg and "greater than or equal to 0" in msg


@pytest.mark.parametrize("data, what", [
    ({"grid": [{"key": "controller.kd", "values": [1.0]}, {"key": "controller.kd", "values": [2.0]}]}, "same key"),
    ({"grid": [{"key": "controller", "values": [{"kd": [1.0, 1.0]}]},
               {"key": "controller.kd", "values": [1.0]}]}, "same key"),
    ({"grid": [{"key": "simulation.seed", "values": [1]}]}, "seeds"),
    ({"random": [{"key": "arm.mp", "distribution": "uniform", "low": 0.1, "high": 0.2, "count": 3}],
      "perturb": {"percent": 10, "count": 4}}, "counts must agree"),
    ({"seeds": []}, "seeds is empty"), ({"seeds": [1, 1]}, "repeat"), ({"metrics": []}, "metrics is empty"),
    ({"grid": [{"key": "controller.kd", "values": [1.0, [1.0, 2.0]]}]}, "mixes"),
    ({"grid": [{"key": "controller.kd", "values": [1.0, 1.0]}]}, "repeats"),
    ({"grid": [{"key": "controller.kd", "values": [1.0], "labels": ["a", "b"]}]}, "labels"),
    ({"perturb": {"percent": 150, "count": 4}}, "percent"),
    ({"gird": []}, "gird: unknown key"),
    ({"perturb": {"percent": 10, "count": "4"}}, "perturb.count"), ({"draw_seed": 1.5}, "draw_seed"),
    ({"set": {"controller": {"kdd": 1}}}, "set:"),
])
def test_other_bad_files(data, what):
    assert what in err(data)


def test_bad_base_and_bad_toml(tmp_path):
    with pytest.raises(SweepError, match="base: unknown scenario"):
        parse_sweep({"base": "no-such-scenario"}, source="s.toml")
    with pytest.raises(SweepError, match="invalid TOML"):
        load_sweep(write_sweep(tmp_path, "base = \n"))
    with pytest.raises(SweepError, match="not a file, not a built-in"):
        load_sweep("no-such-sweep")


def test_table_value_and_key_inside_it_may_be_swept_together():
    sw = parse_sweep({**BASE, "grid": [{"key": "controller.kd", "values": [1.0]},
                                       {"key": "controller", "values": [{"kind": "pid"}]}]})
    assert sw.n_runs == 1


def test_base_path_is_relative_to_the_sweep_file(tmp_path):
    from pidac.sim.scenario import builtin_text
    (tmp_path / "sc").mkdir()
    (tmp_path / "sc" / "mine.toml").write_text(builtin_text("fig6-pid-vertical").replace(
        'name = "fig6-pid-vertical"', 'name = "mine"'))
    sw = load_sweep(write_sweep(tmp_path, 'base = "sc/mine.toml"\nseeds = 3\n'))
    assert sw.base.name == "mine" and sw.seeds == [0, 1, 2] and sw.n_runs == 3


def test_builtins_load_and_count():
    names = builtin_sweeps()
    assert set(names) == {"stability-map", "payload-controller", "noise-controller", "montecarlo-model-error"}
    n = {k: load_sweep(k).n_runs for k in names}
    assert n["stability-map"] == 15 * 12 * 2 and n["payload-controller"] == 11 * 3 * 3
    assert n["noise-controller"] == 8 * 3 * 5 and n["montecarlo-model-error"] == 2 * 200


def _cli(capsys, *args):
    rc = main(["sweep", *map(str, args)])
    e = capsys.readouterr().err.strip()
    return rc, e


@pytest.mark.parametrize("body", [
    '[[grid]]\nkey = "controller.kdd"\nvalues = [1.0]\n',
    '[[grid]]\nkey = "controller.kd"\nvalues = []\n',
    '[[random]]\nkey = "arm.mp"\ndistribution = "beta"\ncount = 2\n',
    'metrics = ["rms_eror"]\n',
])
def test_cli_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys, body):
    f = write_sweep(tmp_path, f'base = "fig7-pidac-vertical"\n{body}')
    out = tmp_path / "out" / "deeper"
    rc, e = _cli(capsys, f, "--out", out, "--no-progress")
    assert rc == 2 and e.startswith("pidac: error: ") and len(e.splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_cli_unreachable_scheduler_exit_2_nothing_written(tmp_path, capsys, small_sweep):
    with socket.socket() as s:            # a port nobody listens on: bound, never listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        out = tmp_path / "out"
        rc, e = _cli(capsys, small_sweep, "--out", out, "--scheduler", f"tcp://127.0.0.1:{port}")
    assert rc == 2 and "cannot connect" in e and len(e.splitlines()) == 1
    assert not out.exists()
    rc, e = _cli(capsys, small_sweep, "--out", out, "--scheduler", "nonsense")
    assert rc == 2 and "tcp://HOST:PORT" in e and not out.exists()


def test_cli_option_conflicts(tmp_path, capsys, small_sweep):
    for args in (["--out", tmp_path / "o", "--workers", "2", "--local-cluster", "2"],
                 ["--plot", tmp_path, "--out", tmp_path / "o"], [], ["--out", tmp_path / "o", "--workers", "0"]):
        rc, e = _cli(capsys, *([small_sweep] if args and args[0] != "--plot" else []), *args)
        assert rc == 2 and len(e.splitlines()) == 1
    assert not (tmp_path / "o").exists()
