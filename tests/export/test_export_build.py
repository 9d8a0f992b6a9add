"""The exported C as C: strict warnings under every compiler present, nothing mutable or
allocated (nm), one run under AddressSanitizer and UndefinedBehaviorSanitizer, the float build
within its stated tolerance, the state size, and the one-line errors of what cannot be exported."""
from __future__ import annotations

import importlib.util
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from export_helpers import NO_CC, _TMP, assert_rel, exported, needs_c, record
from pidac.cli import main
from pidac.export import ExportError, export_c
from pidac.export.drive import build_driver, replay
from pidac.export.loader import STRICT_FLAGS, find_compiler
from pidac.sim.scenario import builtin_names, load_scenario

COMPILERS = [c for c in ("gcc", "clang") if shutil.which(c)]
_MATH = {"sin", "cos", "sqrt", "floor", "sinf", "cosf", "sqrtf", "floorf", "fabs", "fabsf", "sincos", "sincosf"}


def _compile(cc, src_dir: Path, name="pidac_ctl", extra=()):
    """Every source of the export in src_dir compiled with the strict flags; the objects."""
    objs = []
    for src in sorted(src_dir.glob(f"{name}*.c")):
        obj = src.with_suffix(f".{Path(cc).name}.o")
        r = subprocess.run([cc, *STRICT_FLAGS, "-O2", *extra, "-I", str(src_dir), "-c", str(src), "-o", str(obj)],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        objs.append(obj)
    return objs


def _urdf(name):
    return getattr(load_scenario(name).arm, "robot", None) is not None


def _exportable():
    """The built-in scenarios the export covers (of the URDF arms' only panda-pidac-si, whose
    model generation takes seconds), exported."""
    out = []
    for name in builtin_names():
        if _urdf(name) and name != "panda-pidac-si":
            continue
        try:
            export_c(name, out=_TMP / "all" / name)
            out.append(name)
        except ExportError:
            pass
    return out


@pytest.mark.skipif(NO_CC or not COMPILERS, reason="no gcc or clang on the PATH")
@pytest.mark.parametrize("cc", COMPILERS)
def test_every_exportable_scenario_compiles_with_strict_warnings(cc):
    """-std=c99 -pedantic -Wall -Wextra -Werror, double and float, for every built-in scenario the
    export covers (each a different set of compiled-in options)."""
    names = _exportable()
    assert {"fig7-pidac-vertical", "fig8-pidac-si-improved", "fig6-pid-vertical"} <= set(names)
    for name in names:
        _compile(cc, _TMP / "all" / name)
    for name in ("fig6-pid-vertical", "fig7-pidac-vertical", "fig8-pidac-si-vertical", "pidac-mhat-zero"):
        d = _TMP / "float" / name
        export_c(name, out=d, real="float", name="arm_f")
        _compile(cc, d, "arm_f")


@pytest.mark.skipif(NO_CC or shutil.which("nm") is None, reason="needs a C compiler and nm")
@pytest.mark.parametrize("scenario", ["fig8-pidac-si-improved", "panda-pidac-si"])
def test_object_has_no_heap_no_io_no_mutable_globals(scenario):
    """nm on the objects: undefined symbols are libm's only; no data or bss symbols (no mutable
    globals); no malloc, free or printf in the source either."""
    if _urdf(scenario) and importlib.util.find_spec("casadi") is None:
        pytest.skip("a URDF arm's model code needs CasADi (pip install 'pidac[codegen]')")
    d = _TMP / "nm" / scenario
    export_c(scenario, out=d)
    lines = []
    for obj in _compile(find_compiler(), d):
        lines += subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout.splitlines()
    defined = {ln.split()[-1] for ln in lines if len(ln.split()) == 3}
    undefined = {ln.split()[-1] for ln in lines if ln.split()[0] == "U"} - defined
    # memset/memcpy: what the compiler may call to zero or copy a buffer (C requires them even
    # freestanding); the model code's zero-initialized work arrays do
    assert undefined <= _MATH | {"memset", "memcpy"}, undefined
    kinds = {ln.split()[-2] for ln in lines if len(ln.split()) == 3}
    assert not kinds & set("DdBbCGgSs"), [ln for ln in lines if len(ln.split()) == 3 and ln.split()[-2] in "DdBbCGgSs"]
    assert {"T"} <= kinds                                    # the functions are there
    src = "".join(f.read_text() for f in sorted(d.glob("*.[ch]")))
    for word in ("malloc", "free(", "printf", "#include <stdio", "#include <stdlib"):
        assert word not in src
    includes = {ln.split()[1] for ln in src.splitlines() if ln.startswith("#include")}
    assert includes <= {"<math.h>", "<stdint.h>", "<stddef.h>", '"pidac_ctl.h"', '"pidac_ctl_model.h"'}


def _asan_works(cc, d):
    probe = d / "probe.c"
    probe.write_text("int main(void) { return 0; }\n")
    r = subprocess.run([cc, "-fsanitize=address,undefined", str(probe), "-o", str(d / "probe")],
                       capture_output=True)
    return r.returncode == 0 and subprocess.run([str(d / "probe")]).returncode == 0


@needs_c
def test_one_run_under_address_and_undefined_behaviour_sanitizers():
    """The driver and the controller built with -fsanitize=address,undefined replay a whole run
    with glitches, a NaN, an inf and an out-of-range reading; no report, and the same τ as the
    C loaded in Python (which equals the Python controller, test_export_lockstep)."""
    cc = find_compiler()
    d = _TMP / "asan"
    d.mkdir(exist_ok=True)
    if not _asan_works(cc, d):
        pytest.skip(f"{cc} cannot build and run with -fsanitize=address,undefined here")
    sc = load_scenario("fig8-pidac-si-improved").with_(faults={"spike_prob": 0.005, "spike_mag": 0.5})
    r = record(sc)
    q = r["q"].copy()
    q[1000, 0], q[2000, 1], q[3000, 0] = np.nan, np.inf, 50.0      # non-finite and outside the range
    folder, c = exported(sc)
    exe = build_driver(folder, d / "drive", extra=("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
                                                   "-fno-omit-frame-pointer"), opt="-O1")
    tau, sig, flags = replay(exe, r["t"], q, c.n, c.p, env={"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0",
                                                             "UBSAN_OPTIONS": "print_stacktrace=1"})
    c.reset()
    want = np.array([c.step(q[k], r["t"][k]) for k in range(q.shape[0])])
    assert_rel(tau, want, 1e-12, "τ under the sanitizers")
    assert flags[1000] & 1 and flags[2000] & 1 and flags[3000] & 2


# The float build against the double build, fed the same angles on the encoder's grid (what an
# encoder gives; off the grid, float rounding can move a reading by one count, which the DAC then
# differentiates). Tolerance: |τ_float - τ_double| <= 1e-3·max|τ_double| per joint (measured:
# <= 9e-5), σ̂ within 5 % of max|σ̂_double| per parameter (measured: <= 2.2 %, Ĵ8).
FLOAT_TAU_TOL, FLOAT_SIGMA_TOL = 1e-3, 0.05


@needs_c
@pytest.mark.parametrize("name", ["fig6-pid-vertical", "fig7-pidac-vertical", "fig8-pidac-si-vertical"])
def test_float_build_within_stated_tolerance_of_double(name):
    r = record(name)
    res = 2 * np.pi / 4000
    q = res * np.floor(r["q"] / res + 0.5)
    _, cd = exported(name)
    _, cf = exported(name, real="float")
    cd.reset()
    cf.reset()
    K = q.shape[0]
    td, tf, sd, sf = np.zeros((K, 2)), np.zeros((K, 2)), np.zeros((K, 9)), np.zeros((K, 9))
    for k in range(K):
        td[k], tf[k] = cd.step(q[k], r["t"][k]), cf.step(q[k], r["t"][k])
        sd[k], sf[k] = cd.sigma, cf.sigma
    assert np.all(np.abs(tf - td).max(0) <= FLOAT_TAU_TOL * np.abs(td).max(0))
    assert np.all(np.abs(sf - sd).max(0) <= FLOAT_SIGMA_TOL * np.maximum(np.abs(sd).max(0), 1e-12))
    assert cf.state_size < cd.state_size


@needs_c
def test_paper_arm_pidac_si_state_fits_4_kib_and_the_readme_says_its_size():
    for name, real in (("fig8-pidac-si-vertical", "double"), ("fig8-pidac-si-improved", "double"),
                       ("fig7-pidac-vertical", "float")):
        folder, c = exported(name, real=real)
        assert c.state_size <= 4096, (name, c.state_size)
        assert f"= {c.state_size} bytes" in (folder / "README.md").read_text()


@pytest.mark.parametrize("scenario, option", [
    ("compare-ctc-nominal", "controller.kind"), ("pidac-oracle", "controller.mass_matrix")])
def test_a_scenario_that_cannot_be_exported_is_one_line_naming_the_option(scenario, option, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["export", "c", scenario, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("pidac: error: ") and "\n" not in err and option in err, err
    assert not out.exists()


def test_other_differentiator_and_float_svf_are_named(tmp_path, capsys):
    toml = tmp_path / "lev.toml"
    toml.write_text('name = "lev"\n[controller]\ndifferentiator = "levant"\n')
    assert main(["export", "c", str(toml), "--out", str(tmp_path / "a")]) == 2
    assert "controller.differentiator = 'levant'" in capsys.readouterr().err
    assert main(["export", "c", "fig8-pidac-si-improved", "--out", str(tmp_path / "b"), "--real", "float"]) == 2
    assert "identification.signals = 'svf'" in capsys.readouterr().err
    for bad in (["--real", "half"], ["--name", "9x"], ["--name", "a-b"]):
        assert main(["export", "c", "fig7-pidac-vertical", "--out", str(tmp_path / "c"), *bad]) == 2
        assert capsys.readouterr().err.count("\n") == 1
    assert not any((tmp_path / k).exists() for k in "abc")


def test_cli_writes_the_files(tmp_path, capsys):
    assert main(["export", "c", "fig7-pidac-vertical", "--out", str(tmp_path), "--name", "arm"]) == 0
    assert {"arm.h", "arm.c", "Makefile", "CMakeLists.txt", "README.md", "export.json"} <= {
        p.name for p in tmp_path.iterdir()}
    assert "arm_step(arm_state *s" in (tmp_path / "arm.h").read_text()


def test_urdf_options_the_export_does_not_cover_are_named(tmp_path):
    sc = load_scenario("panda-pidac-si")
    for change, option in (({"mass_matrix": "estimate"}, "controller.mass_matrix = 'estimate' on a URDF arm"),
                           ({"identification": {"projection": True}}, "identification.projection on a URDF arm")):
        with pytest.raises(ExportError, match=option):
            export_c(sc.with_(controller=change), out=tmp_path / "x")
    assert not (tmp_path / "x").exists()
