"""The real-time client driving the plant server with the exported C (``pidac control
--controller-from DIR``), in lockstep over UDP on 127.0.0.1: the torques it sent are those of
pidac.simulate with the Python controller, bit for bit (the C equals it on the paper arm)."""
from __future__ import annotations

import numpy as np

import pidac
from export_helpers import exported, needs_c
from pidac.rt.client import ClientOptions, run_control
from pidac.rt.local import LocalServer
from pidac.rt.loop import LoopOptions
from pidac.rt.server import ServerOptions

pytestmark = needs_c


def test_rt_client_runs_the_exported_c_in_lockstep():
    sc = pidac.load_scenario("fig8-pidac-si-improved")
    _, c = exported("fig8-pidac-si-improved")
    t_end = 2.0
    opts = ClientOptions(seconds=t_end, fifo=False, figure=False, connect_timeout=20.0,
                         loop=LoopOptions(pace=False))
    with LocalServer(sc, ServerOptions(lockstep=True, max_sessions=1, idle_exit=30.0), fifo=False) as srv:
        run = run_control(sc, *srv.address, None, opts, controller=c)
    res = pidac.simulate(sc, t_end=t_end)
    assert run.summary["samples"] == len(res.t) and run.summary["safe_stops"] == 0
    assert np.array_equal(run.log.tau_sent, res.tau)


def test_control_cli_rejects_an_export_of_another_scenario(tmp_path, capsys):
    from pidac.cli import main
    folder, _ = exported("fig7-pidac-vertical")
    rc = main(["control", "--scenario", "fig8-pidac-si-improved", "--connect", "127.0.0.1:9",
               "--out", str(tmp_path / "o"), "--controller-from", str(folder)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "fig7-pidac-vertical" in err
    assert not (tmp_path / "o").exists()
