"""Fixtures of the real-time tests.

Servers bind 127.0.0.1 only, run in a child process (pidac.rt.local.LocalServer), stop by
themselves (idle_exit) and are stopped by the test that started them.
"""
from __future__ import annotations

import numpy as np
import pytest

import pidac

SCENARIO = "fig7-pidac-vertical"


@pytest.fixture(scope="session")
def sc():
    s = pidac.load_scenario(SCENARIO)
    pidac.Controller.from_scenario(s).step(np.zeros(2), 0.0)     # load the compiled code once
    pidac.plants.make_plant(s).step(np.zeros(2))
    return s
