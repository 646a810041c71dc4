"""Synthetic cable clouds from known curves, for the modelling tests and the benchmark's fallback.

The truth is analytic: a centerline r(y) = (x(y), y, z(y)) or an arbitrary polyline, points
scattered around it with seeded Gaussian noise.
"""

from __future__ import annotations

import numpy as np

# A sagging power cable in front of the wall (y = -0.6): tip end at y = -0.55, 40 cm long.
A_TRUE = np.array([0.05, 0.10, 0.20])  # x = a0 + a1 y + a2 y²
B_TRUE = np.array([0.10, -0.60, -0.80])  # z = b0 + b1 y + b2 y²


def quad(c: np.ndarray, y: np.ndarray) -> np.ndarray:
    return c[0] + c[1] * y + c[2] * y * y


def quadratic_cloud(
    a=A_TRUE, b=B_TRUE, y_lo=-0.55, y_hi=-0.15, n=2000, noise_m=0.0015, seed=0
) -> np.ndarray:
    """(n, 3) float32 points at uniformly random y on the curve, plus isotropic noise."""
    rng = np.random.default_rng(seed)
    y = rng.uniform(y_lo, y_hi, n)
    pts = np.stack([quad(a, y), y, quad(b, y)], axis=1)
    return (pts + rng.normal(0.0, noise_m, pts.shape)).astype(np.float32)


def polyline_cloud(centerline: np.ndarray, n=2000, noise_m=0.0015, seed=0) -> np.ndarray:
    """(n, 3) points spread uniformly by arc length along a (M, 3) polyline, plus noise."""
    rng = np.random.default_rng(seed)
    seg = np.linalg.norm(np.diff(centerline, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = rng.uniform(0.0, s[-1], n)
    pts = np.stack([np.interp(t, s, centerline[:, k]) for k in range(3)], axis=1)
    return (pts + rng.normal(0.0, noise_m, pts.shape)).astype(np.float32)
