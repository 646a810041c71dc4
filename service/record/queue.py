"""A queue bounded by bytes between the bus's threads and the writer thread.

``put`` never blocks: a message that does not fit is refused (the caller counts it), so a slow
disk costs recorded messages, never time on the bus's or the event loop's threads. A reader
takes one item (``get``: woken by each put) or everything waiting (``get_all``: woken only by
``close``, so a writer that drains every few milliseconds costs no wake-up per message).
"""

from __future__ import annotations

import collections
import threading
from typing import Any


class ByteQueue:
    """FIFO of (item, size) with at most ``max_bytes`` waiting."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self.bytes = 0
        self._items: collections.deque[tuple[Any, int]] = collections.deque()
        self._cond = threading.Condition()
        self._closed = False
        self._waiting = 0  # readers in get(), the only ones a put wakes

    def put(self, item: Any, size: int) -> bool:
        """Queue ``item``; False (nothing queued) when it does not fit or the queue is closed."""
        with self._cond:
            if self._closed or self.bytes + size > self.max_bytes:
                return False
            self._items.append((item, size))
            self.bytes += size
            if self._waiting:
                self._cond.notify()
        return True

    def get(self, timeout_s: float) -> Any | None:
        """The oldest item, waiting up to ``timeout_s``; None on timeout or when closed and
        empty."""
        with self._cond:
            if not self._items and not self._closed:
                self._waiting += 1
                try:
                    self._cond.wait(timeout_s)
                finally:
                    self._waiting -= 1
            if not self._items:
                return None
            item, size = self._items.popleft()
            self.bytes -= size
            return item

    def get_all(self, wait_s: float) -> list[Any]:
        """Everything waiting, oldest first, after waiting ``wait_s`` (less once closed: then
        at once); an empty list when nothing came."""
        with self._cond:
            if wait_s > 0 and not self._closed:
                self._cond.wait(wait_s)
            items = [item for item, _ in self._items]
            self._items.clear()
            self.bytes = 0
            return items

    def close(self) -> None:
        """No more puts; ``get`` drains what is left, then returns None."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed

    def __len__(self) -> int:
        return len(self._items)
