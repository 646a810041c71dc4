"""The wire format of every bus message: msgpack, numpy arrays as raw bytes.

A message travels as one msgpack map::

    {"schema": "cableplug.CableCloud", "version": 1, "header": {...}, <field>: <value>, ...}

Nested models are maps, tuples and lists are msgpack arrays, enums their string values, and
every numpy array one msgpack ExtType (code :data:`NDARRAY_EXT`) holding::

    u8 len(dtype) | dtype (ascii, e.g. "<f4") | u8 ndim | ndim x u64 LE shape | C-order bytes

Decoding trusts nothing: the dtype must be one of :data:`WIRE_DTYPES` and exactly the field's,
the byte length must equal the shape's, scalars must be of their field's kind (a number where a
number goes, never a string; see :mod:`schemas.wire_types`), and the message is then validated by
its pydantic model (bounds, lengths, NaN, extra and missing fields). Whatever is wrong raises one
:class:`DecodeError` carrying the key and the reason.

The hot path: a valid message is checked and built by its class's compiled validator
(:mod:`schemas.compiled`, the same checks without pydantic's machinery); a map that validator
refuses goes through the pydantic path above, which gives the verdict and the reason. Encoding
builds the wire map with the class's compiled dumper (what ``model_dump`` gives). msgspec
encodes and decodes the msgpack (its ext hook sees an array's bytes as a view on the payload:
one copy into the decoded array, or none for read-only views).
"""

from __future__ import annotations

import functools
import math
import struct
import threading
from typing import Any, TypeVar

import msgpack
import msgspec
import numpy as np
from pydantic import ValidationError

from schemas.base import WIRE_CONTEXT, Message
from schemas.compiled import Reject, dumper, validator
from schemas.wire_types import wrong_kinds

M = TypeVar("M", bound=Message)

NDARRAY_EXT = 42
"""msgpack ExtType code of a numpy array."""

WIRE_DTYPES: frozenset[str] = frozenset(
    ["|b1", "|i1", "|u1", "<i2", "<u2", "<i4", "<u4", "<i8", "<u8", "<f2", "<f4", "<f8"]
)
"""The dtypes an array may carry on the wire (little-endian numbers and bools; never objects)."""

_DTYPES = {name: np.dtype(name) for name in WIRE_DTYPES}
_MAX_NDIM = 8
_LITTLE = np.little_endian


class DecodeError(ValueError):
    """Bytes that are not a valid message of the expected schema: ``key`` and ``reason``."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"{key or '<no key>'}: {reason}")
        self.key = key
        self.reason = reason


class _WireError(Exception):
    """Raised inside the msgpack hooks; turned into DecodeError with the key."""


_HEADS: dict[Any, bytes] = {}  # (dtype, shape) -> the ext header of a little-endian array
_SHAPES: dict[bytes, tuple[np.dtype, tuple[int, ...], int, int]] = {}  # header -> its parse
_CACHE_MAX = 1024  # bounded: point clouds change length every frame
_SMALL_BYTES = 1024  # below this a copy via tobytes is cheaper than a join over a view
_SPLICE_BYTES = 64 << 10  # a top-level array this large is copied once, into the output
_Ext = msgspec.msgpack.Ext


class _BigArray:
    """A large array's ext header and its C-order bytes, not yet copied: :func:`pack` splices
    the bytes into the output (one copy) instead of the encoder copying them twice."""

    __slots__ = ("head", "data")

    def __init__(self, head: bytes, data: memoryview) -> None:
        self.head = head
        self.data = data

    def ext(self) -> msgspec.msgpack.Ext:
        return _Ext(NDARRAY_EXT, b"".join((self.head, self.data)))


def _remember(cache: dict[Any, Any], key: Any, value: Any) -> None:
    if len(cache) >= _CACHE_MAX:
        cache.clear()
    cache[key] = value


def _pack_array(arr: np.ndarray) -> msgspec.msgpack.Ext | _BigArray:
    key = (arr.dtype, arr.shape)
    head = _HEADS.get(key)
    if head is None:
        if arr.dtype.byteorder == ">" or (arr.dtype.byteorder == "=" and not _LITTLE):
            return _pack_array(arr.astype(arr.dtype.newbyteorder("<")))
        dtype = arr.dtype.str
        if dtype not in WIRE_DTYPES:
            raise TypeError(
                f"cannot encode an array of dtype {arr.dtype}: "
                f"expected one of {sorted(WIRE_DTYPES)}"
            )
        head = _head(dtype, arr.shape)
        _remember(_HEADS, key, head)
    if arr.nbytes < _SMALL_BYTES:
        return _Ext(NDARRAY_EXT, head + arr.tobytes())
    big = _BigArray(head, np.ascontiguousarray(arr).data.cast("B"))
    return big if arr.nbytes >= _SPLICE_BYTES else big.ext()


def _head(dtype: str, shape: tuple[int, ...]) -> bytes:
    """The ext header of an array: dtype string, ndim, shape."""
    return (
        bytes([len(dtype)])
        + dtype.encode()
        + bytes([len(shape)])
        + struct.pack(f"<{len(shape)}Q", *shape)
    )


def _fixed(dtype: np.dtype, shape: tuple[int, ...]) -> tuple[Any, bytes] | None:
    """How the compiled dumper packs an array of exactly ``dtype`` and ``shape`` inline (its
    bytes as they are: only a little-endian or single-byte dtype of the wire)."""
    if dtype.str not in WIRE_DTYPES or (dtype.byteorder == "=" and not _LITTLE):
        return None
    return functools.partial(_Ext, NDARRAY_EXT), _head(dtype.str, shape)


def _enc_hook(obj: Any) -> Any:
    """What the encoder does not know: arrays (nested large ones too), numpy scalars."""
    if type(obj) is _BigArray:  # not at the top level of the map: packed by the encoder
        return obj.ext()
    if isinstance(obj, np.ndarray):
        packed = _pack_array(obj)
        return packed.ext() if type(packed) is _BigArray else packed
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode {type(obj).__name__}")


def _default(obj: Any) -> Any:
    """msgpack-python's ``default`` hook packing arrays as the wire does (for a tool or a test
    that packs a map with msgpack-python itself)."""
    value = _enc_hook(obj)
    return msgpack.ExtType(value.code, value.data) if type(value) is _Ext else value


def _unpack_array(code: int, data: memoryview) -> Any:
    """The decoder's ext hook: ``data`` is a view on the payload; the array, a copy of it."""
    if code == NDARRAY_EXT and len(data) > 1 and len(data) > 1 + data[0]:
        end = 2 + data[0] + 8 * data[1 + data[0]]
        known = _SHAPES.get(data[:end].tobytes())  # not the view: its hash hashes the payload
        if known is not None and len(data) - end == known[3]:
            # a writable array that owns its bytes: one copy, into a bytearray
            return _ndarray(known[1], known[0], bytearray(data[end:]))
    return _unpack_array_checked(code, data)


def _unpack_array_view(code: int, data: memoryview) -> Any:
    """As :func:`_unpack_array`, but a read-only view on the payload's bytes (no copy)."""
    if code == NDARRAY_EXT and len(data) > 1 and len(data) > 1 + data[0]:
        end = 2 + data[0] + 8 * data[1 + data[0]]
        known = _SHAPES.get(data[:end].tobytes())  # not the view: its hash hashes the payload
        if known is not None and len(data) - end == known[3]:
            return _ndarray(known[1], known[0], data, end)
    return _unpack_array_checked(code, data, copy=False)


_ndarray = np.ndarray  # positional (shape, dtype, buffer, offset): the cheapest way to an array


def _unpack_array_checked(code: int, data: memoryview, copy: bool = True) -> Any:
    if code != NDARRAY_EXT:
        raise _WireError(f"unknown msgpack extension type {code}, expected {NDARRAY_EXT}")
    try:
        n = data[0]
        dtype = bytes(data[1 : 1 + n]).decode("ascii")
        ndim = data[1 + n]
    except (IndexError, UnicodeDecodeError):
        raise _WireError("truncated array header") from None
    dt = _DTYPES.get(dtype)
    if dt is None:
        raise _WireError(f"array dtype {dtype!r} is not one of {sorted(WIRE_DTYPES)}")
    if ndim > _MAX_NDIM:
        raise _WireError(f"array of {ndim} dimensions, at most {_MAX_NDIM} allowed")
    off = 2 + n
    if len(data) < off + 8 * ndim:
        raise _WireError("truncated array shape")
    shape = struct.unpack_from(f"<{ndim}Q", data, off)
    off += 8 * ndim
    count = math.prod(shape)  # exact (Python ints): a huge shape cannot wrap around
    want = dt.itemsize * count
    if len(data) - off != want:
        raise _WireError(
            f"array of shape {shape} and dtype {dtype} needs {want} bytes, got {len(data) - off}"
        )
    _remember(_SHAPES, bytes(data[:off]), (dt, shape, count, want))
    if copy:
        return _ndarray(shape, dt, bytearray(data[off:]))
    return _ndarray(shape, dt, data, off)


def encode_dict(msg: Message) -> dict[str, Any]:
    """The map that goes on the wire, before packing (the publisher sets ``header.seq`` in it)."""
    cls = type(msg)
    dump = _DUMPS.get(cls)
    if dump is None:
        envelope = (("schema", cls.SCHEMA), ("version", cls.VERSION))
        dump = _DUMPS[cls] = dumper(cls, _pack_array, envelope, _fixed)
    return dump(msg)


_DUMPS: dict[type[Message], Any] = {}  # class -> its compiled dumper, envelope included
_local = threading.local()  # an encoder and decoders per thread (building one costs)


def _encoder() -> msgspec.msgpack.Encoder:
    enc = getattr(_local, "encoder", None)
    if enc is None:
        enc = _local.encoder = msgspec.msgpack.Encoder(enc_hook=_enc_hook)
    return enc


def pack(body: dict[str, Any]) -> bytes:
    """Pack a map from :func:`encode_dict`. Large top-level arrays (camera images, clouds) are
    spliced in: their bytes are copied once, into the output, the same bytes msgpack gives."""
    enc = _encoder()
    if _BigArray in map(type, body.values()):
        return _pack_spliced(enc, body)
    return enc.encode(body)


def _pack_spliced(enc: msgspec.msgpack.Encoder, body: dict[str, Any]) -> bytes:
    """The map as msgpack packs it, each large array's ext written as msgpack's ext 32 (type
    0xc9, u32 big-endian length, the type code) followed by its bytes, all joined once. The
    items between large arrays are encoded together, as a map whose header is cut off."""
    parts: list[Any] = [_map_header(len(body))]
    run: dict[str, Any] = {}
    for k, v in body.items():
        if type(v) is _BigArray:
            if run:
                parts.append(_items(enc, run))
                run = {}
            n = len(v.head) + v.data.nbytes
            if n >= 1 << 32:
                raise ValueError(f"cannot encode an array of {n} bytes: msgpack's limit is 4 GiB")
            parts += (enc.encode(k), _EXT32.pack(0xC9, n, NDARRAY_EXT), v.head, v.data)
        else:
            run[k] = v
    if run:
        parts.append(_items(enc, run))
    return b"".join(parts)


def _map_header(n: int) -> bytes:
    """msgpack's header of a map of ``n`` items (fixmap, map 16, map 32)."""
    if n < 16:
        return bytes([0x80 | n])
    return struct.pack(">BH", 0xDE, n) if n < 1 << 16 else struct.pack(">BI", 0xDF, n)


def _items(enc: msgspec.msgpack.Encoder, run: dict[str, Any]) -> memoryview:
    """The encoded items of ``run``, without the map's header."""
    n = len(run)
    return memoryview(enc.encode(run))[1 if n < 16 else 3 if n < 1 << 16 else 5 :]


_EXT32 = struct.Struct(">BIb")


def encode(msg: Message) -> bytes:
    """The bytes of a message on the wire."""
    if not isinstance(msg, Message):
        raise TypeError(f"expected a schemas Message, got {type(msg).__name__}")
    return pack(encode_dict(msg))


def _decoder(copy: bool) -> msgspec.msgpack.Decoder:
    decoders = getattr(_local, "decoders", None)
    if decoders is None:
        decoders = _local.decoders = (
            msgspec.msgpack.Decoder(ext_hook=_unpack_array_view),
            msgspec.msgpack.Decoder(ext_hook=_unpack_array),
        )
    return decoders[copy]


def _unpack(data: bytes, key: str, copy: bool = True) -> dict[str, Any]:
    if type(data) is not bytes:
        if not isinstance(data, bytes | bytearray | memoryview):
            raise DecodeError(key, f"expected bytes, got {type(data).__name__}")
        data = bytes(data)  # arrays may be views on it: it must not change
    try:
        body = _decoder(copy).decode(data)
    except _WireError as e:
        raise DecodeError(key, str(e)) from None
    except msgspec.DecodeError as e:
        if "trailing characters" in str(e):
            reason = "not one msgpack message: trailing bytes after the first object"
        else:  # truncated input, invalid msgpack, unhashable keys ...
            reason = f"not a msgpack message ({e})"
        raise DecodeError(key, reason) from None
    except (ValueError, TypeError, RecursionError) as e:
        raise DecodeError(key, f"not a msgpack message ({type(e).__name__}: {e})") from None
    if type(body) is not dict:
        raise DecodeError(key, f"expected a msgpack map, got {type(body).__name__}")
    return body


def _validate(body: dict[str, Any], schema: type[M], key: str) -> M:
    name = body.pop("schema", None)
    version = body.pop("version", None)
    if name != schema.SCHEMA:
        raise DecodeError(key, f"expected schema {schema.SCHEMA!r}, got {name!r}")
    if version != schema.VERSION or type(version) is not int:
        raise DecodeError(
            key, f"expected {schema.SCHEMA} version {schema.VERSION}, got {version!r}"
        )
    fast = validator(schema)
    if fast is not None:
        try:
            return fast(body)
        except Reject:
            pass  # the pydantic path decides, and says why
    return _validate_slow(body, schema, key)


def _validate_slow(body: dict[str, Any], schema: type[M], key: str) -> M:
    """The kinds (:mod:`schemas.wire_types`), then the pydantic model, with the reasons."""
    wrong = wrong_kinds(schema, body)
    if wrong:
        raise DecodeError(key, wrong)
    try:
        return schema.model_validate(body, context=WIRE_CONTEXT)
    except ValidationError as e:
        raise DecodeError(key, _describe(e)) from None


def _describe(e: ValidationError) -> str:
    parts = []
    for err in e.errors(include_url=False, include_input=False)[:5]:
        loc = ".".join(str(p) for p in err["loc"]) or "(message)"
        parts.append(f"{loc}: {err['msg']}")
    more = e.error_count() - len(parts)
    return "; ".join(parts) + (f"; and {more} more" if more > 0 else "")


def decode(data: bytes, schema: type[M], key: str = "") -> M:
    """The message of type ``schema`` in ``data``; :class:`DecodeError` naming ``key`` if not."""
    return _validate(_unpack(data, key), schema, key)


def _registry() -> dict[str, type[Message]]:
    found: dict[str, type[Message]] = {}
    todo = list(Message.__subclasses__())
    while todo:
        cls = todo.pop()
        todo.extend(cls.__subclasses__())
        if cls.SCHEMA:
            found[cls.SCHEMA] = cls
    return found


_SCHEMAS: dict[str, type[Message]] = {}  # the registry, rebuilt when a name is not in it


def schema_named(name: str) -> type[Message] | None:
    """The message class whose ``SCHEMA`` is ``name`` (any imported Message subclass)."""
    cls = _SCHEMAS.get(name)
    if cls is None:  # a class imported since, or no such schema
        _SCHEMAS.update(_registry())
        cls = _SCHEMAS.get(name)
    return cls


def decode_any(data: bytes, key: str = "", *, copy: bool = True) -> Message:
    """The message in ``data``, of whichever schema its ``"schema"`` entry names. With
    ``copy=False`` its arrays are read-only views on ``data`` (for a reader that only looks at
    them: a camera frame's pixels are not copied)."""
    body = _unpack(data, key, copy)
    name = body.get("schema")
    schema = schema_named(name) if isinstance(name, str) else None
    if schema is None:
        raise DecodeError(key, f"unknown schema {name!r}")
    return _validate(body, schema, key)
