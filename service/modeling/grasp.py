"""Choice of the grasp sample (paper III-D, IV)."""

from __future__ import annotations

import math

import numpy as np


def select_grasp_index(arc_lengths_m: np.ndarray, d_min_m: float, d_max_m: float) -> int:
    """The sample whose arc length d_s from the plug's tip lies in [d_min_m, d_max_m] and is
    closest to the middle of that range; -1 when no sample lies in it.

    p1 (index 0, the cable's end at the plug) is never a candidate: the plug is in the socket and
    the jaws would hit the wall (paper III-D). Ties go to the sample nearer the tip.
    """
    middle = 0.5 * (d_min_m + d_max_m)
    best, best_gap = -1, math.inf
    for k, d in enumerate(np.asarray(arc_lengths_m, dtype=float).tolist()):
        if k > 0 and d_min_m <= d <= d_max_m and abs(d - middle) < best_gap:
            best, best_gap = k, abs(d - middle)
    return best
