"""The controller for a controller board: a scenario's controller exported as C99.

:func:`export_c` writes the library (``pidac export c SCENARIO --out DIR``); :func:`load`
builds it with the system's C compiler and loads its step as an object with the
:class:`~pidac.control.controller.Controller` interface (cffi).
"""
from __future__ import annotations

from .writer import ExportError, ExportResult, check_exportable, export_c

__all__ = ["ExportError", "ExportResult", "check_exportable", "export_c", "load"]


def load(path, **kw):
    """The exported C controller in folder ``path`` built and loaded (:func:`pidac.export.loader.load`)."""
    from .loader import load as _load
    return _load(path, **kw)
