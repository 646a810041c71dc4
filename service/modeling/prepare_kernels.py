"""The cluster filter, the ⊃ rule and the steep cut compiled as one pass set (numba).

The same rules as ``clusters``, ``fold`` and ``steep`` (their docstrings say what and why),
with the same arithmetic on the same cell coordinates, so the points kept are the same: numpy
spent ~350 us of a 5,000-point fit here on its per-call overhead (bincount, label, nonzero,
compress, ~60 calls), the loops below take ~40 us. The points are never copied until the end:
``idx`` holds the indices still kept, each stage filters it in order (as ``np.compress`` does).

Everything that leaves :func:`prepare_pass` is numbers; ``service.modeling.prepare`` turns them
into the notes and reasons the numpy form writes. Grids larger than the numpy form's limits
(``clusters._MAX_CELLS``, clouds metres wide) are left to that form: the caller checks.
"""

from __future__ import annotations

import numba
import numpy as np

# info[] layout returned by prepare_pass
CLUSTERS, CLUSTER_DROPPED, CLUSTER_BY_PLUG = 0, 1, 2
FOLD_Z, FOLD_X = 3, 7  # + 0 applied, + 1 keep_above, + 2 kept, + 3 y_turn
REASON, REASON_AXIS = 11, 12  # REASON: 0 none, 1 nothing left after the rule, 2 still folds
STEEP_APPLIED, STEEP_Y_CUT, STEEP_KEPT = 13, 14, 15
INFO_SIZE = 16


@numba.njit(cache=True, nogil=True)
def _cells(xyz, idx, cell_m, lo):
    """The fold's cells of the points ``idx`` from their lowest x, y, z (``lo``, or computed
    when it is empty): (ci (3, N) int32, valid at ``idx``; dims (3,); the lowest y).
    int() of a non-negative float is its floor: ``fold._column_index``, ``cells.Cells.of``."""
    if lo.size == 0:
        lo = np.full(3, np.inf)
        for i in idx:
            for r in range(3):
                lo[r] = min(lo[r], xyz[r, i])
    inv = 1.0 / cell_m
    ci = np.empty((3, xyz.shape[1]), dtype=np.int32)
    dims = np.zeros(3, dtype=np.int64)
    full = idx.size == xyz.shape[1]
    for r in range(3):
        row, o, d = xyz[r], lo[r], 0
        for k in range(idx.size):
            i = k if full else idx[k]
            c = int((row[i] - o) * inv)
            ci[r, i] = c
            d = max(d, c)
        dims[r] = d + 1
    return ci, dims, lo[1]


@numba.njit(cache=True, nogil=True)
def _profile(ci, dims, idx, axis, cell_m, gap_cells):
    """(folded (ny,), span_m (ny,)): ``fold.column_profile`` of the projection (y, ``axis``) of
    the points ``idx`` from their cells."""
    return _profiles(ci, dims, idx, axis, axis, cell_m, gap_cells)[:2]


@numba.njit(cache=True, nogil=True)
def _profiles(ci, dims, idx, a, b, cell_m, gap_cells):
    """(folded, span_m) of the projections (y, ``a``) and (y, ``b``) in one pass."""
    ny, na, nb = dims[1], dims[a], dims[b]
    occ_a = np.zeros((ny, na), dtype=np.bool_)
    occ_b = np.zeros((ny, nb), dtype=np.bool_)
    if idx.size == ci.shape[1]:  # every point: no gather
        for i in range(idx.size):
            occ_a[ci[1, i], ci[a, i]] = True
            occ_b[ci[1, i], ci[b, i]] = True
    else:
        for i in idx:
            occ_a[ci[1, i], ci[a, i]] = True
            occ_b[ci[1, i], ci[b, i]] = True
    fa, sa = _columns(occ_a, cell_m, gap_cells)
    fb, sb = _columns(occ_b, cell_m, gap_cells)
    return fa, sa, fb, sb


@numba.njit(cache=True, nogil=True)
def _columns(occupied, cell_m, gap_cells):
    """Per column of an occupancy grid (ny, nv): two runs more than ``gap_cells`` apart, and
    the span from the lowest to the highest occupied cell."""
    ny, nv = occupied.shape
    folded = np.zeros(ny, dtype=np.bool_)
    span = np.zeros(ny)
    for c in range(ny):
        first, prev = -1, -1
        for r in range(nv):
            if occupied[c, r]:
                if first < 0:
                    first = r
                elif r - prev > gap_cells:
                    folded[c] = True
                prev = r
        if first >= 0:
            span[c] = (prev - first + 1) * cell_m
    return folded, span


@numba.njit(cache=True, nogil=True)
def _folds(folded, cell_m, overlap_m):
    return np.count_nonzero(folded) * cell_m >= max(overlap_m, cell_m)


@numba.njit(cache=True, nogil=True)
def _label(occupied):
    """26-connected components of a 3-D grid, numbered 1.. in raster order of their first cell
    (as ``scipy.ndimage.label`` numbers them); (labels, count)."""
    dx, dy, dz = occupied.shape
    labels = np.zeros(occupied.shape, dtype=np.int32)
    stack = np.empty(dx * dy * dz, dtype=np.int64)
    n = 0
    for s in range(dx * dy * dz):
        a, b, c = s // (dy * dz), (s // dz) % dy, s % dz
        if not occupied[a, b, c] or labels[a, b, c]:
            continue
        n += 1
        labels[a, b, c] = n
        top = 0
        stack[0] = s
        while top >= 0:
            t = stack[top]
            top -= 1
            a, b, c = t // (dy * dz), (t // dz) % dy, t % dz
            for i in range(max(a - 1, 0), min(a + 2, dx)):
                for j in range(max(b - 1, 0), min(b + 2, dy)):
                    for k in range(max(c - 1, 0), min(c + 2, dz)):
                        if occupied[i, j, k] and not labels[i, j, k]:
                            labels[i, j, k] = n
                            top += 1
                            stack[top] = (i * dy + j) * dz + k
    return labels, n


@numba.njit(cache=True, nogil=True)
def _cluster_cells(xyz, lo, cluster_m, ci, ratio):
    """The cluster cube of each point ((N,) keys) and the grid's dims: the fold's cells ``ci``
    floored by ``ratio`` (``cells.Cells.coarser``) when it is > 0, else directly at
    ``cluster_m`` from ``lo`` (``cells.Cells.of``)."""
    n = xyz.shape[1]
    q = np.empty((3, n), dtype=np.int64)
    dims = np.zeros(3, dtype=np.int64)
    inv = 1.0 / ratio if ratio > 0 else 1.0 / cluster_m
    for r in range(3):
        d = 0
        for i in range(n):
            t = float(ci[r, i]) if ratio > 0 else xyz[r, i] - lo[r]
            c = int(t * inv)
            q[r, i] = c
            d = max(d, c)
        dims[r] = d + 1
    key = (q[0] * dims[1] + q[1]) * dims[2] + q[2]
    return key, dims


@numba.njit(cache=True, nogil=True)
def _cluster(xyz, lo, cluster_m, ci, ratio, plug, has_plug, substantial, info):
    """``clusters.cable_cluster``: the indices of the kept cluster's points."""
    n = xyz.shape[1]
    key, dims = _cluster_cells(xyz, lo, cluster_m, ci, ratio)
    occupied = np.zeros(dims[0] * dims[1] * dims[2], dtype=np.bool_)
    for i in range(n):
        occupied[key[i]] = True
    labels, count = _label(occupied.reshape((dims[0], dims[1], dims[2])))
    info[CLUSTERS] = count
    if count <= 1:
        return np.arange(n)
    flat = labels.ravel()
    point_label = np.empty(n, dtype=np.int32)
    for i in range(n):
        point_label[i] = flat[key[i]]
    if has_plug:
        best, best_d2 = 0, np.inf
        for i in range(n):
            d2 = (xyz[0, i] - plug[0]) ** 2 + (xyz[1, i] - plug[1]) ** 2
            d2 += (xyz[2, i] - plug[2]) ** 2
            if d2 < best_d2:
                best, best_d2 = i, d2
        chosen = point_label[best]
    else:
        chosen = _tip_cluster(point_label, xyz[1], count, substantial)
    info[CLUSTER_BY_PLUG] = has_plug
    idx = np.flatnonzero(point_label == chosen)
    info[CLUSTER_DROPPED] = n - idx.size
    return idx


@numba.njit(cache=True, nogil=True)
def _tip_cluster(point_label, y, count, substantial):
    """``clusters._tip_cluster``."""
    counts = np.zeros(count + 1, dtype=np.int64)
    lowest = np.full(count + 1, np.inf)
    for i in range(point_label.size):
        counts[point_label[i]] += 1
        lowest[point_label[i]] = min(lowest[point_label[i]], y[i])
    best, best_y = -1, np.inf
    for c in range(1, count + 1):
        if counts[c] >= substantial * y.size and lowest[c] < best_y:
            best, best_y = c, lowest[c]
    return best if best >= 0 else np.argmax(counts)


@numba.njit(cache=True, nogil=True)
def _fold_axis(xyz, idx, axis, folded, cell_m, y0, plug, has_plug, info, slot):
    """The ⊃ rule on one projection (``fold.apply_fold_rule``): the indices kept."""
    y, v = xyz[1], xyz[axis]
    right, y_max = idx[0], -np.inf
    for i in idx:
        if y[i] > y_max:
            right, y_max = i, y[i]
    v_right = v[right]
    if has_plug:
        keep_above = plug[axis] >= v_right
    elif axis == 2:
        keep_above = True
    else:
        low, y_min = idx[0], np.inf
        for i in idx:
            if y[i] < y_min:
                low, y_min = i, y[i]
        keep_above = v[low] >= v_right
    y_turn = y0 + (np.flatnonzero(folded)[-1] + 1) * cell_m
    keep = np.zeros(idx.size, dtype=np.bool_)
    for k in range(idx.size):
        i = idx[k]
        side = v[i] >= v_right if keep_above else v[i] <= v_right
        keep[k] = side and y[i] <= y_turn
    idx = idx[keep]
    info[slot], info[slot + 1], info[slot + 2], info[slot + 3] = 1, keep_above, idx.size, y_turn
    return idx


@numba.njit(cache=True, nogil=True)
def _fold_rule(xyz, idx, ci, dims, y0, cell_m, gap_cells, overlap_m, plug, has_plug, info):
    """``fold.apply_fold_rule`` on the points ``idx`` whose cells are ``ci``, ``dims``: the
    indices kept; the cells are recomputed from the kept points' own lowest x, y, z after a
    drop, as the numpy form does. Returns (idx, ci, dims, y0, span z, span x), the spans
    those of the input's columns when nothing was dropped (empty otherwise)."""
    none = np.empty(0)
    fz, sz, fx, sx = _profiles(ci, dims, idx, 2, 0, cell_m, gap_cells)
    applied = False
    if _folds(fz, cell_m, overlap_m):
        idx = _fold_axis(xyz, idx, 2, fz, cell_m, y0, plug, has_plug, info, FOLD_Z)
        applied = True
        if idx.size < 2:
            info[REASON], info[REASON_AXIS] = 1, 2
            return idx, ci, dims, y0, none, none
        ci, dims, y0 = _cells(xyz, idx, cell_m, none)
        fx = _profile(ci, dims, idx, 0, cell_m, gap_cells)[0]
    if _folds(fx, cell_m, overlap_m):
        idx = _fold_axis(xyz, idx, 0, fx, cell_m, y0, plug, has_plug, info, FOLD_X)
        applied = True
        if idx.size < 2:
            info[REASON], info[REASON_AXIS] = 1, 0
            return idx, ci, dims, y0, none, none
        ci, dims, y0 = _cells(xyz, idx, cell_m, none)
    if not applied:
        return idx, ci, dims, y0, sz, sx
    for axis in (2, 0):
        if _folds(_profile(ci, dims, idx, axis, cell_m, gap_cells)[0], cell_m, overlap_m):
            info[REASON], info[REASON_AXIS] = 2, axis
            break
    return idx, ci, dims, y0, none, none


@numba.njit(cache=True, nogil=True)
def _steep_cut(idx, ci, dims, y0, cell_m, gap_cells, span_m, sz, sx, info):
    """``steep.steep_cut``: the indices before the first steep column."""
    if sz.size == 0:  # the fold rule dropped points: the columns of those that are left
        _, sz, _, sx = _profiles(ci, dims, idx, 2, 0, cell_m, gap_cells)
    steep = -1
    for span in (sz, sx):
        for c in range(span.size):
            if span[c] > span_m + 1e-9:
                steep = c if steep < 0 else min(steep, c)
                break
    if steep < 0:
        return idx
    keep = np.zeros(idx.size, dtype=np.bool_)
    for k in range(idx.size):
        keep[k] = ci[1, idx[k]] < steep
    idx = idx[keep]
    info[STEEP_APPLIED], info[STEEP_Y_CUT], info[STEEP_KEPT] = 1, y0 + steep * cell_m, idx.size
    return idx


@numba.njit(cache=True, nogil=True)
def prepare_pass(xyz, lo, params, plug, has_plug):
    """The points the fit uses ((3, M), in the input's order) and ``info`` (INFO_SIZE,):
    ``clusters.cable_cluster``, then ``fold.apply_fold_rule``, then ``steep.steep_cut``.

    xyz: (3, N) float64; lo: (3,) its lowest x, y, z; params: cluster_cell_m, fold_cell_m,
    ratio (cluster cells from the fold's cells when > 0, see ``cells.integer_ratio``),
    gap_cells, fold_min_overlap_m, steep_span_m, the substantial cluster fraction; plug: (3,),
    used when ``has_plug``."""
    info = np.zeros(INFO_SIZE)
    cluster_m, cell_m, ratio, gap_cells = params[0], params[1], int(params[2]), int(params[3])
    overlap_m, span_m, substantial = params[4], params[5], params[6]
    idx = np.arange(xyz.shape[1])
    ci, dims, y0 = _cells(xyz, idx, cell_m, lo)
    idx = _cluster(xyz, lo, cluster_m, ci, ratio, plug, has_plug, substantial, info)
    if idx.size < xyz.shape[1]:
        ci, dims, y0 = _cells(xyz, idx, cell_m, np.empty(0))
    idx, ci, dims, y0, sz, sx = _fold_rule(
        xyz, idx, ci, dims, y0, cell_m, gap_cells, overlap_m, plug, has_plug, info
    )
    if info[REASON] == 0:
        idx = _steep_cut(idx, ci, dims, y0, cell_m, gap_cells, span_m, sz, sx, info)
    if idx.size == xyz.shape[1]:
        return xyz, info  # nothing dropped: the input itself, as the numpy form returns
    out = np.empty((3, idx.size))
    for r in range(3):
        for k in range(idx.size):
            out[r, k] = xyz[r, idx[k]]
    return out, info


@numba.njit(cache=True, nogil=True)
def screen_pass(pts, enough):
    """(xyz (3, N) float64 rows x, y, z; lo (3,); hi (3,); non-finite points; distinct y in
    the strided subset ``validity._distinct_y_count`` reads first, -1 when the cloud is too
    small for it) of an (N, 3) array: one pass instead of a transposed copy, min, max."""
    n = pts.shape[0]
    xyz = np.empty((3, n))
    lx = ly = lz = np.inf
    hx = hy = hz = -np.inf
    bad = 0
    for i in range(n):  # scalar accumulators: registers, no branch (~1.5x the array form)
        x, y, z = float(pts[i, 0]), float(pts[i, 1]), float(pts[i, 2])
        xyz[0, i], xyz[1, i], xyz[2, i] = x, y, z
        lx, hx = min(lx, x), max(hx, x)
        ly, hy = min(ly, y), max(hy, y)
        lz, hz = min(lz, z), max(hz, z)
        e = x * 0.0 + y * 0.0 + z * 0.0  # NaN exactly when x, y or z is NaN or inf
        bad += e != e
    lo, hi = np.empty(3), np.empty(3)  # meaningless when bad: the caller rejects the cloud
    lo[0], lo[1], lo[2], hi[0], hi[1], hi[2] = lx, ly, lz, hx, hy, hz
    distinct = -1
    if n > 8 * enough and bad == 0:
        distinct = np.unique(xyz[1, :: max(1, n // (8 * enough))]).size
    return xyz, lo, hi, bad, distinct


def warm_up() -> None:
    """Compile (or load from the cache) both passes for the argument types the fit uses."""
    pts = np.zeros((4, 3))
    screen_pass(pts, 3), screen_pass(pts.astype(np.float32), 3)
    prepare_pass(np.zeros((3, 4)), np.zeros(3), np.array([2.0, 1, 2, 3, 0, 1, 0.1]), pts[0], False)
