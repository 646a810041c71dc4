"""glibc told to serve payload-sized blocks from the heap: checked with glibc's own account of
its mmapped blocks (mallinfo2), not by timing."""

from __future__ import annotations

import ctypes
import ctypes.util

import pytest

from service.bus import allocator


class _MallInfo2(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_size_t)
        for name in (
            "arena",
            "ordblks",
            "smblks",
            "hblks",
            "hblkhd",
            "usmblks",
            "fsmblks",
            "uordblks",
            "fordblks",
            "keepcost",
        )
    ]


def _mmapped_bytes() -> int:
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    try:
        fn = libc.mallinfo2
    except AttributeError:
        pytest.skip("not glibc >= 2.33 (no mallinfo2)")
    fn.restype = _MallInfo2
    return fn().hblkhd


def test_blocks_of_a_camera_frame_come_from_the_heap_once_set() -> None:
    before = _mmapped_bytes()
    if not allocator.keep_large_blocks():
        pytest.skip("not glibc: the allocator's thresholds cannot be set")
    assert allocator.keep_large_blocks()  # once per process, then the same answer
    blocks = [bytearray(size) for size in (300_000, 2_000_000, 8_000_000)]
    assert _mmapped_bytes() <= before  # none of these is its own mapping
    del blocks
