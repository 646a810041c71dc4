"""Choice of the grasp sample (paper III-D, IV)."""

from __future__ import annotations

import numpy as np


def select_grasp_index(arc_lengths_m: np.ndarray, d_min_m: float, d_max_m: float) -> int:
    """The sample whose arc length d_s from the plug's tip lies in [d_min_m, d_max_m] and is
    closest to the middle of that range; -1 when no sample lies in it.

    p1 (index 0, the cable's end at the plug) is never a candidate: the plug is in the socket and
    the jaws would hit the wall (paper III-D). Ties go to the sample nearer the tip.
    """
    d = np.asarray(arc_lengths_m, dtype=float)
    candidates = np.flatnonzero((d >= d_min_m) & (d <= d_max_m))
    candidates = candidates[candidates > 0]
    if candidates.size == 0:
        return -1
    middle = 0.5 * (d_min_m + d_max_m)
    return int(candidates[np.argmin(np.abs(d[candidates] - middle))])
