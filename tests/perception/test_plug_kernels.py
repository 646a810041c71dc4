"""The plug's compiled passes (``service.perception.plug_kernels``) against brute-force
computations of their rules (plain Python loops and numpy's definitions) on random clouds."""

from __future__ import annotations

import numpy as np
import pytest

from service.perception import plug_kernels as pk


@pytest.fixture(scope="module")
def cloud():
    """A cable-like cloud: 600 points along a 30 cm bent line with 3 mm of scatter, plus a few
    stray points below it (smaller y: the end search must not take them)."""
    rng = np.random.default_rng(7)
    s = rng.uniform(0.0, 0.3, 600)
    line = np.stack([0.1 * np.sin(4 * s), s, 0.05 * s], axis=1)
    stray = np.array([[0.02, -0.03, 0.0], [0.05, -0.02, 0.01], [-0.04, -0.01, 0.0]])
    return np.vstack([line + rng.normal(0, 0.003, line.shape), stray])


def _brute_end(p, key, n_cand, r, k):
    order = sorted(range(len(key)), key=lambda i: key[i])[:n_cand]
    limit = key[order[-1]] + r
    for i in order:
        count = sum(
            1
            for j in range(len(key))
            if key[j] <= limit and sum((p[j, a] - p[i, a]) ** 2 for a in range(3)) <= r * r
        )
        if count >= k:
            return i
    return -1


def _end(p, key, n_cand, reach=0.04):
    return pk.plug_end(p, key, n_cand, 0.005, 10, reach, np.empty(len(p)))[0]


@pytest.mark.parametrize("n_cand", [128, 1000])
def test_the_end_is_the_lowest_point_with_enough_neighbours(cloud, n_cand):
    key = np.ascontiguousarray(cloud[:, 1])
    got = _end(cloud, key, n_cand)
    assert got == _brute_end(cloud, key, n_cand, 0.005, 10)
    assert got >= 0 and got < 600  # a line point, not a stray one


def test_no_end_when_no_candidate_is_dense(cloud):
    key = np.ascontiguousarray(cloud[:, 1])
    assert _end(cloud, key, 3) == -1  # the 3 lowest are the stray points
    assert _end(cloud[:0], key[:0], 3) == -1


def test_plug_end_gives_the_near_points_centroid_and_scatter(cloud):
    key = np.ascontiguousarray(cloud[:, 1])
    gap = np.empty(len(cloud))
    e, m, c, S = pk.plug_end(cloud, key, 128, 0.005, 10, 0.04, gap)
    assert e == _brute_end(cloud, key, 128, 0.005, 10)
    np.testing.assert_allclose(gap, ((cloud - cloud[e]) ** 2).sum(axis=1), rtol=1e-12)
    near = cloud[(key <= key[e] + 0.04) & (gap <= 0.08**2)]
    assert m == len(near) > 10
    np.testing.assert_allclose(c, near.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(S, np.cov(near.T, bias=True) * len(near), atol=1e-15)


def test_along_axis_measures_from_the_extreme_into_the_cable(cloud):
    a = np.array([0.0, -1.0, 0.0])
    end = int(np.argmin(cloud[:600, 1]))
    gap = ((cloud - cloud[end]) ** 2).sum(axis=1)
    d = np.empty(len(cloud))
    near = pk.along_axis(cloud, a, gap, 0.005**2, 0.1**2, 0.06, d)
    s = cloud @ a
    s_end = s[gap <= 0.005**2].max()
    want = np.where(gap <= 0.1**2, np.maximum(s_end - s, 0.0), np.inf)
    np.testing.assert_allclose(d, want, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(near, np.flatnonzero(want < 0.06))


def test_scatter_and_moved_scatter_match_their_definitions(cloud):
    c, S = pk.scatter(cloud)
    np.testing.assert_allclose(c, cloud.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(S, np.cov(cloud.T, bias=True) * len(cloud), atol=1e-15)
    origin = np.array([0.0, 0.5, 0.4])
    ray = cloud - origin
    u = ray / np.linalg.norm(ray, axis=1)[:, None]
    a = np.array([0.0, 0.6, 0.8])
    depth = np.linspace(0.001, 0.004, len(cloud))
    sin = np.sqrt(np.clip(1.0 - (u @ a) ** 2, 0.2**2, 1.0))
    q = cloud + u * (depth / sin - 0.004)[:, None]
    c2, S2 = pk.moved_scatter(cloud, origin, depth, a, 0.2, 0.004)
    np.testing.assert_allclose(c2, q.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(S2, np.cov(q.T, bias=True) * len(q), atol=1e-14)


def test_principal_is_the_largest_eigenvalues_eigenvector():
    rng = np.random.default_rng(11)
    for _ in range(50):
        q = rng.normal(size=(40, 3)) * rng.uniform(0.001, 0.1, 3)
        S = q.T @ q
        want = np.linalg.eigh(S)[1][:, 2]
        got = pk.principal(S)
        assert abs(abs(float(got @ want)) - 1.0) < 1e-12
        np.testing.assert_allclose(np.linalg.norm(got), 1.0, rtol=1e-14)
    assert abs(pk.principal(np.diag([1.0, 5.0, 2.0]))[1]) == 1.0  # already diagonal


def test_thickness_profile_is_the_largest_radius_per_bin_of_three_or_more():
    rng = np.random.default_rng(3)
    d = np.concatenate([rng.uniform(0.0, 0.12, 200), [np.inf, 0.0051, 0.0052]])
    r = rng.uniform(0.001, 0.01, len(d))
    got = pk.thickness_profile(r, d, 0.005, 20)
    for k in range(20):
        inside = [r[i] for i in range(len(d)) if k * 0.005 <= d[i] < (k + 1) * 0.005]
        if len(inside) < 3:
            assert np.isnan(got[k])
        else:
            assert got[k] == max(inside)
