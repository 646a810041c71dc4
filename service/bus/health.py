"""Liveliness watched: which nodes hold a ``health/{node}`` token, and when one is lost.

A token disappears when its node undeclares it, when its bus closes, or (Zenoh) when its
process dies and the session's lease runs out. The Zenoh callback (a Zenoh thread) hands each
change to the event loop; ``alive`` is the set of nodes seen alive, ``lost`` counts losses, and
``await wait_lost(node, timeout_s)`` returns when that node's token is gone (timeouts in
service-clock seconds, as everywhere on the bus).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any

import zenoh

log = logging.getLogger("cableplug.bus")


class Health:
    """The live ``health/*`` tokens matching one key expression (see module docstring)."""

    def __init__(
        self, key: str, prefix: str, loop: asyncio.AbstractEventLoop, speed: float = 1.0
    ) -> None:
        self.key = key
        self._speed = speed
        self.alive: set[str] = set()
        self.lost = 0
        self._prefix = prefix
        self._loop = loop
        self._changed = asyncio.Event()
        self._sub: Any = None
        # called with the node's name in the Zenoh thread when the token of a node seen alive
        # goes, before the event loop hears of it (a stop that must not wait for the loop: the
        # loop's handling of the same loss follows); each must be thread-safe
        self.on_lost_now: list[Callable[[str], None]] = []

    def _attach(self, sub: Any) -> None:
        self._sub = sub

    def on_sample(self, sample: Any) -> None:
        """Zenoh thread: a token appeared (PUT) or was lost (DELETE)."""
        try:
            node = str(sample.key_expr).removeprefix(self._prefix)
            put = sample.kind == zenoh.SampleKind.PUT
            if not put and node in self.alive:  # a loss the loop will handle too
                self._lost_now(node)
            self._loop.call_soon_threadsafe(self._change, node, put)
        except RuntimeError:
            pass  # the loop is closed
        except Exception:
            log.exception("health %s: unexpected error in the Zenoh callback", self.key)

    def _lost_now(self, node: str) -> None:
        for hook in self.on_lost_now:
            try:
                hook(node)
            except Exception:
                log.exception("health %s: a loss hook failed for %s", self.key, node)

    def _change(self, node: str, put: bool) -> None:
        if put:
            self.alive.add(node)
        elif node in self.alive:
            self.alive.discard(node)
            self.lost += 1
        self._changed.set()

    async def wait_lost(self, node: str, timeout_s: float) -> bool:
        """True once ``node`` is not alive (at once if it is not), False after ``timeout_s``
        of service time."""
        try:
            async with asyncio.timeout(timeout_s / self._speed):
                while node in self.alive:
                    self._changed.clear()
                    await self._changed.wait()
        except TimeoutError:
            return False
        return True

    async def wait_alive(self, node: str, timeout_s: float) -> bool:
        """True once ``node`` is alive, False after ``timeout_s`` of service time."""
        try:
            async with asyncio.timeout(timeout_s / self._speed):
                while node not in self.alive:
                    self._changed.clear()
                    await self._changed.wait()
        except TimeoutError:
            return False
        return True

    def close(self) -> None:
        """Undeclare (idempotent)."""
        sub, self._sub = self._sub, None
        if sub is not None:
            try:
                sub.undeclare()
            except zenoh.ZError as e:
                log.debug("undeclare liveliness subscriber %s: %s", self.key, e)
