"""The Zenoh bus in asyncio: one session per process, typed publishers, subscriptions,
latest-value readers, queryables, queries and liveliness tokens (see ``session.Bus``)."""

from service.bus.errors import BusClosed, BusConfigError, QueryError
from service.bus.publisher import Publisher
from service.bus.query import Served
from service.bus.session import Bus
from service.bus.subscription import Latest, Subscription

__all__ = [
    "Bus",
    "BusClosed",
    "BusConfigError",
    "Latest",
    "Publisher",
    "QueryError",
    "Served",
    "Subscription",
]
