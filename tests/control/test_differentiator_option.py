"""``controller.differentiator``: the controller's θ̇_e, θ̈_e are those of the chosen block,
fed the quantized angles (the same block classes, pidac.blocks.levant / backward_difference /
kalman / esds, run beside it)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import pidac
from pidac.blocks.backward_difference import BackwardDifference, BackwardDifferenceParams
from pidac.blocks.encoder import Encoder
from pidac.blocks.esds import CascadeESDS
from pidac.blocks.kalman import KalmanCA, KalmanParams
from pidac.blocks.levant import Levant, LevantParams
from pidac.control.layout import W


def _twin(kind, cfg, dt):
    if kind == "levant":
        return Levant(LevantParams(cfg.levant_order, cfg.levant_lipschitz, dt, cfg.levant_method), n=2)
    if kind == "backward-difference":
        return BackwardDifference(BackwardDifferenceParams(cfg.bd_order, cfg.bd_cutoff_hz, dt), n=2)
    if kind == "kalman":
        return KalmanCA(KalmanParams(q=cfg.kalman_q, r=cfg.encoder_resolution ** 2 / 12, dt=dt), n=2)
    return CascadeESDS(cfg.esds_params(1, dt), cfg.esds_params(2, dt), n=2)


@pytest.mark.parametrize("kind", ["esds", "levant", "backward-difference", "kalman"])
@pytest.mark.parametrize("compiled", [True, False])
def test_controller_differentiates_as_the_block(kind, compiled):
    sc = pidac.load_scenario("fig6-pid-vertical").with_(controller={"differentiator": kind, "kp": [0.0, 0.0],
                                                                   "ki": [0.0, 0.0], "kd": [0.0, 0.0]})
    cfg, dt = sc.controller.runtime(), sc.simulation.dt
    ctl = pidac.Controller(cfg, sc.arm.runtime(), dt=dt, compiled=compiled)
    twin = _twin(kind, cfg, dt)
    enc = Encoder(cfg.encoder_params())
    for k in range(600):
        t = k * dt
        q = np.array([0.4 * math.sin(3.0 * t), -0.3 * math.cos(2.0 * t)])
        ctl.step(q, t)
        qm = enc.read(q)
        if k == 0:
            twin.reset(qm)
        v, a = twin.step(qm)
        np.testing.assert_allclose(ctl.state.work[W.VEL], v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ctl.state.work[W.ACC], a, rtol=0, atol=1e-12)
