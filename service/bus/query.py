"""Queries in asyncio: a queryable served by an async handler, and a query with a timeout.

Served: the Zenoh callback copies the request payload and schedules the handler on the event
loop (``call_soon_threadsafe``); it never blocks and never calls Zenoh. The task decodes the
request, awaits the handler and replies: the handler's message, or an error reply (UTF-8 text)
naming the reason when the request does not decode or the handler raises. The service lives on.

Asked: ``session.get`` with a callback; the first ok reply is decoded into the reply schema, an
error reply or no reply within the timeout raises :class:`QueryError` with the reason.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable
from typing import Any, Generic, TypeVar

import zenoh

from schemas.base import Message
from schemas.codec import DecodeError, decode, encode
from service.bus.errors import QueryError
from service.bus.publisher import ENCODING

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)

log = logging.getLogger("cableplug.bus")

Handler = Callable[[Any], Awaitable[Message]]

ZENOH_TIMEOUT = "Timeout"
"""The error reply Zenoh itself gives when a queryable did not answer within the timeout (a
handler's own errors are ``"Type: message"``)."""


class Served(Generic[M]):
    """A declared queryable: ``key``, the request schema, counters of answers and errors."""

    def __init__(
        self, key: str, schema: type[M], handler: Handler, loop: asyncio.AbstractEventLoop
    ) -> None:
        self.key = key
        self.schema = schema
        self.handler = handler
        self.answered = 0
        self.errors = 0
        self._loop = loop
        self._tasks: set[asyncio.Task[None]] = set()
        self._zq: zenoh.Queryable | None = None

    def on_query(self, query: zenoh.Query) -> None:
        """Zenoh thread: copy the payload, schedule the handler. Never raises, never blocks."""
        try:
            payload = query.payload
            data = None if payload is None else payload.to_bytes()
            self._loop.call_soon_threadsafe(self._start, query, data)
        except RuntimeError:
            pass  # loop closed: the query is dropped with it and the asker times out
        except Exception:
            log.exception("queryable %s: unexpected error in the Zenoh callback", self.key)

    def _start(self, query: zenoh.Query, data: bytes | None) -> None:
        task = self._loop.create_task(self._serve(query, data), name=f"query {self.key}")
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _serve(self, query: zenoh.Query, data: bytes | None) -> None:
        try:
            payload, error = await self._answer(data)
            if self._zq is None:
                return  # closed meanwhile
            if error is None:
                query.reply(self.key, payload, encoding=ENCODING)
                self.answered += 1
            else:
                self.errors += 1
                query.reply_err(error.encode())
        except zenoh.ZError as e:
            log.warning("queryable %s: could not reply: %s", self.key, e)
        finally:
            try:
                query.drop()
            except zenoh.ZError:
                pass

    async def _answer(self, data: bytes | None) -> tuple[bytes, str | None]:
        try:
            request = None if not data else decode(data, self.schema, self.key)
        except DecodeError as e:
            return b"", f"bad request: {e.reason}"
        try:
            reply = await self.handler(request)
            if not isinstance(reply, Message):
                raise TypeError(f"handler returned {type(reply).__name__}, not a Message")
            return encode(reply), None
        except asyncio.CancelledError:
            raise
        except Exception as e:
            log.warning("queryable %s: handler failed: %s: %s", self.key, type(e).__name__, e)
            return b"", f"{type(e).__name__}: {e}"

    def close(self) -> None:
        """Undeclare (idempotent) and cancel the handlers still running."""
        zq, self._zq = self._zq, None
        if zq is not None:
            try:
                zq.undeclare()
            except zenoh.ZError as e:
                log.debug("undeclare queryable %s: %s", self.key, e)
        for task in list(self._tasks):
            task.cancel()


async def ask(
    session: zenoh.Session,
    key: str,
    request: Message | None,
    reply_schema: type[R],
    timeout_s: float,
    speed: float = 1.0,
) -> R:
    """Send a query and await the first reply (see module docstring). ``timeout_s`` is service
    time; the clock's ``speed`` turns it into real time for Zenoh."""
    timeout_real_s = timeout_s / speed
    loop = asyncio.get_running_loop()
    done: asyncio.Future[tuple[str, Any]] = loop.create_future()

    def settle(kind: str, value: Any) -> None:
        if not done.done():
            done.set_result((kind, value))

    def on_reply(reply: zenoh.Reply) -> None:  # Zenoh thread
        try:
            ok, err = reply.ok, reply.err
            item: tuple[str, bytes | str]
            if ok is not None:
                item = ("ok", ok.payload.to_bytes())
            elif err is not None:
                item = ("err", err.payload.to_bytes().decode("utf-8", "replace"))
            else:
                item = ("err", "a reply with neither a value nor an error")
            loop.call_soon_threadsafe(settle, *item)
        except RuntimeError:
            pass

    def on_end() -> None:  # Zenoh thread: no more replies
        try:
            loop.call_soon_threadsafe(settle, "end", None)
        except RuntimeError:
            pass

    payload = None if request is None else encode(request)
    session.get(
        key,
        zenoh.handlers.Callback(on_reply, on_end),
        payload=payload,
        encoding=ENCODING if payload is not None else None,
        timeout=timeout_real_s,
    )
    try:
        kind, value = await asyncio.wait_for(done, timeout_real_s + 1.0)
    except TimeoutError:
        kind, value = "end", None
    if kind == "end":
        raise QueryError(key, f"no reply within {timeout_s:g} s (is a service running?)")
    if kind == "err" and value == ZENOH_TIMEOUT:
        raise QueryError(key, f"no reply within {timeout_s:g} s (the service did not answer)")
    if kind == "err":
        raise QueryError(key, value)
    try:
        return decode(value, reply_schema, key)
    except DecodeError as e:
        raise QueryError(key, f"bad reply: {e.reason}") from None
