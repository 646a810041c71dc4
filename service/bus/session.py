"""The Bus: one Zenoh session per process and the typed entities declared on it.

Keys are relative to ``cableplug/{robot}/``. Every entity is remembered and undeclared at
:meth:`Bus.close`, which then closes the session (Zenoh's callback threads are non-daemon and
would hang the exit otherwise); ``with Bus.open(...) as bus:`` closes on exceptions too.
Timeouts are service-clock seconds.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any, TypeVar

import zenoh

from schemas.base import Message
from service.bus.allocator import keep_large_blocks
from service.bus.config import BusConfig
from service.bus.errors import BusClosed, BusConfigError
from service.bus.health import Health
from service.bus.memory import MemoryNetwork, MemorySession
from service.bus.publisher import ENCODING, Publisher, RawPublisher
from service.bus.query import Handler, Served, ask
from service.bus.subscription import Latest, Subscription
from service.bus.tap import Tap, TapFn, Taps
from service.bus.zenoh_config import zenoh_config
from service.clock import Clock, MonotonicClock

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)

log = logging.getLogger("cableplug.bus")


class Bus:
    """Typed pub/sub, latest-value readers, queries and liveliness over one Zenoh session."""

    def __init__(self, session: zenoh.Session, robot: str, clock: Clock) -> None:
        self.session = session
        self.robot = robot
        self.clock = clock
        self.prefix = f"cableplug/{robot}"
        self._entities: list[Any] = []
        self._tokens: list[zenoh.LivelinessToken] = []
        self.taps = Taps()  # in-process listeners of this bus's publishers (service.bus.tap)
        self._closed = False

    @classmethod
    def open(
        cls, config: BusConfig | None = None, robot: str = "jaco", clock: Clock | None = None
    ) -> Bus:
        """Open the session from ``[bus]`` (defaults: peer, multicast scouting off);
        ``backend = "memory"`` gives a :class:`MemoryBus` (below) instead."""
        config = config or BusConfig()
        if config.backend == "memory":
            return MemoryBus.open(config, robot, clock)
        conf = zenoh_config(config)
        keep_large_blocks()  # a payload-sized buffer per message: from the heap, not mmap
        try:
            session = zenoh.open(conf)
        except zenoh.ZError as e:
            raise BusConfigError(
                f"bus: cannot open the Zenoh session (mode {conf.get_json('mode')}, listen "
                f"{conf.get_json('listen/endpoints')}, connect "
                f"{conf.get_json('connect/endpoints')}): {e}"
            ) from None
        log.debug("bus open: zid %s, robot %s", session.zid(), robot)
        return cls(session, robot, clock or MonotonicClock())

    # -- keys ---------------------------------------------------------------------------------

    def key(self, relative: str) -> str:
        """The full key of ``relative`` (ValueError naming it when it is not a valid key)."""
        if not isinstance(relative, str) or not relative or relative.startswith("/"):
            raise ValueError(f"expected a relative key like 'arm/state', got {relative!r}")
        full = f"{self.prefix}/{relative}"
        try:
            zenoh.KeyExpr(full)
        except zenoh.ZError as e:
            raise ValueError(f"{relative!r} is not a valid key: {e}") from None
        return full

    def _check_open(self) -> None:
        if self._closed:
            raise BusClosed("the bus is closed")

    @staticmethod
    def _loop() -> asyncio.AbstractEventLoop:
        try:
            return asyncio.get_running_loop()
        except RuntimeError:
            raise RuntimeError(
                "subscribe/latest/queryable must be called from a coroutine (the bus hands "
                "messages to the running event loop)"
            ) from None

    # -- entities -----------------------------------------------------------------------------

    def publisher(
        self, key: str, schema: type[M], *, block: bool = False, on_demand: bool = False
    ) -> Publisher[M]:
        """A publisher of ``schema`` on ``key`` (DROP + express; ``block`` for BLOCK;
        ``on_demand``: through Zenoh only to other sessions that subscribe, see Publisher)."""
        self._check_open()
        full = self.key(key)
        zpub = self._zpub(full, block, on_demand)
        pub = Publisher(zpub, full, schema, block, self.taps, on_demand)
        self._entities.append(pub)
        return pub

    def raw_publisher(self, key: str, *, block: bool = True) -> RawPublisher:
        """A publisher of bytes that are already encoded messages (``replay``): BLOCK unless
        ``block`` is False; this bus's taps see them as they see a Publisher's."""
        self._check_open()
        full = self.key(key)
        pub = RawPublisher(self._zpub(full, block, False), full, self.taps)
        self._entities.append(pub)
        return pub

    def _zpub(self, full: str, block: bool, on_demand: bool) -> zenoh.Publisher:
        return self.session.declare_publisher(
            full,
            encoding=ENCODING,
            congestion_control=(
                zenoh.CongestionControl.BLOCK if block else zenoh.CongestionControl.DROP
            ),
            express=True,
            allowed_destination=zenoh.Locality.REMOTE if on_demand else zenoh.Locality.ANY,
        )

    def tap(self, key: str, fn: TapFn) -> Tap:
        """``fn(full_key, data)`` for every message this bus's publishers put on ``key`` (a
        relative key expression), in the publishing thread; ``tap.close()`` or :meth:`close`
        ends it (see :mod:`service.bus.tap`)."""
        self._check_open()
        return self.taps.add(self.key(key), fn)

    def subscribe(self, key: str, schema: type[M], maxsize: int = 16) -> Subscription[M]:
        """An async iterator over ``key``'s messages, keeping the newest ``maxsize``."""
        self._check_open()
        sub = Subscription(self.key(key), schema, self._loop(), self.clock, maxsize)
        sub._attach(self.session.declare_subscriber(sub.key, sub.on_sample), self._local(sub))
        self._entities.append(sub)
        return sub

    def latest(self, key: str, schema: type[M]) -> Latest[M]:
        """A latest-value reader of ``key``."""
        self._check_open()
        reader = Latest(self.key(key), schema, self._loop(), self.clock)
        reader._attach(
            self.session.declare_subscriber(reader.key, reader.on_sample), self._local(reader)
        )
        self._entities.append(reader)
        return reader

    def _local(self, receiver: Subscription[Any] | Latest[Any]) -> Tap:
        """The receiver's tap for this bus's on-demand publishers (Zenoh does not bring it
        their messages: they go only to other sessions)."""
        return self.taps.add(
            receiver.key, lambda _key, data: receiver.on_payload(data), local_only=True
        )

    def queryable(self, key: str, schema: type[M], handler: Handler) -> Served[M]:
        """Serve queries on ``key``: ``await handler(request | None) -> Message``."""
        self._check_open()
        if not callable(handler):
            raise TypeError(f"queryable {key}: handler must be an async callable")
        served = Served(self.key(key), schema, handler, self._loop())
        served._zq = self.session.declare_queryable(served.key, served.on_query)
        self._entities.append(served)
        return served

    async def query(
        self, key: str, request: Message | None, reply_schema: type[R], timeout_s: float = 10.0
    ) -> R:
        """The reply to ``request`` on ``key``; :class:`QueryError` with the reason if none."""
        self._check_open()
        if not timeout_s > 0:
            raise ValueError(f"query {key}: timeout_s must be > 0, got {timeout_s!r}")
        return await ask(
            self.session, self.key(key), request, reply_schema, timeout_s, self.clock.speed
        )

    def liveliness(self, node: str) -> zenoh.LivelinessToken:
        """Declare ``health/{node}`` alive until :meth:`close` (or ``token.undeclare()``)."""
        self._check_open()
        token = self.session.liveliness().declare_token(self.key(f"health/{node}"))
        self._tokens.append(token)
        return token

    def health(self, node: str = "*") -> Health:
        """Which nodes' ``health/{node}`` tokens are alive (any process), and their loss."""
        self._check_open()
        watch = Health(
            self.key(f"health/{node}"), f"{self.prefix}/health/", self._loop(), self.clock.speed
        )
        watch._attach(
            self.session.liveliness().declare_subscriber(watch.key, watch.on_sample, history=True)
        )
        self._entities.append(watch)
        return watch

    # -- shutdown -----------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Undeclare everything, then close the session. Idempotent; never raises."""
        if self._closed:
            return
        self._closed = True
        for entity in reversed(self._entities):
            try:
                entity.close()
            except Exception as e:  # keep closing the rest
                log.warning("bus close: %s: %s", getattr(entity, "key", entity), e)
        for token in self._tokens:
            try:
                token.undeclare()
            except zenoh.ZError as e:
                log.debug("undeclare token: %s", e)
        self._entities.clear()
        self._tokens.clear()
        self.taps.close()
        try:
            self.session.close()
        except zenoh.ZError as e:
            log.warning("bus close: session: %s", e)

    def __enter__(self) -> Bus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    async def __aenter__(self) -> Bus:
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()


class MemoryBus(Bus):
    """A :class:`Bus` over a :class:`MemorySession` (everything else is the Bus's own code)."""

    @classmethod
    def open(
        cls,
        config: Any = None,
        robot: str = "jaco",
        clock: Clock | None = None,
        network: MemoryNetwork | None = None,
    ) -> MemoryBus:
        """A memory bus on ``network`` (the process's shared one by default); ``config`` is
        accepted for the Bus's signature and ignored (there is nothing to configure)."""
        return cls(MemorySession(network), robot, clock or MonotonicClock())  # type: ignore[arg-type]
