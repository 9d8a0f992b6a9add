"""Arms, their symbolic model functions and compiled libraries, built once per session."""
from __future__ import annotations

import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("casadi")
pytest.importorskip("cffi")

# (robot name, from_urdf options): a payload, and a known (not identified) armature on one arm
ARMS = {
    "ur5": ("ur5", {"payload_mass": 0.7, "armature": 0.05, "identify_armature": False}),
    "panda": ("panda", {"payload_mass": 0.4, "armature": 0.02}),
    "paper": ("paper", {}),
}


@pytest.fixture(scope="session")
def arm_model():
    from pidac.models.robots import robot
    cache = {}

    def get(key):
        if key not in cache:
            name, opts = ARMS[key]
            cache[key] = robot(name, **opts)
        return cache[key]
    return get


@pytest.fixture(scope="session")
def arm_funcs(arm_model):
    from pidac.codegen.functions import model_functions
    cache = {}

    def get(key):
        if key not in cache:
            cache[key] = model_functions(arm_model(key))
        return cache[key]
    return get


@pytest.fixture(scope="session")
def arm_lib(arm_funcs):
    from pidac.codegen.build import compile_and_load, find_compiler
    if find_compiler() is None:
        pytest.skip("no C compiler")
    cache = {}

    def get(key):
        if key not in cache:
            cache[key] = compile_and_load(arm_funcs(key), f"pidac_test_{key}")
        return cache[key]
    return get
