"""Large buffers kept by the C allocator, so that camera frames do not cost page faults.

Recording camera frames moves a few MB per frame through fresh buffers at 30 Hz (the encoded
frame, Zenoh's copy, the subscriber's bytes, the file writer's chunk). glibc's malloc serves
such sizes with ``mmap`` or trims them back to the kernel when freed, so every frame's buffers
are new pages: the kernel faults in and zeroes each 4 KiB page again, a cost of the same order
as the copies themselves. :func:`keep_freed_buffers` raises the two thresholds (process-wide,
once) so that freed frame-sized buffers stay in the heap and are reused: the process keeps up
to ``trim_mb`` of freed memory per allocator arena instead of returning it at once.

Only glibc has ``mallopt``; elsewhere this does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import threading
from typing import Any

log = logging.getLogger("cableplug.record")

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_MMAP_MAX_MB = 32  # glibc refuses a larger mmap threshold (half its heap size on 64-bit)

_lock = threading.Lock()
_done = False


def keep_freed_buffers(mmap_mb: int = _MMAP_MAX_MB, trim_mb: int = 128) -> bool:
    """Serve allocations below ``mmap_mb`` from the heap and keep up to ``trim_mb`` freed at
    its top. True when applied (now or before), False where the C library has no mallopt."""
    global _done
    with _lock:
        if _done:
            return True
        mallopt = _mallopt()
        if mallopt is None:
            return False
        mmap_b = min(mmap_mb, _MMAP_MAX_MB) << 20
        _done = mallopt(_M_MMAP_THRESHOLD, mmap_b) == 1 == mallopt(_M_TRIM_THRESHOLD, trim_mb << 20)
        if not _done:
            log.debug("record: mallopt refused the buffer thresholds")
        return _done


def _mallopt() -> Any:
    name = ctypes.util.find_library("c")
    try:
        fn = ctypes.CDLL(name).mallopt if name else None
    except (OSError, AttributeError):
        return None
    if fn is not None:
        fn.argtypes, fn.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return fn
