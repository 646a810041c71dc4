"""Which pixels of a detector's box are the cable's (paper III-B: "the black pixels in this
region"), before any deprojection.

Rule: dark (gray <= ``dark_max_gray``) with a valid depth; then cut along depth edges (a pixel
whose depth differs from a dark 8-neighbour's by more than ``depth_jump_m`` is dropped: the
cable is continuous in depth along its surface, a dark thing seen beside it but behind it is
not, e.g. another socket's hole peeking out from under the cable, a stain on the wall); of the
connected pieces (8-connected) those at least ``min_component_fraction`` as large as the largest
are the cable (two pieces when a finger hides its middle).
"""

from __future__ import annotations

import cv2
import numpy as np

from service.perception.camera_geometry import valid_depth
from service.perception.config import CableConfig

_WINDOW_3 = np.ones((3, 3), np.uint8)


def large_components(mask: np.ndarray, min_fraction: float) -> np.ndarray:
    """The pixels of the 8-connected components at least ``min_fraction`` of the largest."""
    n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
        mask.view(np.uint8),
        8,
        cv2.CV_32S,
        cv2.CCL_GRANA,  # 3x faster than the default here
    )
    if n <= 2:
        return mask
    area = stats[:, cv2.CC_STAT_AREA].copy()
    area[0] = 0
    return (area >= min_fraction * area.max())[labels]


def depth_edges(mask: np.ndarray, z_m: np.ndarray, jump_m: float) -> np.ndarray:
    """The pixels of ``mask`` whose depth differs from a masked 8-neighbour's by > ``jump_m``."""
    z = z_m.astype(np.float32, copy=False)
    lo = cv2.erode(np.where(mask, z, np.float32(np.inf)), _WINDOW_3)
    hi = cv2.dilate(np.where(mask, z, np.float32(-np.inf)), _WINDOW_3)
    with np.errstate(invalid="ignore"):
        return mask & ((z - lo > jump_m) | (hi - z > jump_m))


def cable_pixels(
    gray: np.ndarray, z_m: np.ndarray, cfg: CableConfig
) -> tuple[np.ndarray, np.ndarray]:
    """(the cable's pixels with depth, the dark body for its thickness: every dark pixel but
    those of the dropped pieces; the edge pixels stay in it: a cylinder's depth jumps at its
    limbs, and a sensor drops returns at silhouettes)."""
    dark = gray <= cfg.dark_max_gray
    with_depth = dark & valid_depth(z_m, cfg.depth_min_m, cfg.depth_max_m)
    cut = with_depth & ~depth_edges(with_depth, z_m, cfg.depth_jump_m)
    cable = large_components(cut, cfg.min_component_fraction)
    return cable, dark & ~(cut & ~cable)
