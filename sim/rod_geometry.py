"""Polyline helpers of the rod: unit vectors, resampling by arc length, point-segment distance."""

from __future__ import annotations

import numpy as np


def unit(v: np.ndarray, what: str = "vector") -> np.ndarray:
    """``v`` normalised; raises when it is not a finite non-zero (3,) vector."""
    a = np.asarray(v, dtype=float).reshape(-1)
    norm = float(np.linalg.norm(a)) if a.shape == (3,) else 0.0
    if not (np.isfinite(norm) and norm > 1e-12):
        raise ValueError(f"expected a finite non-zero (3,) {what}, got {v!r}")
    return a / norm


def polyline_resample(points_m: np.ndarray, arc_m: np.ndarray) -> np.ndarray:
    """Points at arc lengths ``arc_m`` (from the first point) along a polyline (k >= 2, 3);
    past its end the last segment is extended straight. Shape (len(arc_m), 3)."""
    P = np.asarray(points_m, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2 or not np.all(np.isfinite(P)):
        raise ValueError(f"expected a finite (k >= 2, 3) polyline, got shape {P.shape}")
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    P, seg = P[keep], seg[seg > 1e-12]
    if P.shape[0] < 2:
        raise ValueError("expected a polyline of non-zero length, all its points coincide")
    s = np.concatenate([[0.0], np.cumsum(seg)])
    out = np.column_stack([np.interp(arc_m, s, P[:, c]) for c in range(3)])
    beyond = arc_m > s[-1]
    if np.any(beyond):
        direction = (P[-1] - P[-2]) / seg[-1]
        out[beyond] = P[-1] + (arc_m[beyond] - s[-1])[:, None] * direction
    return out


def segment_distances_m(X: np.ndarray, point_m: np.ndarray) -> np.ndarray:
    """Distance from a point to each segment of the polyline X (n, 3). Shape (n-1,)."""
    a, b = X[:-1], X[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", point_m - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    return np.linalg.norm(a + t[:, None] * ab - point_m, axis=1)
