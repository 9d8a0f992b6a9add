"""Dotted key paths into a scenario: ``controller.kd``, ``arm.rotor_inertia``, ``payload.0.mp``.

A path names a key of a scenario's TOML as nested tables: words address table keys, integers
(0-based, as Python and TOML arrays count) address array elements (``payload.0.mp`` is the mass
of the first ``[[payload]]`` change). Paths are checked against the base scenario's full
dump (``Scenario.model_dump()``, where every key is present, defaults included), so an unknown
path is found before anything runs.

A swept value becomes an *update*: nested dicts that :meth:`Scenario.with_` merges into the
base (tables merge key by key; arrays are replaced whole, so an array on the way to the key is
copied from the base and changed in one element). Every point is then validated by
``with_`` like any scenario.
"""
from __future__ import annotations

import copy
import difflib
import json
from numbers import Real

__all__ = ["coerce", "columns", "label", "leaves", "lookup", "overlaps", "put", "split"]


class PathError(ValueError):
    """A key path that does not exist in the base scenario (the message is one line)."""


def split(path: str) -> list[str | int]:
    """``"payload.0.mp"`` → ``["payload", 0, "mp"]`` (integers address array elements)."""
    if not isinstance(path, str) or not path.strip():
        raise PathError("a key path must be a non-empty string such as 'controller.kd'")
    parts: list[str | int] = []
    for w in path.split("."):
        if w == "":
            raise PathError(f"key path {path!r} has an empty part")
        parts.append(int(w) if w.isdigit() else w)
    return parts


def lookup(base: dict, path: str):
    """The base value at ``path`` (``base`` is ``Scenario.model_dump()``); :class:`PathError`
    names the first part that does not exist, and the nearest keys that do."""
    node = base
    seen: list = []
    for p in split(path):
        where = ".".join(map(str, seen)) or "the scenario"
        if isinstance(node, dict):
            if not isinstance(p, str) or p not in node:
                near = difflib.get_close_matches(str(p), list(node), n=3)
                hint = f"; did you mean {', '.join(repr(n) for n in near)}?" if near else (
                    f"; {where} has {', '.join(sorted(node))}" if len(node) <= 40 else "")
                raise PathError(f"unknown key path {path!r}: {where} has no key {p!r}{hint}")
        elif isinstance(node, (list, tuple)):
            if not isinstance(p, int) or not 0 <= p < len(node):
                raise PathError(f"unknown key path {path!r}: {where} is an array of {len(node)}, "
                                f"index {p!r} is not in 0..{len(node) - 1}")
        else:
            raise PathError(f"unknown key path {path!r}: {where} is a value ({_kind(node)}), not a table")
        node = node[p]
        seen.append(p)
    return node


def _kind(v) -> str:
    return "none" if v is None else type(v).__name__


def _is_num(v) -> bool:
    return isinstance(v, Real) and not isinstance(v, bool)


def coerce(value, base_value):
    """The value to apply at a key whose base value is ``base_value``.

    - a number for a per-joint key (an array of numbers) is the same value on every joint
      (``controller.kd = 1.2`` → ``[1.2, 1.2]``);
    - an integer where the base holds a float is that float (so a column has one type);
    - anything else (a table too: :func:`put` merges it into the base's table) is given as is; ``Scenario.with_`` validates it.
    """
    if _is_num(value) and isinstance(base_value, (list, tuple)) and base_value \
            and all(_is_num(x) for x in base_value):
        return [float(value) if isinstance(x, float) else value for x in base_value]
    if _is_num(value) and isinstance(base_value, float):
        return float(value)
    if isinstance(value, (list, tuple)) and isinstance(base_value, (list, tuple)) \
            and len(value) == len(base_value):
        return [float(v) if _is_num(v) and isinstance(b, float) else v for v, b in zip(value, base_value)]
    return value


def _merge(a: dict, b: dict) -> dict:
    for k, v in b.items():
        a[k] = _merge(a[k], v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
    return a


def put(updates: dict, base: dict, path: str, value) -> None:
    """Add ``value`` at ``path`` to ``updates`` (nested sections for ``Scenario.with_``).

    Tables on the way are minimal dicts (``with_`` merges them into the base); an array on the
    way is copied whole from ``base`` (``with_`` replaces arrays), then changed in one place.
    A table value is merged into what is there: the keys it does not name keep their values.
    """
    parts = split(path)
    u, b = updates, base
    for p in parts[:-1]:
        bn = b[p]
        if isinstance(u, dict) and p not in u:
            u[p] = {} if isinstance(bn, dict) else copy.deepcopy(list(bn))
        elif isinstance(u[p], tuple):
            u[p] = list(u[p])
        u, b = u[p], bn
    last = parts[-1]
    here = u.get(last) if isinstance(u, dict) else u[last]
    value = copy.deepcopy(value)          # never share a value between runs' updates
    if isinstance(value, dict) and isinstance(here, dict):
        value = _merge(copy.deepcopy(here), value)
    u[last] = value


def leaves(path: str, values) -> list[str]:
    """The keys an axis sets: ``path`` itself, or for table values every key inside them
    (``controller`` with ``{kind = "pid"}`` sets ``controller.kind``)."""
    out: dict = {}

    def walk(prefix, v):
        if isinstance(v, dict) and v:
            for k, x in v.items():
                walk(f"{prefix}.{k}", x)
        else:
            out[prefix] = None
    for v in values:
        walk(path, v)
    return list(out)


def overlaps(a: str, b: str) -> bool:
    """Whether two paths address the same key or one lies inside the other."""
    pa, pb = split(a), split(b)
    n = min(len(pa), len(pb))
    return pa[:n] == pb[:n]


def label(value) -> str:
    """A short text for a swept value (figure ticks, the column of a table-valued axis)."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return str(value)
    if _is_num(value):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        if value and all(_is_num(v) for v in value) and len(set(value)) == 1:
            return f"{value[0]:g}"
        return "[" + ", ".join(label(v) for v in value) + "]"
    if isinstance(value, dict):
        return ",".join(f"{k}={label(v)}" for k, v in value.items())
    return json.dumps(value, default=str)


def columns(path: str, value, text: str | None = None) -> dict:
    """The row columns of one swept value: a number → ``path``; an array of numbers → one
    column per element, ``path_1``, ``path_2``, ... (1-based, as joints are counted); a table
    → ``path`` holding ``text`` (its label)."""
    if isinstance(value, (list, tuple)) and value and all(_is_num(v) for v in value):
        return {f"{path}_{i + 1}": v for i, v in enumerate(value)}
    if isinstance(value, dict):
        return {path: text if text is not None else label(value)}
    if isinstance(value, (list, tuple)):
        return {path: label(value)}
    return {path: value}
