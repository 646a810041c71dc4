"""Skeletons of thin image structures, split into simple branches (numba, ``cache=True``).

OpenCV's thinning lives in ``cv2.ximgproc`` (opencv-contrib), which the headless wheels the
project installs do not carry, and scikit-image would be a large dependency for one function:
the two passes here are short loops.

- :func:`thin`: Zhang-Suen thinning (Zhang & Suen, CACM 1984) of a 0/1 mask, in place.
- :func:`junction_labels`: the junction clusters: pixels whose 8-neighbourhood crosses from
  background to skeleton 3 or more times (the crossing number, which a staircase step of an
  8-connected line does not trip) with their skeleton neighbours, labelled.
- :func:`trace_branches`: the skeleton without the clusters, as simple paths each ordered from
  one end to the other, with the cluster each end touches.
- :func:`branch_shape`: length, sharpest bend and end tangents of each path.
- :func:`histogram`, :func:`levels`, :func:`hysteresis_fill`: the response's histogram, its
  median, MAD and Otsu's threshold, and its hysteresis mask (flood fills from the strong pixels
  over the weak ones; small pieces dropped): one pass each instead of OpenCV's labelling of
  every weak piece and a lookup over the whole image.

- :func:`group_points`: a candidate's points (its branches in order), their 95th-percentile
  radius and median contrast; :func:`depth_along`, :func:`standoff_diffs`: the depth tests along
  a skeleton (its returns' share and near quarter; the depths beside it); :func:`grid_overlap`:
  the share near the previous frame's skeleton; :func:`channel_level`: the chosen cable's best
  channel and level. Each replaces a dozen numpy calls on a few hundred points, whose overhead
  was the work.

All work on the skeleton's pixel list, not the whole image.

:func:`warm_up` compiles (or loads from the cache) both for the types the perception stage
passes, so that no compilation lands on a frame's path.
"""

from __future__ import annotations

import numba
import numpy as np

# the 8 neighbours in circular order P2..P9 (N, NE, E, SE, S, SW, W, NW): (drow, dcol)
_DR = np.array([-1, -1, 0, 1, 1, 1, 0, -1], np.int64)
_DC = np.array([0, 1, 1, 1, 0, -1, -1, -1], np.int64)


@numba.njit(cache=True, nogil=True)
def _zs_pass(img, rr, cc, n, step, dr, dc, mark) -> int:
    """One Zhang-Suen sub-iteration over the n active pixels (rr, cc); returns how many it
    removed."""
    m = 0
    p = np.zeros(8, np.uint8)
    for i in range(n):
        r, c = rr[i], cc[i]
        b = 0
        for k in range(8):
            p[k] = img[r + dr[k], c + dc[k]]
            b += p[k]
        if b < 2 or b > 6:
            continue
        a = 0
        for k in range(8):
            if p[k] == 0 and p[(k + 1) % 8] == 1:
                a += 1
        if a != 1:
            continue
        if step == 0:
            if p[0] * p[2] * p[4] != 0 or p[2] * p[4] * p[6] != 0:
                continue
        elif p[0] * p[2] * p[6] != 0 or p[0] * p[4] * p[6] != 0:
            continue
        mark[m] = i
        m += 1
    for j in range(m):
        img[rr[mark[j]], cc[mark[j]]] = 0
    return m


@numba.njit(cache=True, nogil=True)
def thin(img: np.ndarray):
    """Zhang-Suen thinning of ``img`` (uint8 0/1, C-contiguous), in place; returns the
    skeleton's pixels (rows, cols). The border rows and columns must be 0 (the caller pads).
    Only the mask's own pixels are visited (a cable is a few percent of the image)."""
    h, w = img.shape
    n = 0
    for r in range(1, h - 1):
        for c in range(1, w - 1):
            n += img[r, c] != 0
    rr = np.empty(n, np.int64)
    cc = np.empty(n, np.int64)
    mark = np.empty(n, np.int64)
    n = 0
    for r in range(1, h - 1):
        for c in range(1, w - 1):
            if img[r, c]:
                img[r, c] = 1
                rr[n], cc[n] = r, c
                n += 1
    while True:
        removed = _zs_pass(img, rr, cc, n, 0, _DR, _DC, mark)
        k = 0
        for i in range(n):  # keep the list to the pixels still on
            if img[rr[i], cc[i]]:
                rr[k], cc[k] = rr[i], cc[i]
                k += 1
        n = k
        removed += _zs_pass(img, rr, cc, n, 1, _DR, _DC, mark)
        k = 0
        for i in range(n):
            if img[rr[i], cc[i]]:
                rr[k], cc[k] = rr[i], cc[i]
                k += 1
        n = k
        if removed == 0:
            return rr[:n].copy(), cc[:n].copy()


@numba.njit(cache=True, nogil=True)
def _crossings(skel: np.ndarray, r: int, c: int) -> int:
    a = 0
    for k in range(8):
        q0 = skel[r + _DR[k], c + _DC[k]]
        q1 = skel[r + _DR[(k + 1) % 8], c + _DC[(k + 1) % 8]]
        if q0 == 0 and q1 != 0:
            a += 1
    return a


@numba.njit(cache=True, nogil=True)
def junction_labels(skel: np.ndarray, rr: np.ndarray, cc: np.ndarray) -> np.ndarray:
    """int32 image: > 0 on the junction clusters (a junction pixel, crossing number >= 3, and
    its skeleton 8-neighbours; touching clusters share a label), 0 elsewhere."""
    h, w = skel.shape
    lab = np.zeros((h, w), np.int32)
    n = len(rr)
    mark = np.zeros((h, w), np.uint8)
    for i in range(n):
        r, c = rr[i], cc[i]
        if _crossings(skel, r, c) >= 3:
            mark[r, c] = 1
            for k in range(8):
                if skel[r + _DR[k], c + _DC[k]]:
                    mark[r + _DR[k], c + _DC[k]] = 1
    stack_r = np.empty(n + 1, np.int64)
    stack_c = np.empty(n + 1, np.int64)
    nl = 0
    for i in range(n):
        r0, c0 = rr[i], cc[i]
        if mark[r0, c0] == 0 or lab[r0, c0] != 0:
            continue
        nl += 1
        top = 0
        stack_r[0], stack_c[0] = r0, c0
        lab[r0, c0] = nl
        while top >= 0:
            r, c = stack_r[top], stack_c[top]
            top -= 1
            for k in range(8):
                r2, c2 = r + _DR[k], c + _DC[k]
                if mark[r2, c2] and lab[r2, c2] == 0:
                    lab[r2, c2] = nl
                    top += 1
                    stack_r[top], stack_c[top] = r2, c2
    return lab


@numba.njit(cache=True, nogil=True)
def _end_junction(r: int, c: int, jl: np.ndarray) -> int:
    for k in range(8):
        lab = jl[r + _DR[k], c + _DC[k]]
        if lab > 0:
            return lab
    return -1


@numba.njit(cache=True, nogil=True)
def trace_branches(skel, rr, cc, jl, min_len: int):
    """The branches of the skeleton ``skel`` (uint8, zero border; its pixels ``rr``, ``cc``)
    without its junction clusters (``jl`` > 0 there, :func:`junction_labels`): (points (N, 2)
    int32 (row, col) in path order, concatenated; offsets (B + 1,) int64; ends (B, 2) int32,
    the junction label each end touches or -1). Branches shorter than ``min_len`` pixels are
    left out."""
    h, w = skel.shape
    free = np.zeros((h, w), np.uint8)
    total = 0
    for i in range(len(rr)):
        if jl[rr[i], cc[i]] == 0:
            free[rr[i], cc[i]] = 1
            total += 1
    pts = np.empty((total, 2), np.int32)
    offsets = np.zeros(total + 1, np.int64)
    ends = np.empty((total, 2), np.int32)
    n_pts, nb = 0, 0
    for sweep in range(2):  # first from the ends of open paths, then what is left: loops
        for i in range(len(rr)):
            r0, c0 = rr[i], cc[i]
            if free[r0, c0] == 0:
                continue
            if sweep == 0:
                k_nb = 0
                for k in range(8):
                    k_nb += free[r0 + _DR[k], c0 + _DC[k]]
                if k_nb > 1:
                    continue
            start = n_pts
            r, c = r0, c0
            while True:
                free[r, c] = 0
                pts[n_pts, 0] = r
                pts[n_pts, 1] = c
                n_pts += 1
                nr, nc = -1, -1
                for k in (0, 2, 4, 6, 1, 3, 5, 7):  # 4-neighbours first: no staircase skips
                    r2, c2 = r + _DR[k], c + _DC[k]
                    if free[r2, c2]:
                        nr, nc = r2, c2
                        break
                if nr < 0:
                    break
                r, c = nr, nc
            if n_pts - start < min_len:
                n_pts = start
                continue
            ends[nb, 0] = _end_junction(pts[start, 0], pts[start, 1], jl)
            ends[nb, 1] = _end_junction(pts[n_pts - 1, 0], pts[n_pts - 1, 1], jl)
            nb += 1
            offsets[nb] = n_pts
    return pts[:n_pts].copy(), offsets[: nb + 1].copy(), ends[:nb].copy()


@numba.njit(cache=True, nogil=True)
def split_at_bends(pts, offsets, ends, step, max_turn_rad: float):
    """The branches cut where they bend by more than ``max_turn_rad`` between successive chords
    of ``step[b]`` points (a corner is where two things meet, not a cable's curve): (offsets,
    ends) of the pieces; a cut end gets -1 (nothing to link it to)."""
    nb = len(offsets) - 1
    new_off = np.zeros(len(pts) + 1, np.int64)
    new_ends = np.empty((len(pts) + 1, 2), np.int32)
    m = 0
    for b in range(nb):
        o, e = offsets[b], offsets[b + 1]
        s = max(1, step[b])
        first_end = ends[b, 0]
        i = o
        while i < e - 2 * s:
            ar, ac = pts[i + s, 0] - pts[i, 0], pts[i + s, 1] - pts[i, 1]
            br, bc = pts[i + 2 * s, 0] - pts[i + s, 0], pts[i + 2 * s, 1] - pts[i + s, 1]
            na, nb2 = np.sqrt(ar * ar + ac * ac), np.sqrt(br * br + bc * bc)
            if na > 0 and nb2 > 0:
                cs = (ar * br + ac * bc) / (na * nb2)
                if np.arccos(min(1.0, max(-1.0, cs))) > max_turn_rad:
                    cut = i + s
                    new_ends[m, 0] = first_end
                    new_ends[m, 1] = -1
                    m += 1
                    new_off[m] = cut
                    first_end = -1
                    i = cut + s
                    continue
            i += 1
        new_ends[m, 0] = first_end
        new_ends[m, 1] = ends[b, 1]
        m += 1
        new_off[m] = e
    return new_off[: m + 1].copy(), new_ends[:m].copy()


@numba.njit(cache=True, nogil=True)
def branch_shape(pts: np.ndarray, offsets: np.ndarray, step: np.ndarray):
    """Per branch b (points pts[offsets[b]:offsets[b+1]]): (length [px] along the path; the
    largest turning angle [rad] between successive chords of ``step[b]`` points; the unit
    tangents (B, 2, 2) at its start and end, pointing out of the branch, over ``step[b]``
    points)."""
    nb = len(offsets) - 1
    length = np.zeros(nb)
    turn = np.zeros(nb)
    tang = np.zeros((nb, 2, 2))
    for b in range(nb):
        o, e = offsets[b], offsets[b + 1]
        n = e - o
        s = max(1, min(step[b], n - 1))
        for i in range(o + 1, e):
            dr = pts[i, 0] - pts[i - 1, 0]
            dc = pts[i, 1] - pts[i - 1, 1]
            length[b] += np.sqrt(dr * dr + dc * dc)
        best = 0.0
        # chords wholly inside the path, its first and last s points left out: a skeleton
        # bends into the junction or the end it reaches
        for i in range(o + s, e - 3 * s):
            ar, ac = pts[i + s, 0] - pts[i, 0], pts[i + s, 1] - pts[i, 1]
            br, bc = pts[i + 2 * s, 0] - pts[i + s, 0], pts[i + 2 * s, 1] - pts[i + s, 1]
            na, nb2 = np.sqrt(ar * ar + ac * ac), np.sqrt(br * br + bc * bc)
            if na == 0 or nb2 == 0:
                continue
            cs = (ar * br + ac * bc) / (na * nb2)
            ang = np.arccos(min(1.0, max(-1.0, cs)))
            best = max(best, ang)
        turn[b] = best
        h0 = s // 2 if n > 2 * s else 0  # the last pixels bend into the junction: skip them
        for end in range(2):
            i0, i1 = (o + s + h0, o + h0) if end == 0 else (e - 1 - s - h0, e - 1 - h0)
            i0 = min(max(i0, o), e - 1)
            dr = float(pts[i1, 0] - pts[i0, 0])
            dc = float(pts[i1, 1] - pts[i0, 1])
            nn = np.sqrt(dr * dr + dc * dc)
            if nn > 0:
                tang[b, end, 0] = dr / nn
                tang[b, end, 1] = dc / nn
    return length, turn, tang


@numba.njit(cache=True, nogil=True)
def histogram(img: np.ndarray) -> np.ndarray:
    """The 256-bin histogram (float64) of a uint8 image (four partial histograms: successive
    pixels of one level do not wait on each other's increment)."""
    part = np.zeros((4, 256), np.int32)
    h, w = img.shape
    for r in range(h):
        c = 0
        while c + 4 <= w:
            part[0, img[r, c]] += 1
            part[1, img[r, c + 1]] += 1
            part[2, img[r, c + 2]] += 1
            part[3, img[r, c + 3]] += 1
            c += 4
        while c < w:
            part[0, img[r, c]] += 1
            c += 1
    hist = np.zeros(256, np.float64)
    for k in range(256):
        hist[k] = part[0, k] + part[1, k] + part[2, k] + part[3, k]
    return hist


@numba.njit(cache=True, nogil=True)
def levels(hist: np.ndarray):
    """(median, median absolute deviation, Otsu's threshold) of a 256-bin histogram, in levels:
    the median is the first level whose cumulative count reaches half; the MAD the smallest t
    with half the count within [median - t, median + t]; Otsu's threshold (the level t splitting
    x < t from x >= t) maximises the between-class variance."""
    cdf = np.cumsum(hist)
    half = 0.5 * cdf[255]
    med = 0
    while med < 255 and cdf[med] < half:
        med += 1
    mad = 256
    for t in range(256):
        up = cdf[min(med + t, 255)]
        down = cdf[med - t - 1] if med - t - 1 >= 0 else 0.0
        if up - down >= half:
            mad = t
            break
    total = max(cdf[255], 1.0)
    w0, mu, mu_t = 0.0, 0.0, 0.0
    for k in range(256):
        mu_t += hist[k] / total * k
    best, arg = -1.0, 0
    for k in range(256):
        p = hist[k] / total
        w0 += p
        mu += p * k
        den = w0 * (1.0 - w0)
        var = (mu_t * w0 - mu) ** 2 / den if den != 0.0 else 0.0
        if not np.isfinite(var):
            var = 0.0
        if var > best:
            best, arg = var, k
    return float(med), float(mad), float(arg) + 1.0


@numba.njit(cache=True, nogil=True)
def hysteresis_fill(resp: np.ndarray, low: float, high: float, min_area: float, min_diag: float):
    """uint8 0/1 mask: the 8-connected pieces of ``resp > low`` that hold a pixel ``>= high``
    (flood fills from those seeds), less the pieces of fewer than ``min_area`` pixels or whose
    bounding box's diagonal ((w² + h²), w, h in pixels as OpenCV's stats count them) is below
    ``min_diag``. Only the pieces reached are visited."""
    h, w = resp.shape
    out = np.zeros((h, w), np.uint8)
    stack = np.empty(h * w, np.int64)
    piece = np.empty(h * w, np.int64)
    for r0 in range(h):
        for c0 in range(w):
            if resp[r0, c0] < high or out[r0, c0] != 0:
                continue
            out[r0, c0] = 1
            stack[0] = r0 * w + c0
            top, n = 1, 0
            rmin, rmax, cmin, cmax = r0, r0, c0, c0
            while top > 0:
                top -= 1
                q = stack[top]
                piece[n] = q
                n += 1
                r, c = q // w, q % w
                rmin, rmax = min(rmin, r), max(rmax, r)
                cmin, cmax = min(cmin, c), max(cmax, c)
                for dr in range(-1, 2):
                    r2 = r + dr
                    if r2 < 0 or r2 >= h:
                        continue
                    for dc in range(-1, 2):
                        c2 = c + dc
                        if c2 < 0 or c2 >= w or out[r2, c2] != 0 or resp[r2, c2] <= low:
                            continue
                        out[r2, c2] = 1
                        stack[top] = r2 * w + c2
                        top += 1
            bw, bh = cmax - cmin + 1, rmax - rmin + 1
            if n < min_area or bw * bw + bh * bh < min_diag * min_diag:
                for i in range(n):  # marked 2: visited, not kept (no second fill from it)
                    out[piece[i] // w, piece[i] % w] = 2
    for r in range(h):
        for c in range(w):
            if out[r, c] == 2:
                out[r, c] = 0
    return out


@numba.njit(cache=True, nogil=True)
def group_points(pts, offsets, order, starts, groups, dist, resp):
    """The points of each group of branches in ``groups`` (group g's branches are
    ``order[starts[g]:starts[g + 1]]``, each ``pts[offsets[b]:offsets[b + 1]]``, in that order):
    (their indices into ``pts``, concatenated; offsets (G + 1,); per group the nearest-rank 95th
    percentile of ``dist`` (N,) float64 at them and the nearest-rank median of ``resp`` (the
    unpadded image: pts - 1) at them)."""
    ng = len(groups)
    total = 0
    for i in range(ng):
        g = groups[i]
        for j in range(starts[g], starts[g + 1]):
            total += offsets[order[j] + 1] - offsets[order[j]]
    idx = np.empty(total, np.int64)
    goff = np.zeros(ng + 1, np.int64)
    p95 = np.empty(ng)
    med = np.empty(ng)
    m = 0
    for i in range(ng):
        g = groups[i]
        for j in range(starts[g], starts[g + 1]):
            b = order[j]
            for k in range(offsets[b], offsets[b + 1]):
                idx[m] = k
                m += 1
        goff[i + 1] = m
        n = m - goff[i]
        dd = np.empty(n)
        rv = np.empty(n)
        for k in range(n):
            q = idx[goff[i] + k]
            dd[k] = dist[q]
            rv[k] = resp[pts[q, 0] - 1, pts[q, 1] - 1]
        k95 = min(n - 1, max(0, int(np.rint(0.95 * (n - 1)))))
        p95[i] = np.partition(dd, k95)[k95]
        med[i] = _median(rv)
    return idx, goff, p95, med


@numba.njit(cache=True, nogil=True)
def standoff_diffs(uv, breaks, depth, r: float, occluder: float):
    """Per skeleton point of each path (``uv`` (N, 2) float64 (u, v), the paths starting at
    ``breaks[:-1]``, a path of fewer than 5 points left out, one of more than 128 taken every
    len // 64-th point): the nearer of the depths ``r`` pixels to either side along the normal
    (central differences), a side more than ``occluder`` nearer than the point left out, minus
    the point's own depth; only where the point and a side have a return. float32 as ``depth``
    (float32, H x W)."""
    h, w = depth.shape
    out = np.empty(len(uv), np.float32)
    occ = np.float32(occluder)
    m = 0
    for b in range(len(breaks) - 1):
        o, e = breaks[b], breaks[b + 1]
        n = e - o
        if n < 5:
            continue
        st = max(1, n // 64) if n > 128 else 1
        k = (n + st - 1) // st  # the subsampled path's points o, o + st, ...
        for i in range(k):
            j = o + i * st
            if i == 0:
                jp, jn = j, j + st
            elif i == k - 1:
                jp, jn = j - st, j
            else:
                jp, jn = j - st, j + st
            tu, tv = uv[jn, 0] - uv[jp, 0], uv[jn, 1] - uv[jp, 1]
            nn = max(np.sqrt(tu * tu + tv * tv), 1e-9)
            nu, nv = -tv / nn, tu / nn
            zc = _depth_at(depth, uv[j, 0], uv[j, 1], h, w)
            za = _depth_at(depth, uv[j, 0] + r * nu, uv[j, 1] + r * nv, h, w)
            zb = _depth_at(depth, uv[j, 0] - r * nu, uv[j, 1] - r * nv, h, w)
            if za < zc - occ:  # a side with no return (0) counts as in front too
                za = np.float32(np.inf)
            if zb < zc - occ:
                zb = np.float32(np.inf)
            near = min(za, zb)
            if zc > 0 and za > 0 and zb > 0 and np.isfinite(zc) and np.isfinite(near):
                out[m] = near - zc
                m += 1
    return out[:m].copy()


@numba.njit(cache=True, nogil=True)
def depth_along(uv, depth, q: float):
    """(share of the points ``uv`` (N >= 1, 2) float64 (u, v) with a return (finite, > 0) at
    their nearest pixel of ``depth`` (H x W, clamped into it), the nearest-rank q-quantile of
    those returns (NaN without any))."""
    h, w = depth.shape
    z = np.empty(len(uv), np.float64)
    m = 0
    for i in range(len(uv)):
        zi = _depth_at(depth, uv[i, 0], uv[i, 1], h, w)
        if np.isfinite(zi) and zi > 0:
            z[m] = zi
            m += 1
    if m == 0:
        return 0.0, np.nan
    k = min(m - 1, max(0, int(np.rint(q * (m - 1)))))
    return m / len(uv), np.partition(z[:m], k)[k]


@numba.njit(cache=True, nogil=True)
def _depth_at(depth, u: float, v: float, h: int, w: int):
    """The depth at the pixel nearest (u, v) (round half to even), clamped into the image."""
    iu = int(min(max(np.rint(u), 0.0), w - 1.0))
    iv = int(min(max(np.rint(v), 0.0), h - 1.0))
    return depth[iv, iu]


@numba.njit(cache=True, nogil=True)
def edge_share(uv, lo: float, hi_u: float, hi_v: float) -> float:
    """The share of the points ``uv`` (N >= 1, 2) (u, v) with u or v below ``lo``, u above
    ``hi_u`` or v above ``hi_v`` (along the image's edge)."""
    if uv.shape[0] == 0:
        return 0.0
    n = 0
    for i in range(uv.shape[0]):
        u, v = uv[i, 0], uv[i, 1]
        if u < lo or v < lo or u > hi_u or v > hi_v:
            n += 1
    return n / uv.shape[0]


@numba.njit(cache=True, nogil=True)
def grid_overlap(uv, prior_uv, cell_px: float, gh: int, gw: int) -> float:
    """Share of the points ``uv`` (N, 2) float64 (u, v) whose cell (a grid of ``cell_px``,
    ``gh`` x ``gw`` cells, indices truncated and clamped) is one of the ``prior_uv`` points'
    cells or next to one (8-neighbours)."""
    grid = np.zeros((gh, gw), np.uint8)
    for i in range(len(prior_uv)):
        cu = min(max(int(prior_uv[i, 0] / cell_px), 0), gw - 1)
        cv = min(max(int(prior_uv[i, 1] / cell_px), 0), gh - 1)
        for a in range(max(cv - 1, 0), min(cv + 2, gh)):
            for b in range(max(cu - 1, 0), min(cu + 2, gw)):
                grid[a, b] = 1
    hit = 0
    for i in range(len(uv)):
        cu = min(max(int(uv[i, 0] / cell_px), 0), gw - 1)
        cv = min(max(int(uv[i, 1] / cell_px), 0), gh - 1)
        hit += grid[cv, cu]
    return hit / max(len(uv), 1)


@numba.njit(cache=True, nogil=True)
def _median(x):
    """The nearest-rank median (rank round(0.5 (n - 1)), half to even) of a non-empty array."""
    k = int(np.rint(0.5 * (len(x) - 1)))
    return np.partition(x, k)[k]


@numba.njit(cache=True, nogil=True)
def channel_max(img, out) -> None:
    """``out`` (h, w) uint8 = the largest of the three channels of ``img`` (h, w, 3) uint8 (one
    pass: OpenCV's split and two maxima cost three times this)."""
    h, w = out.shape
    for y in range(h):
        for x in range(w):
            a, b, c = img[y, x, 0], img[y, x, 1], img[y, x, 2]
            m = a if a > b else b
            out[y, x] = m if m > c else c


@numba.njit(cache=True, nogil=True)
def channel_level(small, r0, r1, r2, uv, s: float, ox: int, oy: int, dark: bool):
    """(best channel, level) of a skeleton ``uv`` (N >= 1, 2) float64 full-resolution (u, v) on
    the analysis cells ``small`` (h, w, 3) uint8 from (ox, oy) and their responses r0..r2
    (h, w) uint8: the channel whose median response along it is the largest (the first of
    equals), and halfway between the medians of its values and of its background's (value +
    response for a dark cable, value - response for a light one)."""
    h, w = r0.shape
    n = len(uv)
    uu = np.empty(n, np.int64)
    vv = np.empty(n, np.int64)
    for i in range(n):
        uu[i] = min(max(int((uv[i, 0] + 0.5) / s) - ox, 0), w - 1)
        vv[i] = min(max(int((uv[i, 1] + 0.5) / s) - oy, 0), h - 1)
    best, ch = -1.0, 0
    vals = np.empty(n, np.float64)
    for k in range(3):
        r = r0 if k == 0 else (r1 if k == 1 else r2)
        for i in range(n):
            vals[i] = r[vv[i], uu[i]]
        m = _median(vals)
        if m > best:
            best, ch = m, k
    r = r0 if ch == 0 else (r1 if ch == 1 else r2)
    val = np.empty(n, np.float64)
    bg = np.empty(n, np.float64)
    for i in range(n):
        val[i] = small[vv[i], uu[i], ch]
        x = np.float64(r[vv[i], uu[i]])
        bg[i] = val[i] + x if dark else val[i] - x
    return ch, 0.5 * (_median(val) + _median(bg))


def warm_up() -> None:
    """Compile (or load from the cache) the kernels for the types the perception stage uses."""
    from service.perception import arm_kernels, pixel_kernels, plug_kernels, voxel_kernels

    pixel_kernels.warm_up()
    plug_kernels.warm_up()
    arm_kernels.warm_up()
    voxel_kernels.warm_up()
    img = np.zeros((8, 8), np.uint8)
    img[2:6, 2:6] = 1
    rr, cc = thin(img)
    jl = junction_labels(img, rr, cc)
    pts, off, ends = trace_branches(img, rr, cc, jl, 1)
    step = np.ones(len(off) - 1, np.int64)
    split_at_bends(pts, off, ends, step, 1.0)
    branch_shape(pts, off, step)
    resp = np.zeros((8, 8), np.uint8)
    hysteresis_fill(resp, 1.0, 2.0, 1.0, 1.0)
    levels(histogram(resp))
    uv = np.zeros((6, 2))
    for z in (np.ones((8, 8), np.float32), np.ones((8, 8))):
        standoff_diffs(uv, np.array([0, 6], np.int64), z, 3.0, 0.016)
        depth_along(uv, z, 0.25)
    grid_overlap(uv, uv, 2.0, 4, 4)
    edge_share(uv, 1.0, 5.0, 5.0)
    one = np.zeros(1, np.int64)
    line = np.array([[1, 1], [1, 2]], np.int32)
    group_points(line, np.array([0, 2]), one, np.array([0, 1]), one, np.ones(2), resp)
    small = np.zeros((4, 6, 3), np.uint8)
    for sm in (small, small[:, 1:]):
        resp = np.zeros(sm.shape[:2], np.uint8)
        channel_level(sm, resp, resp, resp, uv, 2.0, 0, 0, True)
        channel_level(sm, sm[:, :, 0], sm[:, :, 1], sm[:, :, 2], uv, 2.0, 0, 0, True)
    channel_max(small, np.zeros(small.shape[:2], np.uint8))
