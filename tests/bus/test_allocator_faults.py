"""Freed frame-sized buffers are reused, not faulted in again (the kernel's own count)."""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

_CHURN = """
import resource, sys
from service.bus.allocator import keep_large_blocks
if sys.argv[1] == "keep":
    assert keep_large_blocks() and keep_large_blocks()  # applied, and idempotent
n = 2_150_000  # a 640 x 480 RGB-D frame
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for i in range(50):  # as the file's chunk: grown frame by frame, written, freed
    chunk = bytearray()
    for _ in range(2):
        chunk += bytes([i % 256]) * n
    del chunk
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(mode: str) -> int:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for k in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES"):
        env.pop(k, None)
    out = subprocess.run(
        [sys.executable, "-c", _CHURN, mode], env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    return int(out.stdout)


@pytest.mark.skipif(
    not sys.platform.startswith("linux") or not ctypes.util.find_library("c"),
    reason="glibc's mallopt only",
)
def test_frame_sized_buffers_are_reused_instead_of_faulted_in_again() -> None:
    pages = 50 * 2 * 2_150_000 // 4096  # the frames' pages once
    default, kept = _faults("default"), _faults("keep")
    assert default > pages  # glibc's default: fresh pages, several times per chunk
    assert kept < pages // 10, (default, kept)
