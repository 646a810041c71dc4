"""Payload-sized buffers from the heap: glibc's allocator told to keep large blocks.

Every message the bus carries is a fresh buffer (the encoded bytes, Zenoh's copy into Python,
a decoded array's copy): a point cloud is 240 kB, a camera frame some MB. glibc serves a
block this large with its own ``mmap`` and gives it back with ``munmap`` when it is freed, and
the next one of the same size is mapped again (its dynamic threshold rises only above the size
freed), so every message pays a page fault per 4 kB page it touches: on a virtual machine
several times the cost of the copy itself. :func:`keep_large_blocks` raises the thresholds
once per process, so such blocks come from the heap and are reused. Elsewhere (musl, macOS) it
does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import threading

log = logging.getLogger("cableplug.bus")

MMAP_THRESHOLD_BYTES = 32 << 20
"""Blocks below this come from the heap: glibc's largest allowed value on 64-bit (a camera
frame of a few MB stays below)."""
TRIM_THRESHOLD_BYTES = 128 << 20
"""Free memory at the heap's top kept for reuse up to this much before it goes back."""

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_lock = threading.Lock()
_done: bool | None = None  # None: not tried yet


def keep_large_blocks() -> bool:
    """Raise glibc's mmap and trim thresholds (once per process); whether they are set."""
    global _done
    with _lock:
        if _done is None:
            _done = _set_thresholds()
        return _done


def _set_thresholds() -> bool:
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
        gnu = libc.gnu_get_libc_version  # glibc only: its mallopt takes these parameters
    except (OSError, AttributeError, TypeError):
        return False
    gnu.restype = ctypes.c_char_p
    ok = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(
        mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)
    )
    log.debug("glibc %s: large blocks from the heap: %s", gnu().decode(), ok)
    return ok
