"""The plug's passes over the cable's points in one compiled loop each (numba, ``cache=True``,
``nogil=True``), for ``cable_plug.split_plug`` and ``plug_axis``.

Each does what a sequence of numpy calls on a few thousand points did (a partition, a sort, a
pairwise distance matrix, masks, reductions over axes of 3, takes), with the same rule:

- :func:`plug_end`: the first of the lowest keys with enough neighbours (the cable's end;
  neighbours are counted one candidate at a time, and the search stops at the first dense one:
  the distance matrix of every candidate against every point was built before), the squared
  distances from it, and the centroid and scatter matrix of the points near it (the plug's
  first axis is the scatter's principal direction);
- :func:`along_axis`: each point's distance from the end's extreme along the axis, infinite far
  from the end, and the points the thickness profile needs;
- :func:`thickness_profile`: the largest radius per bin, NaN where a bin holds < 3 points
  (``np.maximum.at`` was a tenth of the plug's time);
- :func:`scatter` and :func:`moved_scatter`: centroid and scatter matrix of points (moved along
  their rays by a cross-section's depth, as ``plug_axis`` moves them).

Few entry points (each compiled function costs its load from the cache at start-up).

The principal direction of a scatter matrix is :func:`principal` (Jacobi rotations:
``np.linalg.eigh``'s call on a 3x3 matrix cost 20-40 us, four a frame). Values agree with the
numpy sequences to float rounding (sums taken in another order).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _dense_end(p, key, n_candidates: int, radius_m: float, neighbours: int) -> int:
    """The end's index (:func:`plug_end`), -1 when none."""
    n = len(key)
    if n == 0:
        return -1
    if n > n_candidates:
        kth = np.partition(key, n_candidates - 1)[n_candidates - 1]
        cand = np.flatnonzero(key <= kth)
    else:
        cand = np.arange(n)
    cand = cand[np.argsort(key[cand])][: min(len(cand), n_candidates)]
    limit = key[cand[-1]] + radius_m
    r2 = radius_m * radius_m
    for i in cand:
        x, y, z = p[i, 0], p[i, 1], p[i, 2]
        count = 0
        for j in range(n):
            if key[j] > limit:
                continue
            dx, dy, dz = p[j, 0] - x, p[j, 1] - y, p[j, 2] - z
            if dx * dx + dy * dy + dz * dz <= r2:
                count += 1
                if count >= neighbours:
                    return i  # type: ignore[return-value]  # an int64 in the compiled code
    return -1


@numba.njit(cache=True, nogil=True)
def plug_end(p, key, n_candidates: int, radius_m: float, neighbours: int, reach: float, gap):
    """(end, near, centroid (3,), scatter (3, 3)) of the cable's end; ``gap`` (N,) output.

    end: the index of the point with the smallest ``key`` among the ``n_candidates`` smallest
    that has at least ``neighbours`` points (itself included) within ``radius_m`` among those
    whose key is at most the last candidate's + ``radius_m`` (-1 when none has: the rest is then
    not computed); ``gap``: each point's squared distance from the end; near: how many points
    have a key at most the end's + ``reach`` and lie within 2 ``reach`` of it, of which the
    centroid and the scatter matrix sum (q - c)(q - c)^T."""
    c = np.zeros(3)
    S = np.zeros((3, 3))
    end = _dense_end(p, key, n_candidates, radius_m, neighbours)
    if end < 0:
        return end, 0, c, S
    n = len(key)
    ex, ey, ez = p[end, 0], p[end, 1], p[end, 2]
    key_max = key[end] + reach
    g2 = (2 * reach) * (2 * reach)
    m = 0
    for i in range(n):
        dx, dy, dz = p[i, 0] - ex, p[i, 1] - ey, p[i, 2] - ez
        gap[i] = dx * dx + dy * dy + dz * dz
        if key[i] <= key_max and gap[i] <= g2:
            c[0] += p[i, 0]
            c[1] += p[i, 1]
            c[2] += p[i, 2]
            m += 1
    if m == 0:
        return end, 0, c, S
    c /= m
    for i in range(n):
        if key[i] <= key_max and gap[i] <= g2:
            q0, q1, q2 = p[i, 0] - c[0], p[i, 1] - c[1], p[i, 2] - c[2]
            S[0, 0] += q0 * q0
            S[0, 1] += q0 * q1
            S[0, 2] += q0 * q2
            S[1, 1] += q1 * q1
            S[1, 2] += q1 * q2
            S[2, 2] += q2 * q2
    S[1, 0], S[2, 0], S[2, 1] = S[0, 1], S[0, 2], S[1, 2]
    return end, m, c, S


@numba.njit(cache=True, nogil=True)
def along_axis(p, a, gap, end_r2: float, far_r2: float, d_max: float, d):
    """The indices with ``d`` below ``d_max``; ``d`` (N,) output: the distance along ``a`` from
    the extreme (the largest p·a among the points within sqrt(``end_r2``) of the end, ``gap``)
    into the cable, >= 0, infinite for the points farther than sqrt(``far_r2``) from the end."""
    n = len(gap)
    a0, a1, a2 = a[0], a[1], a[2]
    s_end = -np.inf
    for i in range(n):
        if gap[i] <= end_r2:
            s = p[i, 0] * a0 + p[i, 1] * a1 + p[i, 2] * a2
            s_end = max(s_end, s)
    near = np.empty(n, np.int64)
    m = 0
    for i in range(n):
        if gap[i] <= far_r2:
            d[i] = max(s_end - (p[i, 0] * a0 + p[i, 1] * a1 + p[i, 2] * a2), 0.0)
        else:
            d[i] = np.inf
        if d[i] < d_max:
            near[m] = i
            m += 1
    return near[:m]


@numba.njit(cache=True, nogil=True)
def principal(S):
    """The unit eigenvector of the largest eigenvalue of a symmetric 3x3 matrix (cyclic Jacobi
    rotations until the off-diagonal part is below rounding; its sign is arbitrary)."""
    A = S.copy()
    V = np.eye(3)
    for _ in range(32):
        off = abs(A[0, 1]) + abs(A[0, 2]) + abs(A[1, 2])
        if off <= 1e-18 * (abs(A[0, 0]) + abs(A[1, 1]) + abs(A[2, 2])) or off == 0.0:
            break
        for p, q in ((0, 1), (0, 2), (1, 2)):
            if A[p, q] == 0.0:
                continue
            theta = (A[q, q] - A[p, p]) / (2.0 * A[p, q])
            t = 1.0 / (abs(theta) + np.sqrt(theta * theta + 1.0))
            t = t if theta >= 0.0 else -t
            c = 1.0 / np.sqrt(t * t + 1.0)
            s = t * c
            for k in range(3):  # A J, V J
                akp, akq = A[k, p], A[k, q]
                A[k, p], A[k, q] = c * akp - s * akq, s * akp + c * akq
                vkp, vkq = V[k, p], V[k, q]
                V[k, p], V[k, q] = c * vkp - s * vkq, s * vkp + c * vkq
            for k in range(3):  # J^T A
                apk, aqk = A[p, k], A[q, k]
                A[p, k], A[q, k] = c * apk - s * aqk, s * apk + c * aqk
    j = 0
    for k in range(1, 3):
        if A[k, k] > A[j, j]:
            j = k
    return V[:, j].copy()


@numba.njit(cache=True, nogil=True)
def thickness_profile(radius_m, d, b: float, n: int):
    """The largest ``radius_m`` per bin of ``d`` (width b, n bins from 0); NaN where a bin holds
    fewer than 3 points."""
    out = np.full(n, -np.inf)
    count = np.zeros(n, np.int64)
    for i in range(len(d)):
        if d[i] < n * b:
            k = int(d[i] / b)
            count[k] += 1
            out[k] = max(out[k], radius_m[i])
    for k in range(n):
        if count[k] < 3:
            out[k] = np.nan
    return out


@numba.njit(cache=True, nogil=True)
def _scatter_of(q):
    n = q.shape[0]
    c = np.zeros(3)
    for i in range(n):
        for k in range(3):
            c[k] += q[i, k]
    c /= max(n, 1)
    S = np.zeros((3, 3))
    for i in range(n):
        q0, q1, q2 = q[i, 0] - c[0], q[i, 1] - c[1], q[i, 2] - c[2]
        S[0, 0] += q0 * q0
        S[0, 1] += q0 * q1
        S[0, 2] += q0 * q2
        S[1, 1] += q1 * q1
        S[1, 2] += q1 * q2
        S[2, 2] += q2 * q2
    S[1, 0], S[2, 0], S[2, 1] = S[0, 1], S[0, 2], S[1, 2]
    return c, S


@numba.njit(cache=True, nogil=True)
def scatter(p):
    """(centroid (3,), scatter matrix sum (p - c)(p - c)^T (3, 3)) of points (N, 3)."""
    return _scatter_of(p)


@numba.njit(cache=True, nogil=True)
def moved_scatter(p, origin, depth_m, a, min_sin: float, offset_m: float):
    """Centroid and scatter matrix of the points ``p`` moved along their rays from ``origin``
    by ``depth_m / sin θ - offset_m`` (θ between the ray and the unit axis ``a``, sin θ at
    least ``min_sin``)."""
    n = p.shape[0]
    q = np.empty((n, 3))
    for i in range(n):
        r0, r1, r2 = p[i, 0] - origin[0], p[i, 1] - origin[1], p[i, 2] - origin[2]
        norm = max(np.sqrt(r0 * r0 + r1 * r1 + r2 * r2), 1e-9)
        u0, u1, u2 = r0 / norm, r1 / norm, r2 / norm
        cos = u0 * a[0] + u1 * a[1] + u2 * a[2]
        sin = np.sqrt(min(max(1.0 - cos * cos, min_sin * min_sin), 1.0))
        k = depth_m[i] / sin - offset_m
        q[i, 0] = p[i, 0] + u0 * k
        q[i, 1] = p[i, 1] + u1 * k
        q[i, 2] = p[i, 2] + u2 * k
    return _scatter_of(q)


def warm_up() -> None:
    """Compile (or load from the cache) for the types the cable stage passes."""
    p = np.random.default_rng(0).normal(size=(12, 3))
    key = p[:, 1].copy()
    gap = np.empty(12)
    e, _, _, _ = plug_end(p, key, 4, 1.0, 2, 1.0, gap)
    a = np.array([1.0, 0.0, 0.0])
    along_axis(p, a, gap, 0.1, 4.0, 1.0, np.empty(12))
    scatter(p)
    principal(np.eye(3))
    thickness_profile(np.ones(12), np.abs(key), 0.1, 5)
    moved_scatter(p, np.zeros(3), np.ones(12), a, 0.2, 0.01)
