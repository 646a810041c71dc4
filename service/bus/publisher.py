"""Typed publishers: a message in, msgpack bytes onto a Zenoh key, never blocking."""

from __future__ import annotations

import logging
from typing import Generic, TypeVar

import zenoh

from schemas.base import Message
from schemas.codec import encode_dict, pack
from service.bus.ratelog import RateLimitedLog
from service.bus.tap import Taps

M = TypeVar("M", bound=Message)

ENCODING = zenoh.Encoding("application/msgpack")
"""The Zenoh encoding of every cableplug payload (its schema is inside the payload)."""

log = logging.getLogger("cableplug.bus")
_ratelog = RateLimitedLog(log)


class RawPublisher:
    """Puts bytes that are already a message's encoding (``replay``) on one key: to Zenoh, then
    to the bus's in-process taps (:mod:`service.bus.tap`). ``put`` raises ``zenoh.ZError``."""

    def __init__(
        self, zpub: zenoh.Publisher, key: str, taps: Taps | None = None, on_demand: bool = False
    ) -> None:
        self.key = key
        self.on_demand = on_demand
        self._zpub: zenoh.Publisher | None = zpub
        self._taps = taps if taps is not None else Taps()

    @property
    def matched(self) -> bool:
        """Whether a subscriber matches this key now (of another session, when on demand)."""
        # zenoh's stub types matching_status as bool; it is a MatchingStatus (``.matching``)
        return self._zpub is not None and bool(self._zpub.matching_status.matching)  # type: ignore[attr-defined]

    def put_bytes(self, data: bytes) -> None:
        """Put ``data`` (an on-demand publisher hands Zenoh only what another session wants)."""
        zpub = self._zpub
        if zpub is None:
            raise zenoh.ZError(f"publisher {self.key} is closed")
        if not self.on_demand or zpub.matching_status.matching:  # type: ignore[attr-defined]
            zpub.put(data, encoding=ENCODING)
        if self._taps:
            self._taps.deliver(self.key, data, self.on_demand)

    def close(self) -> None:
        """Undeclare (idempotent)."""
        zpub, self._zpub = self._zpub, None
        if zpub is not None:
            try:
                zpub.undeclare()
            except zenoh.ZError as e:
                log.debug("undeclare publisher %s: %s", self.key, e)


class Publisher(RawPublisher, Generic[M]):
    """Publishes messages of one schema on one key.

    ``put`` sets ``header.seq`` on the wire from this publisher's counter (the message object is
    not modified), never blocks and returns whether the sample was handed to Zenoh. Streams use
    congestion control DROP and express (no batching); ``block=True`` is for the rare message
    that must not be dropped under congestion, at the price of possibly stalling the caller.
    ``on_demand`` (large messages that are rarely wanted: camera frames): Zenoh carries the
    message only to other sessions and only while one of them subscribes; in this process the
    taps and this bus's own subscribers get it directly, the same bytes.
    """

    def __init__(
        self,
        zpub: zenoh.Publisher,
        key: str,
        schema: type[M],
        block: bool = False,
        taps: Taps | None = None,
        on_demand: bool = False,
    ) -> None:
        super().__init__(zpub, key, taps, on_demand)
        self.schema = schema
        self.block = block
        self.seq = 0
        self.failures = 0

    def put(self, msg: M) -> bool:
        """Publish ``msg``; False (counted, logged at a limited rate) if it could not be sent
        (Zenoh refused it, or the bus is closed). A message of another type is a TypeError."""
        if not isinstance(msg, self.schema):
            raise TypeError(
                f"publisher {self.key} sends {self.schema.__name__}, got {type(msg).__name__}"
            )
        if self._zpub is None:
            self.failures += 1
            _ratelog.warning(self.key, f"publish on {self.key} after the bus closed: dropped")
            return False
        body = encode_dict(msg)
        body["header"]["seq"] = self.seq
        self.seq += 1
        try:
            self.put_bytes(pack(body))
        except zenoh.ZError as e:
            self.failures += 1
            _ratelog.warning(self.key, f"publish on {self.key} failed: {e}")
            return False
        return True
