"""``pidac export c SCENARIO --out DIR [--real double|float] [--name PREFIX]``.

A thin layer over :func:`pidac.export.export_c`; a scenario or option the export does not
cover is one line naming it, exit 2, nothing written.
"""
from __future__ import annotations

__all__ = ["COMMANDS", "add_parser", "run"]

COMMANDS = ("export",)


def add_parser(sub) -> None:
    """Add ``export`` (with its one target, ``c``) to the ``pidac`` subcommands."""
    from ..cli import _Parser
    e = sub.add_parser("export", help="write a scenario's controller as code for a controller board")
    es = e.add_subparsers(dest="target", required=True, parser_class=_Parser)
    c = es.add_parser("c", help="a self-contained C99 library of the controller (PREFIX.h, PREFIX.c, "
                      "Makefile, CMakeLists.txt, README.md)")
    c.add_argument("scenario", help="built-in scenario name or path to a TOML file")
    c.add_argument("--out", required=True, help="output folder")
    c.add_argument("--real", choices=["double", "float"], default="double", help="the C type of every "
                   "number (default double; float for a microcontroller without double hardware)")
    c.add_argument("--name", default="pidac_ctl", help="prefix of the files and C names (default pidac_ctl)")


def run(a) -> int:
    """Run ``pidac export c``; prints one line with what was written."""
    from ..cli import UserError
    from .writer import ExportError, export_c
    try:
        r = export_c(a.scenario, out=a.out, real=a.real, name=a.name)
    except ExportError as e:
        raise UserError(str(e)) from None
    print(f"{r.scenario}: wrote {', '.join(r.files)} to {r.out} ({r.n} joints, {r.p} parameters, {r.real})")
    return 0
