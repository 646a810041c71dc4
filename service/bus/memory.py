"""The in-memory transport: the same :class:`~service.bus.session.Bus` (as ``MemoryBus``) over an
in-process stand-in for the Zenoh session.

As httpx's MockTransport is a transport behind the real client, :class:`MemorySession` stands in
for the Zenoh session behind the real Bus: publishers, subscriptions, latest-value readers,
queryables, queries, liveliness tokens and their loss all run the Bus's own code (the codec on
every payload, the bounded queues and their drops, bad payloads counted, error replies and
:class:`~service.bus.errors.QueryError`); only the bytes move through a :class:`MemoryNetwork`
instead of Zenoh. Keys are Zenoh key expressions, validated and matched by Zenoh's own rules.

Delivery is synchronous in the sender's thread (a put runs the matching subscribers' callbacks,
which decode and hand over to their event loop as they do on Zenoh's threads), so nothing is
lost and nothing waits on a network: unit tests on it run in milliseconds. Buses of one
network see each other as Zenoh sessions of one host do; ``MemoryBus.open()`` without a network
joins the process's shared one (``[bus] backend = "memory"``: one-process tests of the service).
"""

from __future__ import annotations

import asyncio
import itertools
import threading
from collections.abc import Callable
from typing import Any

import zenoh

from service.bus.query import ZENOH_TIMEOUT

_ids = itertools.count(1)


class _Payload:
    """What Zenoh's ZBytes gives the Bus: the bytes."""

    __slots__ = ("_data",)

    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class _Sample:
    __slots__ = ("key", "payload", "kind")

    def __init__(self, key: str, data: bytes | None, kind: zenoh.SampleKind) -> None:
        self.key = key
        self.payload = _Payload(data or b"")
        self.kind = kind

    @property
    def key_expr(self) -> zenoh.KeyExpr:
        return zenoh.KeyExpr(self.key)


class _Reply:
    """A query's reply: ``ok`` (a sample) or ``err`` (with a payload)."""

    def __init__(self, ok: _Sample | None = None, err: bytes | None = None) -> None:
        self.ok = ok
        self.err = None if err is None else _Sample("", err, zenoh.SampleKind.PUT)


def _as_bytes(payload: Any) -> bytes:
    if payload is None:
        return b""
    if isinstance(payload, str):
        return payload.encode()
    return bytes(payload)


class _Entity:
    """A declared subscriber, queryable, publisher or token: its key and how to undeclare."""

    def __init__(
        self,
        session: MemorySession,
        key: str,
        kind: str,
        callback: Any = None,
        locality: zenoh.Locality | None = None,
    ) -> None:
        self.id = next(_ids)
        self.session = session
        self.key = key
        self.ke = zenoh.KeyExpr(key)
        self.kind = kind
        self.callback = callback
        self.locality = locality  # a publisher's allowed destination, a subscriber's origin
        self.alive = True

    def undeclare(self) -> None:
        if self.alive:
            self.alive = False
            self.session.network._remove(self)


class _Matching:
    """Zenoh's MatchingStatus: whether a subscriber matches."""

    def __init__(self, matching: bool) -> None:
        self.matching = matching


class _Publisher(_Entity):
    """The Bus's view of a Zenoh publisher: put, matching status, undeclare."""

    def put(self, payload: Any, *, encoding: Any = None, attachment: Any = None) -> None:
        if not self.alive or self.session.closed:
            raise zenoh.ZError("publisher undeclared")
        self.session.network._deliver(self.key, _as_bytes(payload), self.session, self.locality)

    @property
    def matching_status(self) -> _Matching:
        return _Matching(self.session.network._matched(self.ke, self.session, self.locality))


class _Query:
    """A query as a queryable's callback sees it; replies go to the asker's handler."""

    def __init__(self, key: str, data: bytes | None, pending: _PendingQuery) -> None:
        self.key_expr = zenoh.KeyExpr(key)
        self.payload = None if data is None else _Payload(data)
        self._pending = pending
        self._dropped = False

    def reply(self, key: Any, payload: Any, *, encoding: Any = None, **_: Any) -> None:
        self._pending.reply(_Reply(ok=_Sample(str(key), _as_bytes(payload), zenoh.SampleKind.PUT)))

    def reply_err(self, payload: Any, *, encoding: Any = None) -> None:
        self._pending.reply(_Reply(err=_as_bytes(payload)))

    def drop(self) -> None:
        if not self._dropped:
            self._dropped = True
            self._pending.finalize()


class _PendingQuery:
    """One get(): replies to the asker until every queryable finalized or the timeout."""

    def __init__(self, handler: Any, expected: int) -> None:
        self._on_reply, self._on_end = _handler_parts(handler)
        self._left = expected
        self._ended = False
        self._lock = threading.Lock()

    def reply(self, reply: _Reply) -> None:
        if not self._ended:
            self._on_reply(reply)

    def finalize(self) -> None:
        with self._lock:
            self._left -= 1
            done = self._left <= 0
        if done:
            self.end()

    def expire(self) -> None:
        """The timeout: what Zenoh does, an error reply "Timeout" if not all have answered."""
        if not self._ended:
            self._on_reply(_Reply(err=ZENOH_TIMEOUT.encode()))
        self.end()

    def end(self) -> None:
        with self._lock:
            if self._ended:
                return
            self._ended = True
        if self._on_end is not None:
            self._on_end()


def _handler_parts(handler: Any) -> tuple[Callable[[Any], None], Callable[[], None] | None]:
    """(on_reply, on_end) of a Zenoh handler: a ``zenoh.handlers.Callback`` or a callable."""
    if isinstance(handler, zenoh.handlers.Callback):
        return handler.callback, handler.drop
    if callable(handler):
        return handler, None
    raise TypeError(f"memory bus: unsupported query handler {handler!r}")


class _Channel:
    """Replies as an iterator that blocks until the next one or the end (any thread)."""

    def __init__(self) -> None:
        self._items: list[Any] = []
        self._ended = False
        self._cond = threading.Condition()

    def put(self, item: Any) -> None:
        with self._cond:
            self._items.append(item)
            self._cond.notify_all()

    def end(self) -> None:
        with self._cond:
            self._ended = True
            self._cond.notify_all()

    def __iter__(self) -> Any:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._items or self._ended)
                if not self._items:
                    return
                item = self._items.pop(0)
            yield item


class _Liveliness:
    """``session.liveliness()``: tokens, their subscribers, and get."""

    def __init__(self, session: MemorySession) -> None:
        self._session = session

    def declare_token(self, key: Any) -> _Entity:
        return self._session._declare(str(key), "token")

    def declare_subscriber(self, key: Any, handler: Any, *, history: bool = False) -> _Entity:
        sub = self._session._declare(str(key), "liveliness_sub", _handler_parts(handler)[0])
        if history:
            for token in self._session.network._tokens(sub.ke):
                sub.callback(_Sample(token.key, None, zenoh.SampleKind.PUT))
        return sub

    def get(self, key: Any, handler: Any = None, *, timeout: float | None = None) -> list[_Reply]:
        ke = zenoh.KeyExpr(str(key))
        replies = [
            _Reply(ok=_Sample(t.key, None, zenoh.SampleKind.PUT))
            for t in self._session.network._tokens(ke)
        ]
        if handler is not None:
            on_reply, on_end = _handler_parts(handler)
            for r in replies:
                on_reply(r)
            if on_end is not None:
                on_end()
        return replies


class MemoryNetwork:
    """Where memory sessions meet: the declared entities of every session, by kind."""

    _shared: MemoryNetwork | None = None

    def __init__(self) -> None:
        self._lock = threading.RLock()
        self._entities: dict[int, _Entity] = {}

    @classmethod
    def shared(cls) -> MemoryNetwork:
        """The process's network (what ``[bus] backend = "memory"`` joins)."""
        if cls._shared is None:
            cls._shared = cls()
        return cls._shared

    def _add(self, entity: _Entity) -> None:
        with self._lock:
            self._entities[entity.id] = entity
        if entity.kind == "token":
            self._liveliness(entity.key, zenoh.SampleKind.PUT)

    def _remove(self, entity: _Entity) -> None:
        with self._lock:
            gone = self._entities.pop(entity.id, None)
        if gone is not None and gone.kind == "token":
            self._liveliness(gone.key, zenoh.SampleKind.DELETE)

    def _of(self, kind: str, ke: zenoh.KeyExpr) -> list[_Entity]:
        with self._lock:
            found = [e for e in self._entities.values() if e.kind == kind]
        return [e for e in found if e.ke.intersects(ke)]

    def _deliver(
        self,
        key: str,
        data: bytes,
        sender: MemorySession | None = None,
        destination: zenoh.Locality | None = None,
    ) -> None:
        sample = _Sample(key, data, zenoh.SampleKind.PUT)
        for sub in self._of("sub", sample.key_expr):
            if _reaches(sender, destination, sub):
                sub.callback(sample)

    def _matched(
        self,
        ke: zenoh.KeyExpr,
        sender: MemorySession | None = None,
        destination: zenoh.Locality | None = None,
    ) -> bool:
        return any(_reaches(sender, destination, sub) for sub in self._of("sub", ke))

    def _tokens(self, ke: zenoh.KeyExpr) -> list[_Entity]:
        return self._of("token", ke)

    def _liveliness(self, key: str, kind: zenoh.SampleKind) -> None:
        for sub in self._of("liveliness_sub", zenoh.KeyExpr(key)):
            sub.callback(_Sample(key, None, kind))

    def _get(self, key: str, handler: Any, data: bytes | None, timeout_s: float | None) -> None:
        ke = zenoh.KeyExpr(key)
        servers = self._of("queryable", ke)
        pending = _PendingQuery(handler, len(servers))
        if not servers:
            pending.end()
            return
        if timeout_s is not None:
            _later(timeout_s, pending.expire)
        for q in servers:
            q.callback(_Query(key, data, pending))


def _reaches(
    sender: MemorySession | None, destination: zenoh.Locality | None, sub: _Entity
) -> bool:
    """Whether a put of ``sender`` (allowed ``destination``) reaches ``sub`` (allowed origin
    ``sub.locality``): Zenoh's localities, with a session's own entities the local ones."""
    local = sub.session is sender
    for allowed in (destination, sub.locality):
        if allowed == zenoh.Locality.REMOTE and local:
            return False
        if allowed == zenoh.Locality.SESSION_LOCAL and not local:
            return False
    return True


def _later(delay_s: float, fn: Callable[[], None]) -> None:
    """``fn`` after ``delay_s`` of real time: on the running loop, else on a timer thread."""
    try:
        asyncio.get_running_loop().call_later(delay_s, fn)
    except RuntimeError:
        timer = threading.Timer(delay_s, fn)
        timer.daemon = True
        timer.start()


class MemorySession:
    """The part of ``zenoh.Session`` the Bus uses, over a :class:`MemoryNetwork`."""

    def __init__(self, network: MemoryNetwork | None = None) -> None:
        self.network = network or MemoryNetwork.shared()
        self.closed = False
        self._zid = f"memory-{next(_ids)}"
        self._mine: list[_Entity] = []

    def zid(self) -> str:
        return self._zid

    def _declare(self, key: str, kind: str, callback: Any = None, locality: Any = None) -> _Entity:
        if self.closed:
            raise zenoh.ZError("session closed")
        cls = _Publisher if kind == "pub" else _Entity
        entity = cls(self, key, kind, callback, locality)
        self._mine.append(entity)
        self.network._add(entity)
        return entity

    def declare_publisher(
        self, key: Any, *, allowed_destination: Any = None, **_: Any
    ) -> _Publisher:
        return self._declare(str(key), "pub", None, allowed_destination)  # type: ignore[return-value]

    def declare_subscriber(
        self, key: Any, handler: Any, *, allowed_origin: Any = None, **_: Any
    ) -> _Entity:
        return self._declare(str(key), "sub", _handler_parts(handler)[0], allowed_origin)

    def declare_queryable(self, key: Any, handler: Any, **_: Any) -> _Entity:
        return self._declare(str(key), "queryable", _handler_parts(handler)[0])

    def put(self, key: Any, payload: Any, **_: Any) -> None:
        if self.closed:
            raise zenoh.ZError("session closed")
        self.network._deliver(str(key), _as_bytes(payload), self)

    def get(
        self,
        selector: Any,
        handler: Any = None,
        *,
        payload: Any = None,
        timeout: float | None = None,
        **_: Any,
    ) -> Any:
        if self.closed:
            raise zenoh.ZError("session closed")
        if handler is None:  # Zenoh's default: a channel that blocks until the query ends
            channel = _Channel()
            self.network._get(
                str(selector),
                zenoh.handlers.Callback(channel.put, channel.end),
                _opt_bytes(payload),
                10.0 if timeout is None else timeout,
            )
            return channel
        self.network._get(str(selector), handler, _opt_bytes(payload), timeout)
        return None

    def liveliness(self) -> _Liveliness:
        return _Liveliness(self)

    def is_closed(self) -> bool:
        return self.closed

    def close(self) -> None:
        """Undeclare what is left (tokens are lost: liveliness subscribers see DELETE)."""
        if self.closed:
            return
        self.closed = True
        for entity in self._mine:
            entity.undeclare()
        self._mine.clear()


def _opt_bytes(payload: Any) -> bytes | None:
    return None if payload is None else _as_bytes(payload)
