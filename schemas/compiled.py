"""Per-schema decoders and dumpers compiled once from a model's fields: the codec's fast path.

Pydantic's generic validation is the costly part of decoding a small message, and a message
class's fields are known once it is defined. :func:`validator` builds, from ``model_fields``
(annotations, ``Field`` bounds, :class:`~schemas.base.ArraySpec`, defaults) and the model's
after-validators, one function per class that checks a decoded wire map and builds the model
without pydantic (as ``model_construct`` would). It is strict where the wire is strict
(:mod:`schemas.wire_types`) and deliberately narrow: it accepts only what it knows pydantic
accepts, and raises
:class:`Reject` (no reason) for everything else, bad input and unusual-but-valid input alike.
The codec then runs the full pydantic path on that map, which gives the verdict and the reason:
a payload the fast path refuses is judged exactly as before, one it accepts must be one pydantic
accepts with the same value (tests/schemas/test_compiled.py checks this on mutated payloads).

Model validators of ``mode="after"`` run on the built instance (a ValueError: Reject). A model
using something this module does not know (other constraints, aliases, other model
validators, unions of several models, ...) gets no compiled validator: :func:`validator` returns
None and the codec always validates it with pydantic.

:func:`dumper` is the encoder's counterpart of ``model_dump(mode="python")``: the wire map of a
message, nested models as maps, arrays packed by ``pack_array``.
"""

from __future__ import annotations

import enum
import functools
import inspect
import math
import operator
import types
import typing
from collections.abc import Callable
from typing import Any

import annotated_types as at
import numpy as np
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from schemas.base import ArraySpec

Convert = Callable[[Any], Any]
"""convert(wire value) -> model value; raises Reject when it cannot vouch for the value."""

_setattr = object.__setattr__
_isfinite = math.isfinite
_MAX_EXACT_INT = 2**53  # ints beyond this go to pydantic when a float is expected


class Reject(Exception):
    """The fast path cannot accept this value (the pydantic path decides and says why)."""


class Unsupported(Exception):
    """A model construct the compiler does not know: the model keeps the pydantic path."""


_REJECT = Reject()  # one instance: raising it costs no allocation
_MISSING = object()


# -- scalars ----------------------------------------------------------------------------------


def _compare(op: Callable[[Any, Any], bool], bound: Any, x: Any) -> bool:
    return op(x, bound)


def _compare_len(op: Callable[[Any, Any], bool], bound: Any, x: Any) -> bool:
    return op(len(x), bound)


def _bounds(meta: tuple[Any, ...]) -> list[Callable[[Any], bool]]:
    tests: list[Callable[[Any], bool]] = []
    for m in meta:
        if isinstance(m, at.Ge):
            tests.append(functools.partial(_compare, operator.ge, m.ge))
        elif isinstance(m, at.Gt):
            tests.append(functools.partial(_compare, operator.gt, m.gt))
        elif isinstance(m, at.Le):
            tests.append(functools.partial(_compare, operator.le, m.le))
        elif isinstance(m, at.Lt):
            tests.append(functools.partial(_compare, operator.lt, m.lt))
        else:
            raise Unsupported(f"constraint {m!r}")
    return tests


def _lengths(meta: tuple[Any, ...]) -> list[Callable[[Any], bool]]:
    tests: list[Callable[[Any], bool]] = []
    for m in meta:
        if isinstance(m, at.MinLen):
            tests.append(functools.partial(_compare_len, operator.ge, m.min_length))
        elif isinstance(m, at.MaxLen):
            tests.append(functools.partial(_compare_len, operator.le, m.max_length))
        else:
            raise Unsupported(f"constraint {m!r}")
    return tests


def _bounded(conv: Convert, tests: list[Callable[[Any], bool]]) -> Convert:
    if not tests:
        return conv

    def check(v: Any) -> Any:
        x = conv(v)
        for t in tests:
            if not t(x):
                raise _REJECT
        return x

    return check


def _float(v: Any) -> float:
    t = type(v)
    if t is float:
        if _isfinite(v):
            return v
    elif t is int and -_MAX_EXACT_INT <= v <= _MAX_EXACT_INT:
        return float(v)
    raise _REJECT


def _int(v: Any) -> int:
    if type(v) is int:
        return v
    raise _REJECT


def _bool(v: Any) -> bool:
    if v is True or v is False:
        return v
    raise _REJECT


def _str(v: Any) -> str:
    if type(v) is str:
        return v
    raise _REJECT


def _choice(values: dict[str, Any]) -> Convert:
    """A string that must be one of ``values``' keys; the model holds the mapped value."""

    def check(v: Any) -> Any:
        if type(v) is str:
            x = values.get(v, _REJECT)
            if x is not _REJECT:
                return x
        raise _REJECT

    return check


# -- containers -------------------------------------------------------------------------------


def _floats(n: int) -> Convert:
    """A tuple of ``n`` finite floats (positions, quaternions): the common case in one loop."""

    def check(v: Any) -> tuple[float, ...]:
        if type(v) is not list or len(v) != n:
            raise _REJECT
        for x in v:
            if type(x) is not float or not _isfinite(x):
                return tuple(map(_float, v))  # ints (or a reject) on the general path
        return tuple(v)

    return check


def _tuple(items: list[Convert]) -> Convert:
    n = len(items)

    def check(v: Any) -> tuple[Any, ...]:
        if type(v) is not list or len(v) != n:
            raise _REJECT
        return tuple([c(x) for c, x in zip(items, v, strict=True)])

    return check


def _list(item: Convert) -> Convert:
    def check(v: Any) -> list[Any]:
        if type(v) is not list:
            raise _REJECT
        return [item(x) for x in v]

    return check


def _dict(value: Convert) -> Convert:
    def check(v: Any) -> dict[str, Any]:
        if type(v) is not dict:
            raise _REJECT
        out = {}
        for k, x in v.items():
            if type(k) is not str:
                raise _REJECT
            out[k] = value(x)
        return out

    return check


def _optional(conv: Convert) -> Convert:
    def check(v: Any) -> Any:
        return None if v is None else conv(v)

    return check


def _array(spec: ArraySpec) -> Convert:
    dtype, shape, ndim = spec.dtype, spec.shape, len(spec.shape)
    fixed = [(i, n) for i, n in enumerate(shape) if n is not None]
    finite = spec.finite and dtype.kind == "f"

    def check(v: Any) -> np.ndarray:
        if type(v) is not np.ndarray or v.ndim != ndim:
            raise _REJECT
        if v.dtype is not dtype and v.dtype != dtype:
            raise _REJECT
        s = v.shape
        for i, n in fixed:
            if s[i] != n:
                raise _REJECT
        if finite and not _finite(v):
            raise _REJECT
        return v

    return check


def _finite(arr: np.ndarray) -> bool:
    """No NaN, no inf. Small arrays: a sum in Python floats; large ones: a dot product with
    zeros (x * 0 is 0 for finite x, NaN for NaN and inf, and NaN propagates through the sum).
    A non-finite sum of finite values (overflow) is then checked element by element."""
    if arr.size <= 16:
        if _isfinite(sum(arr.tolist() if arr.ndim == 1 else arr.ravel().tolist())):
            return True
    elif arr.dtype.kind == "f" and arr.dtype.itemsize >= 4:
        flat = arr.reshape(-1)
        with np.errstate(invalid="ignore"):
            if _isfinite(float(np.dot(flat, _zeros(arr.dtype, flat.size)))):
                return True
    return bool(np.isfinite(arr).all())


_ZEROS: dict[np.dtype, np.ndarray] = {}


def _zeros(dtype: np.dtype, n: int) -> np.ndarray:
    """n zeros of ``dtype`` (a view of one read-only buffer grown as needed)."""
    z = _ZEROS.get(dtype)
    if z is None or z.size < n:
        z = np.zeros(max(n, 1024), dtype=dtype)
        z.flags.writeable = False
        _ZEROS[dtype] = z
    return z[:n]


# -- annotations ------------------------------------------------------------------------------


def _convert(tp: Any, meta: tuple[Any, ...] = ()) -> Convert:
    """The converter of a field's annotation and metadata (Unsupported if unknown)."""
    specs = [m for m in meta if isinstance(m, ArraySpec)]
    if specs:
        if len(meta) != 1:
            raise Unsupported("an array with more metadata")
        return _array(specs[0])
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Annotated:
        return _convert(args[0], (*meta, *args[1:]))
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        if len(rest) != 1 or len(rest) == len(args):
            raise Unsupported(f"union {tp!r}")
        return _optional(_convert(rest[0], meta))
    if tp is float:
        return _bounded(_float, _bounds(meta))
    if tp is int:
        return _bounded(_int, _bounds(meta))
    if tp is str and meta:
        return _bounded(_str, _lengths(meta))
    if meta:
        raise Unsupported(f"constraints on {tp!r}")
    if tp is bool:
        return _bool
    if tp is str:
        return _str
    if origin is typing.Literal:
        if not all(type(a) is str for a in args):
            raise Unsupported(f"literal {tp!r}")
        return _choice({a: a for a in args})
    if origin is tuple:
        if not args or (len(args) == 2 and args[1] is ...):
            raise Unsupported(f"variable tuple {tp!r}")
        if all(a is float for a in args):
            return _floats(len(args))
        return _tuple([_convert(a) for a in args])
    if origin is list and args:
        return _list(_convert(args[0]))
    if origin is dict and len(args) == 2 and args[0] is str:
        return _dict(_convert(args[1]))
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        v = validator(tp)
        if v is None:
            raise Unsupported(f"model {tp.__name__}")
        return v
    if isinstance(tp, type) and issubclass(tp, enum.Enum) and issubclass(tp, str):
        return _choice({m.value: m for m in tp})
    raise Unsupported(f"type {tp!r}")


def _after_validators(cls: type[BaseModel]) -> dict[str, list[Callable[[Any], Any]]]:
    """The model's ``mode="after"`` field validators taking the value alone, by field."""
    decorators = cls.__pydantic_decorators__
    if (
        decorators.validators
        or decorators.root_validators
        or any(d.info.mode != "after" for d in decorators.model_validators.values())
        or decorators.field_serializers
        or decorators.model_serializers
        or decorators.computed_fields
    ):
        raise Unsupported(f"{cls.__name__}: model-level validators or serializers")
    found: dict[str, list[Callable[[Any], Any]]] = {}
    for dec in decorators.field_validators.values():
        if dec.info.mode != "after" or len(inspect.signature(dec.func).parameters) != 1:
            raise Unsupported(f"{cls.__name__}: validator {dec.cls_var_name}")
        for name in dec.info.fields:
            found.setdefault(name, []).append(dec.func)
    return found


def _default(field: Any) -> tuple[Any, Callable[[], Any] | None]:
    """(a default used as is, None) or (None, a factory called per message), as pydantic does
    (hashable defaults shared, others copied)."""
    if field.default_factory is not None:
        if field.default_factory_takes_validated_data:
            raise Unsupported("a default factory that reads the validated data")
        return None, field.default_factory
    try:
        hash(field.default)
    except TypeError:
        return None, functools.partial(field.get_default, call_default_factory=True)
    return field.default, None


@functools.cache
def validator(cls: type[BaseModel]) -> Callable[[dict[str, Any]], Any] | None:
    """The compiled validator of ``cls``: ``check(wire map) -> instance`` (Reject if it cannot
    vouch for the map); None when ``cls`` uses something the compiler does not know."""
    try:
        return _compile(cls)
    except Unsupported:
        return None


def _compile(cls: type[BaseModel]) -> Callable[[dict[str, Any]], Any]:
    env: dict[str, Any] = {
        "R": _REJECT,
        "M": _MISSING,
        "new": object.__new__,
        "isfinite": _isfinite,
        "setattr": _setattr,
        "MAXI": _MAX_EXACT_INT,
        "ndarray": np.ndarray,
    }
    lines = ["def check(body):"]
    lines += ["    " + ln for ln in _model_code(cls, "body", "obj", env, "")]
    lines.append("    return obj")
    exec("\n".join(lines), env)  # noqa: S102 (generated from the model's own field list)
    return env["check"]


def _model_code(cls: type[BaseModel], src: str, dst: str, env: dict[str, Any], p: str) -> list[str]:
    """Statements that check the wire map in ``src`` and build the instance into ``dst``;
    ``p`` prefixes every name, so that nested models are checked inline (no call per model)."""
    config = cls.model_config
    if config.get("extra") != "forbid" or cls.__private_attributes__:
        raise Unsupported(f"{cls.__name__}: extra fields or private attributes")
    if cls.model_post_init is not BaseModel.model_post_init or cls.__new__ is not object.__new__:
        raise Unsupported(f"{cls.__name__}: model_post_init or __new__")
    if config.get("strict") or config.get("allow_inf_nan", True):
        raise Unsupported(f"{cls.__name__}: strict mode or inf/NaN allowed")
    validators = _after_validators(cls)
    # mode="after" model validators (self -> self) run on the built instance, as pydantic does
    model_checks = [d.func for d in cls.__pydantic_decorators__.model_validators.values()]
    env[f"{p}cls"], env[f"{p}MV"] = cls, model_checks
    # required fields are read in one try (free when nothing is missing); optional ones are
    # counted, so that a key that is no field shows as a count that is not the map's length
    required: list[str] = []
    lines = [f"if type({src}) is not dict:", "    raise R", f"{p}n = 0"]
    names = []
    for i, (name, f) in enumerate(cls.model_fields.items()):
        if f.alias not in (None, name) or f.validation_alias not in (None, name):
            raise Unsupported(f"{cls.__name__}.{name}: alias")
        var = f"{p}f{i}"
        names.append((name, var))
        code = _field_code(f, var, env, validators.pop(name, []))
        if f.default is PydanticUndefined and f.default_factory is None:
            required.append(f"{var} = {src}[{name!r}]")
            lines += code
            continue
        lines.append(f"{var} = {src}.get({name!r}, M)")
        lines.append(f"if {var} is not M:")
        lines.append(f"    {p}n += 1")
        lines += ["    " + ln for ln in code]
        default, factory = _default(f)
        env[f"{p}d{i}"] = default if factory is None else factory
        lines += ["else:", f"    {var} = {p}d{i}" + ("()" if factory else "")]
    if validators:
        raise Unsupported(f"{cls.__name__}: validators of unknown fields {sorted(validators)}")
    if required:
        lines[3:3] = ["try:", *("    " + r for r in required), "except KeyError:", "    raise R"]
    values = ", ".join(f"{name!r}: {var}" for name, var in names)
    lines += [
        f"if {p}n + {len(required)} != len({src}):",
        "    raise R",  # a key that is not a field
        f"{p}fs = set({src})",
        f"{dst} = new({p}cls)",
        f"setattr({dst}, '__dict__', {{{values}}})",
        f"setattr({dst}, '__pydantic_fields_set__', {p}fs)",
        f"setattr({dst}, '__pydantic_extra__', None)",
        f"setattr({dst}, '__pydantic_private__', None)",
    ]
    if model_checks:
        lines += [
            "try:",
            f"    for mv in {p}MV:",
            f"        {dst} = mv({dst})",
            "except (ValueError, AssertionError):",
            "    raise R from None",
        ]
    return lines


def _field_code(f: Any, var: str, env: dict[str, Any], funcs: list[Any]) -> list[str]:
    """Statements that check and convert ``var`` in place (raise R when they cannot vouch)."""
    code = _inline(f.annotation, tuple(f.metadata), var, env)
    if funcs:
        code.append("try:")
        for k, func in enumerate(funcs):
            env[f"v_{var}_{k}"] = func
            code.append(f"    {var} = v_{var}_{k}({var})")
        code += ["except (ValueError, AssertionError):", "    raise R from None"]
    return code


def _inline(tp: Any, meta: tuple[Any, ...], var: str, env: dict[str, Any]) -> list[str]:
    """Scalars (and optional scalars) inline; everything else by its converter."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Annotated and not any(isinstance(m, ArraySpec) for m in args[1:]):
        return _inline(args[0], (*meta, *args[1:]), var, env)
    if origin in (typing.Union, types.UnionType) and not any(
        isinstance(m, ArraySpec) for m in meta
    ):
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1 and len(args) == 2:
            inner = _inline(rest[0], meta, var, env)
            return [f"if {var} is not None:", *("    " + ln for ln in inner)]
    if tp is bool and not meta:
        return [f"if {var} is not True and {var} is not False:", "    raise R"]
    if tp is str and not meta:
        return [f"if type({var}) is not str:", "    raise R"]
    if tp is int:
        return [f"if type({var}) is not int:", "    raise R", *_inline_bounds(meta, var, env)]
    if tp is float:
        return [
            f"if type({var}) is float:",
            f"    if not isfinite({var}):",
            "        raise R",
            f"elif type({var}) is int and -MAXI <= {var} <= MAXI:",
            f"    {var} = float({var})",
            "else:",
            "    raise R",
            *_inline_bounds(meta, var, env),
        ]
    if isinstance(tp, type) and issubclass(tp, BaseModel) and not meta:
        return _model_code(tp, var, var, env, f"{var}_")
    env[f"c_{var}"] = _convert(tp, meta)
    spec = meta[0] if len(meta) == 1 and isinstance(meta[0], ArraySpec) else None
    size = _small_size(spec)
    if spec is not None and size is not None:
        # a small array of fixed shape (joint vectors): its checks inline; anything else
        # (another dtype or shape, NaN, not an array) by the converter, which refuses it
        env[f"dt_{var}"], env[f"sh_{var}"] = spec.dtype, spec.shape
        finite = spec.finite and spec.dtype.kind == "f" and size > 0
        flat = ".tolist()" if len(spec.shape) == 1 else ".ravel().tolist()"
        return [
            f"if not (type({var}) is ndarray and {var}.dtype is dt_{var} "
            f"and {var}.shape == sh_{var}"
            + (f" and isfinite(sum({var}{flat}))" if finite else "")
            + "):",
            f"    {var} = c_{var}({var})",
        ]
    if origin is tuple and 0 < len(args) <= 4 and all(a is float for a in args) and not meta:
        # the common case (positions, quaternions) inline; ints, NaN, ... by the converter
        items = [f"{var}[{k}]" for k in range(len(args))]
        floats = " and ".join(f"type({x}) is float" for x in items)
        return [
            f"if type({var}) is list and len({var}) == {len(args)} and {floats} "
            f"and isfinite({' + '.join(items)}):",
            f"    {var} = ({', '.join(items)},)",
            "else:",
            f"    {var} = c_{var}({var})",
        ]
    return [f"{var} = c_{var}({var})"]


def _small_size(spec: ArraySpec | None) -> int | None:
    """The element count of an array field of fixed shape and at most 16 elements, else None."""
    if spec is None:
        return None
    sizes = [n for n in spec.shape if n is not None]
    if len(sizes) != len(spec.shape) or math.prod(sizes) > 16:
        return None
    return math.prod(sizes)


_OPS = {at.Ge: (">=", "ge"), at.Gt: (">", "gt"), at.Le: ("<=", "le"), at.Lt: ("<", "lt")}


def _inline_bounds(meta: tuple[Any, ...], var: str, env: dict[str, Any]) -> list[str]:
    lines = []
    for k, m in enumerate(meta):
        op, attr = _OPS.get(type(m), (None, None))
        if op is None or attr is None:
            raise Unsupported(f"constraint {m!r}")
        bound = getattr(m, attr)
        if type(bound) not in (int, float):
            raise Unsupported(f"bound {bound!r}")
        env[f"b_{var}_{k}"] = bound
        lines += [f"if not {var} {op} b_{var}_{k}:", "    raise R"]
    return lines


# -- the encoder's side -----------------------------------------------------------------------


def _dump_for(tp: Any, meta: tuple[Any, ...], pack_array: Convert) -> Convert | None:
    """How a field's value becomes its wire value (None: as it is)."""
    if any(isinstance(m, ArraySpec) for m in meta):
        return lambda v: pack_array(v) if type(v) is np.ndarray else v
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Annotated:
        return _dump_for(args[0], (*meta, *args[1:]), pack_array)
    if origin in (typing.Union, types.UnionType, list, tuple, dict):
        inner = [_dump_for(a, (), pack_array) for a in args if a is not ...]
        if all(c is None for c in inner):
            return None
        return functools.partial(_dump_any, pack_array=pack_array)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return functools.partial(_dump_any, pack_array=pack_array)
    return None


def _dump_any(v: Any, pack_array: Convert) -> Any:
    """A value of unknown shape, by its runtime type (nested models, containers of them)."""
    if isinstance(v, BaseModel):
        return dumper(type(v), pack_array)(v)
    t = type(v)
    if t is list or t is tuple:
        return [_dump_any(x, pack_array) for x in v]
    if t is dict:
        return {k: _dump_any(x, pack_array) for k, x in v.items()}
    if t is np.ndarray:
        return pack_array(v)
    return v


FixedPacker = Callable[[np.dtype, tuple[int, ...]], tuple[Callable[[bytes], Any], bytes] | None]
"""fixed(dtype, shape) -> (make, head): an array of exactly that dtype and shape packs as
``make(head + arr.tobytes())``; None when it cannot (the array then goes to ``pack_array``)."""


@functools.cache
def dumper(
    cls: type[BaseModel],
    pack_array: Convert,
    envelope: tuple[tuple[str, Any], ...] = (),
    fixed: FixedPacker | None = None,
) -> Callable[[BaseModel], dict[str, Any]]:
    """``dump(instance) -> map`` as ``model_dump(mode="python")`` gives it, arrays packed, the
    ``envelope``'s items first: one generated function per class, nested models of their
    declared class dumped inline, small fixed-shape arrays packed inline by ``fixed``."""
    env: dict[str, Any] = {
        "ndarray": np.ndarray,
        "pa": pack_array,
        "dump_any": _dump_any,
        "FIXED": fixed,
    }
    lead = []
    for k, (name, value) in enumerate(envelope):
        env[f"E{k}"] = value
        lead.append(f"{name!r}: E{k}")
    lines = ["def dump(m):"]
    out = _dump_model_code(cls, "m", lines, env, "    ", [0], lead)
    lines.append(f"    return {out}")
    exec("\n".join(lines), env)  # noqa: S102 (generated from the model's own field list)
    return env["dump"]


def _dump_model_code(
    cls: type[BaseModel],
    var: str,
    lines: list[str],
    env: dict[str, Any],
    ind: str,
    n: list[int],
    lead: list[str] | None = None,
) -> str:
    """Statements (appended to ``lines``) that dump the instance in ``var``; returns the
    expression of its map (``lead``'s items first). Nested models of exactly their declared
    class are inlined; another class (a subclass) goes by its runtime type, as
    :func:`_dump_any` does."""
    n[0] += 1
    d = f"d{n[0]}"
    lines.append(f"{ind}{d} = {var}.__dict__")
    items = list(lead or ())
    for name, f in cls.model_fields.items():
        value = f"{d}[{name!r}]"
        expr = _dump_field_code(f.annotation, tuple(f.metadata), value, lines, env, ind, n)
        items.append(f"{name!r}: {expr}")
    return "{" + ", ".join(items) + "}"


def _dump_field_code(
    tp: Any,
    meta: tuple[Any, ...],
    value: str,
    lines: list[str],
    env: dict[str, Any],
    ind: str,
    n: list[int],
) -> str:
    if any(isinstance(m, ArraySpec) for m in meta):
        packed = f"(pa({value}) if type({value}) is ndarray else {value})"
        spec: ArraySpec = meta[0]
        how = None
        if len(meta) == 1 and _small_size(spec) is not None and env["FIXED"] is not None:
            how = env["FIXED"](spec.dtype, spec.shape)
        if how is None:
            return packed
        n[0] += 1
        k = n[0]
        env[f"X{k}"], env[f"H{k}"] = how
        env[f"T{k}"], env[f"S{k}"] = spec.dtype, spec.shape
        return (
            f"(X{k}(H{k} + {value}.tobytes()) if type({value}) is ndarray and "
            f"{value}.dtype is T{k} and {value}.shape == S{k} else {packed})"
        )
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Annotated:
        return _dump_field_code(args[0], (*meta, *args[1:]), value, lines, env, ind, n)
    optional = False
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1 and len(args) == 2:
            tp, optional = rest[0], True
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        n[0] += 1
        v, c = f"v{n[0]}", f"C{n[0]}"
        env[c] = tp
        lines.append(f"{ind}{v} = {value}")
        lines.append(f"{ind}if type({v}) is {c}:")
        inner = _dump_model_code(tp, v, lines, env, ind + "    ", n)
        lines.append(f"{ind}    {v} = {inner}")
        none = f"elif {v} is not None:" if optional else "else:"
        lines += [f"{ind}{none}", f"{ind}    {v} = dump_any({v}, pa)"]
        return v
    if _dump_for(tp, meta, lambda x: x) is None:
        return value  # scalars, enums, containers of scalars: as they are
    return f"dump_any({value}, pa)"
