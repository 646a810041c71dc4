"""The steep cut: the model covers the cable from its tip as far as it runs along y.

The two-plane model writes x and z as quadratics of y, which holds while the cable runs roughly
along y. In the simulator's scenes (and on the real bench) the cable leaves the plug along the
socket's axis, bends down and, before its anchor, hangs almost vertically: there z(y) is nearly a
vertical line that no quadratic of y follows, and a fit over the whole cloud misses the tip by
centimetres. The paper's pass-through box kept only the part near the plug; we make that
explicit: walking from the tip (smallest y), the cloud is cut at the first column of y (width
``fold_cell_m``) whose points spread over more than ``steep_span_m`` of z or of x, i.e. where the
cable turns steeper than about atan((steep_span_m - thickness) / cell) from y. The rest of the
cable is not modelled (nor needed: the grasp window ends 30 cm from the tip).
"""

from __future__ import annotations

import numpy as np

from service.modeling.fold import _column_index, column_profile


def steep_cut(
    xyz_m: np.ndarray,
    cell_m: float,
    gap_m: float,
    span_m: float,
    spans: dict[int, np.ndarray] | None = None,
) -> tuple[np.ndarray, str]:
    """(kept points (3, M), note): the points before the first steep column; the note says
    where the cut was made (empty when nothing was cut). ``spans``: the column spans per axis
    (2: z, 0: x) when the fold test already has them for these points."""
    y = xyz_m[1]
    iy = None if spans else _column_index(y, cell_m)
    steep = None
    for axis in (2, 0):
        span = spans[axis] if spans else column_profile(y, xyz_m[axis], cell_m, gap_m, iy)[1]
        cols = np.flatnonzero(span > span_m + 1e-9)
        if cols.size:
            steep = int(cols[0]) if steep is None else min(steep, int(cols[0]))
    if steep is None:
        return xyz_m, ""
    iy = _column_index(y, cell_m) if iy is None else iy
    keep = iy < steep
    y_cut = float(y.min()) + steep * cell_m
    note = f"cut where the cable turns steep, at y = {y_cut:.3f} m ({int(keep.sum())} points kept)"
    return np.compress(keep, xyz_m, axis=1), note
