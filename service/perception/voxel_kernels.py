"""Connected cubes of a point cloud in one compiled pass (numba, ``cache=True``,
``nogil=True``), for ``held_stretch.voxel_components``.

The points' cubes of side ``voxel_m`` (floor of the coordinate over the side), the occupied
ones sorted by their key, each joined to its 13 following neighbours (faces, edges, corners:
the other 13 are their mirror images) found by binary search, in a union-find: what
``np.unique``, 13 vectorised searches and a sparse graph's connected components did.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _root(parent, i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@numba.njit(cache=True, nogil=True)
def voxel_labels(p, voxel_m: float):
    """int64 (N,): a label per point of ``p`` (3, N); two points share one when their cubes
    touch, directly or through other occupied cubes (labels are cube indices, < N)."""
    n = p.shape[1]
    q = np.empty((3, n), np.int64)
    dims = np.empty(3, np.int64)
    for k in range(3):
        lo = np.int64(0)
        hi = np.int64(0)
        for i in range(n):
            q[k, i] = np.int64(np.floor(p[k, i] / voxel_m))
            if i == 0 or q[k, i] < lo:
                lo = q[k, i]
            if i == 0 or q[k, i] > hi:
                hi = q[k, i]
        for i in range(n):
            q[k, i] -= lo - 1  # >= 1: a neighbour's coordinate stays >= 0
        dims[k] = hi - lo + 3
    key = (q[0] * dims[1] + q[1]) * dims[2] + q[2]
    order = np.argsort(key)
    cubes = np.empty(n, np.int64)
    cube_of = np.empty(n, np.int64)
    m = 0
    for i in order:
        if m == 0 or key[i] != cubes[m - 1]:
            cubes[m] = key[i]
            m += 1
        cube_of[i] = m - 1
    cubes = cubes[:m]
    parent = np.arange(m)
    for dx in range(-1, 2):
        for dy in range(-1, 2):
            for dz in range(-1, 2):
                if not (dx > 0 or (dx == 0 and (dy > 0 or (dy == 0 and dz > 0)))):
                    continue
                step = (dx * dims[1] + dy) * dims[2] + dz
                for c in range(m):
                    want = cubes[c] + step
                    j = np.searchsorted(cubes, want)
                    if j < m and cubes[j] == want:
                        a, b = _root(parent, c), _root(parent, j)
                        if a != b:
                            parent[a] = b
    label = np.empty(n, np.int64)
    for i in range(n):
        label[i] = _root(parent, cube_of[i])
    return label


def warm_up() -> None:
    """Compile (or load from the cache) for a (3, N) float64 cloud."""
    voxel_labels(np.random.default_rng(0).normal(size=(3, 8)), 0.5)
