"""The Zenoh bus in asyncio: one session per process, typed publishers, subscriptions,
latest-value readers, queryables, queries, liveliness tokens and their watchers (see
``session.Bus``); ``MemoryBus`` is the same Bus over ``memory.MemorySession``, an in-process
transport."""

from service.bus.errors import BusClosed, BusConfigError, QueryError
from service.bus.health import Health
from service.bus.memory import MemoryNetwork
from service.bus.publisher import Publisher
from service.bus.query import Served
from service.bus.session import Bus, MemoryBus
from service.bus.subscription import Latest, Subscription

__all__ = [
    "Bus",
    "BusClosed",
    "BusConfigError",
    "Health",
    "Latest",
    "MemoryBus",
    "MemoryNetwork",
    "Publisher",
    "QueryError",
    "Served",
    "Subscription",
]
