"""In-process taps: what this Bus's publishers put, handed over in the process, not by Zenoh.

``bus.tap(key_expr, fn)`` calls ``fn(key, data)`` for every message a publisher of this Bus
puts on a key matching ``key_expr`` (``key`` the full key, ``data`` the encoded bytes that go
to Zenoh: the same object, never a copy), in the publishing thread, right after the put. The
service's recorder takes its own process's messages this way and only other sessions' samples
from Zenoh (``allowed_origin=REMOTE``): no round trip through Zenoh, no copy of the payload,
nothing twice. ``fn`` runs on the publisher's thread (the 100 Hz loop's, for `arm/state`): it
must be quick and never block; an exception in it is logged (at a limited rate), never raised.

An ``on_demand`` publisher (``bus.publisher(..., on_demand=True)``) hands Zenoh only what other
sessions subscribe to; this Bus's own subscriptions and latest-value readers of its key get its
messages through their taps (registered as ``local_only``: they see only those publishers, the
others reach them through Zenoh).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import zenoh

from service.bus.ratelog import RateLimitedLog

log = logging.getLogger("cableplug.bus")
_ratelog = RateLimitedLog(log)

TapFn = Callable[[str, bytes], None]


class Tap:
    """One registered tap: ``close()`` removes it (idempotent)."""

    __slots__ = ("key", "fn", "local_only", "_ke", "_taps")

    def __init__(self, taps: Taps, key: str, fn: TapFn, local_only: bool) -> None:
        self.key = key
        self.fn = fn
        self.local_only = local_only
        self._ke = zenoh.KeyExpr(key)
        self._taps: Taps | None = taps

    def matches(self, key: str) -> bool:
        return self._ke.intersects(zenoh.KeyExpr(key))

    def close(self) -> None:
        taps, self._taps = self._taps, None
        if taps is not None:
            taps._remove(self)


class Taps:
    """A Bus's taps, and which of them each key reaches (cached until a tap comes or goes)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._taps: tuple[Tap, ...] = ()
        # (key, on_demand) -> the taps it reaches; replaced, never mutated, on a change
        self._by_key: dict[tuple[str, bool], tuple[Tap, ...]] = {}

    def add(self, key: str, fn: TapFn, *, local_only: bool = False) -> Tap:
        if not callable(fn):
            raise TypeError(f"tap {key}: fn must be callable")
        tap = Tap(self, key, fn, local_only)
        with self._lock:
            self._taps = (*self._taps, tap)
            self._by_key = {}
        return tap

    def _remove(self, tap: Tap) -> None:
        with self._lock:
            self._taps = tuple(t for t in self._taps if t is not tap)
            self._by_key = {}

    def __bool__(self) -> bool:
        return bool(self._taps)

    def reaching(self, key: str, on_demand: bool) -> tuple[Tap, ...]:
        """The taps a message on ``key`` of a publisher (``on_demand`` or not) goes to."""
        by_key = self._by_key
        found = by_key.get((key, on_demand))
        if found is None:
            found = tuple(
                t for t in self._taps if (on_demand or not t.local_only) and t.matches(key)
            )
            by_key[(key, on_demand)] = found
        return found

    def deliver(self, key: str, data: bytes, on_demand: bool = False) -> None:
        """Hand ``data`` to every tap ``key`` reaches; a tap's error is logged, not raised."""
        for tap in self.reaching(key, on_demand):
            try:
                tap.fn(key, data)
            except Exception as e:
                _ratelog.warning(f"tap:{tap.key}", f"tap {tap.key} on {key}: {e!r}")

    def close(self) -> None:
        with self._lock:
            self._taps = ()
            self._by_key = {}
