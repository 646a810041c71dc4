"""Which pixels may be the cable before detection, and how removed pixels are painted, for a
cable darker than its background (a black cord) or lighter (a white one).

The robot self-filter and the held-stretch filter (``node.mask_arm``) test only the pixels that
may be taken for the cable, and paint the pixels they remove so that the detector sees no
structure there:

- a dark cable: the dark pixels (gray level at most ``dark_max_gray``), painted white;
- a light cable: the light thin structures (white top-hat of the gray image with a square
  ``LIGHT_KERNEL_FRAC`` of the short side wide, at least ``LIGHT_MIN_CONTRAST`` levels), painted
  with the local background, the morphological opening of the colour image (a light cable on a
  light wall painted white would stay as light as itself, and a white arm would become a light
  blob beside it).
"""

from __future__ import annotations

import cv2
import numpy as np

#: The square of the light top-hat and the opening, as a fraction of the image's short side:
#: wider than the light cables' width in the wrist camera's view (an 8 mm cord at 0.3 m spans
#: 16 px of 480), as the detector's own top-hat (4 %) is.
LIGHT_KERNEL_FRAC = 0.05
#: Gray levels above the local background from which a pixel may be a light cable (the
#: detector's lowest threshold, 8 % of full scale).
LIGHT_MIN_CONTRAST = 20


def _kernel(shape: tuple[int, ...]) -> np.ndarray:
    side = max(3, int(round(LIGHT_KERNEL_FRAC * min(shape[:2]))) | 1)
    return cv2.getStructuringElement(cv2.MORPH_RECT, (side, side))


def may_be_cable(color: np.ndarray, dark_max_gray: int, light: bool) -> np.ndarray:
    """bool (H, W): the pixels of ``color`` (RGB uint8) that may be a dark (``light`` False) or
    light cable."""
    gray = cv2.cvtColor(color, cv2.COLOR_RGB2GRAY)
    if not light:
        return gray <= dark_max_gray
    return cv2.morphologyEx(gray, cv2.MORPH_TOPHAT, _kernel(gray.shape)) >= LIGHT_MIN_CONTRAST


def paint_out(color: np.ndarray, mask: np.ndarray, light: bool) -> np.ndarray:
    """A copy of ``color`` with the pixels of ``mask`` painted out: white for a dark cable, the
    local background (the opening, which a light structure narrower than its square leaves
    out) for a light one."""
    out = color.copy()
    m = np.ascontiguousarray(mask, dtype=bool).view(np.uint8)  # OpenCV's mask: nonzero = on
    if not light:
        # x | 255 = 255 (OpenCV's stubs take no scalar where it accepts one)
        cv2.bitwise_or(out, (255, 255, 255, 0), dst=out, mask=m)  # type: ignore[call-overload]
        return out
    background = cv2.morphologyEx(color, cv2.MORPH_OPEN, _kernel(color.shape))
    cv2.copyTo(background, m, out)
    return out
