"""Hough circles on the head camera and the rule that scores them as the target socket's hole.

Candidates: the Hough circles (cv2.HoughCircles), plus, when ``blob_candidates`` is on, the
round dark blobs (pixels darker than their neighbourhood's mean by
``min_contrast``, connected, of a hole's size, filling at least half their box, aspect <= 2): a
hole of 3 px radius, as the head camera sees a socket 1.2 m away, gets too few Hough votes to be
found reliably, and the rule below is what decides anyway.

The rule (each step rejects; a rejected circle keeps score 0 and its reason):

1. size: the radius in metres, r_m = r_px Z / f with Z the centre's depth on the rim plane, lies in
   [hole_radius_min_m, hole_radius_max_m];
2. darkness: the mean gray inside 0.7 r is below the ring's mean (rim_inner_ratio r to
   rim_outer_ratio r) by at least ``min_contrast`` of full scale (a hole is dark on a light face);
3. depth plausibility: at least ``rim_min_valid_fraction`` of the ring has depth; the ring's
   points stand a median h in front of the wall plane (the rim's plane, parallel to the wall),
   with h within
   [0, rim_max_height_m] (a socket face may stand proud of the wall) give or take
   ``plane_tolerance_m``; and the inside (its 90th-percentile height) does not stand out of
   the rim by more than
   ``protrusion_max_m`` (the source socket's seated plug does: its dark face is a plug length in
   front of the socket face; a hole returns nothing or the bore behind the face).

score = min(1, contrast / (2 min_contrast)) × rim valid fraction × (1 − e / plane_tolerance_m),
e the distance of h outside [0, rim_max_height_m].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from drivers.protocol import Intrinsics
from service.perception.camera_geometry import deproject, valid_depth
from service.perception.config import SocketConfig
from service.perception.wall_plane import WallPlane


@dataclass(frozen=True)
class Candidate:
    """One Hough circle and what the rule found. ``center_camera_m``: the centre deprojected at
    the rim's plane (camera frame); None when the rim has too little depth."""

    pixel_uv: tuple[float, float]
    radius_px: float
    score: float
    reason: str = ""
    contrast: float = 0.0
    rim_depth_m: float | None = None
    radius_m: float | None = None
    plane_distance_m: float | None = None
    center_camera_m: np.ndarray | None = None


def hough_circles(gray: np.ndarray, radius_px: tuple[int, int], cfg: SocketConfig) -> np.ndarray:
    """(N, 3) circles (u, v, r) [px] from cv2.HoughCircles (HOUGH_GRADIENT), strongest first."""
    blurred = cv2.medianBlur(gray, cfg.hough_blur_px) if cfg.hough_blur_px > 1 else gray
    r_lo, r_hi = radius_px
    found = cv2.HoughCircles(
        blurred,
        cv2.HOUGH_GRADIENT,
        dp=cfg.hough_dp,
        minDist=max(2.0 * r_lo, 4.0),
        param1=cfg.hough_canny_high,
        param2=cfg.hough_accumulator,
        minRadius=r_lo,
        maxRadius=r_hi,
    )
    if found is None:
        return np.zeros((0, 3))
    return found.reshape(-1, 3)[: cfg.max_hough_circles].astype(np.float64)


def dark_blobs(gray: np.ndarray, radius_px: tuple[int, int], cfg: SocketConfig) -> np.ndarray:
    """(N, 3) round dark blobs (u, v, r) [px]: centroid and r = sqrt(area / π)."""
    r_lo, r_hi = radius_px
    block = 4 * r_hi + 1  # odd: the neighbourhood whose mean a hole is darker than
    dark = cv2.adaptiveThreshold(
        gray,
        1,
        cv2.ADAPTIVE_THRESH_MEAN_C,
        cv2.THRESH_BINARY_INV,
        max(block, 3),
        255.0 * cfg.min_contrast,
    )
    _, _, stats, cents = cv2.connectedComponentsWithStatsWithAlgorithm(
        dark, 8, cv2.CV_32S, cv2.CCL_GRANA
    )
    w, h, area = stats[1:, 2], stats[1:, 3], stats[1:, 4].astype(np.float64)
    r = np.sqrt(area / np.pi)
    ok = (
        (r >= 0.7 * r_lo)
        & (r <= r_hi)
        & (area >= 0.5 * w * h)
        & (np.maximum(w, h) <= 2 * np.minimum(w, h))
    )
    return np.column_stack([cents[1:][ok], r[ok]]) if ok.any() else np.zeros((0, 3))


def candidates(gray: np.ndarray, radius_px: tuple[int, int], cfg: SocketConfig) -> np.ndarray:
    """Hough circles, then the dark blobs (a blob inside a socket face's Hough circle is kept:
    the face and its hole are concentric; one hole seen twice is merged when choosing)."""
    circles = hough_circles(gray, radius_px, cfg)
    if not cfg.blob_candidates:
        return circles
    return np.concatenate([circles, dark_blobs(gray, radius_px, cfg)[: cfg.max_hough_circles]])


def _rings(shape: tuple[int, int], u: float, v: float, r: float, cfg: SocketConfig):
    """Pixel index arrays (rows, cols) of the inside disc and of the rim ring of a circle."""
    R = cfg.rim_outer_ratio * r + 1.0
    v0, v1 = max(int(v - R), 0), min(int(v + R) + 2, shape[0])
    u0, u1 = max(int(u - R), 0), min(int(u + R) + 2, shape[1])
    vv, uu = np.mgrid[v0:v1, u0:u1]
    rr = np.hypot(uu - u, vv - v)
    inside = rr <= 0.7 * r
    ring = (rr >= cfg.rim_inner_ratio * r) & (rr <= cfg.rim_outer_ratio * r)
    return (vv[inside], uu[inside]), (vv[ring], uu[ring])


def score_circle(
    u: float,
    v: float,
    r: float,
    gray: np.ndarray,
    depth_m: np.ndarray,
    k: Intrinsics,
    plane: WallPlane,
    cfg: SocketConfig,
) -> Candidate:
    """Apply the module's rule to one circle (u, v, r) [px]."""
    base: dict[str, Any] = {"pixel_uv": (float(u), float(v)), "radius_px": float(r)}
    (iv, iu), (rv, ru) = _rings(gray.shape, u, v, r, cfg)
    if len(iv) == 0 or len(rv) == 0:
        return Candidate(**base, score=0.0, reason="circle outside the image")
    contrast = (float(gray[rv, ru].mean()) - float(gray[iv, iu].mean())) / 255.0
    ring_z = depth_m[rv, ru]
    ok = valid_depth(ring_z, cfg.depth_min_m, cfg.depth_max_m)
    valid_fraction = float(ok.mean())
    if valid_fraction < cfg.rim_min_valid_fraction:
        return Candidate(
            **base,
            score=0.0,
            contrast=contrast,
            reason=f"rim depth valid on {valid_fraction:.0%} of the ring",
        )
    dist = float(np.median(plane.signed_distance_m(deproject(ru[ok], rv[ok], ring_z[ok], k))))
    p = rim_point(u, v, dist, k, plane)
    if p is None:
        return Candidate(**base, score=0.0, contrast=contrast, reason="rim plane behind the camera")
    r_m = r * p[2] / k.fx
    seen = {
        "contrast": contrast,
        "rim_depth_m": float(p[2]),
        "radius_m": r_m,
        "plane_distance_m": dist,
        "center_camera_m": p,
    }
    excess = max(-dist, dist - cfg.rim_max_height_m, 0.0)
    protrusion = _inside_height_m(iv, iu, depth_m, k, plane, cfg) - dist
    reason = _rejection(contrast, r_m, dist, excess, protrusion, cfg)
    if reason:
        return Candidate(**base, score=0.0, reason=reason, **seen)
    score = (
        min(1.0, contrast / (2 * cfg.min_contrast))
        * valid_fraction
        * (1.0 - excess / cfg.plane_tolerance_m)
    )
    return Candidate(**base, score=float(score), **seen)


def rim_point(u: float, v: float, height_m: float, k: Intrinsics, plane: WallPlane):
    """The camera-frame point of pixel (u, v) on the rim's plane: parallel to the wall, at the
    rim's median height above it (eq. 1 inverted along the pixel's ray). Fitting the rim's
    height, not its depth, keeps the estimate free of which rim pixels returned a depth (a
    sensor loses returns next to the hole's edge, unevenly on a tilted face)."""
    ray = np.array([(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0])
    return plane.intersect_ray(ray, height_m)


def _inside_height_m(iv, iu, depth_m, k, plane, cfg) -> float:
    """The 90th-percentile height [m] above the wall plane of the inside pixels that have depth
    (-inf when fewer than a fifth have: a hole returns nothing). A high percentile, not the
    median: a plug seen from above covers its hole with its root, at the face's height, and only
    part of the disc sees the body standing out."""
    z = depth_m[iv, iu]
    ok = valid_depth(z, cfg.depth_min_m, cfg.depth_max_m)
    if ok.mean() < 0.2:
        return -np.inf
    h = plane.signed_distance_m(deproject(iu[ok], iv[ok], z[ok], k))
    return float(np.percentile(h, 90))


def _rejection(contrast, r_m, dist, excess, protrusion, cfg: SocketConfig) -> str:
    if not cfg.hole_radius_min_m <= r_m <= cfg.hole_radius_max_m:
        return (
            f"radius {r_m * 1000:.1f} mm outside [{cfg.hole_radius_min_m * 1000:.1f}, "
            f"{cfg.hole_radius_max_m * 1000:.1f}] mm"
        )
    if contrast < cfg.min_contrast:
        return f"not dark inside: contrast {contrast:.2f} < {cfg.min_contrast}"
    if excess > cfg.plane_tolerance_m:
        return f"rim {dist * 1000:+.1f} mm from the wall plane"
    if protrusion > cfg.protrusion_max_m:
        return f"inside stands {protrusion * 1000:.0f} mm out of the rim (a plug)"
    return ""


def refine_center(gray: np.ndarray, c: Candidate, cfg: SocketConfig) -> tuple[float, float]:
    """Sub-pixel hole centre: the centroid of the dark blob (gray below the midpoint of the inside
    and ring levels) that contains the Hough centre, within the ring's inner edge. Falls back to the
    Hough centre when the blob's area is not within [0.3, 2] of π r²."""
    u, v = c.pixel_uv
    R = int(np.ceil(cfg.rim_inner_ratio * c.radius_px)) + 1
    v0, u0 = max(int(v) - R, 0), max(int(u) - R, 0)
    patch = gray[v0 : int(v) + R + 1, u0 : int(u) + R + 1].astype(np.float32)
    vv, uu = np.mgrid[v0 : v0 + patch.shape[0], u0 : u0 + patch.shape[1]]
    within = np.hypot(uu - u, vv - v) <= cfg.rim_inner_ratio * c.radius_px
    inside = within & (np.hypot(uu - u, vv - v) <= 0.7 * c.radius_px)
    if not inside.any() or not within.any():
        return u, v
    level = (
        0.5 * (patch[inside].mean() + patch[within & ~inside].mean())
        if (within & ~inside).any()
        else patch[inside].mean()
    )
    dark = ((patch <= level) & within).astype(np.uint8)
    n, labels = cv2.connectedComponents(dark, connectivity=8)
    lab = labels[
        min(int(round(v)) - v0, patch.shape[0] - 1), min(int(round(u)) - u0, patch.shape[1] - 1)
    ]
    if lab == 0:
        return u, v
    blob = labels == lab
    area = float(blob.sum())
    if not 0.3 <= area / (np.pi * c.radius_px**2) <= 2.0:
        return u, v
    return float(uu[blob].mean()), float(vv[blob].mean())
