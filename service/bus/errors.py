"""The bus's exceptions::

    Exception
    ├── QueryError(key, reason)   a query got no usable reply: timeout, error reply, bad payload
    ├── BusClosed                 the bus was closed (recv on a closed subscription, open entity)
    └── ValueError
        └── BusConfigError        the Zenoh configuration cannot be used (at open)

A malformed key is a ValueError naming the key, raised where the entity is declared.

Decoding errors of received payloads never reach a consumer: they are counted and logged.
"""

from __future__ import annotations


class QueryError(Exception):
    """A query to ``key`` failed; ``reason`` says how (no reply within the timeout, an error
    reply from the service, a reply that did not decode)."""

    def __init__(self, key: str, reason: str) -> None:
        super().__init__(f"query {key}: {reason}")
        self.key = key
        self.reason = reason


class BusClosed(RuntimeError):
    """The bus (or this entity) was closed."""


class BusConfigError(ValueError):
    """A Zenoh configuration that cannot be used: which setting and why."""
