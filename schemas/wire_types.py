"""Strict scalar types on the wire, checked before pydantic validates a decoded message.

Pydantic's lax mode (which the codec needs: msgpack gives lists where the models have tuples, and
strings where they have enums) would also turn ``"1.5"`` into a float, ``"yes"`` into True and
bytes into a str. On the wire a number must be a number, a bool a bool, a string a string: each
message class gets a checker compiled once from its field annotations; it checks the kinds and
leaves values, bounds, lengths, extra and missing fields to the model.
"""

from __future__ import annotations

import enum
import functools
import types
import typing
from collections.abc import Callable
from typing import Any

from pydantic import BaseModel

from schemas.base import ArraySpec

Check = Callable[[Any], "_Wrong | None"]
"""check(value) -> None when fine, else what is wrong and where."""


class _Wrong:
    """What is wrong (``msg``) and where (``path``, built only on the way out of an error)."""

    __slots__ = ("msg", "path")

    def __init__(self, msg: str) -> None:
        self.msg = msg
        self.path: list[str] = []

    def at(self, part: object) -> _Wrong:
        self.path.append(str(part))
        return self

    def __str__(self) -> str:
        loc = ".".join(reversed(self.path)) or "(message)"
        return f"{loc}: {self.msg}"


def _wrong_kind(name: str, v: Any) -> _Wrong:
    return _Wrong(f"expected {name}, got {type(v).__name__}")


def _BOOL(v: Any) -> _Wrong | None:  # noqa: N802
    return None if v is True or v is False else _wrong_kind("a bool", v)


def _INT(v: Any) -> _Wrong | None:  # noqa: N802
    return None if type(v) is int else _wrong_kind("an integer", v)


def _FLOAT(v: Any) -> _Wrong | None:  # noqa: N802
    t = type(v)
    return None if t is float or t is int else _wrong_kind("a number", v)


def _STR(v: Any) -> _Wrong | None:  # noqa: N802
    return None if type(v) is str else _wrong_kind("a string", v)


def _seq(item: Check | None, items: list[Check | None] | None = None) -> Check:
    if items is not None and all(c is _FLOAT for c in items):
        return _floats  # the common case (positions, quaternions): one fast loop

    def check(v: Any) -> _Wrong | None:
        if type(v) is not list:
            return _Wrong(f"expected an array, got {type(v).__name__}")
        for i, x in enumerate(v):
            c = item if items is None else (items[i] if i < len(items) else None)
            if c is not None and (err := c(x)):
                return err.at(i)
        return None

    return check


def _floats(v: Any) -> _Wrong | None:
    if type(v) is not list:
        return _Wrong(f"expected an array, got {type(v).__name__}")
    for x in v:
        t = type(x)
        if t is not float and t is not int:
            break
    else:
        return None
    for i, x in enumerate(v):  # where (not list.index: it compares, and arrays refuse to)
        if (err := _FLOAT(x)) is not None:
            return err.at(i)
    return None


def _mapping(value: Check | None) -> Check:
    def check(v: Any) -> _Wrong | None:
        if type(v) is not dict:
            return _Wrong(f"expected a map, got {type(v).__name__}")
        if value is not None:
            for k, x in v.items():
                if err := value(x):
                    return err.at(k)
        return None

    return check


def _union(options: list[Check | None], nullable: bool) -> Check | None:
    if any(o is None for o in options):
        return None

    if len(options) == 1 and nullable:
        only: Check = options[0]  # type: ignore[assignment]

        def optional(v: Any) -> _Wrong | None:
            return None if v is None else only(v)

        return optional

    def check(v: Any) -> _Wrong | None:
        if v is None and nullable:
            return None
        errors = [o(v) for o in options]  # type: ignore[misc]
        return None if any(e is None for e in errors) else errors[0]

    return check


def _for(tp: Any, meta: tuple[Any, ...] = ()) -> Check | None:
    if any(isinstance(m, ArraySpec) for m in meta):
        return None  # ArraySpec checks arrays strictly on the wire
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Annotated:
        return _for(args[0], (*meta, *args[1:]))
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        return _union([_for(a, meta) for a in rest], nullable=len(rest) < len(args))
    if origin is tuple:
        if len(args) == 2 and args[1] is ...:
            return _seq(_for(args[0]))
        return _seq(None, [_for(a) for a in args])
    if origin is list:
        return _seq(_for(args[0]) if args else None)
    if origin is dict:
        return _mapping(_for(args[1]) if len(args) == 2 else None)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return model_check(tp)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return _STR if issubclass(tp, str) else None
    return {bool: _BOOL, int: _INT, float: _FLOAT, str: _STR}.get(tp)


@functools.cache
def model_check(cls: type[BaseModel]) -> Check:
    """The checker of a model: a map whose known fields have the right kinds."""
    fields = [
        (name, c)
        for name, f in cls.model_fields.items()
        if (c := _for(f.annotation, tuple(f.metadata))) is not None
    ]

    def check(v: Any) -> _Wrong | None:
        if type(v) is not dict:
            return _Wrong(f"expected a map, got {type(v).__name__}")
        for name, c in fields:
            if name in v and (err := c(v[name])):
                return err.at(name)
        return None

    return check


def wrong_kinds(cls: type[BaseModel], body: dict[str, Any]) -> str | None:
    """None when every known field of ``body`` has its kind, else ``"loc: what is wrong"``."""
    err = model_check(cls)(body)
    return None if err is None else str(err)
