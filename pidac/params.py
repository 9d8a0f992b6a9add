"""Declaring parameters once: a field with its doc, unit, bounds and choices, checked everywhere.

Every option of a frozen parameter dataclass is declared with :func:`param`. From that one
declaration:

- :func:`check` validates an instance (bounds, finiteness, choices, element-wise for per-joint
  tuples) with a one-line message naming the field; the dataclass calls it in
  ``__post_init__``, so a parameter object cannot exist with a bad value;
- :func:`code` gives the small integer a compiled kernel sees for a choice;
- ``pidac.sim.schema`` derives the validated scenario schema (pydantic) from the same fields.

Nothing here imports more than the standard library: the controller and blocks need only
NumPy and numba.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

__all__ = ["param", "check", "code", "describe", "ParamError"]


class ParamError(ValueError):
    """A parameter value outside its declared range or choices (one-line message)."""


def param(default: Any, *, doc: str, unit: str = "", ge: float | None = None, gt: float | None = None,
          le: float | None = None, lt: float | None = None, choices: tuple | None = None,
          finite: bool = True, empty: bool = False, source: str = "") -> Any:
    """A dataclass field carrying its documentation and constraints.

    ``doc``: what it is; ``unit``: SI unit; ``source``: the paper's equation/table or reference;
    ``ge``/``gt``/``le``/``lt``: bounds (applied to every element of a tuple); ``choices``: the
    allowed strings (a field of type str); ``finite``: reject inf/NaN (``None`` is allowed only
    when the default is ``None``); ``empty``: an empty tuple is a valid value (else it is
    refused as "must not be empty").
    """
    meta = {"doc": doc, "unit": unit, "ge": ge, "gt": gt, "le": le, "lt": lt, "choices": choices,
            "finite": finite, "empty": empty, "source": source}
    return dataclasses.field(default=default, metadata=meta)


def _numbers(v):
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return (float(v),)
    if isinstance(v, tuple) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
        return tuple(float(x) for x in v)
    return None


def _fmt(v) -> str:
    return repr(list(v)) if isinstance(v, tuple) else repr(v)


def check(obj, prefix: str = "") -> None:
    """Validate every :func:`param` field of the dataclass instance ``obj``; raises ParamError."""
    for f in dataclasses.fields(obj):
        m = f.metadata
        if "doc" not in m:
            continue
        v = getattr(obj, f.name)
        name = prefix + f.name
        if v is None:
            if f.default is not None:
                raise ParamError(f"{name} must not be None")
            continue
        if m["choices"] is not None and not isinstance(v, (str, tuple)):
            raise ParamError(f"{name} must be one of {list(m['choices'])}, got {v!r}")
        if isinstance(v, bool) and not isinstance(f.default, bool):
            raise ParamError(f"{name} must be a number, got {v!r}")
        if isinstance(f.default, bool) and not isinstance(v, bool):
            raise ParamError(f"{name} must be true or false, got {v!r}")
        if m["choices"] is not None:
            if isinstance(v, str):
                if v not in m["choices"]:
                    raise ParamError(f"{name} must be one of {list(m['choices'])}, got {v!r}")
                continue
        nums = _numbers(v)
        if nums is None:
            continue
        if isinstance(v, tuple) and not v:
            if m.get("empty"):
                continue
            raise ParamError(f"{name} must not be empty")
        for x in nums:
            if math.isnan(x) or (m["finite"] and math.isinf(x)):
                raise ParamError(f"{name} must be finite, got {_fmt(v)}")
            for key, ok, word in (("ge", x >= (m["ge"] or 0.0), ">="), ("gt", x > (m["gt"] or 0.0), ">"),
                                  ("le", x <= (m["le"] or 0.0), "<="), ("lt", x < (m["lt"] or 0.0), "<")):
                if m[key] is not None and not ok:
                    raise ParamError(f"{name} must be {word} {m[key]:g}, got {_fmt(v)}")


def code(obj, name: str) -> int:
    """The integer code of a choice field: its position in the declared ``choices``."""
    f = next(f for f in dataclasses.fields(obj) if f.name == name)
    return f.metadata["choices"].index(getattr(obj, name))


def choices(cls, name: str) -> tuple:
    """The declared choices of field ``name`` of dataclass ``cls``."""
    return next(f for f in dataclasses.fields(cls) if f.name == name).metadata["choices"]


def describe(cls) -> list[dict]:
    """One row per declared field: name, default, unit, bounds, choices, doc and source."""
    rows = []
    for f in dataclasses.fields(cls):
        if "doc" in f.metadata:
            rows.append({"name": f.name, "default": f.default, **f.metadata})
    return rows
