"""Per-thread scratch arrays for the per-frame image work, kept mapped between frames.

Why: a wrist frame's box arrays (float32 and int32, 0.1-1.2 MB) are above glibc's mmap
threshold, so every fresh OpenCV or numpy output of that size was mapped from the kernel and
zero-filled page by page on its first touch, and unmapped again when freed: at 640x480 that was
~0.8 ms of the cable stage's ~3.9 ms (``cable_pixels`` alone 1.45 -> 0.66 ms with those
allocations served from memory already mapped). OpenCV writes into a ``dst`` it is given when
the size and type match, so the stage's large temporaries come from here.

Contract: ``scratch(name, shape, dtype)`` returns the calling thread's ``name`` buffer as a
C-contiguous array of that shape (uninitialised contents); the next call with the same name on
the same thread overwrites it. Nothing taken from here may outlive the frame it was taken for:
what a stage returns is copied out (fancy indexing, ``astype``) before it returns.
"""

from __future__ import annotations

import math
import threading

import numpy as np

_local = threading.local()
_ALIGN = 64  # bytes; SIMD loads in OpenCV prefer aligned rows


def scratch(name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
    """This thread's buffer ``name`` as an uninitialised C-contiguous array (grows as needed)."""
    dt = np.dtype(dtype)
    nbytes = math.prod(shape) * dt.itemsize
    bufs = _local.__dict__.setdefault("bufs", {})
    raw = bufs.get(name)
    if raw is None or raw.nbytes < nbytes + _ALIGN:
        raw = np.empty(nbytes + _ALIGN, np.uint8)
        bufs[name] = raw
    start = -raw.ctypes.data % _ALIGN
    return raw[start : start + nbytes].view(dt).reshape(shape)


def scratch_bytes() -> int:
    """Bytes this thread's scratch buffers hold (for tests and diagnostics)."""
    return sum(b.nbytes for b in _local.__dict__.get("bufs", {}).values())
