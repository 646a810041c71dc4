"""The fold test and the paper's "⊃" rule (III-C), in world frames.

A projection "folds back on itself" when, at one y, it holds two separate branches. On the y-z
plane drawn with +y to the right (away from the wall, towards the robot) and +z up, a cable that
leaves the plug towards the robot and then curls back towards the wall under its own weight draws
a "⊃": the rightmost point (largest y) is the turn, the upper branch is the one attached to the
plug, the lower branch is the far part hanging back. The paper's rule drops the points below the
rightmost point, i.e. those with z under its z, so the projection becomes a function of y. We
also drop the turn (the points beyond the last y where both branches are seen apart): its upper
half would stay above the rightmost point and bend the kept branch into a hook.

In our frames, then: "right" is +y, "below" is -z. A fold on the y-x plane (a horizontal curl)
is resolved the same way with the branch that holds the cloud's smallest-y point (the tip end).
When perception identified the plug, the branch on the plug's side is kept instead (the branch
the plug is attached to is the tip branch by definition). Whatever is kept must then pass the
fold test: a cloud that still folds (an α, an S on its side, a "⊂" opening away from the wall) is
not resolved but rejected.
"""

from __future__ import annotations

import math

import numpy as np

from service.modeling.cells import Cells

_MAX_CELLS = 4_000_000


def _column_index(y_m: np.ndarray, cell_m: float, y_min_m: float | None = None) -> np.ndarray:
    y0 = y_m.min() if y_min_m is None else y_min_m
    return ((y_m - y0) * (1.0 / cell_m)).astype(np.intp)


def column_profile(
    y_m: np.ndarray, v_m: np.ndarray, cell_m: float, gap_m: float, iy: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(folded, span_m) per column of y (width ``cell_m``, from min y): folded when the column
    holds two runs of occupied cells of ``v`` separated by at least ``gap_m``; span_m from its
    lowest to its highest occupied cell. ``iy``: the column indices if the caller has them."""
    folded, span = column_profiles(y_m, v_m[None, :], cell_m, gap_m, iy)
    return folded[0], span[0]


def column_profiles(
    y_m: np.ndarray,
    v_m: np.ndarray,
    cell_m: float,
    gap_m: float,
    iy: np.ndarray | None = None,
    v_min_m: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`column_profile` of each row of ``v_m`` ((k, N), e.g. the z and x rows) at once:
    (folded, span_m), each (k, n_columns). The k projections are rasterised into one grid of
    k × n_columns rows of v cells, so each numpy step runs once for all of them. ``v_min_m``:
    (k,) the rows' minima if the caller has them."""
    iy = _column_index(y_m, cell_m) if iy is None else iy
    k = v_m.shape[0]
    lo = v_m.min(axis=1, keepdims=True) if v_min_m is None else v_min_m[:, None]
    iv = ((v_m - lo) * (1.0 / cell_m)).astype(np.intp)  # (k, N)
    ny, nv = int(iy.max()) + 1, int(iv.max()) + 1
    if k * ny * nv > _MAX_CELLS:  # only for clouds metres wide; the box check rejects most first
        coarse = cell_m * math.sqrt(k * ny * nv / _MAX_CELLS)
        return column_profiles(y_m, v_m, coarse, max(gap_m, coarse))
    key = (iy + (np.arange(k) * ny)[:, None]) * nv + iv  # row r = axis * ny + column
    return _profiles(key.ravel(), k, ny, nv, cell_m, gap_m)


def profiles_from_cells(cells: Cells, gap_m: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`column_profiles` of the z and x rows (in that order) from the cloud's cells:
    the two grid keys by one (2, 3) @ (3, N) product of the cell coordinates."""
    _, ny, _ = cells.dims
    nv = max(cells.dims[0], cells.dims[2])
    w = np.array([[0.0, nv, 1.0], [1.0, nv, 0.0]])  # rows z: iy nv + iz, x: iy nv + ix
    key = w @ cells.q
    key[1] += ny * nv
    return _profiles(key.astype(np.intp).ravel(), 2, ny, nv, cells.cell_m, gap_m)


def _profiles(key: np.ndarray, k: int, ny: int, nv: int, cell_m: float, gap_m: float):
    """(folded, span_m), each (k, ny), from the points' keys into a (k ny, nv) grid."""
    occupied = np.bincount(key, minlength=k * ny * nv).reshape(k * ny, nv) > 0
    cols, rows = np.nonzero(occupied)  # row-major: sorted by grid row, then by v
    gap_cells = max(1, math.ceil(gap_m / cell_m - 1e-9))
    same = cols[1:] == cols[:-1]
    split = same & (rows[1:] - rows[:-1] > gap_cells)
    folded = np.zeros(k * ny, dtype=bool)
    folded[cols[1:][split]] = True
    first = np.flatnonzero(np.concatenate(([True], ~same)))
    last = np.append(first[1:] - 1, len(cols) - 1)
    span = np.zeros(k * ny)
    span[cols[first]] = (rows[last] - rows[first] + 1) * cell_m
    return folded.reshape(k, ny), span.reshape(k, ny)


def fold_columns(
    y_m: np.ndarray, v_m: np.ndarray, cell_m: float, gap_m: float, iy: np.ndarray | None = None
) -> np.ndarray:
    """The ``folded`` part of :func:`column_profile`."""
    return column_profile(y_m, v_m, cell_m, gap_m, iy)[0]


def is_folded(
    y_m: np.ndarray, v_m: np.ndarray, cell_m: float, gap_m: float, overlap_m: float
) -> bool:
    """True when the projection (y, v) has two branches over at least ``overlap_m`` of y."""
    if len(y_m) < 2:
        return False
    return _folds(fold_columns(y_m, v_m, cell_m, gap_m), cell_m, overlap_m)


def _folds(folded: np.ndarray, cell_m: float, overlap_m: float) -> bool:
    return int(np.count_nonzero(folded)) * cell_m >= max(overlap_m, cell_m)


def apply_fold_rule(
    xyz_m: np.ndarray,
    cell_m: float,
    gap_m: float,
    overlap_m: float,
    plug_tip_m: np.ndarray | None = None,
    cells: Cells | None = None,
) -> tuple[np.ndarray, str, str, dict[int, np.ndarray] | None]:
    """The ⊃ rule on the y-z then the y-x projection of ``xyz_m`` ((3, N) rows x, y, z);
    ``cells``: the points' cells (``service.modeling.cells``) if the caller has them at
    ``cell_m``.

    Returns (kept points (3, M), note, reason, spans): note names the folds that were
    resolved (empty if none); reason is non-empty when the cloud still folds afterwards (the
    caller marks the model invalid); spans: the column spans (axis -> (n_columns,)) when
    nothing was dropped, for the steep cut to reuse (None otherwise).
    """
    notes: list[str] = []
    if cells is not None and abs(cells.cell_m - cell_m) < 1e-12:
        both = profiles_from_cells(cells, gap_m)  # rows z, x
    else:
        both = column_profiles(xyz_m[1], xyz_m[2::-2], cell_m, gap_m)
    spans: dict[int, np.ndarray] = {2: both[1][0], 0: both[1][1]}
    for axis, name in ((2, "y-z"), (0, "y-x")):
        y, v = xyz_m[1], xyz_m[axis]
        if not notes:
            folded = both[0][0 if axis == 2 else 1]
        else:  # the points changed: the y-x profile again
            folded, spans[axis] = column_profile(y, v, cell_m, gap_m)
        if not _folds(folded, cell_m, overlap_m):
            continue
        v_right = float(v[int(np.argmax(y))])
        if plug_tip_m is not None:
            keep_above = float(plug_tip_m[axis]) >= v_right
        elif axis == 2:
            keep_above = True  # the paper: drop the points below the rightmost point
        else:
            keep_above = float(v[int(np.argmin(y))]) >= v_right
        keep = v >= v_right if keep_above else v <= v_right
        # The turn itself (beyond the last column that shows both branches) bends the kept
        # branch down into a hook the quadratic cannot follow: it goes too.
        y_turn = float(y.min()) + (int(np.flatnonzero(folded)[-1]) + 1) * cell_m
        keep &= y <= y_turn
        xyz_m = np.compress(keep, xyz_m, axis=1)  # 3x faster than xyz_m[:, keep]
        side = "above" if keep_above else "below"
        notes.append(
            f"⊃ rule on {name}: kept {xyz_m.shape[1]} points {side} the rightmost point "
            f"and before the turn at y = {y_turn:.3f} m"
        )
        if xyz_m.shape[1] < 2:
            return xyz_m, "; ".join(notes), f"nothing left after the ⊃ rule on {name}", None
    for axis, name in ((2, "y-z"), (0, "y-x")) if notes else ():
        if is_folded(xyz_m[1], xyz_m[axis], cell_m, gap_m, overlap_m):
            reason = f"the {name} projection still folds after the ⊃ rule (S or α shape)"
            return xyz_m, "; ".join(notes), reason, None
    return xyz_m, "; ".join(notes), "", (None if notes else spans)
