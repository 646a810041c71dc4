"""A cable detector that needs no training data: the largest dark, elongated blob.

The cable and its plug are black; the wall, the sockets' faces and the floor are light. On every
``downscale``-th pixel: gray <= ``dark_max_gray``, a 3x3 morphological closing (rejoins a cable
broken by a specular highlight), connected components (8-connected). A component is a candidate
when its area (in full-resolution pixels) is >= ``min_area_px`` and its elongation
e = (box diagonal)² / area is >= ``min_elongation`` (a thin tube of length L and width w has
e ~ L / w; a disc has 2.5, a square 2). score = min(1, e / (4 min_elongation)); detections are
ordered by area × score, largest first (a big, clearly elongated blob). The box is the
component's, padded by ``pad_px``.
"""

from __future__ import annotations

import cv2
import numpy as np

from service.perception.config import DetectorConfig
from service.perception.detectors.protocol import Detection
from service.perception.scratch import scratch

_KERNEL = np.ones((3, 3), np.uint8)


class ClassicalCableDetector:
    """Dark-pixel mask + morphology + connected components (see the module docstring)."""

    def __init__(self, cfg: DetectorConfig | None = None) -> None:
        self.cfg = cfg or DetectorConfig()

    def detect(self, color: np.ndarray) -> list[Detection]:
        if not isinstance(color, np.ndarray) or color.ndim != 3 or color.shape[2] != 3:
            return []
        c, s = self.cfg, self.cfg.downscale
        h, w = color.shape[:2]
        # every s-th row only (a strided view OpenCV reads as is; gray is per pixel), the columns
        # after the threshold; into scratch arrays (service.perception.scratch): 2.5x faster
        rows = color[::s]
        gray = scratch("detector_gray", rows.shape[:2], np.uint8)
        cv2.cvtColor(rows, cv2.COLOR_RGB2GRAY, dst=gray)
        dark = scratch("detector_dark", rows.shape[:2], np.uint8)
        cv2.compare(gray, c.dark_max_gray, cv2.CMP_LE, dst=dark)
        dark = np.ascontiguousarray(dark[:, ::s])
        mask = cv2.morphologyEx(dark, cv2.MORPH_CLOSE, _KERNEL)
        _, _, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(
            mask,
            8,
            cv2.CV_32S,
            cv2.CCL_GRANA,  # 3x faster than the default here
            labels=scratch("detector_labels", mask.shape, np.int32),
        )
        found = []
        for x, y, bw, bh, area in stats[1:]:
            area_px = float(area) * s * s
            elongation = (bw * bw + bh * bh) / float(area)
            if area_px < c.min_area_px or elongation < c.min_elongation:
                continue
            box = (
                max(x * s - c.pad_px, 0),
                max(y * s - c.pad_px, 0),
                min((x + bw) * s + c.pad_px, w),
                min((y + bh) * s + c.pad_px, h),
            )
            score = float(min(1.0, elongation / (4.0 * c.min_elongation)))
            found.append((area_px * score, Detection(tuple(float(b) for b in box), score)))
        found.sort(key=lambda a: -a[0])
        return [d for _, d in found]
