"""``export_c``: a scenario's controller as a self-contained C99 library (PREFIX.h, PREFIX.c, ...).

The C is the template ``c/controller.c.in`` (one C function per block, ported from the kernels
of :mod:`pidac.control.phases`, :mod:`pidac.control.paper_step` and :mod:`pidac.blocks` with
the same arithmetic in the same order) plus the arm's model (``c/paper_arm.c.in`` for the
paper's arm), with the scenario's numbers written in as constants. Every number comes from the
packed parameters of the Python :class:`~pidac.control.controller.Controller` of the same
scenario (:func:`pidac.control.controller.pack_params`), written with 17 significant digits, so
the double build sees exactly the Python controller's values. Only the options the scenario
chose are compiled in (``#if`` switches); an option the export does not cover is a
:class:`ExportError` naming it.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..blocks.online_id import I
from ..control.layout import JV, PV, C

__all__ = ["ExportError", "ExportResult", "export_c", "check_exportable", "REALS"]

REALS = ("double", "float")
_TEMPLATES = Path(__file__).parent / "c"
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,39}\Z")


class ExportError(ValueError):
    """A scenario or option the C export does not cover (one line, naming the option)."""


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_c` wrote: the folder, the prefix, the files, and the sizes n, p."""
    out: Path
    name: str
    real: str
    files: tuple[str, ...]
    n: int
    p: int
    scenario: str


def check_exportable(sc) -> None:
    """Raise :class:`ExportError` naming the first option of scenario ``sc`` the export does not cover."""
    from ..models.paper_arm import ArmParams
    c = sc.controller
    if c.kind not in ("pid", "pidac"):
        raise ExportError(f"controller.kind = '{c.kind}': the C export covers 'pid' and 'pidac' only")
    if c.differentiator != "esds":
        raise ExportError(f"controller.differentiator = '{c.differentiator}': the C export covers 'esds' only")
    if c.mass_matrix in ("oracle", "scaled-true"):
        raise ExportError(f"controller.mass_matrix = '{c.mass_matrix}' needs the true arm, which a "
                          "controller board does not have: use 'nominal', 'estimate' or 'zero'")
    if sc.reference.kind != "sine":
        raise ExportError(f"reference.kind = '{sc.reference.kind}': the C step's own reference is the "
                          "sine; export a sine scenario and pass θ_d, θ̇_d, θ̈_d to PREFIX_step_ref")
    arm = sc.controller_arm.runtime()
    if not isinstance(arm, ArmParams):
        raise ExportError("arm: a URDF arm needs the generated model code of pidac.codegen, which this "
                          "version does not have yet; the C export covers the paper's arm")


def _lit(v: float) -> str:
    """A C double literal that reads back as exactly v (inf as INFINITY)."""
    v = float(v)
    if math.isinf(v):
        return "INFINITY" if v > 0 else "(-INFINITY)"
    if math.isnan(v):
        raise ExportError("a parameter is NaN")
    r = repr(v)
    return r if any(ch in r for ch in ".en") else r + ".0"


def _array(name: str, values, ctype: str = "PFX_real") -> str:
    a = np.asarray(values)
    if a.ndim == 1:
        body = ", ".join(_lit(x) if ctype == "PFX_real" else str(int(x)) for x in a)
        return f"static const {ctype} {name}[{a.shape[0]}] = {{{body}}};"
    rows = ",\n    ".join("{" + ", ".join(_lit(x) for x in r) + "}" for r in a)
    return f"static const {ctype} {name}[{a.shape[0]}][{a.shape[1]}] = {{\n    {rows}}};"


def _config_block(ctl, real: str) -> tuple[str, dict]:
    """The #defines and constant arrays of one controller (its packed parameters)."""
    P = ctl.params
    cfg, idc = P.cfg, P.idc
    n, p = ctl.n, P.pvec.shape[1]
    pidac = cfg[C.KIND] != 0.0
    ident = idc[I.ENABLED] != 0.0
    svf = ident and idc[I.SIGNALS] != 0.0
    fcols = svf and idc[I.FILTER_COLUMNS] != 0.0
    detect = ident and idc[I.DETECT] != 0.0
    ff = int(cfg[C.FEEDFORWARD])
    mass = int(cfg[C.MASS_MATRIX])
    proj = int(idc[I.PROJECTION]) if ident else 0
    fallback = int(cfg[C.MHAT_FALLBACK])
    scope = int(idc[I.RESET_SCOPE])
    pid = P.pid                           # [T, mode, kp, ki, kd, imax, umax]
    if not np.all(np.isinf(pid[2 + 4 * n:2 + 5 * n])):
        raise ExportError("a PID output limit is set: the C export saturates at controller.torque_limit only")
    ev, ea = P.esds_v, P.esds_a           # [T, substeps, method, ur2(n), s(n), phi(n)]
    if ev[1] != ea[1] or ev[2] != ea[2] or ev[0] != ea[0]:
        raise ExportError("the two ESDS stages differ in T, substeps or method")
    rp = ctl._rp                           # [kind, n, t_id, fade, n_comp, dt_table, A, P, c, φ, a, ω, φ_ms]
    nc = int(rp[4])
    o = 6
    d = {"N": n, "P": p, "NSV": max(1, (2 * n if svf else 0) + (n * p if fcols else 0))}
    f = lambda name, v: f"#define PFXU_{name} PFXU_C({_lit(v)})"
    i = lambda name, v: f"#define PFXU_{name} {int(v)}"
    lines = [
        "#define PFXU_C(x) ((PFX_real)(x))",
        f"#define PFXU_TINY PFXU_C({'1e-200' if real == 'double' else '1e-30'})",
        f"#define PFXU_ULP_SHRINK PFXU_C({_lit(1.0 - 2.0 ** -52) if real == 'double' else '0.99999988'})",
        f("PI", math.pi),
        "/* options (codes as in pidac.control.layout / pidac.blocks.online_id) */",
        i("OPT_PIDAC", pidac), i("OPT_ID", ident), i("OPT_SVF", svf), i("OPT_FILTER_COLUMNS", fcols),
        i("OPT_DETECT", detect), i("OPT_FF", ff > 0), i("FEEDFORWARD", ff),
        i("FF_AT_MEASURED", cfg[C.FEEDFORWARD_AT] != 0.0), i("PROJECTION", proj), i("MASS_MATRIX", mass),
        i("MHAT_FALLBACK", fallback), i("MEMORY", cfg[C.MEMORY]), i("LPF_POSITION", cfg[C.LPF_POSITION]),
        i("OPT_FLOOR", cfg[C.ENCODER_ROUNDING] != 0.0), i("OPT_ESDS_SEMI", ev[2] == 1.0),
        i("ESDS_SUBSTEPS", ev[1]),
        "/* sense: encoder, input checks, ESDS step h = T/substeps */",
        f("RES", cfg[C.ENCODER_RESOLUTION]), f("ANGLE_LIMIT", cfg[C.ANGLE_LIMIT]),
        f("GLITCH_THRESHOLD", cfg[C.GLITCH_THRESHOLD]), f("GLITCH_RESYNC", cfg[C.GLITCH_RESYNC]),
        f("ESDS_H", ev[0] / int(ev[1])),
        "/* low-pass [b0, b1, a1]; PID integral scale (T or 1) */",
        f("LPF_B0", P.lpf[0]), f("LPF_B1", P.lpf[1]), f("LPF_A1", P.lpf[2]),
        f("PID_SCALE", pid[0] if pid[1] == 0.0 else 1.0),
        "/* identifier */",
        f("FORGETTING", idc[I.FORGETTING]), f("TRACE_MAX", idc[I.TRACE_MAX]), f("WARMUP", idc[I.WARMUP]),
        f("EXCITATION", idc[I.EXCITATION]), f("BLANKING", idc[I.BLANKING]), f("REFRACTORY", idc[I.REFRACTORY]),
        f("DETECT_THRESHOLD", idc[I.DETECT_THRESHOLD]), f("DETECT_COUNT", idc[I.DETECT_COUNT]),
        f("P_RESET", idc[I.P_RESET]), i("RESET_SCOPE", scope), f("P0", idc[I.P0]), f("JMIN", idc[I.JMIN]),
        f("MARGIN", idc[I.MARGIN]),
        "/* reference: sine after t_id, multi-sine before */",
        f("REF_TID", rp[2]), f("REF_FADE", rp[3]), i("REF_NC", nc),
        "/* per joint */",
        _array("pfx_kp", pid[2:2 + n]), _array("pfx_ki", pid[2 + n:2 + 2 * n]),
        _array("pfx_kd", pid[2 + 2 * n:2 + 3 * n]), _array("pfx_imax", pid[2 + 3 * n:2 + 4 * n]),
        _array("pfx_tlim", P.jvec[JV.TLIM]),
        _array("pfx_esds1_ur2", ev[3:3 + n]), _array("pfx_esds1_s", ev[3 + n:3 + 2 * n]),
        _array("pfx_esds1_phi", ev[3 + 2 * n:3 + 3 * n]),
        _array("pfx_esds2_ur2", ea[3:3 + n]), _array("pfx_esds2_s", ea[3 + n:3 + 2 * n]),
        _array("pfx_esds2_phi", ea[3 + 2 * n:3 + 3 * n]),
        _array("pfx_ref_a", rp[o:o + n]), _array("pfx_ref_p", rp[o + n:o + 2 * n]),
        _array("pfx_ref_c", rp[o + 2 * n:o + 3 * n]), _array("pfx_ref_ph", rp[o + 3 * n:o + 4 * n]),
        _array("pfx_ref_ms_a", rp[o + 4 * n:o + 4 * n + n * nc].reshape(n, nc)),
        _array("pfx_ref_ms_om", rp[o + 4 * n + n * nc:o + 4 * n + 2 * n * nc].reshape(n, nc)),
        _array("pfx_ref_ms_ph", rp[o + 4 * n + 2 * n * nc:o + 4 * n + 3 * n * nc].reshape(n, nc)),
        "/* model parameters σ */",
        _array("pfx_sigma0", P.pvec[PV.SIG0]),
    ]
    # only what is used (an unused static const is a warning, an error under -Werror)
    if ident or (pidac and mass != 3):
        lines.append(_array("pfx_armature", P.jvec[JV.ARM]))
    if pidac and mass in (0, 1):
        lines.append(_array("pfx_sigma_nominal", P.pvec[PV.NOM]))
    if detect and scope == 2:
        lines.append(_array("pfx_pdir", P.pvec[PV.PDIR]))
    if detect and scope == 1:
        lines.append(_array("pfx_fmask", P.pvec[PV.FMASK]))
    if ff == 2:
        lines.append(_array("pfx_fvisc", P.jvec[JV.FVISC], "int"))
        lines.append(_array("pfx_fcoul", P.jvec[JV.FCOUL], "int"))
    if svf:
        lines.append(_array("pfx_svf_a", P.svf[0:4]))
        lines.append(_array("pfx_svf_b", P.svf[4]))
    return "\n".join(lines), d


_REAL_MATH = {
    "double": "#define PFX_FABS fabs\n#define PFX_SIN sin\n#define PFX_COS cos\n#define PFX_SQRT sqrt\n"
              "#define PFX_FLOOR floor",
    "float": "#define PFX_FABS fabsf\n#define PFX_SIN sinf\n#define PFX_COS cosf\n#define PFX_SQRT sqrtf\n"
             "#define PFX_FLOOR floorf",
}


def _render(text: str, name: str, subs: dict) -> str:
    for k, v in subs.items():
        text = text.replace(f"@{k}@", str(v))
    return text.replace("PFXU_", name.upper() + "_").replace("PFX_", name + "_").replace(
        "pfx_", name + "_").replace("PFXU", name.upper()).replace("PFX", name)


def export_c(scenario, *, out, real: str = "double", name: str = "pidac_ctl") -> ExportResult:
    """Write the C library of ``scenario``'s controller into folder ``out``.

    Files: ``{name}.h``, ``{name}.c``, ``Makefile``, ``CMakeLists.txt``, ``README.md``,
    ``export.json`` (what was exported: scenario, sizes, a hash of the parameters). ``real``: "double" or "float" (``{name}_real``).
    Raises :class:`ExportError` for a scenario or option the export does not cover, an invalid
    name or real; nothing is written then. The files appear together (written in a temporary
    folder first).
    """
    from .. import __version__
    from ..sim.setup import controller_from_scenario, resolve
    if real not in REALS:
        raise ExportError(f"--real must be one of {', '.join(REALS)}, got {real!r}")
    if not isinstance(name, str) or not _NAME.match(name):
        raise ExportError(f"--name must be a C identifier of at most 40 characters, got {name!r}")
    sc = resolve(scenario)
    check_exportable(sc)
    ident = sc.controller.identification
    if real == "float" and ident.enabled and ident.signals == "svf":
        # measured on fig8-pidac-si-improved: σ̂ 1 % off the double build after 1 s, 100 % after 2 s
        raise ExportError("controller.identification.signals = 'svf' in a float build: the RLS on the "
                          "filtered signals loses its estimate in single precision; export with --real double")
    ctl = controller_from_scenario(sc)
    config, dims = _config_block(ctl, real)
    model = (_TEMPLATES / "paper_arm.c.in").read_text()
    subs = dict(SCENARIO=sc.name, VERSION=__version__, DT=_lit(ctl.dt), CONFIG=config, MODEL=model,
                REAL_TYPEDEF=f"typedef {real} PFX_real;", REAL_MATH=_REAL_MATH[real], REAL=real, **dims)
    files = {f"{name}.h": _render((_TEMPLATES / "controller.h.in").read_text(), name, subs),
             f"{name}.c": _render((_TEMPLATES / "controller.c.in").read_text(), name, subs)}
    for tmpl, fname in (("Makefile.in", "Makefile"), ("CMakeLists.txt.in", "CMakeLists.txt"),
                        ("README.md.in", "README.md")):
        files[fname] = _render((_TEMPLATES / tmpl).read_text(), name, subs)
    files["export.json"] = json.dumps({"name": name, "real": real, "scenario": sc.name, "n": dims["N"],
                                       "p": dims["P"], "dt": ctl.dt, "pidac": __version__,
                                       "params_sha1": params_fingerprint(ctl)}, indent=1) + "\n"
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".export-", dir=out))
    except OSError as e:
        raise ExportError(f"cannot write to {out}: {e.strerror or e}") from None
    try:
        for fname, text in files.items():
            (tmp / fname).write_text(text)
        for fname in files:
            os.replace(tmp / fname, out / fname)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return ExportResult(out=out, name=name, real=real, files=tuple(files), n=dims["N"], p=dims["P"],
                        scenario=sc.name)


def params_fingerprint(ctl) -> str:
    """A hash of a controller's packed parameters and reference: whether an export is of it."""
    h = hashlib.sha1()
    for a in (ctl._pb, ctl._rp):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()
