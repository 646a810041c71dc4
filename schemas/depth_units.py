"""Depth in the sensor's integer units: half the bytes of float32 metres, losslessly.

RGB-D sensors measure depth as 16-bit integers of a fixed unit (a RealSense's depth scale,
1 mm by default; the simulator's ``quantum_m``); the driver protocol carries float32 metres.
When every pixel of a float32 depth image is exactly ``float32(k * unit)`` for an integer ``k``
in [0, 65535] (0 = no return), the image travels as the ``k`` (uint16) and the unit, and
:func:`units_to_depth` gives back the same float32 bits. :func:`depth_to_units` checks that,
pixel by pixel, in the same pass that converts: an image that is not exactly such (NaN, a
filtered or interpolated depth, a value beyond 65535 units) gives None and travels as float32.
The RealSense driver makes its metres with :func:`units_to_depth`, so its frames always qualify.
"""

from __future__ import annotations

import numba
import numpy as np

MAX_UNITS = 65535


@numba.njit(cache=True, nogil=True)
def _to_units(depth, inv_unit, unit, out):  # pragma: no cover - compiled
    # branch-free, so that the compiler vectorises it: a bad pixel clears ``ok``, the loop goes
    # on (a NaN fails both comparisons; its count written is never used)
    ok = True
    for i in range(depth.size):
        d = depth[i]
        k = np.rint(np.float64(d) * inv_unit)
        kept = min(max(k, 0.0), 65535.0)
        ok &= (kept == k) & (np.float32(kept * unit) == d)
        out[i] = np.uint16(kept) if kept == kept else np.uint16(0)
    return ok


@numba.njit(cache=True, nogil=True)
def _to_depth(units, unit, out):  # pragma: no cover - compiled
    for i in range(units.size):
        out[i] = np.float32(np.float64(units[i]) * unit)


def depth_to_units(depth_m: np.ndarray, unit_m: float) -> np.ndarray | None:
    """``depth_m`` (float32) as uint16 counts of ``unit_m``, or None when it is not exactly
    that (then it must travel as float32)."""
    if not unit_m > 0.0 or depth_m.dtype != np.float32:
        return None
    flat = np.ascontiguousarray(depth_m).reshape(-1)
    out = np.empty(flat.size, dtype=np.uint16)
    if not _to_units(flat, 1.0 / unit_m, float(unit_m), out):
        return None
    return out.reshape(depth_m.shape)


def units_to_depth(units: np.ndarray, unit_m: float) -> np.ndarray:
    """float32 metres of uint16 ``units`` of ``unit_m``: ``float32(k * unit_m)`` per pixel."""
    flat = np.ascontiguousarray(units).reshape(-1)
    out = np.empty(flat.size, dtype=np.float32)
    _to_depth(flat, float(unit_m), out)
    return out.reshape(units.shape)


def warm_up() -> None:
    """Compile both kernels (cached on disk) before the first frame needs them."""
    units = depth_to_units(np.zeros(4, dtype=np.float32), 0.001)
    assert units is not None
    units_to_depth(units, 0.001)
