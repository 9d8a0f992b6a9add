"""The validated scenario schema, derived from the parameter dataclasses (declared once).

:func:`section_model` turns a frozen dataclass whose fields are declared with
:func:`pidac.params.param` into a pydantic model with the same fields: types, bounds (applied
element-wise to per-joint tuples), choices as ``Literal``, descriptions with units, unknown keys
forbidden. After pydantic has checked every field, the model builds the dataclass itself, so
its cross-field checks (``__post_init__``) run too and a failure is one line naming the section.
The section then answers for the dataclass: ``sc.arm.base_params()`` is
``sc.arm.runtime().base_params()``.
"""
from __future__ import annotations

import dataclasses
import functools
import importlib
import sys
import types
import typing
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, create_model, model_validator

__all__ = ["section_model", "Section"]


class Section(BaseModel):
    """A scenario section backed by a frozen parameter dataclass (see the module docstring)."""
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    _runtime: Any = PrivateAttr(None)
    __dataclass__: typing.ClassVar[type] = object

    def runtime(self):
        """The parameter dataclass these values describe (built once, validated)."""
        if self._runtime is None:
            self._runtime = _build(self)
        return self._runtime

    def __getattr__(self, name: str):
        if name.startswith("_"):
            return super().__getattr__(name)
        return getattr(self.runtime(), name)


def _build(sec: Section):
    kw = {}
    for f in dataclasses.fields(sec.__dataclass__):
        v = getattr(sec, f.name)
        kw[f.name] = v.runtime() if isinstance(v, Section) else v
    return sec.__dataclass__(**kw)


def _bounded(tp, meta):
    """``tp`` with the field's numeric bounds (for float and int)."""
    b = {k: meta[k] for k in ("ge", "gt", "le", "lt") if meta.get(k) is not None}
    return Annotated[tp, Field(**b)] if b else tp


def _translate(tp, meta):
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        return Union[tuple(_translate(a, meta) for a in typing.get_args(tp))]
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple[_translate(args[0], meta), ...]
        return tuple[tuple(_translate(a, meta) for a in args)]
    if tp is str and meta.get("choices"):
        return Literal[tuple(meta["choices"])]
    if tp in (float, int):
        return _bounded(tp, meta)
    if dataclasses.is_dataclass(tp):
        return section_model(tp)
    return tp


#: where the generated classes live (so they pickle, for process pools)
HOME = "pidac.sim.scenario"


@functools.cache
def section_model(dc: type) -> type[Section]:
    """The pydantic model of dataclass ``dc`` (cached: one class per dataclass), registered in
    :data:`HOME` under the name ``<dataclass>Section`` so that it pickles."""
    hints = typing.get_type_hints(dc)
    fields = {}
    for f in dataclasses.fields(dc):
        meta = dict(f.metadata)
        tp = _translate(hints[f.name], meta)
        default = f.default
        if dataclasses.is_dataclass(default):
            default = section_model(type(default))()
        desc = meta.get("doc", "") + (f" [{meta['unit']}]" if meta.get("unit") else "")
        if meta.get("source"):
            desc += f" ({meta['source']})"
        fields[f.name] = (tp, Field(default, description=desc or None))

    def _check(self):
        try:
            self._runtime = _build(self)
        except ValueError as e:
            raise ValueError(str(e).splitlines()[0]) from None
        return self

    validators = {"_dataclass_checks": model_validator(mode="after")(_check)}
    model = create_model(dc.__name__ + "Section", __base__=Section, __validators__=validators, **fields)
    model.__dataclass__ = dc
    model.__doc__ = dc.__doc__
    model.__module__ = HOME
    importlib.import_module(HOME) if HOME not in sys.modules else None
    setattr(sys.modules[HOME], model.__name__, model)
    return model
