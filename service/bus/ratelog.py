"""Logging without flooding: the first occurrence per key, then at most once per interval."""

from __future__ import annotations

import logging
import threading
import time


class RateLimitedLog:
    """Log a warning per key the first time, then at most once per ``interval_s`` (real time),
    saying how many were suppressed in between. Thread-safe: Zenoh callbacks call it."""

    def __init__(self, logger: logging.Logger, interval_s: float = 5.0) -> None:
        self._logger = logger
        self._interval_s = interval_s
        self._lock = threading.Lock()
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def warning(self, key: str, msg: str) -> bool:
        """Log ``msg`` for ``key`` unless one was logged less than the interval ago."""
        now = time.monotonic()
        with self._lock:
            last = self._last.get(key)
            if last is not None and now - last < self._interval_s:
                self._suppressed[key] = self._suppressed.get(key, 0) + 1
                return False
            self._last[key] = now
            n = self._suppressed.pop(key, 0)
        extra = f" ({n} more since the last report)" if n else ""
        self._logger.warning("%s%s", msg, extra)
        return True

    def reset(self) -> None:
        """Forget what was logged (the next warning of every key is logged)."""
        with self._lock:
            self._last.clear()
            self._suppressed.clear()
