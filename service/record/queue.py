"""A queue bounded by bytes between the bus's threads and the writer thread.

``put`` never blocks: a message that does not fit is refused (the caller counts it), so a slow
disk costs recorded messages, never time on the bus's or the event loop's threads.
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

    def put(self, item: Any, size: int) -> bool:
        """Queue ``item``; False (nothing queued) when it does not fit or the queue is closed."""
        with self._cond:
            if self._closed or self.bytes + size > self.max_bytes:
                return False
            self._items.append((item, size))
            self.bytes += size
            self._cond.notify()
        return True

    def get(self, timeout_s: float) -> Any | None:
        """The oldest item, waiting up to ``timeout_s``; None on timeout or when closed and
        empty."""
        with self._cond:
            if not self._items and not self._closed:
                self._cond.wait(timeout_s)
            if not self._items:
                return None
            item, size = self._items.popleft()
            self.bytes -= size
            return item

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
