"""The self-filter's per-pixel tests (``service.perception.arm_kernels``) against a plain loop
over the pixels of a small image: deprojection, the distance to each capsule's segment, the
distance along the jaws' axis."""

from __future__ import annotations

import numpy as np

from service.perception import arm_kernels as ak

FX, FY, CX, CY = 60.0, 55.0, 15.5, 11.5


def _frame():
    rng = np.random.default_rng(2)
    depth = rng.uniform(0.3, 0.9, (24, 32)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.1] = 0.0
    depth[rng.random(depth.shape) < 0.05] = np.nan
    c, s = np.cos(0.3), np.sin(0.3)
    T = np.array([[c, 0, s, 0.1], [0, 1, 0, -0.2], [-s, 0, c, 0.4], [0, 0, 0, 1.0]])
    return depth, T, rng


def _world(u, v, z, T):
    p = np.array([(u - CX) * z / FX, (v - CY) * z / FY, z])
    return T[:3, :3] @ p + T[:3, 3]


def _segment_distance(p, a, b):
    d = b - a
    t = min(max(float((p - a) @ d) / max(float(d @ d), 1e-12), 0.0), 1.0)
    return float(np.linalg.norm(p - (a + t * d)))


def test_outside_capsules_marks_the_ranged_pixels_away_from_every_capsule():
    depth, T, rng = _frame()
    mask = rng.random(depth.shape) < 0.6
    test = rng.random(depth.shape) < 0.7
    p0 = np.array([[0.1, -0.2, 1.0], [0.3, -0.1, 1.1]])
    p1 = np.array([[0.5, 0.0, 1.2], [0.3, -0.1, 1.1]])  # the second: a sphere
    radius = np.array([0.15, 0.2])
    for t in (test, np.zeros((0, 0), bool)):
        out = np.zeros(depth.shape, bool)
        ak.outside_capsules(mask, depth, t, FX, FY, CX, CY, T, p0, p1, radius, out)
        want = np.zeros(depth.shape, bool)
        for v in range(24):
            for u in range(32):
                z = float(depth[v, u])
                if not mask[v, u] or (t.size and not t[v, u]) or not (z > 0):
                    continue
                p = _world(u, v, z, T)
                want[v, u] = all(
                    _segment_distance(p, a, b) > r for a, b, r in zip(p0, p1, radius, strict=True)
                )
        np.testing.assert_array_equal(out, want)
        assert 0 < want.sum() < mask.sum()


def test_off_the_slab_marks_dark_pixels_outside_it_and_those_without_a_return():
    depth, T, rng = _frame()
    dark = rng.random(depth.shape) < 0.5
    origin, axis = np.array([0.2, -0.2, 0.9]), np.array([0.6, 0.0, 0.8])
    out = np.zeros(depth.shape, bool)
    ak.off_the_slab(dark, depth.astype(np.float64), FX, FY, CX, CY, T, origin, axis, 0.0, 0.2, out)
    want = np.zeros(depth.shape, bool)
    for v in range(24):
        for u in range(32):
            z = float(depth[v, u])
            if not dark[v, u]:
                continue
            if not (z > 0):
                want[v, u] = True
                continue
            s = float((_world(u, v, z, T) - origin) @ axis)
            want[v, u] = s < 0.0 or s > 0.2
    np.testing.assert_array_equal(out, want)
    assert 0 < want.sum() < dark.sum()
