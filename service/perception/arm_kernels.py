"""The self-filter's per-pixel tests in one compiled pass each (numba, ``cache=True``,
``nogil=True``), for ``self_filter.outside_capsules`` and ``self_filter.behind_the_jaws``.

Both deproject the pixels they test, (u, v, z) -> z ((u - cx) / fx, (v - cy) / fy, 1) in the
camera's frame, then to world by ``T_world_camera``; one visit per pixel of the image instead
of a dozen whole-image numpy passes (masks, ``np.nonzero``, gathers, an (N, M, 3) broadcast
against the capsules). A pixel has a return when its depth is finite and positive.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _world(u: int, v: int, z: float, fx, fy, cx, cy, T):
    x = (u - cx) * z / fx
    y = (v - cy) * z / fy
    return (
        T[0, 0] * x + T[0, 1] * y + T[0, 2] * z + T[0, 3],
        T[1, 0] * x + T[1, 1] * y + T[1, 2] * z + T[1, 3],
        T[2, 0] * x + T[2, 1] * y + T[2, 2] * z + T[2, 3],
    )


@numba.njit(cache=True, nogil=True)
def outside_capsules(mask, depth, test, fx, fy, cx, cy, T, p0, p1, radius, out) -> None:
    """Set ``out`` (bool (H, W)) at the pixels of ``mask`` (and ``test``, unless it is empty)
    with a return whose point lies farther than ``radius[m]`` from every segment p0[m]-p1[m]."""
    h, w = mask.shape
    use_test = test.shape[0] > 0
    n = len(radius)
    d = p1 - p0
    dd = np.empty(n)
    for m in range(n):
        dd[m] = max(d[m, 0] * d[m, 0] + d[m, 1] * d[m, 1] + d[m, 2] * d[m, 2], 1e-12)
    for v in range(h):
        for u in range(w):
            if not mask[v, u] or (use_test and not test[v, u]):
                continue
            z = np.float64(depth[v, u])
            if not (z > 0.0 and np.isfinite(z)):
                continue
            px, py, pz = _world(u, v, z, fx, fy, cx, cy, T)
            inside = False
            for m in range(n):
                qx, qy, qz = px - p0[m, 0], py - p0[m, 1], pz - p0[m, 2]
                t = (qx * d[m, 0] + qy * d[m, 1] + qz * d[m, 2]) / dd[m]
                t = min(max(t, 0.0), 1.0)
                gx = px - (p0[m, 0] + t * d[m, 0])
                gy = py - (p0[m, 1] + t * d[m, 1])
                gz = pz - (p0[m, 2] + t * d[m, 2])
                if gx * gx + gy * gy + gz * gz <= radius[m] * radius[m]:
                    inside = True
                    break
            if not inside:
                out[v, u] = True


@numba.njit(cache=True, nogil=True)
def off_the_slab(dark, depth, fx, fy, cx, cy, T, origin, axis, lo: float, hi: float, out) -> None:
    """Set ``out`` (bool (H, W)) at the ``dark`` pixels without a return and at those whose
    point's distance along the unit ``axis`` from ``origin`` is outside [lo, hi]."""
    h, w = dark.shape
    for v in range(h):
        for u in range(w):
            if not dark[v, u]:
                continue
            z = np.float64(depth[v, u])
            if not (z > 0.0 and np.isfinite(z)):
                out[v, u] = True
                continue
            px, py, pz = _world(u, v, z, fx, fy, cx, cy, T)
            s = (px - origin[0]) * axis[0] + (py - origin[1]) * axis[1] + (pz - origin[2]) * axis[2]
            if s < lo or s > hi:
                out[v, u] = True


def warm_up() -> None:
    """Compile (or load from the cache) for the cameras' float32 depth images (a float64 one
    compiles, once, when first seen)."""
    mask = np.ones((4, 5), bool)
    T = np.eye(4)
    p0, p1, r = np.zeros((2, 3)), np.ones((2, 3)), np.full(2, 0.1)
    out = np.zeros((4, 5), bool)
    depth = np.ones((4, 5), np.float32)
    outside_capsules(mask, depth, mask, 500.0, 500.0, 2.0, 2.0, T, p0, p1, r, out)
    off_the_slab(mask, depth, 500.0, 500.0, 2.0, 2.0, T, np.zeros(3), np.ones(3), 0.0, 1.0, out)
