"""The cable's pixels of a box in one pass each (numba, ``cache=True``, ``nogil=True``).

:func:`corridor_pixels` is the detector's side of it (``CableChoice.mask``): the pixels within
a corridor around the chosen skeleton's polyline, on the cable's side of its level in its best
channel, where the analysis image has local contrast (its mask grown by one cell). One visit per
pixel of the corridor instead of a polyline drawing, a comparison, a dilation, a nearest resize
and three masks over the box; :func:`path_segments` gives it the polyline's segments from the
skeleton.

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
SEEN = 16  # a state's flag: reached by a piece's flood fill (the labels image is only written)


@numba.njit(cache=True, nogil=True)
def _states(z, rr, cc, lo, hi, jump, state) -> int:
    """Set ``state`` (uint8, the box padded by one pixel, zero on entry: its index (r + 1, c + 1)
    is the box's pixel (r, c), so neighbours need no bounds test) at the dark pixels (rr, cc);
    returns how many are CUT."""
    n = len(rr)
    for i in range(n):
        zi = z[rr[i], cc[i]]
        state[rr[i] + 1, cc[i] + 1] = CUT if zi >= lo and zi <= hi else LINK  # NaN: not in range
    n_cut = 0
    for i in range(n):
        r, c = rr[i], cc[i]
        if state[r + 1, c + 1] == LINK:
            continue
        step = z[r, c]  # the 3x3 minimum over the (first) cut pixels, itself included
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                s2 = state[r + 1 + dr, c + 1 + dc]
                if s2 >= CUT and z[r + dr, c + dc] < step:
                    step = z[r + dr, c + dc]
        if np.float32(z[r, c] - step) > jump:
            state[r + 1, c + 1] = BEHIND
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
    state = np.zeros((h + 2, w + 2), np.uint8)
    n_cut = _states(z, rr, cc, np.float32(lo_m), np.float32(hi_m), np.float32(jump_m), state)
    uu = np.empty(n_cut, np.int32)
    vv = np.empty(n_cut, np.int32)
    labels[:, :] = 0
    k = 0
    for i in range(len(rr)):
        if state[rr[i] + 1, cc[i] + 1] == CUT:
            uu[k], vv[k] = cc[i], rr[i]
            k += 1
    stats = np.zeros((len(rr) + 1, 5), np.int32)
    stack_r = np.empty(max(len(rr), 1), np.int64)  # rows and columns apart: no division
    stack_c = np.empty(max(len(rr), 1), np.int64)
    n = 0
    for i in range(len(rr)):
        r0, c0 = rr[i], cc[i]
        if state[r0 + 1, c0 + 1] == BEHIND or state[r0 + 1, c0 + 1] & SEEN:
            continue
        n += 1
        state[r0 + 1, c0 + 1] |= SEEN
        stack_r[0], stack_c[0] = r0, c0
        top, area = 1, 0
        rmin, rmax, cmin, cmax = r0, r0, c0, c0
        while top > 0:
            top -= 1
            r, c = stack_r[top], stack_c[top]
            labels[r, c] = n
            area += 1
            rmin, rmax = min(rmin, r), max(rmax, r)
            cmin, cmax = min(cmin, c), max(cmax, c)
            for dr in range(-1, 2):
                for dc in range(-1, 2):
                    s2 = state[r + 1 + dr, c + 1 + dc]
                    if s2 == CUT or s2 == LINK:  # not yet SEEN
                        state[r + 1 + dr, c + 1 + dc] = s2 | SEEN
                        stack_r[top], stack_c[top] = r + dr, c + dc
                        top += 1
        stats[n, 0], stats[n, 1] = cmin, rmin
        stats[n, 2], stats[n, 3] = cmax - cmin + 1, rmax - rmin + 1
        stats[n, 4] = area
    return uu, vv, stats[: n + 1].copy()


@numba.njit(cache=True, nogil=True)
def path_segments(uv, breaks, step: int, u0: float, v0: float):
    """(m, 4) float64 segments (u_a, v_a, u_b, v_b) through every ``step``-th point and the last
    of each path of ``uv`` (N, 2) float64 (paths from ``breaks[:-1]`` to ``breaks[1:]``), less
    (u0, v0) and rounded (half to even); a path of one vertex gives a segment of length 0."""
    total = 0
    for b in range(len(breaks) - 1):
        total += (breaks[b + 1] - breaks[b]) // step + 2
    seg = np.empty((total, 4))
    m = 0
    for b in range(len(breaks) - 1):
        o, e = breaks[b], breaks[b + 1]
        if e <= o:
            continue
        pu, pv = np.rint(uv[o, 0] - u0), np.rint(uv[o, 1] - v0)
        i, first = o, True
        while True:
            nxt = i + step if i + step < e else e - 1
            if nxt == i:
                if first:  # one vertex: a disc
                    seg[m, 0], seg[m, 1], seg[m, 2], seg[m, 3] = pu, pv, pu, pv
                    m += 1
                break
            qu, qv = np.rint(uv[nxt, 0] - u0), np.rint(uv[nxt, 1] - v0)
            seg[m, 0], seg[m, 1], seg[m, 2], seg[m, 3] = pu, pv, qu, qv
            m += 1
            pu, pv, i, first = qu, qv, nxt, False
    return seg[:m].copy()


@numba.njit(cache=True, nogil=True)
def _capsule_row(ua, va, ub, vb, r, y):
    """(lo, hi) of the x with (x, y) within ``r`` of the segment (ua, va)-(ub, vb) (the capsule
    is convex: its row is one interval, the union of its two discs' and its band's); lo > hi:
    none."""
    lo, hi = np.inf, -np.inf
    for cu, cv in ((ua, va), (ub, vb)):
        dy = y - cv
        if dy * dy <= r * r:
            half = np.sqrt(r * r - dy * dy)
            lo, hi = min(lo, cu - half), max(hi, cu + half)
    du, dv = ub - ua, vb - va
    ll = np.sqrt(du * du + dv * dv)
    if ll > 0:
        # along the segment 0 <= t <= ll, across it |s| <= r; t and s are linear in x
        blo, bhi = -np.inf, np.inf
        for k in range(2):
            if k == 0:  # t(x) = ((x - ua) du + (y - va) dv) / ll
                a, c, mn, mx = du / ll, (y - va) * dv / ll - ua * du / ll, 0.0, ll
            else:  # s(x) = (-(x - ua) dv + (y - va) du) / ll
                a, c, mn, mx = -dv / ll, (y - va) * du / ll + ua * dv / ll, -r, r
            if a == 0:
                if c < mn or c > mx:
                    blo, bhi = np.inf, -np.inf
                continue
            x1, x2 = (mn - c) / a, (mx - c) / a
            blo, bhi = max(blo, min(x1, x2)), min(bhi, max(x1, x2))
        if blo <= bhi:
            lo, hi = min(lo, blo), max(hi, bhi)
    return lo, hi


@numba.njit(cache=True, nogil=True)
def _near_cell(cells, a: int, b: int) -> bool:
    """True when cell (a, b) or one of its 8 neighbours is set (the centre first)."""
    ch, cw = cells.shape
    if 0 <= a < ch and 0 <= b < cw and cells[a, b] != 0:
        return True
    for a2 in range(max(a - 1, 0), min(a + 2, ch)):
        for b2 in range(max(b - 1, 0), min(b + 2, cw)):
            if cells[a2, b2] != 0:
                return True
    return False


@numba.njit(cache=True, nogil=True)
def corridor_pixels(chan, seg, radius_px, level, dark, cells, sy, sx, v0, u0, out) -> None:
    """Fill ``out`` (uint8, the box's shape, any content on entry) with 255 at the box's pixels
    within ``radius_px`` of a segment of ``seg`` (m, 4) float64 (u_a, v_a, u_b, v_b in box
    pixels) whose channel value ``chan`` (uint8, the box) is <= ``level`` (``dark``) or >= it
    (light) and whose analysis cell (row floor((v0 + v) sy), col floor((u0 + u) sx)) or one of
    its 8 neighbours is set in ``cells`` (uint8, the whole analysis image; empty (0, 0): no
    contrast test); 0 elsewhere. Each pixel of the corridor is visited once: the segments' row
    intervals are merged per row."""
    h, w = out.shape
    out[:, :] = 0
    ch, cw = cells.shape
    r = radius_px
    n = 0
    for k in range(seg.shape[0]):
        n += int(max(seg[k, 1], seg[k, 3]) - min(seg[k, 1], seg[k, 3]) + 2 * r) + 3
    rows = np.empty(n, np.int64)
    los = np.empty(n, np.int64)
    his = np.empty(n, np.int64)
    count = np.zeros(h + 1, np.int64)
    m = 0
    for k in range(seg.shape[0]):
        ua, va, ub, vb = seg[k, 0], seg[k, 1], seg[k, 2], seg[k, 3]
        ya = max(int(np.ceil(min(va, vb) - r)), 0)
        yb = min(int(np.floor(max(va, vb) + r)), h - 1)
        for y in range(ya, yb + 1):
            lo, hi = _capsule_row(ua, va, ub, vb, r, float(y))
            ilo, ihi = max(int(np.ceil(lo)), 0), min(int(np.floor(hi)), w - 1)
            if ilo <= ihi:
                rows[m], los[m], his[m] = y, ilo, ihi
                count[y + 1] += 1
                m += 1
    # the intervals by row (a counting sort), then by start within a row (a few per row)
    start = np.cumsum(count)
    fill = start[:h].copy()
    slot = np.empty(m, np.int64)
    for j in range(m):
        slot[fill[rows[j]]] = j
        fill[rows[j]] += 1
    for y in range(h):
        o, e = start[y], start[y + 1]
        for i in range(o + 1, e):
            j, q = slot[i], i - 1
            while q >= o and los[slot[q]] > los[j]:
                slot[q + 1] = slot[q]
                q -= 1
            slot[q + 1] = j
        a = int((v0 + y) * sy)
        done = -1
        for i in range(o, e):
            ilo, ihi = los[slot[i]], his[slot[i]]
            for u in range(max(ilo, done + 1), ihi + 1):
                x = chan[y, u]
                if (dark and x > level) or (not dark and x < level):
                    continue
                if ch > 0 and not _near_cell(cells, a, int((u0 + u) * sx)):
                    continue
                out[y, u] = 255
            done = max(done, ihi)


@numba.njit(cache=True, nogil=True)
def depth_at_pixels(z, uu, vv):
    """(N,) float64 depths ``z[vv[i], uu[i]]`` (numpy's fancy index on a strided 2-D view
    costs several times this loop)."""
    out = np.empty(len(uu))
    for i in range(len(uu)):
        out[i] = z[vv[i], uu[i]]
    return out


@numba.njit(cache=True, nogil=True)
def axis_points(uu, vv, u0: int, v0: int, z, cx, cy, fx, fy, R, t, radius_m):
    """((3, N) world points, (N,) depths along z moved onto the axis) of the box's pixels
    (uu + u0, vv + v0) at depths ``z`` [m]: ``cable_cloud.axis_points_world``'s arithmetic,
    one pass per point in the same order of operations (the same floats)."""
    n = len(uu)
    p = np.empty((3, n))
    s = np.empty(n)
    for i in range(n):
        x = (float(uu[i] + u0) - cx) / fx
        y = (float(vv[i] + v0) - cy) / fy
        si = z[i] + radius_m / np.sqrt(x * x + y * y + 1.0) if radius_m > 0 else z[i]
        s[i] = si
        for j in range(3):
            p[j, i] = ((x * R[j, 0] + R[j, 1] * y) + R[j, 2]) * si + t[j]
    return p, s


def warm_up() -> None:
    """Compile (or load from the cache) for the layouts the cable stage passes: the depth box
    as a strided view of the frame's float32 depth, or a contiguous copy."""
    uv = np.array([[1, 2], [2, 2], [1, 3]], np.int32)
    z = np.full((6, 8), 0.5, np.float32)
    labels = np.zeros((6, 6), np.int32)
    cable_pieces(uv, z[:, :6], 0.1, 2.0, 0.015, labels)
    cable_pieces(uv, np.ascontiguousarray(z[:, :6]), 0.1, 2.0, 0.015, labels)
    uu, vv = uv[:, 0].copy(), uv[:, 1].copy()
    for zz in (z[:, :6], np.ascontiguousarray(z[:, :6])):
        zp = depth_at_pixels(zz, uu, vv)
    T = np.eye(4)
    axis_points(uu, vv, 0, 0, zp, 3.0, 3.0, 100.0, 100.0, T[:3, :3], T[:3, 3], 0.004)
    color = np.zeros((6, 8, 3), np.uint8)
    seg = np.array([[1.0, 1.0, 4.0, 3.0]])
    cells = np.ones((3, 4), np.uint8)
    out = np.empty((6, 6), np.uint8)
    path_segments(np.zeros((3, 2)), np.array([0, 1, 3], np.int64), 2, 0.0, 0.0)
    for c in (cells, np.zeros((0, 0), np.uint8)):
        corridor_pixels(color[:, :6, 1], seg, 2.0, 10.0, True, c, 0.5, 0.5, 0, 0, out)
