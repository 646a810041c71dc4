"""Subscriptions bridged from Zenoh's threads into asyncio.

The Zenoh callback runs on a Zenoh-python thread: it copies the payload, decodes it there (so the
event loop never pays for decoding) and puts the message in the receiver's inbox. The loop is
woken (``loop.call_soon_threadsafe``) only when the inbox goes from empty to non-empty: a burst
that arrives while the loop is busy costs one wake-up, and the loop drains the whole inbox in
one call. The callback never blocks and never calls Zenoh. On the loop, a bounded deque keeps
the newest ``maxsize`` messages (the oldest is dropped and counted). A payload that does not
decode is dropped, counted (``errors``) and logged with the key and the reason, the first time
and then at most once per 5 s per key; it never reaches the consumer.
"""

from __future__ import annotations

import asyncio
import collections
import logging
from collections.abc import Callable
from typing import Generic, TypeVar

import zenoh

from schemas.base import Message
from schemas.codec import DecodeError, decode
from service.bus.errors import BusClosed
from service.bus.ratelog import RateLimitedLog
from service.bus.tap import Tap
from service.clock import Clock

M = TypeVar("M", bound=Message)

log = logging.getLogger("cableplug.bus")
_ratelog = RateLimitedLog(log)


class _Receiver(Generic[M]):
    """What Subscription and Latest share: the Zenoh callback, decoding, counters, close."""

    def __init__(
        self, key: str, schema: type[M], loop: asyncio.AbstractEventLoop, clock: Clock
    ) -> None:
        self.key = key
        self.schema = schema
        self.received = 0
        self.errors = 0
        self._loop = loop
        self._clock = clock
        self._zsub: zenoh.Subscriber | None = None
        self._tap: Tap | None = None
        self._closed = False
        self._inbox: collections.deque[tuple[M, int]] = collections.deque()
        self._wake_pending = False

    def _attach(self, zsub: zenoh.Subscriber, tap: Tap | None = None) -> None:
        """The Zenoh subscriber, and the tap of the bus's on-demand publishers (both ended by
        :meth:`close`)."""
        self._zsub = zsub
        self._tap = tap

    def on_sample(self, sample: zenoh.Sample) -> None:
        """Zenoh thread: copy, decode, hand over. Never raises, never blocks."""
        try:
            if sample.kind == zenoh.SampleKind.PUT:
                self.on_payload(sample.payload.to_bytes())
        except Exception:  # never into Zenoh's thread
            log.exception("subscription %s: unexpected error in the Zenoh callback", self.key)

    def on_payload(self, data: bytes) -> None:
        """Any thread: decode ``data`` and hand the message to the loop (bad ones counted)."""
        try:
            msg = decode(data, self.schema, self.key)
        except DecodeError as e:
            self.errors += 1
            _ratelog.warning(self.key, f"dropped a bad payload on {self.key}: {e.reason}")
            return
        self._inbox.append((msg, self._clock.now_ns()))
        if not self._wake_pending:
            self._wake_pending = True
            try:
                self._loop.call_soon_threadsafe(self._drain)
            except RuntimeError:
                pass  # the event loop is closed: the process is shutting down

    def _drain(self) -> None:
        """Loop: deliver everything in the inbox (flag first: a message appended meanwhile
        either is drained here or schedules another drain)."""
        self._wake_pending = False
        inbox = self._inbox
        while inbox:
            self._deliver(*inbox.popleft())

    def _deliver(self, msg: M, arrived_ns: int) -> None:
        raise NotImplementedError

    def _wake_closed(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        """Undeclare (idempotent); waiting consumers are woken (iteration ends)."""
        if self._closed:
            return
        self._closed = True
        if self._tap is not None:
            self._tap.close()
        zsub, self._zsub = self._zsub, None
        if zsub is not None:
            try:
                zsub.undeclare()
            except zenoh.ZError as e:
                log.debug("undeclare subscriber %s: %s", self.key, e)
        _call_on_loop(self._loop, self._wake_closed)


def _call_on_loop(loop: asyncio.AbstractEventLoop, fn: Callable[[], None]) -> None:
    """Run ``fn`` on ``loop``: now if we are on it, else scheduled; nothing if it is closed."""
    try:
        running = asyncio.get_running_loop()
    except RuntimeError:
        running = None
    if running is loop:
        fn()
    elif not loop.is_closed():
        try:
            loop.call_soon_threadsafe(fn)
        except RuntimeError:
            pass


class Subscription(_Receiver[M]):
    """An async iterator over the messages of one key: bounded, oldest dropped (``drops``).
    ``arrived_ns``: service time at which the last message taken had left Zenoh's callback.

    ``async for msg in sub`` ends when the bus closes; ``await sub.recv()`` raises
    :class:`BusClosed` then.
    """

    def __init__(
        self,
        key: str,
        schema: type[M],
        loop: asyncio.AbstractEventLoop,
        clock: Clock,
        maxsize: int,
    ) -> None:
        if maxsize < 1:
            raise ValueError(f"subscription {key}: maxsize must be >= 1, got {maxsize}")
        super().__init__(key, schema, loop, clock)
        self.maxsize = maxsize
        self.drops = 0
        self.arrived_ns: int | None = None
        self._queue: collections.deque[tuple[M, int]] = collections.deque(maxlen=maxsize)
        self._waiters: list[asyncio.Future[None]] = []  # one per waiting recv()

    def _deliver(self, msg: M, arrived_ns: int) -> None:
        if self._closed:
            return
        if len(self._queue) == self.maxsize:
            self.drops += 1
        self._queue.append((msg, arrived_ns))
        self.received += 1
        self._wake()

    def _wake(self) -> None:
        waiters, self._waiters = self._waiters, []
        for w in waiters:
            if not w.done():
                w.set_result(None)

    _wake_closed = _wake

    def pending(self) -> int:
        """Messages waiting in the queue."""
        return len(self._queue)

    def get_nowait(self) -> M | None:
        """The oldest waiting message, or None."""
        return self._pop() if self._queue else None

    def _pop(self) -> M:
        msg, self.arrived_ns = self._queue.popleft()
        return msg

    async def recv(self) -> M:
        """The next message (oldest first); :class:`BusClosed` once the bus is closed."""
        while not self._queue:
            if self._closed:
                raise BusClosed(f"subscription {self.key} is closed")
            # a future of its own (no shield: one loop iteration less per message), so that
            # a cancelled recv() cancels no other
            fut = self._loop.create_future()
            self._waiters.append(fut)
            try:
                await fut
            except BaseException:
                if fut in self._waiters:  # not taken by _wake
                    self._waiters.remove(fut)
                raise
        return self._pop()

    def __aiter__(self) -> Subscription[M]:
        return self

    async def __anext__(self) -> M:
        try:
            return await self.recv()
        except BusClosed:
            raise StopAsyncIteration from None


class Latest(_Receiver[M]):
    """The latest message of one key: ``get()``, ``received_ns`` (service clock at arrival) and
    ``await wait_new(timeout_s)`` for the next one."""

    def __init__(
        self, key: str, schema: type[M], loop: asyncio.AbstractEventLoop, clock: Clock
    ) -> None:
        super().__init__(key, schema, loop, clock)
        self.received_ns: int | None = None
        self._msg: M | None = None
        self._waiters: list[asyncio.Future[None]] = []

    def get(self) -> M | None:
        """The newest message so far, or None."""
        return self._msg

    def age_ns(self) -> int | None:
        """Service time since the newest message arrived [ns], or None if none has."""
        return None if self.received_ns is None else self._clock.now_ns() - self.received_ns

    def _deliver(self, msg: M, arrived_ns: int) -> None:
        if self._closed:
            return
        self._msg = msg
        self.received_ns = arrived_ns
        self.received += 1
        self._wake_closed()

    def _wake_closed(self) -> None:
        waiters, self._waiters = self._waiters, []
        for w in waiters:
            if not w.done():
                w.set_result(None)

    async def wait_new(self, timeout_s: float) -> M | None:
        """The next message to arrive after this call, or None after ``timeout_s`` of service
        time (or when the bus closes)."""
        if self._closed:
            return None
        seen = self.received
        fut = self._loop.create_future()
        self._waiters.append(fut)
        try:
            await asyncio.wait_for(asyncio.shield(fut), timeout_s / self._clock.speed)
        except TimeoutError:
            return None
        finally:
            if fut in self._waiters:
                self._waiters.remove(fut)
        return self._msg if self.received > seen else None
