"""Cell coordinates of a cloud, computed once for the cluster filter, the fold test and the
steep cut (which all rasterise the points) instead of once by each.

q = floor((p - origin) / cell) is kept as float64 (the integers are exact): converting floats
to integers costs numpy as much as three arithmetic passes, so each stage combines the rows it
needs into its grid key with one small product and converts only that key.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Cells:
    """origin_m: (3,) the cloud's lowest x, y, z; cell_m: the cell size; q: (3, N) the cell
    coordinates (floats holding integers >= 0); dims: cells along x, y, z (max q + 1)."""

    origin_m: np.ndarray
    cell_m: float
    q: np.ndarray
    dims: tuple[int, int, int]

    @staticmethod
    def of(xyz_m: np.ndarray, cell_m: float, lo_m: np.ndarray, hi_m: np.ndarray) -> Cells:
        """The cells of ``xyz_m`` ((3, N)) whose per-row bounds are ``lo_m``, ``hi_m``."""
        q = np.floor((xyz_m - lo_m[:, None]) * (1.0 / cell_m))
        nx, ny, nz = (int(v) + 1 for v in np.floor((hi_m - lo_m) * (1.0 / cell_m)).tolist())
        return Cells(lo_m, cell_m, q, (nx, ny, nz))

    def coarser(self, factor: int) -> tuple[np.ndarray, tuple[int, int, int]]:
        """(q', dims'): the coordinates of cells ``factor`` times larger, same origin
        (floor(floor(t) / k) = floor(t / k) for an integer k)."""
        q = np.floor(self.q * (1.0 / factor))
        nx, ny, nz = ((d - 1) // factor + 1 for d in self.dims)
        return q, (nx, ny, nz)


def integer_ratio(coarse_m: float, fine_m: float) -> int:
    """coarse / fine when it is a whole number (within 1e-9), else 0."""
    r = coarse_m / fine_m
    k = round(r)
    return k if k >= 1 and abs(r - k) < 1e-9 else 0
