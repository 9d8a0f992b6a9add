"""The public API, as the docs and the docstring test see it: every module of ``pidac`` whose
dotted name has no part starting with ``_``, and in each the names of its ``__all__`` (or, for
a module without one, its top-level functions and classes not starting with ``_``)."""
from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
from types import ModuleType

import pidac


def public_modules() -> list[str]:
    """Dotted names of every public module of pidac, sorted."""
    names = ["pidac"]
    for info in pkgutil.walk_packages(pidac.__path__, "pidac."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def public_names(mod: ModuleType) -> list[str]:
    """The public names a module exports (its ``__all__``, or its own functions and classes)."""
    if hasattr(mod, "__all__"):
        return list(mod.__all__)
    return [n for n, v in vars(mod).items() if not n.startswith("_")
            and (inspect.isfunction(v) or inspect.isclass(v)) and v.__module__ == mod.__name__]


def public_members(cls: type) -> list[str]:
    """Public methods and properties that a class defines itself (not inherited ones)."""
    out = []
    for n, v in vars(cls).items():
        if n.startswith("_"):
            continue
        if isinstance(v, (staticmethod, classmethod)):
            v = v.__func__
        if inspect.isfunction(v) or isinstance(v, property):
            out.append(n)
    return out


def _doc(obj) -> str:
    obj = getattr(obj, "py_func", obj)   # a numba dispatcher: the Python function's docstring
    return (getattr(obj, "__doc__", None) or "").strip()


def _doc_comment(mod: ModuleType, name: str) -> bool:
    """Whether ``name = ...`` at module level is preceded by a ``#:`` comment (autodoc reads those)."""
    try:
        lines = inspect.getsource(mod).splitlines()
    except (OSError, TypeError):
        return False
    for i, line in enumerate(lines):
        if line.startswith(f"{name} =") or line.startswith(f"{name}: "):
            return i > 0 and lines[i - 1].startswith("#:")
    return False


def _defined_by_statement(mod: ModuleType, name: str) -> bool:
    try:
        src = inspect.getsource(mod)
    except (OSError, TypeError):
        return True
    return re.search(rf"^\s*(class|def) {name}\b", src, re.M) is not None


def undocumented() -> list[str]:
    """Every public module, function, class and method without a docstring of its own.

    Constants are documented in their module's docstring. A class made by a call (a functional
    ``enum.IntEnum``) cannot hold a docstring: it counts as documented with a ``#:`` comment.
    """
    missing = []
    for mname in public_modules():
        mod = importlib.import_module(mname)
        if not _doc(mod):
            missing.append(mname)
        for name in public_names(mod):
            obj = getattr(mod, name)
            if not callable(obj):
                continue
            own = getattr(obj, "__module__", None) == mname
            if inspect.isclass(obj) and own and not _defined_by_statement(mod, name):
                if not _doc_comment(mod, name):
                    missing.append(f"{mname}.{name}")
                continue
            if not _doc(obj):
                missing.append(f"{mname}.{name}")
            if inspect.isclass(obj) and own:
                for m in public_members(obj):
                    v = vars(obj)[m]
                    f = v.__func__ if isinstance(v, (staticmethod, classmethod)) else v
                    f = f.fget if isinstance(f, property) else f
                    if not _doc(f):
                        missing.append(f"{mname}.{name}.{m}")
    return missing
