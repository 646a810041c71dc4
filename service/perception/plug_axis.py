"""The plug's axis from its points: every cross-section moved onto the axis by its own radius.

A camera sees the near side of the plug. On a viewing ray at angle θ to the axis, passing at
lateral offset ρ from it, the visible surface of a cross-section of radius R lies
sqrt(R² - ρ²) / sin θ before the axis along the ray (the ray approaches the axis at sin θ per
metre); over the silhouette's width (ρ uniform in [-R, R]) the mean is (π/4) R / sin θ. Each of
the plug's points is therefore moved that far along its ray (less the ``axis_offset_m``
perception already moved it), with R the thickness profile's radius of its own bin along the
plug (``cable_plug``, step 2) and θ from the axis of the previous pass; the axis is the principal
direction of the moved points, ``AXIS_PASSES`` times.

Why per cross-section: the plug is not one cylinder. The simulator draws the HDMI plug as a
7 mm capsule with a 10 mm face plate over its front 16 mm (``sim.world_scene``; 40 % of the
plug's labelled pixels are the plate's) and a hemispherical end where it meets the cable; a real
plug has a moulded head and a strain relief. Moved by one radius (the profile's median w_p,
and along the ray without the 1 / sin θ), the plate's points stayed ~3 mm nearer the camera
than the body's and the axis tilted towards the camera at the front: on 12 HDMI seated scenes
(seeds 0-3, left/middle/right, the wrist camera with its noise, the truth axis ``X[0] - X[1]``,
the same axis the renderer draws the plug and its plate along) perception's plug axis erred
3.10° RMS with a mean of -1.96° sideways (world x) and +1.97° vertical; moved per cross-section
by (π/4) R / sin θ, 2.15° RMS, means -0.57° and +0.95°.

What is left: without the depth noise both are worse (4.8° and 4.0° RMS): the visible patch
includes the plug's rounded end, which no cross-section radius moves onto the axis. A
surface-of-revolution fit (the line minimising Σ (ρ_i - R(s_i))² with a free radius per 1 mm
of length) recovers the axis to 0.3° RMS without noise but 3.8° with it, so it is not used.
"""

from __future__ import annotations

import numpy as np

from service.perception import plug_kernels as pk
from service.perception.config import CableConfig

AXIS_PASSES = 2
MIN_SIN = 0.2  # rays within ~12° of the axis: the 1 / sin θ factor is capped


def principal_axis(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and unit principal direction of points (N, 3)."""
    c, S = pk.scatter(np.ascontiguousarray(p, dtype=np.float64))
    return c, pk.principal(S)


def section_radii_m(d: np.ndarray, profile_m: np.ndarray, bin_m: float, fallback_m: float):
    """(N,) the thickness profile's radius of each point's bin of ``d`` (``fallback_m`` where the
    bin has no radius)."""
    k = np.minimum((np.asarray(d) / bin_m).astype(np.int64), len(profile_m) - 1)
    r = profile_m[np.maximum(k, 0)]
    return np.where(np.isfinite(r) & (r > 0), r, fallback_m)


def plug_axis(
    points_m: np.ndarray,
    radii_m: np.ndarray,
    first_axis: np.ndarray,
    camera_m: np.ndarray,
    cfg: CableConfig,
) -> np.ndarray:
    """The plug's unit axis (module docstring), oriented as ``first_axis`` (the first pass's θ
    comes from it); ``points_m`` (N, 3) as perception moved them (``axis_offset_m`` along their
    rays from ``camera_m``), ``radii_m`` (N,) each point's cross-section radius."""
    a = np.ascontiguousarray(first_axis, dtype=np.float64)
    p = np.ascontiguousarray(points_m, dtype=np.float64)
    origin = np.ascontiguousarray(camera_m, dtype=np.float64)
    mean_depth = (np.pi / 4) * np.asarray(radii_m, dtype=np.float64)
    for _ in range(AXIS_PASSES):
        _, S = pk.moved_scatter(p, origin, mean_depth, a, MIN_SIN, float(cfg.axis_offset_m))
        new = pk.principal(S)
        a = new if new @ a >= 0 else -new
    return a
