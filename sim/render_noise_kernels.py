"""Numba kernels of the sensor noise (`sim.render_noise.apply_depth_noise`): one pass per image.

The whole-image steps of the noise model (flying pixels, Gaussian noise, disparity steps,
rounding, range, edge / random / dark / shiny dropouts) each cost a full-image temporary when
written as numpy or OpenCV calls (a dozen of them per frame); here they are fused into one loop
over the pixels that reads the ideal depth, the random windows and the colour once and writes
the result once. The random samples come from the caller (windows of `sim.render_noise`'s
banks), so the kernels themselves are deterministic. ``cache=True``: compiled once per machine;
``nogil``: the two cameras' worker threads run them in parallel.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")
def depth_noise(z, near, far, gauss, u_fly, u_edge, u_random, u_surface, edge, gray, params, out):
    """Write the noisy depth of ``z`` (N,) float32 into ``out`` (see `apply_depth_noise`).

    All images flat (N,): near / far float32 the 3x3 minimum / maximum of ``z`` (flying pixels);
    gauss float32 N(0, 1); u_* uint16 uniform draws; edge uint8 (non-zero = far side of an
    edge); gray uint8 (dark / shiny dropouts). params float64: sigma0, k, 1 / q (q the disparity
    step, 0 = off), quantum (0 = off), min depth, max depth, edge jump, flying probability, then
    the thresholds out of 65536 (0 = off) of the flying, edge, random, dark and shiny draws, and
    the dark and shiny grey levels. Branch-free in the pixel loop (selects, not jumps), so that
    the compiler can vectorise it.
    """
    sigma0, k, inv_q, quantum = params[0], params[1], params[2], params[3]
    z_min, z_max, jump, p_fly = params[4], params[5], params[6], params[7]
    t_fly, t_edge, t_random = np.uint16(params[8]), np.uint16(params[9]), np.uint16(params[10])
    t_dark, t_shiny = np.uint16(params[11]), np.uint16(params[12])
    dark_gray, shiny_gray = np.uint8(params[13]), np.uint8(params[14])
    use_q = inv_q > 0.0
    use_quantum = quantum > 0.0
    inv_quantum = 1.0 / quantum if use_quantum else 1.0
    mix_scale = 1.0 / (65536.0 * p_fly) if p_fly > 0.0 else 0.0
    for i in range(z.size):
        zc = np.float64(z[i])
        lo = np.float64(near[i])
        span = np.float64(far[i]) - lo
        fly = (lo > 0.0) & (span > jump + 0.05 * lo) & (u_fly[i] < t_fly)
        src = lo + (u_fly[i] * mix_scale) * span if fly else zc
        d = src + (sigma0 + k * src * src) * gauss[i]
        steps = np.rint(inv_q / d)  # whole disparity steps; 0 stays 0 (inf steps)
        d = (inv_q / steps if steps != 0.0 else 0.0) if use_q else d
        d = np.rint(d * inv_quantum) * quantum if use_quantum else d
        keep = (zc > 0.0) & (d >= z_min) & (d <= z_max)
        keep &= ~((edge[i] != 0) & (u_edge[i] < t_edge))
        keep &= u_random[i] >= t_random
        g, s = gray[i], u_surface[i]
        keep &= ~((g < dark_gray) & (s < t_dark)) & ~((g >= shiny_gray) & (s < t_shiny))
        out[i] = d if keep else 0.0


@numba.njit(cache=True, nogil=True)
def near_far(z, near, far):
    """``near`` / ``far`` (H, W) float32: the minimum / maximum of ``z`` over each pixel's 3x3
    neighbourhood (the border replicated, as OpenCV's erode / dilate with BORDER_REPLICATE);
    column extremes of three rows first, then along the row (loops the compiler vectorises)."""
    h, w = z.shape
    lo = np.empty(w + 2, dtype=z.dtype)
    hi = np.empty(w + 2, dtype=z.dtype)
    for v in range(h):
        a, b, c = z[max(v - 1, 0)], z[v], z[min(v + 1, h - 1)]
        for u in range(w):
            lo[u + 1] = min(min(a[u], b[u]), c[u])
            hi[u + 1] = max(max(a[u], b[u]), c[u])
        lo[0], hi[0], lo[w + 1], hi[w + 1] = lo[1], hi[1], lo[w], hi[w]
        for u in range(w):
            near[v, u] = min(min(lo[u], lo[u + 1]), lo[u + 2])
            far[v, u] = max(max(hi[u], hi[u + 1]), hi[u + 2])


@numba.njit(cache=True, nogil=True)
def far_side(z, jump, edge):
    """``edge`` (H, W) uint8: 255 where ``z`` (H, W) float32 is deeper than the nearest of its
    4-neighbours and itself (the border replicated, as OpenCV's cross erode with
    BORDER_REPLICATE) by more than ``jump`` (float32, as OpenCV compares a float32 image with a
    scalar), else 0. One pass instead of an erode, a subtraction and a comparison; the column
    minimum of three rows first, then the row's neighbours from a padded copy (loops the
    compiler vectorises)."""
    h, w = z.shape
    t = np.float32(jump)
    col = np.empty(w, dtype=z.dtype)
    row = np.empty(w + 2, dtype=z.dtype)
    for v in range(h):
        a, b, c = z[max(v - 1, 0)], z[v], z[min(v + 1, h - 1)]
        for u in range(w):
            col[u] = min(min(a[u], c[u]), b[u])
            row[u + 1] = b[u]
        row[0], row[w + 1] = b[0], b[w - 1]
        out = edge[v]
        for u in range(w):
            lo = min(min(row[u], row[u + 2]), col[u])
            out[u] = 255 if row[u + 1] - lo > t else 0
