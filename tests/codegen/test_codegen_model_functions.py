"""The generated model functions against Pinocchio (an independent implementation) and the
model's own methods, on 1,000 random states per built-in arm; the paper arm's symbolic closed
form against its compiled kernels."""
from __future__ import annotations

import numpy as np
import pytest

from pidac.codegen.ccall import call3

N_STATES = 1000
REL = 1e-10


def _states(model, k, seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (k, model.n))
    return q, 2.0 * rng.standard_normal((k, model.n)), 3.0 * rng.standard_normal((k, model.n))


def _assert_close(a, b, rel=REL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    err = np.max(np.abs(a - b))
    assert err <= rel * max(np.max(np.abs(b)), 1e-300), (err, np.max(np.abs(b)))


@pytest.mark.parametrize("key", ["ur5", "panda", "paper"])
def test_compiled_functions_equal_pinocchio_on_random_states(key, arm_model, arm_lib):
    import pinocchio as pin
    model, lib = arm_model(key), arm_lib(key)
    assert lib is not None and lib.p == model.base.rank
    pm = model.pinocchio_model()            # the physical arm: payload, true rotor inertia
    data = pm.createData()
    sig = model.params()
    rng = np.random.default_rng(1)
    sig_any = sig * (1.0 + 0.5 * rng.standard_normal(sig.size))   # not physical: M̂ of an estimate
    known_arm = model.armature              # the rotor inertia not among the parameters
    for q, dq, ddq in zip(*_states(model, N_STATES, 7)):
        Y = lib.call("Y", q, dq, ddq)
        tau = pin.rnea(pm, data, q, dq, ddq) + pm.damping * dq + pm.friction * np.sign(dq)
        _assert_close(Y @ sig + known_arm * ddq, tau)
        _assert_close(Y, model.regressor(q, dq, ddq))
        M = pin.crba(pm, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        _assert_close(lib.call("M", q, sig), M)
        _assert_close(lib.call("g", q, sig).ravel(), pin.computeGeneralizedGravity(pm, data, q))
        _assert_close(lib.call("M0", q, sig_any), model.inertia(q, sig_any))
        _assert_close(lib.call("g", q, sig_any).ravel(), model.gravity(q, sig_any))
        _assert_close(lib.call("Yg", q), model.static_regressor(q, np.zeros(model.n)))
        _assert_close(lib.call("Ys", q, dq), model.static_regressor(q, dq), rel=1e-12)
        _assert_close(lib.call("Yd", q, dq, ddq), model.dynamic_regressor(q, dq, ddq))


def test_casadi_functions_equal_compiled_ones(arm_funcs, arm_lib):
    f, lib = arm_funcs("panda"), arm_lib("panda")
    q, dq, ddq = (s[0] for s in _states(f, 1, 3))
    sig = np.linspace(0.1, 2.0, f.p)
    for name, args in (("Y", (q, dq, ddq)), ("Yd", (q, dq, ddq)), ("M", (q, sig)), ("g", (q, sig))):
        _assert_close(np.array(getattr(f, name)(*args)).reshape(lib.shapes[name]), lib.call(name, *args), rel=1e-14)


def test_call3_from_numba_writes_the_column_major_output(arm_lib, arm_model):
    from numba import njit

    @njit
    def run(addr, a, b, c, out):
        return call3(addr, a, b, c, out)

    model, lib = arm_model("panda"), arm_lib("panda")
    q, dq, ddq = (s[0] for s in _states(model, 1, 5))
    out = np.full(model.n * lib.p, np.nan)
    assert run(lib.addresses["Y"], q, dq, ddq, out) == 0
    np.testing.assert_array_equal(out.reshape(lib.p, model.n).T, lib.call("Y", q, dq, ddq))
    M = np.full(model.n * model.n, np.nan)
    assert run(lib.addresses["M"], q, model.params(), q, M) == 0
    _assert_close(M.reshape(model.n, model.n).T, model.inertia(q) + np.diag(model.armature))


def test_paper_arm_symbolic_equals_its_closed_form():
    from pidac.codegen.functions import model_functions
    from pidac.models.paper_arm import ArmParams, gravity_into, inertia_into, regressor_into
    arm = ArmParams.paper(rotor_inertia=(5e-4, 3e-4))
    f = model_functions(arm)
    rng = np.random.default_rng(2)
    L, M, g = np.zeros((2, 9)), np.zeros((2, 2)), np.zeros(2)
    for _ in range(200):
        q, dq, ddq = rng.uniform(-np.pi, np.pi, 2), rng.standard_normal(2), rng.standard_normal(2)
        J = arm.params() * (1.0 + 0.3 * rng.standard_normal(9))
        regressor_into(q[0], q[1], dq[0], dq[1], ddq[0], ddq[1], L)
        _assert_close(np.array(f.Y(q, dq, ddq)), L, rel=1e-12)
        _assert_close(np.array(f.Ys(q, dq)), arm.static_regressor(q, dq), rel=1e-12)
        _assert_close(np.array(f.Yd(q, dq, ddq)), L - arm.static_regressor(q, dq), rel=1e-12)
        inertia_into(J, q[1], M)
        _assert_close(np.array(f.M0(q, J)), M, rel=1e-12)
        _assert_close(np.array(f.M(q, J)), M + np.diag(arm.armature), rel=1e-12)
        gravity_into(J, q[0], q[1], g)
        _assert_close(np.array(f.g(q, J)).ravel(), g, rel=1e-12)


def test_generated_c_is_self_contained_and_float_builds(arm_funcs, tmp_path, monkeypatch):
    from pidac.codegen.build import compile_and_load, generate_c
    f = arm_funcs("paper")
    files = generate_c(f, "arm2", real="float")
    assert set(files) == {"arm2.c", "arm2.h"}
    assert "#define casadi_real float" in files["arm2.c"] and "arm2_Y_call" in files["arm2.h"]
    assert "#include <casadi" not in files["arm2.c"]
    monkeypatch.setenv("PIDAC_CACHE_DIR", str(tmp_path))
    lib = compile_and_load(f, "arm2", real="float")
    q, dq, ddq = np.array([0.3, -0.2]), np.array([0.5, 1.0]), np.array([-1.0, 2.0])
    _assert_close(lib.call("Y", q, dq, ddq), np.array(f.Y(q, dq, ddq)), rel=1e-6)
    with pytest.raises(ValueError, match="real must be"):
        generate_c(f, "x", real="long double")


def test_no_compiler_gives_one_notice_and_none(arm_funcs, monkeypatch, capsys):
    from pidac.codegen import build
    monkeypatch.setattr(build, "find_compiler", lambda: None)
    assert build.compile_and_load(arm_funcs("paper"), "nocc") is None
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pidac: notice: no C compiler")
