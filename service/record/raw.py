"""The lossless channels: one per bus key, the payload exactly as it travelled.

Message encoding ``cableplug-msgpack`` (``schemas.codec``); the channel's schema is named after
the message's schema and version (``cableplug.CableCloud@2``) and holds the message's JSON
Schema (its fields, types and bounds: documentation for a reader of the file; the bytes are
msgpack, decoded by ``schemas.codec.decode_any``).
"""

from __future__ import annotations

import json
import logging
from functools import cache

import msgpack
from foxglove import Channel, Context, Schema

from schemas.codec import schema_named

log = logging.getLogger("cableplug.record")

MESSAGE_ENCODING = "cableplug-msgpack"
"""The MCAP message encoding of the lossless channels."""

UNKNOWN_SCHEMA = "cableplug.unknown"


def schema_name(name: str, version: int) -> str:
    """The MCAP schema name of a message schema and version: ``cableplug.CableCloud@2``."""
    return f"{name}@{version}"


def parse_schema_name(text: str) -> tuple[str, int] | None:
    """(schema, version) of :func:`schema_name`'s text, or None."""
    name, sep, version = text.rpartition("@")
    return (name, int(version)) if sep and version.isdigit() else None


def peek_schema(data: bytes) -> tuple[str, int] | None:
    """The ``schema`` and ``version`` entries that start every message's map (cheap: only the
    first bytes are read), or None when the payload is not a cableplug message."""
    u = msgpack.Unpacker(raw=False, ext_hook=lambda code, b: None, max_buffer_size=1 << 30)
    u.feed(data[:256])
    try:
        n = u.read_map_header()
        found: dict[str, object] = {}
        for _ in range(min(n, 2)):
            name = u.unpack()
            found[name] = u.unpack()
    except Exception:
        return None
    name, version = found.get("schema"), found.get("version")
    if isinstance(name, str) and type(version) is int:
        return name, version
    return None


@cache
def schema_document(name: str, version: int) -> bytes:
    """The JSON Schema of a message class (its pydantic schema; arrays described by dtype and
    shape), or a short description when the class is unknown to this version of cableplug."""
    cls = schema_named(name)
    doc: dict[str, object] = {"title": schema_name(name, version), "type": "object"}
    if cls is not None and cls.VERSION == version:
        props: dict[str, object] = {}
        for field, info in cls.model_fields.items():
            props[field] = {"description": _describe_annotation(info)}
        doc["description"] = (cls.__doc__ or "").strip()
        doc["properties"] = props
        doc["required"] = [f for f, i in cls.model_fields.items() if i.is_required()]
    else:
        doc["description"] = "a cableplug message of a schema or version this build does not know"
    doc["x-cableplug-encoding"] = (
        "msgpack map {schema, version, header, fields}; numpy arrays as msgpack ExtType 42 "
        "(dtype, shape, little-endian bytes)"
    )
    return json.dumps(doc, separators=(",", ":")).encode()


def _describe_annotation(info) -> str:
    from schemas.base import ArraySpec

    for m in info.metadata:
        if isinstance(m, ArraySpec):
            shape = ", ".join("N" if s is None else str(s) for s in m.shape)
            return f"array of {m.dtype} ({shape})"
    ann = info.annotation
    return getattr(ann, "__name__", None) or str(ann).replace("typing.", "")


class RawChannels:
    """A ``cableplug-msgpack`` channel per key of ``context``, made on the key's first message."""

    def __init__(self, context: Context) -> None:
        self.context = context
        self._channels: dict[str, Channel] = {}

    def log(self, key: str, data: bytes, log_time_ns: int) -> None:
        ch = self._channels.get(key)
        if ch is None:
            ch = self._channels[key] = self._make(key, data)
        ch.log(data, log_time=log_time_ns)

    def _make(self, key: str, data: bytes) -> Channel:
        found = peek_schema(data)
        name, version = found if found is not None else (UNKNOWN_SCHEMA, 0)
        schema = Schema(
            name=schema_name(name, version),
            encoding="jsonschema",
            data=schema_document(name, version),
        )
        return Channel(
            key,
            schema=schema,
            message_encoding=MESSAGE_ENCODING,
            context=self.context,
            metadata={"cableplug.key": key},
        )
