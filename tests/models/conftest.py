"""Models shared by the model tests (built once per session: a URDF parse and a QR each)."""
from __future__ import annotations

import pytest

pytest.importorskip("pinocchio")


@pytest.fixture(scope="session")
def ur5():
    from pidac.models.robots import robot
    return robot("ur5", payload_mass=0.7, armature=0.05)


@pytest.fixture(scope="session")
def panda():
    from pidac.models.robots import robot
    return robot("panda", payload_mass=0.4)


@pytest.fixture(scope="session")
def paper_urdf():
    from pidac.models.robots import robot
    return robot("paper")
