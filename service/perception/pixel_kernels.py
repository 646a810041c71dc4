"""The cable's pixels of a box in one pass (numba, ``cache=True``, ``nogil=True``).

:func:`cable_pieces` does what ``cable_pixels`` describes up to the pieces: the dark pixels with
a depth in range, less those behind a dark neighbour by more than the jump (the depth-edge cut),
and the 8-connected pieces of the cut pixels and the dark pixels without a return (labels and
OpenCV's statistics layout). The same rule as the OpenCV sequence it replaces (range test,
masked copy, 3x3 erosion, difference, comparison, labelling: a dozen passes over the whole box
and their temporaries); here only the box's dark pixels (``cv2.findNonZero``) are visited,
and the comparisons are made in float32 as OpenCV makes them on a float32 image.
"""

from __future__ import annotations

import numba
import numpy as np

NONE, LINK, CUT, BEHIND = 0, 1, 2, 3  # a pixel's state: not dark; dark without range; cut; cut


@numba.njit(cache=True, nogil=True)
def _states(z, rr, cc, lo, hi, jump, state) -> int:
    """Set ``state`` (uint8, zero on entry) at the dark pixels (rr, cc); returns how many are
    CUT."""
    h, w = state.shape
    n = len(rr)
    for i in range(n):
        zi = z[rr[i], cc[i]]
        state[rr[i], cc[i]] = CUT if zi >= lo and zi <= hi else LINK  # NaN: not in range
    n_cut = 0
    for i in range(n):
        r, c = rr[i], cc[i]
        if state[r, c] == LINK:
            continue
        step = z[r, c]  # the 3x3 minimum over the (first) cut pixels, itself included
        for r2 in range(max(r - 1, 0), min(r + 2, h)):
            for c2 in range(max(c - 1, 0), min(c + 2, w)):
                s2 = state[r2, c2]
                if (s2 == CUT or s2 == BEHIND) and z[r2, c2] < step:
                    step = z[r2, c2]
        if np.float32(z[r, c] - step) > jump:
            state[r, c] = BEHIND
        else:
            n_cut += 1
    return n_cut


@numba.njit(cache=True, nogil=True)
def cable_pieces(uv, z, lo_m: float, hi_m: float, jump_m: float, labels):
    """(uu, vv, stats) of a box: ``uv`` (n, 2) int32 the dark pixels (the candidates), (u, v) in
    row-major order (``cv2.findNonZero``'s), ``z`` float32
    depth [m] (NaN or out of [lo_m, hi_m]: no return), ``labels`` int32 output of the same
    shape. uu, vv (int32): the cut pixels (dark, in range, not more than ``jump_m`` behind a cut
    8-neighbour) in row-major order; labels: the 8-connected pieces of the cut pixels and the
    dark pixels without a return, 1.. in row-major order of their first pixel, 0 elsewhere;
    stats (n + 1, 5) int32: x, y, width, height, area per label (OpenCV's layout; row 0 the
    background, its area 0)."""
    h, w = labels.shape
    rr, cc = uv[:, 1].astype(np.int64), uv[:, 0].astype(np.int64)
    state = np.zeros((h, w), np.uint8)
    n_cut = _states(z, rr, cc, np.float32(lo_m), np.float32(hi_m), np.float32(jump_m), state)
    uu = np.empty(n_cut, np.int32)
    vv = np.empty(n_cut, np.int32)
    labels[:, :] = 0
    k = 0
    for i in range(len(rr)):
        if state[rr[i], cc[i]] == CUT:
            uu[k], vv[k] = cc[i], rr[i]
            k += 1
    stats = np.zeros((len(rr) + 1, 5), np.int32)
    stack = np.empty(max(len(rr), 1), np.int64)
    n = 0
    for i in range(len(rr)):
        r0, c0 = rr[i], cc[i]
        if state[r0, c0] == BEHIND or labels[r0, c0] != 0:
            continue
        n += 1
        labels[r0, c0] = n
        stack[0] = r0 * w + c0
        top, area = 1, 0
        rmin, rmax, cmin, cmax = r0, r0, c0, c0
        while top > 0:
            top -= 1
            q = stack[top]
            r, c = q // w, q % w
            area += 1
            rmin, rmax = min(rmin, r), max(rmax, r)
            cmin, cmax = min(cmin, c), max(cmax, c)
            for r2 in range(max(r - 1, 0), min(r + 2, h)):
                for c2 in range(max(c - 1, 0), min(c + 2, w)):
                    s2 = state[r2, c2]
                    if (s2 == CUT or s2 == LINK) and labels[r2, c2] == 0:
                        labels[r2, c2] = n
                        stack[top] = r2 * w + c2
                        top += 1
        stats[n, 0], stats[n, 1] = cmin, rmin
        stats[n, 2], stats[n, 3] = cmax - cmin + 1, rmax - rmin + 1
        stats[n, 4] = area
    return uu, vv, stats[: n + 1].copy()


def warm_up() -> None:
    """Compile (or load from the cache) for the layouts the cable stage passes: the depth box
    as a strided view of the frame's float32 depth, or a contiguous copy."""
    uv = np.array([[1, 2], [2, 2], [1, 3]], np.int32)
    z = np.full((6, 8), 0.5, np.float32)
    labels = np.zeros((6, 6), np.int32)
    cable_pieces(uv, z[:, :6], 0.1, 2.0, 0.015, labels)
    cable_pieces(uv, np.ascontiguousarray(z[:, :6]), 0.1, 2.0, 0.015, labels)
