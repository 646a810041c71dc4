"""The cable's own points: the connected cluster of the cloud that holds the cable.

A cloud from the detector's box can hold dark things besides the cable: the other socket's hole,
a finger of the gripper, a stray patch of the wall. They sit centimetres away from the cable, and
one of them at the tip's y breaks the fold test and the steep cut that work column by column.
The points are binned into cubes of ``cluster_cell_m``; cubes that touch (26-neighbourhood) are
one cluster (points up to ~2 cells apart join, points more than 2 cells apart never do). Kept:
the cluster nearest the plug when perception identified it (after the grasp, the gripper can
split the cable in two, and the tip's side is the one that matters); without it, of the
clusters holding at least a tenth of the points, the one reaching the smallest y (the tip end by
the scene's convention: a piece of cable cut off by a gap in perception's mask or hidden by the
gripper is not mistaken for the cable's start, a socket's hole is too small to count).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from service.modeling.cells import Cells, integer_ratio

_NEIGHBOURS = np.ones((3, 3, 3), dtype=bool)  # 26-connectivity
_MAX_CELLS = 2_000_000


SUBSTANTIAL_FRACTION = 0.1  # of the cloud: smaller clusters are clutter (a socket's hole)


def _tip_cluster(point_label: np.ndarray, y_m: np.ndarray, n: int) -> int:
    """Among the clusters holding at least SUBSTANTIAL_FRACTION of the points, the one reaching
    the smallest y (the tip end, by the scene's convention); the largest when none is."""
    counts = np.bincount(point_label, minlength=n + 1)
    lowest = np.full(n + 1, np.inf)
    np.minimum.at(lowest, point_label, y_m)
    big = np.flatnonzero(counts >= SUBSTANTIAL_FRACTION * len(y_m))
    big = big[big > 0]
    if big.size == 0:
        return int(np.argmax(counts))
    return int(big[np.argmin(lowest[big])])


def cable_cluster(
    xyz_m: np.ndarray,
    cell_m: float,
    plug_tip_m: np.ndarray | None = None,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
    fine: Cells | None = None,
) -> tuple[np.ndarray, str]:
    """(kept points (3, M), note): the cable's cluster; note says what was dropped ("" if
    nothing). ``bounds``: the points' (3,) lowest and highest coordinates, if known; ``fine``:
    their cells, if known and ``cell_m`` is a whole multiple of their size."""
    k = 0 if fine is None else integer_ratio(cell_m, fine.cell_m)
    if k and fine is not None:
        q, dims = fine.coarser(k)
    else:
        lo, hi = (xyz_m.min(axis=1), xyz_m.max(axis=1)) if bounds is None else bounds
        c = Cells.of(xyz_m, cell_m, lo, hi)
        q, dims = c.q, c.dims
    cells = dims[0] * dims[1] * dims[2]
    if cells > _MAX_CELLS:  # a cloud metres wide: coarser cubes
        return cable_cluster(xyz_m, cell_m * math.cbrt(cells / _MAX_CELLS), plug_tip_m)
    # the cube key (i_x dims_y + i_y) dims_z + i_z by one product of the cell coordinates
    key = (np.array([dims[1] * dims[2], dims[2], 1.0]) @ q).astype(np.intp)
    occupied = np.bincount(key, minlength=cells).reshape(dims) > 0
    labels, n = ndimage.label(occupied, structure=_NEIGHBOURS)
    if n <= 1:
        return xyz_m, ""
    point_label = labels.ravel()[key]
    if plug_tip_m is not None:
        d2 = ((xyz_m - np.asarray(plug_tip_m, dtype=float)[:, None]) ** 2).sum(axis=0)
        chosen, why = point_label[int(np.argmin(d2))], "nearest the plug"
    else:
        chosen, why = _tip_cluster(point_label, xyz_m[1], n), "at the tip end"
    keep = point_label == chosen
    dropped = len(keep) - int(keep.sum())
    return np.compress(
        keep, xyz_m, axis=1
    ), f"kept the cluster {why}: dropped {dropped} points in {n - 1} others"
