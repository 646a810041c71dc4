"""The compiled sums of the fit against the definitions written out with numpy."""

import numpy as np

from service.modeling.kernels import power_sums, residual_sums


def _cloud(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    y = rng.uniform(-0.6, -0.1, n)
    return np.stack([0.1 + 0.3 * y + rng.normal(0, 0.002, n), y, 0.2 - y * y]), rng


def test_power_sums_are_the_sums_they_name():
    xyz, _ = _cloud()
    center, scale, h = -0.35, 0.25, 0.6
    s = power_sums(xyz, center, scale, h)
    x, y, z = xyz
    u = (y - center) / scale
    near = u <= h - 1.0
    v = (u[near] + 1.0) / h
    want = [len(u), *(np.sum(u**k) for k in range(1, 7))]
    want += [np.sum(u**k * x) for k in range(4)] + [np.sum(u**k * z) for k in range(4)]
    want += [np.sum(x * x), np.sum(z * z)]
    want += [np.sum(v**k) for k in range(5)]
    want += [np.sum(v**k * x[near]) for k in range(3)] + [np.sum(v**k * z[near]) for k in range(3)]
    want += [near.sum()]
    np.testing.assert_allclose(s, want, rtol=1e-11, atol=1e-11)
    assert 0 < s[28] < len(u)


def test_no_tip_window_sums_nothing_near_the_tip():
    xyz, _ = _cloud()
    s = power_sums(xyz, -0.35, 0.25, 0.0)
    assert s[28] == 0 and not np.any(s[17:28])


def test_residual_sums_vanish_on_exact_curves_and_equal_the_noise_otherwise():
    n = 4000
    rng = np.random.default_rng(1)
    u = rng.uniform(-1, 1, n)
    center, scale = -0.3, 0.2
    quad = np.array([[0.1, 0.02, -0.03], [0.5, -0.1, 0.04]])
    cubic = np.array([[0.1, 0.02, -0.03, 0.01], [0.5, -0.1, 0.04, -0.02]])
    x = quad[0, 0] + u * (quad[0, 1] + u * quad[0, 2])
    z = cubic[1, 0] + u * (cubic[1, 1] + u * (cubic[1, 2] + u * cubic[1, 3]))
    noise = rng.normal(0, 0.003, n)
    xyz = np.stack([x + noise, center + scale * u, z])
    r = residual_sums(xyz, center, scale, quad, cubic)
    assert r[0] == np.sum(noise**2) or abs(r[0] - np.sum(noise**2)) < 1e-12
    assert r[3] < 1e-25  # z is the cubic exactly
    np.testing.assert_allclose(r[1], np.sum((cubic[1, 3] * u**3) ** 2), rtol=1e-9)
    np.testing.assert_allclose(r[2], np.sum((noise - cubic[0, 3] * u**3) ** 2), rtol=1e-9)
