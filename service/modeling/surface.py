"""From the cable's visible surface to its axis.

A depth camera sees the half of the cable's surface that faces it, so the cloud, and every curve
fitted to it, lies off the axis towards the camera. Seen from far compared with the radius r,
the pixels are uniform across the cable's image, w = r sin φ uniform in [-r, r] (φ the angle
from the viewing direction), and a point at w sits r cos φ = √(r² - w²) towards the camera from
the axis; its mean over w is (π/4) r. The samples are moved back by that much, across the
cable: along -v⊥, the direction to the camera with its component along the tangent removed.
"""

from __future__ import annotations

import math

import numpy as np

SURFACE_OFFSET = math.pi / 4  # mean depth offset of the visible surface, in cable radii


def surface_to_axis(
    points_m: np.ndarray, tangents: np.ndarray, camera_position_m: np.ndarray, radius_m: float
) -> np.ndarray:
    """(M, 3) the points moved (π/4) r away from the camera, across the unit ``tangents``
    (M, 3). Points whose view is along the tangent (no "across") are left where they are."""
    view = np.asarray(camera_position_m, dtype=float)[None, :] - points_m
    across = view - np.einsum("ij,ij->i", view, tangents)[:, None] * tangents
    norm = np.linalg.norm(across, axis=1, keepdims=True)
    ok = norm[:, 0] > 1e-9
    shift = np.zeros_like(points_m)
    shift[ok] = across[ok] / norm[ok] * (SURFACE_OFFSET * radius_m)
    return points_m - shift
