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
builds the wire map with the class's compiled dumper (what ``model_dump`` gives).
"""

from __future__ import annotations

import math
import struct
import threading
from typing import Any, TypeVar

import msgpack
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
_ExtType = msgpack.ExtType


class _BigArray:
    """A large array's ext header and its C-order bytes, not yet copied: :func:`pack` splices
    the bytes into the output (one copy) instead of msgpack copying them twice."""

    __slots__ = ("head", "data")

    def __init__(self, head: bytes, data: memoryview) -> None:
        self.head = head
        self.data = data

    def ext(self) -> msgpack.ExtType:
        return tuple.__new__(_ExtType, (NDARRAY_EXT, b"".join((self.head, self.data))))


def _remember(cache: dict[Any, Any], key: Any, value: Any) -> None:
    if len(cache) >= _CACHE_MAX:
        cache.clear()
    cache[key] = value


def _pack_array(arr: np.ndarray) -> msgpack.ExtType:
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
        head = bytes([len(dtype)]) + dtype.encode() + bytes([arr.ndim])
        head += struct.pack(f"<{arr.ndim}Q", *arr.shape)
        _remember(_HEADS, key, head)
    if arr.nbytes < _SMALL_BYTES:
        return tuple.__new__(_ExtType, (NDARRAY_EXT, head + arr.tobytes()))
    big = _BigArray(head, np.ascontiguousarray(arr).data.cast("B"))
    return big if arr.nbytes >= _SPLICE_BYTES else big.ext()


def _default(obj: Any) -> Any:
    if type(obj) is _BigArray:  # not at the top level of the map: packed by msgpack
        return obj.ext()
    if isinstance(obj, np.ndarray):
        return _pack_array(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode {type(obj).__name__}")


def _unpack_array(code: int, data: bytes) -> Any:
    if code == NDARRAY_EXT and len(data) > 1 and len(data) > 1 + data[0]:
        end = 2 + data[0] + 8 * data[1 + data[0]]
        known = _SHAPES.get(data[:end])
        if known is not None and len(data) - end == known[3]:
            dt, shape, count, _ = known
            arr = np.frombuffer(data, dtype=dt, count=count, offset=end).copy()  # writable
            return arr if len(shape) == 1 else arr.reshape(shape)
    return _unpack_array_checked(code, data)


def _unpack_array_view(code: int, data: bytes) -> Any:
    """As :func:`_unpack_array`, but a read-only view on the ext's bytes (no copy)."""
    if code == NDARRAY_EXT and len(data) > 1 and len(data) > 1 + data[0]:
        end = 2 + data[0] + 8 * data[1 + data[0]]
        known = _SHAPES.get(data[:end])
        if known is not None and len(data) - end == known[3]:
            dt, shape, count, _ = known
            return np.frombuffer(data, dtype=dt, count=count, offset=end).reshape(shape)
    return _unpack_array_checked(code, data, copy=False)


def _unpack_array_checked(code: int, data: bytes | memoryview, copy: bool = True) -> Any:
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
    arr = np.frombuffer(data, dtype=dt, count=count, offset=off)
    return (arr.copy() if copy else arr).reshape(shape)


def encode_dict(msg: Message) -> dict[str, Any]:
    """The map that goes on the wire, before packing (the publisher sets ``header.seq`` in it)."""
    cls = type(msg)
    return {"schema": cls.SCHEMA, "version": cls.VERSION, **dumper(cls, _pack_array)(msg)}


_local = threading.local()  # a Packer per thread: one is not thread-safe, building one costs


def pack(body: dict[str, Any]) -> bytes:
    """Pack a map from :func:`encode_dict`. Large top-level arrays (camera images, clouds) are
    spliced in: their bytes are copied once, into the output, the same bytes msgpack gives."""
    packer = getattr(_local, "packer", None)
    if packer is None:
        packer = _local.packer = msgpack.Packer(
            default=_default, use_bin_type=True, datetime=False, autoreset=True
        )
    try:
        if _BigArray in map(type, body.values()):
            return _pack_spliced(packer, body)
        return packer.pack(body)
    except BaseException:
        packer.reset()  # a failed pack can leave bytes behind in its buffer
        raise


def _pack_spliced(packer: msgpack.Packer, body: dict[str, Any]) -> bytes:
    """The map as msgpack packs it, each large array's ext written as msgpack's ext 32 (type
    0xc9, u32 big-endian length, the type code) followed by its bytes, all joined once."""
    parts: list[Any] = [packer.pack_map_header(len(body))]
    for k, v in body.items():
        parts.append(packer.pack(k))
        if type(v) is _BigArray:
            n = len(v.head) + v.data.nbytes
            if n >= 1 << 32:
                raise ValueError(f"cannot encode an array of {n} bytes: msgpack's limit is 4 GiB")
            parts += (_EXT32.pack(0xC9, n, NDARRAY_EXT), v.head, v.data)
        else:
            parts.append(packer.pack(v))
    return b"".join(parts)


_EXT32 = struct.Struct(">BIb")


def encode(msg: Message) -> bytes:
    """The bytes of a message on the wire."""
    if not isinstance(msg, Message):
        raise TypeError(f"expected a schemas Message, got {type(msg).__name__}")
    return pack(encode_dict(msg))


# msgpack's first bytes: the size of a fixed-size value, or (the length's bytes, the extra
# bytes after it) of a sized one, or (the count's bytes, items per count) of a container
_FIXED = {0xC0: 1, 0xC2: 1, 0xC3: 1, 0xCA: 5, 0xCB: 9, 0xCC: 2, 0xCD: 3, 0xCE: 5, 0xCF: 9}
_FIXED |= {0xD0: 2, 0xD1: 3, 0xD2: 5, 0xD3: 9, 0xD4: 3, 0xD5: 4, 0xD6: 6, 0xD7: 10, 0xD8: 18}
_SIZED = {0xC4: (1, 0), 0xC5: (2, 0), 0xC6: (4, 0), 0xD9: (1, 0), 0xDA: (2, 0), 0xDB: (4, 0)}
_SIZED |= {0xC7: (1, 1), 0xC8: (2, 1), 0xC9: (4, 1)}
_COUNTED = {0xDC: (2, 1), 0xDD: (4, 1), 0xDE: (2, 2), 0xDF: (4, 2)}
_VIEW_BYTES = 128 << 10  # a payload this large is walked for its large arrays (copy=False)


def _skip(buf: bytes, pos: int) -> int:
    """Where the msgpack value at ``pos`` ends (IndexError/KeyError: not msgpack)."""
    pending = 1
    while pending:
        pending -= 1
        b = buf[pos]
        if b <= 0x7F or b >= 0xE0:
            pos += 1
        elif b <= 0x8F:
            pending += 2 * (b & 0x0F)
            pos += 1
        elif b <= 0x9F:
            pending += b & 0x0F
            pos += 1
        elif b <= 0xBF:
            pos += 1 + (b & 0x1F)
        elif b in _FIXED:
            pos += _FIXED[b]
        elif b in _SIZED:
            width, extra = _SIZED[b]
            pos += 1 + width + extra + int.from_bytes(buf[pos + 1 : pos + 1 + width], "big")
        else:
            width, per = _COUNTED[b]
            pending += per * int.from_bytes(buf[pos + 1 : pos + 1 + width], "big")
            pos += 1 + width
        if pos > len(buf):
            raise IndexError("truncated")
    return pos


def _unpack_views(data: bytes) -> dict[str, Any] | None:
    """A large payload's top-level map with its large arrays (ext 32, as :func:`pack` splices
    them) as read-only views on ``data``, not copied out as msgpack's ext hook would; the other
    values unpacked as usual. None when ``data`` is not such a map (the caller's msgpack path
    then gives the verdict): the same values as that path for every map it accepts."""
    try:
        b = data[0]
        if 0x80 <= b <= 0x8F:
            n, pos = b & 0x0F, 1
        elif b in (0xDE, 0xDF):
            width = 2 if b == 0xDE else 4
            n, pos = int.from_bytes(data[1 : 1 + width], "big"), 1 + width
        else:
            return None
        view = memoryview(data)
        body: dict[str, Any] = {}
        for _ in range(n):
            end = _skip(data, pos)
            name = msgpack.unpackb(view[pos:end], raw=False)
            if type(name) is not str:
                return None
            pos = end
            if data[pos] == 0xC9 and data[pos + 5] == NDARRAY_EXT:
                size = int.from_bytes(data[pos + 1 : pos + 5], "big")
                if size >= _SPLICE_BYTES and pos + 6 + size <= len(data):
                    body[name] = _unpack_array_checked(
                        NDARRAY_EXT, view[pos + 6 : pos + 6 + size], copy=False
                    )
                    pos += 6 + size
                    continue
            end = _skip(data, pos)
            body[name] = msgpack.unpackb(
                view[pos:end], ext_hook=_unpack_array_view, raw=False, strict_map_key=True
            )
            pos = end
    except (IndexError, KeyError, ValueError, TypeError, _WireError, msgpack.UnpackException):
        return None
    return body if pos == len(data) else None


def _unpack(data: bytes, key: str, copy: bool = True) -> dict[str, Any]:
    if not isinstance(data, bytes | bytearray | memoryview):
        raise DecodeError(key, f"expected bytes, got {type(data).__name__}")
    if not copy and type(data) is bytes and len(data) >= _VIEW_BYTES:
        body = _unpack_views(data)
        if body is not None:
            return body
    hook = _unpack_array if copy else _unpack_array_view
    try:
        body = msgpack.unpackb(data, ext_hook=hook, raw=False, strict_map_key=True, use_list=True)
    except _WireError as e:
        raise DecodeError(key, str(e)) from None
    except msgpack.ExtraData:
        raise DecodeError(
            key, "not one msgpack message: trailing bytes after the first object"
        ) from None
    except (ValueError, TypeError, msgpack.UnpackException) as e:
        # truncated input, invalid msgpack, non-str map keys, unhashable keys ...
        raise DecodeError(key, f"not a msgpack message ({type(e).__name__}: {e})") from None
    if not isinstance(body, dict):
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
    them: a large payload's top-level arrays, a camera frame's pixels, are not copied)."""
    body = _unpack(data, key, copy)
    name = body.get("schema")
    schema = schema_named(name) if isinstance(name, str) else None
    if schema is None:
        raise DecodeError(key, f"unknown schema {name!r}")
    return _validate(body, schema, key)
